//! `strapcal qualify`: can this IMU find latitude with this procedure, and
//! how long must it dwell? (see `strapcal::qualify` for the model).

use std::path::{Path, PathBuf};
use strapcal::allan::report::AllanDoc;
use strapcal::dataset::procedure::resolve;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::units::{RAD_PER_ARCMIN, RAD_PER_DEG};
use strapcal::io::json::to_json;
use strapcal::io::number_format::fixed;
use strapcal::qualify::{qualify, LINEAR_LIMIT_RAD};
use strapcal::report::documents::QualifyDoc;
use strapcal::report::qualification_table::{self, BeyondModel};
use strapcal::sensor::imu::{
    accel_noise_si, gyro_noise_si, resolve_imu, ImuSource, NoiseModel, DEFAULT_GM_TAU_S,
};

/// Arguments of `strapcal qualify`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// IMU: a shipped preset (nav-rlg, paper-rlg, tactical-fog, industrial-mems,
    /// consumer-mems), a preset or instance file, or `datasheet` with the noise flags below.
    #[arg(long)]
    pub imu: String,
    /// Procedure: a shipped name or a path.
    #[arg(long)]
    pub procedure: String,
    /// Re-orient a one-face procedure to this up face (+x .. -z).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<strapcal::geo::frames::Face>,
    /// Target latitude 1σ, arc-minutes.
    #[arg(long, allow_hyphen_values = true)]
    pub target_arcmin: f64,
    /// Site latitude (degrees or D:M:S).
    #[arg(long, default_value_t = strapcal::geo::latitude::PLANNING_DEG, allow_hyphen_values = true, value_parser = crate::cli::args::estimable_latitude_deg)]
    pub latitude_deg: f64,
    /// Dwell per position, s (default: the procedure's, else 300).
    #[arg(long, allow_hyphen_values = true)]
    pub dwell_s: Option<f64>,
    /// Time between positions (turning the table), s.
    #[arg(long, default_value_t = 30.0)]
    pub transition_s: f64,
    /// Datasheet: gyro angle random walk, deg/√h.
    #[arg(long)]
    pub arw_deg_rt_h: Option<f64>,
    /// Datasheet: gyro bias instability B (IEEE 952; Allan floor 0.664 B), deg/h.
    #[arg(long)]
    pub bias_instability_deg_h: Option<f64>,
    /// Datasheet: gyro rate random walk, deg/h/√h.
    #[arg(long, default_value_t = 0.0)]
    pub rrw_deg_h_rt_h: f64,
    /// Datasheet: accelerometer velocity random walk, m/s/√h.
    #[arg(long, default_value_t = 0.0)]
    pub vrw_m_s_rt_h: f64,
    /// Datasheet: accelerometer bias instability, mg.
    #[arg(long, default_value_t = 0.0)]
    pub accel_bias_instability_mg: f64,
    /// Replace output files that already exist (without it an existing
    /// output is refused).
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Plot σ versus dwell (SVG or PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Record the run in the records database (--db or STRAPCAL_DB): the
    /// σ at the dwell, the dwell needed and the verdict.
    #[arg(long)]
    pub record: bool,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
}

fn nonneg(v: f64, flag: &str) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::input(
            Location::field(flag),
            format!("{v}: expected a finite number >= 0"),
        ))
    }
}

/// The noise model from `--imu`.
pub fn noise_from_args(a: &Args) -> Result<(String, NoiseModel)> {
    if a.imu == "datasheet" {
        let arw = a.arw_deg_rt_h.ok_or_else(|| {
            Error::input(
                Location::argument("arw_deg_rt_h"),
                "required with --imu datasheet",
            )
        })?;
        let bi = a.bias_instability_deg_h.ok_or_else(|| {
            Error::input(
                Location::argument("bias_instability_deg_h"),
                "required with --imu datasheet",
            )
        })?;
        let noise = NoiseModel {
            gyro: gyro_noise_si(
                nonneg(arw, "--arw-deg-rt-h")?,
                nonneg(bi, "--bias-instability-deg-h")?,
                nonneg(a.rrw_deg_h_rt_h, "--rrw-deg-h-rt-h")?,
                0.0,
            ),
            accel: accel_noise_si(
                nonneg(a.vrw_m_s_rt_h, "--vrw-m-s-rt-h")?,
                nonneg(a.accel_bias_instability_mg, "--accel-bias-instability-mg")?,
                0.0,
                0.0,
            ),
            bias_instability_tau_s: DEFAULT_GM_TAU_S.to_vec(),
        };
        return Ok(("datasheet".into(), noise));
    }
    if a.imu.to_ascii_lowercase().ends_with(".json") && !looks_like_instance(&a.imu) {
        return noise_from_allan_json(Path::new(&a.imu));
    }
    let src = resolve_imu(&a.imu, Path::new("."))?;
    Ok(match src {
        ImuSource::Preset(p) => (p.name.clone(), p.noise()),
        ImuSource::Instance(i) => (i.name.clone(), i.noise.clone()),
    })
}

/// `true` when a JSON file is an IMU instance file rather than `strapcal allan --json` output.
fn looks_like_instance(path: &str) -> bool {
    strapcal::io::open::read_text(Path::new(path)).is_ok_and(|t| !AllanDoc::is_allan_json(&t))
}

/// Noise terms from `strapcal allan --json` output ([`AllanDoc::noise_model`]),
/// its notes on stderr.
fn noise_from_allan_json(path: &Path) -> Result<(String, NoiseModel)> {
    let text = strapcal::io::open::read_text(path)?;
    let (noise, notes) = AllanDoc::from_json_str(&text, path)?.noise_model(path)?;
    for n in notes {
        crate::cli::output::warn_line(&format!("strapcal: note: {n}"));
    }
    Ok((format!("allan:{}", path.display()), noise))
}

/// Run `strapcal qualify`.
pub fn run(a: &Args) -> Result<()> {
    let lat = a.latitude_deg;
    // 1e-6′ (6e-5″) to 10800′ (180°): a subnormal target (4.9e-324) was
    // 0 rad once converted.
    if !(a.target_arcmin.is_finite() && (1e-6..=10_800.0).contains(&a.target_arcmin)) {
        return Err(Error::input(
            Location::argument("target_arcmin"),
            format!(
                "{}: expected a positive number of arc-minutes from 1e-6 to 10800",
                strapcal::error::short_number(a.target_arcmin)
            ),
        ));
    }
    if !(a.transition_s.is_finite() && a.transition_s >= 0.0) {
        return Err(Error::input(
            Location::argument("transition_s"),
            "expected a number of seconds >= 0",
        ));
    }
    let (imu_name, noise) = noise_from_args(a)?;
    let mut procedure = resolve(&a.procedure, Path::new("."))?;
    if let Some(face) = a.up {
        procedure = procedure.reoriented(face)?;
    }
    let statics: Vec<Option<f64>> = procedure
        .steps
        .iter()
        .filter_map(|s| match s {
            strapcal::dataset::procedure::Step::Static { dwell_s, .. } => Some(*dwell_s),
            _ => None,
        })
        .collect();
    if statics.is_empty() {
        return Err(Error::input(
            Location::argument("procedure"),
            format!(
                "procedure '{}' has no static position: a latitude needs at least one",
                procedure.name
            ),
        ));
    }
    let dwell = match a.dwell_s {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => {
            return Err(Error::input(
                Location::argument("dwell_s"),
                format!("{d}: expected a positive number of seconds"),
            ))
        }
        None => match statics.iter().find_map(|d| *d) {
            Some(d) if d.is_finite() && d > 0.0 => d,
            Some(d) => {
                return Err(Error::input(
                    Location::argument("procedure"),
                    format!(
                        "procedure '{}': the first static step's dwell_s = {} s must be positive (or give --dwell-s)",
                        procedure.name,
                        strapcal::error::short_number(d)
                    ),
                ))
            }
            None => 300.0,
        },
    };
    if let Some(p) = &a.plot {
        strapcal::plot::format_of(p, "plot")?;
    }
    let q = qualify(
        &noise,
        &procedure,
        lat * RAD_PER_DEG,
        a.target_arcmin * RAD_PER_ARCMIN,
        dwell,
        a.transition_s,
    )?;
    if let Some(p) = &a.plot {
        let bytes = strapcal::plot::qualify::render(&q, &imu_name, &procedure.name, p)?;
        strapcal::io::atomic::write_atomic(p, &bytes, "plot", a.force)?;
    }
    let doc = QualifyDoc {
        imu: imu_name,
        procedure: procedure.name.clone(),
        qualification: q,
    };
    if a.record {
        let target = a.db.target()?;
        // The result depends on the noise model, the procedure (both in
        // the fingerprint) and these options.
        let key = format!(
            "qualify latitude_deg={lat} target_arcmin={} dwell_s={dwell} transition_s={} up={:?}",
            a.target_arcmin, a.transition_s, a.up
        );
        let rec = strapcal::records::qualify_record(
            &doc,
            strapcal::records::qualify_fingerprint(&noise, &procedure),
            key,
            crate::cli::output::command_line(),
            to_json(&doc)?,
        );
        let r = strapcal::records::record(&target, &rec)?;
        crate::cli::output::warn_line(&crate::cli::args::recorded_line(r));
    }
    crate::cli::output::emit(&doc, a.json, crate::cli::output::KeyOrder::Declared, text)
}

/// The text table: the report's qualification rows
/// ([`qualification_table::rows`]) with the limits above and the
/// variants' reasons below.
fn text(doc: &QualifyDoc) -> String {
    use std::fmt::Write as _;
    let (q, imu, procedure) = (&doc.qualification, &doc.imu, &doc.procedure);
    let mut out = String::new();
    // σ beyond the first-order model's range mean nothing: print the bound.
    let limit = qualification_table::limit_arcmin();
    let cell = |v: f64| qualification_table::sigma_cell(v, BeyondModel::Bound);
    writeln!(
            out,
        "Qualification of {imu} with {procedure} at φ = {}°: target 1σ = {}′, dwell {} s per position (+{} s between positions)",
        fixed(q.latitude_deg, 4), fixed(q.target_arcmin, 3), fixed(q.dwell_s, 0), fixed(q.transition_s, 0)
    ).ok();
    writeln!(
            out,
        "Classical one-position limits: white gyro {}′ (nominal) / {}′ (normalized); Allan-minimum floor 0.664B/(Ω cos φ) = {}′",
        cell(q.classical.white_nominal_arcmin), cell(q.classical.white_normalized_arcmin), cell(q.classical.floor_nominal_arcmin)
    ).ok();
    writeln!(
        out,
        "{:<11} {:<6} {:>4} | {:>9} = RSS of {:>9} {:>9} {:>9} {:>9} | {:>9} {:>12} | verdict",
        "estimator",
        "flips",
        "pos",
        "σ′",
        "gyro wn",
        "gyro bi",
        "gyro rw",
        "accel",
        "best σ′",
        "dwell needed"
    )
    .ok();
    for [estimator, flips, pos, sigma, white, bi, rw, accel, best, dwell, verdict] in
        qualification_table::rows(q, BeyondModel::Bound)
    {
        writeln!(
            out,
            "{estimator:<11} {flips:<6} {pos:>4} | {sigma:>9}         {white:>9} {bi:>9} {rw:>9} {accel:>9} | {best:>9} {dwell:>12} | {verdict}"
        ).ok();
    }
    writeln!(
        out,
        "  (accel = RSS of its white, bias-instability and random-walk parts)"
    )
    .ok();
    if qualification_table::any_beyond_model(q) {
        writeln!(
            out,
            "  >{}: beyond the first-order model ({}°), where the predicted σ has no meaning",
            fixed(limit, 0),
            fixed(LINEAR_LIMIT_RAD.to_degrees(), 0)
        )
        .ok();
    }
    for v in &q.variants {
        writeln!(
            out,
            "  {} {}: {}",
            v.estimator,
            if v.flipped { "with flips" } else { "as given" },
            v.reason
        )
        .ok();
    }
    out
}
