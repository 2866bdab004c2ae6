//! `strapcal simulate`: write a simulated dataset (per-step CSVs,
//! `dataset.toml`, `truth.json`) of a procedure run on an IMU instance, or
//! draw an IMU instance from a preset (`--draw-instance FILE`). With
//! `--positions N` a free-positions procedure runs as a hand-held session
//! (`simulate::handheld`: random attitudes, motions between them, one
//! continuous log).

use crate::cli::args::Seconds;
use crate::cli::output::{emit, progress_bar, KeyOrder};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use strapcal::dataset::manifest::{OutputKind, ProcedureRef};
use strapcal::dataset::procedure::{resolve, BUILTIN};
use strapcal::error::{Error, Location, Result};
use strapcal::geo::frames::Face;
use strapcal::geo::units::{parse_triple, RAD_PER_ARCSEC};
use strapcal::io::atomic::write_atomic;
use strapcal::io::number_format::fixed;
use strapcal::sensor::imu::{resolve_imu, ImuSource};
use strapcal::simulate::handheld::{Handheld, DEFAULT_MOTION_S};
use strapcal::simulate::{total_samples, write_dataset, SimConfig, TableErrors};

/// Arguments of `strapcal simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// IMU: a shipped preset (nav-rlg, paper-rlg, tactical-fog, industrial-mems, consumer-mems) or a preset/instance file.
    #[arg(long)]
    pub imu: String,
    /// Seed of the instance drawn from a preset (ignored for instance files).
    #[arg(long, default_value_t = 0)]
    pub instance_seed: u64,
    /// Only draw an instance from the preset and save it to this file (TOML), then stop.
    #[arg(long, conflicts_with_all = ["procedure", "out"])]
    pub draw_instance: Option<PathBuf>,
    /// Procedure: a shipped name or a path to a procedure TOML file.
    #[arg(long, required_unless_present = "draw_instance")]
    pub procedure: Option<String>,
    /// Re-orient a one-axis procedure (the sweeps) to this up face (+x..-z).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Site latitude (degrees or D:M:S).
    #[arg(
        long,
        allow_hyphen_values = true,
        required_unless_present = "draw_instance",
        value_parser = crate::cli::args::latitude_deg
    )]
    pub latitude_deg: Option<f64>,
    /// Height above the ellipsoid, m.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    pub height_m: f64,
    /// Gravity override, m/s² (default: Somigliana normal gravity at the site).
    #[arg(long)]
    pub gravity_m_s2: Option<f64>,
    /// Site name written to the manifest.
    #[arg(long, default_value = "simulated")]
    pub site: String,
    /// Session seed: noise, in-run drift and per-step heading errors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output dataset directory.
    #[arg(long, required_unless_present = "draw_instance")]
    pub out: Option<PathBuf>,
    /// Dwell of every static step, s (default: the procedure's, else 60 s;
    /// hand-held sessions 10 s). Hand-held sessions also take a range
    /// MIN:MAX: each hold's dwell drawn uniformly from it.
    #[arg(long, value_parser = crate::cli::args::seconds)]
    pub dwell_s: Option<Seconds>,
    /// Hand-held session of a free-positions procedure: the number of
    /// random static attitudes (one continuous log with motions between them).
    #[arg(long)]
    pub positions: Option<usize>,
    /// Hand-held sessions: duration of each motion between two positions, s
    /// (default 3), or a range MIN:MAX (each motion's drawn uniformly from it).
    #[arg(long, value_parser = crate::cli::args::seconds)]
    pub motion_s: Option<Seconds>,
    /// Output rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,
    /// Output as rates (rad/s, m/s²) or increments per sample (rad, m/s).
    #[arg(long, default_value = "rate")]
    pub output: String,
    /// Write gzip-compressed step files (.csv.gz).
    #[arg(long)]
    pub gzip: bool,
    /// Replace a non-empty output directory (or, with --draw-instance, an
    /// existing instance file).
    #[arg(long)]
    pub force: bool,
    /// Write a session larger than the size limit (8 GiB estimated; the
    /// free space of the target's file system is checked in any case).
    #[arg(long)]
    pub allow_large: bool,
    /// Table axis tilt about east and north, arcsec ("E,N"; default 0,0).
    #[arg(long, allow_hyphen_values = true)]
    pub table_tilt_arcsec: Option<String>,
    /// Table zero-heading offset ψ₀, degrees (clockwise; default 0).
    #[arg(long, allow_hyphen_values = true)]
    pub heading_offset_deg: Option<f64>,
    /// IMU mounting misalignment on the table, small rotation in the platform frame, arcsec ("X,Y,Z"; default 0,0,0).
    #[arg(long, allow_hyphen_values = true)]
    pub mount_arcsec: Option<String>,
    /// 1σ per-step heading (positioning) error of the table, arcsec (default 0).
    #[arg(long)]
    pub heading_error_arcsec: Option<f64>,
    /// 1σ per axis of a random placement error of every static position,
    /// degrees: a session held or pressed by hand instead of a precise
    /// table (default 0).
    #[arg(long)]
    pub placement_error_deg: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Simulate a lot of N units into --out (unit-0001 …, serials LOTNAME-0001 …), each its own instance of the preset.
    #[arg(long, requires = "lot_name")]
    pub lot: Option<usize>,
    /// The lot's name (the serials' prefix, the manifests' `lot`).
    #[arg(long, requires = "lot")]
    pub lot_name: Option<String>,
    /// Lots: sessions per unit (unit-0001-s1, -s2, …).
    #[arg(long, default_value_t = 1)]
    pub sessions: usize,
    /// Lots: days between a unit's sessions.
    #[arg(long, default_value_t = 90.0)]
    pub interval_days: f64,
    /// Lots: 1σ drift per year of every bias, in multiples of the preset's bias instability (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub drift_per_year: f64,
    /// Lots: date of every unit's first session (RFC 3339).
    #[arg(long, default_value = "2024-01-01T00:00:00Z")]
    pub lot_start: String,
}

/// `strapcal simulate --lot --json` output.
#[derive(Debug, Serialize)]
struct LotDoc {
    out_dir: PathBuf,
    lot: String,
    preset: String,
    procedure: String,
    seed: u64,
    datasets: Vec<LotDatasetDoc>,
}

#[derive(Debug, Serialize)]
struct LotDatasetDoc {
    folder: String,
    serial: String,
    session: usize,
    date: Option<String>,
    instance_seed: Option<u64>,
}

/// `--lot N`: one dataset per unit and session under `out`.
fn run_lot(
    a: &Args,
    n: usize,
    cfg: &SimConfig,
    source: &ImuSource,
    out: &Path,
    quiet: bool,
) -> Result<()> {
    let ImuSource::Preset(preset) = source else {
        return Err(Error::input(
            Location::argument("imu"),
            "--lot draws every unit from a preset: give a preset, not an instance",
        ));
    };
    if cfg.procedure_ref.path.is_some() {
        return Err(Error::input(
            Location::argument("procedure"),
            "--lot takes a shipped procedure (its name), not a procedure file",
        ));
    }
    if n == 0 || a.sessions == 0 {
        return Err(Error::input(
            Location::argument(if n == 0 { "lot" } else { "sessions" }),
            "expected at least 1",
        ));
    }
    if !(a.interval_days.is_finite() && a.interval_days >= 0.0) {
        return Err(Error::input(
            Location::argument("interval_days"),
            "expected a finite number of days >= 0",
        ));
    }
    if !(a.drift_per_year.is_finite() && a.drift_per_year >= 0.0) {
        return Err(Error::input(
            Location::argument("drift_per_year"),
            "expected a finite multiple >= 0",
        ));
    }
    let start = strapcal::dataset::conditions::Timestamp::parse(&a.lot_start)
        .map_err(|m| Error::input(Location::argument("lot_start"), m))?;
    let spec = strapcal::simulate::lot::LotSpec {
        name: a.lot_name.clone().unwrap_or_default(),
        units: n,
        sessions: a.sessions,
        interval_days: a.interval_days,
        drift_per_year: a.drift_per_year,
        start_unix_s: start.unix_s().floor() as i64,
        seed: a.seed,
        model: preset.name.clone(),
    };
    let sessions = strapcal::simulate::lot::sessions(cfg, preset, &spec);
    if out.exists()
        && !a.force
        && std::fs::read_dir(out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
    {
        return Err(Error::input(
            Location::argument("out"),
            format!(
                "{} is not empty (use --force to replace its unit folders)",
                out.display()
            ),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let pb = progress_bar(sessions.len() as u64, "simulating lot", quiet);
    let mut docs = Vec::new();
    for (i, s) in sessions.iter().enumerate() {
        let extra = vec![("README.md".to_string(), readme(&s.config).into_bytes())];
        write_dataset(
            &s.config,
            &out.join(&s.folder),
            a.force,
            &[],
            &extra,
            &mut |_| {},
        )?;
        pb.set_position(i as u64 + 1);
        docs.push(LotDatasetDoc {
            folder: s.folder.clone(),
            serial: s.serial.clone(),
            session: s.session,
            date: s
                .config
                .identity
                .conditions
                .as_ref()
                .and_then(|c| c.date.as_ref())
                .map(|d| d.as_str().to_string()),
            instance_seed: s.config.imu.instance_seed,
        });
    }
    pb.finish_and_clear();
    let doc = LotDoc {
        out_dir: out.to_path_buf(),
        lot: spec.name.clone(),
        preset: preset.name.clone(),
        procedure: cfg.procedure.name.clone(),
        seed: a.seed,
        datasets: docs,
    };
    emit(&doc, a.json, KeyOrder::Declared, |d| {
        format!(
            "wrote lot {} ({} units × {} session(s) of {}, preset {}) to {}\n",
            d.lot,
            n,
            a.sessions,
            d.procedure,
            d.preset,
            d.out_dir.display()
        )
    })
}

/// `strapcal simulate --json` output.
#[derive(Debug, Serialize)]
struct Report {
    out_dir: Option<PathBuf>,
    instance_file: Option<PathBuf>,
    imu: String,
    preset: String,
    instance_seed: Option<u64>,
    procedure: Option<String>,
    seed: Option<u64>,
    rate_hz: Option<f64>,
    samples: Option<u64>,
    files: Vec<String>,
    steps: Vec<StepReport>,
    /// `handheld` for a hand-held session (absent for table sessions).
    #[serde(skip_serializing_if = "Option::is_none")]
    mode: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    positions: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    dwell_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    motion_s: Option<f64>,
    /// Hand-held sessions with `--dwell-s MIN:MAX`: the range, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    dwell_range_s: Option<[f64; 2]>,
    /// Hand-held sessions with `--motion-s MIN:MAX`: the range, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    motion_range_s: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    motions: Option<Vec<MotionReport>>,
}

#[derive(Debug, Serialize)]
struct MotionReport {
    from: String,
    to: String,
    samples: u64,
    duration_s: f64,
    angle_deg: f64,
    axis_body: [f64; 3],
}

#[derive(Debug, Serialize)]
struct StepReport {
    label: String,
    samples: u64,
    duration_s: f64,
    omega_mean_deg_h: [f64; 3],
    f_mean_m_s2: [f64; 3],
}

/// README.md of a simulated dataset.
fn readme(cfg: &SimConfig) -> String {
    let n: usize = cfg.procedure.steps.len();
    let (what, files) = match &cfg.handheld {
        Some(h) => (
            format!(
                "a hand-held session of {} random positions ({} s each, motions of {} s)",
                h.positions,
                h.dwell_range_s.map_or_else(
                    || cfg
                        .dwell_s
                        .unwrap_or(strapcal::simulate::handheld::DEFAULT_HANDHELD_DWELL_S)
                        .to_string(),
                    |[lo, hi]| format!("{lo}–{hi}")
                ),
                h.motion_range_s
                    .map_or_else(|| h.motion_s.to_string(), |[lo, hi]| format!("{lo}–{hi}"))
            ),
            "`log.csv` the continuous log (header `t,gx,gy,gz,ax,ay,az`, SI units; positions found by the detector),\n  \
             `truth.json` every true parameter (constant errors, noise model, per-position attitude and sample range,\n  \
             per-motion angle, axis and sample range)",
        ),
        None => (
            format!("{n} steps"),
            "`steps/` the per-step samples (header `t,gx,gy,gz,ax,ay,az`, SI units),\n  \
             `truth.json` every true parameter (constant errors, noise model, table errors, per-step attitude and\n  \
             expected outputs)",
        ),
    };
    format!(
        "# Simulated dataset: {proc} on {imu}\n\n\
         Generated by strapcal {ver} with:\n\n```sh\n{cmd}\n```\n\n\
         * procedure `{proc}` ({what}), site {site} at latitude {lat}° (height {h} m), {rate} Hz, {out} output;\n\
         * IMU `{imu}` (preset `{preset}`, instance seed {iseed}), session seed {seed};\n\
         * `dataset.toml` is the manifest, {files}, `imu-instance.toml` the unit (accepted by `--imu`).\n\n\
         The same command and seeds give byte-identical files. See docs/simulate.md for the model.\n",
        proc = cfg.procedure.name,
        imu = cfg.imu.name,
        ver = env!("CARGO_PKG_VERSION"),
        cmd = crate::cli::output::command_line(),
        site = cfg.site_name,
        lat = cfg.latitude_rad.to_degrees(),
        h = cfg.height_m,
        rate = cfg.rate_hz,
        out = match cfg.output {
            OutputKind::Rate => "rate (rad/s, m/s²)",
            OutputKind::Increment => "increment (rad, m/s per sample)",
        },
        preset = cfg.imu.preset,
        iseed = cfg.imu.instance_seed.map_or("—".to_string(), |s| s.to_string()),
        seed = cfg.seed,
    )
}

/// The hand-held mode asked for (`--positions`, `--motion-s`), refusing the
/// table-only flags with it and `--motion-s` without it.
fn handheld_mode(a: &Args) -> Result<Option<Handheld>> {
    let Some(positions) = a.positions else {
        if a.motion_s.is_some() {
            return Err(Error::input(
                Location::argument("motion_s"),
                "a motion duration is for a hand-held session: give --positions N with a free-positions procedure",
            ));
        }
        return Ok(None);
    };
    for (option, given) in [
        ("up", a.up.is_some()),
        ("table_tilt_arcsec", a.table_tilt_arcsec.is_some()),
        ("heading_offset_deg", a.heading_offset_deg.is_some()),
        ("mount_arcsec", a.mount_arcsec.is_some()),
        ("heading_error_arcsec", a.heading_error_arcsec.is_some()),
        ("placement_error_deg", a.placement_error_deg.is_some()),
    ] {
        if given {
            return Err(Error::input(
                Location::argument(option),
                "a table option makes no sense in a hand-held session (--positions): its attitudes are random and there is no table",
            ));
        }
    }
    Ok(Some(Handheld {
        positions,
        motion_s: a
            .motion_s
            .and_then(Seconds::fixed)
            .unwrap_or(DEFAULT_MOTION_S),
        dwell_range_s: a.dwell_s.and_then(Seconds::range),
        motion_range_s: a.motion_s.and_then(Seconds::range),
    }))
}

fn base() -> PathBuf {
    PathBuf::from(".")
}

/// Run `strapcal simulate`: draw an instance, or configure a session
/// ([`session_config`]) and write it as one dataset ([`write_session`])
/// or a lot ([`run_lot`]).
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let source = resolve_imu(&a.imu, &base())?;
    let imu_path = Path::new(&a.imu);
    let imu_input: Option<&Path> = imu_path.is_file().then_some(imu_path);
    if let Some(path) = &a.draw_instance {
        return draw_instance(a, &source, imu_input, path);
    }
    // clap guarantees these when --draw-instance is absent.
    let (Some(pname), Some(out)) = (&a.procedure, &a.out) else {
        return Err(Error::input(
            Location::argument("procedure"),
            "--procedure, --latitude-deg and --out are required",
        ));
    };
    let cfg = session_config(a, &source, pname)?;
    if let Some(n) = a.lot {
        return run_lot(a, n, &cfg, &source, out, quiet);
    }
    let r = write_session(a, &cfg, imu_input, pname, out, quiet)?;
    emit(&r, a.json, KeyOrder::Declared, |r| session_text(r, a))
}

/// `--draw-instance FILE`: draw an instance from the preset and write it.
fn draw_instance(
    a: &Args,
    source: &ImuSource,
    imu_input: Option<&Path>,
    path: &Path,
) -> Result<()> {
    if !matches!(source, ImuSource::Preset(_)) {
        return Err(Error::input(
            Location::argument("imu"),
            "--draw-instance needs a preset (a shipped name or a preset file), not an instance",
        ));
    }
    let imu = source.instance(a.instance_seed);
    if let Some(i) = imu_input {
        strapcal::io::atomic::ensure_not_input(path, &[i], "draw_instance")?;
    }
    write_atomic(
        path,
        imu.to_toml_string()?.as_bytes(),
        "draw_instance",
        a.force,
    )?;
    let r = Report {
        out_dir: None,
        instance_file: Some(path.to_path_buf()),
        imu: imu.name.clone(),
        preset: imu.preset.clone(),
        instance_seed: imu.instance_seed,
        procedure: None,
        seed: None,
        rate_hz: None,
        samples: None,
        files: vec![path.display().to_string()],
        steps: vec![],
        mode: None,
        positions: None,
        dwell_s: None,
        motion_s: None,
        dwell_range_s: None,
        motion_range_s: None,
        motions: None,
    };
    emit(&r, a.json, KeyOrder::Declared, |r| {
        format!(
            "wrote IMU instance '{}' (preset {}, instance seed {}) to {}\n",
            r.imu,
            r.preset,
            a.instance_seed,
            path.display()
        )
    })
}

/// The session the flags describe: procedure (re-oriented by `--up`),
/// site, rate, output kind, hand-held mode and table errors, each flag
/// checked.
fn session_config(a: &Args, source: &ImuSource, pname: &str) -> Result<SimConfig> {
    let imu = source.instance(a.instance_seed);
    let Some(lat) = a.latitude_deg else {
        return Err(Error::input(
            Location::argument("procedure"),
            "--procedure, --latitude-deg and --out are required",
        ));
    };
    let mut procedure = resolve(pname, &base())?;
    let mut procedure_ref = if BUILTIN.iter().any(|(n, _)| *n == pname) {
        ProcedureRef {
            name: Some(pname.to_string()),
            path: None,
            up: None,
        }
    } else {
        ProcedureRef {
            name: None,
            path: Some("procedure.toml".into()),
            up: None,
        }
    };
    let handheld = handheld_mode(a)?;
    if let Some(u) = &a.up {
        let face: Face = u
            .parse()
            .map_err(|m: String| Error::input(Location::argument("up"), m))?;
        procedure = procedure.reoriented(face)?;
        procedure_ref.up = Some(face.to_string());
    }
    let output = match a.output.to_ascii_lowercase().as_str() {
        "rate" => OutputKind::Rate,
        "increment" => OutputKind::Increment,
        o => {
            return Err(Error::input(
                Location::argument("output"),
                format!("unknown output '{o}': expected rate or increment"),
            ))
        }
    };
    let table = table_errors(a)?;
    let mut cfg = SimConfig::new(procedure, imu, lat.to_radians(), a.seed);
    cfg.procedure_ref = procedure_ref;
    cfg.height_m = a.height_m;
    cfg.gravity_m_s2 = a.gravity_m_s2;
    cfg.site_name = a.site.clone();
    cfg.rate_hz = a.rate_hz;
    if a.dwell_s.is_some_and(|d| d.range().is_some()) && handheld.is_none() {
        return Err(Error::input(
            Location::argument("dwell_s"),
            "a dwell range MIN:MAX is for a hand-held session (--positions N): a table procedure's steps take one dwell",
        ));
    }
    cfg.dwell_s = a.dwell_s.and_then(Seconds::fixed);
    cfg.output = output;
    cfg.gzip = a.gzip;
    cfg.handheld = handheld;
    cfg.table = table;
    Ok(cfg)
}

/// The table's errors from `--table-tilt-arcsec`, `--heading-offset-deg`,
/// `--mount-arcsec`, `--heading-error-arcsec` and `--placement-error-deg`
/// (SI inside).
fn table_errors(a: &Args) -> Result<TableErrors> {
    let tilt_arcsec = a.table_tilt_arcsec.as_deref().unwrap_or("0,0");
    let tilt = parse_triple(
        &format!("{tilt_arcsec},0"),
        &Location::argument("table_tilt_arcsec"),
    )
    .map_err(|_| {
        Error::input(
            Location::argument("table_tilt_arcsec"),
            format!("'{tilt_arcsec}': expected two comma-separated numbers E,N (arcsec)"),
        )
    })?;
    let mount = parse_triple(
        a.mount_arcsec.as_deref().unwrap_or("0,0,0"),
        &Location::argument("mount_arcsec"),
    )?;
    let heading_offset_deg = a.heading_offset_deg.unwrap_or(0.0);
    let heading_error_arcsec = a.heading_error_arcsec.unwrap_or(0.0);
    let placement_error_deg = a.placement_error_deg.unwrap_or(0.0);
    for (flag, v) in [
        ("--heading-offset-deg", heading_offset_deg),
        ("--heading-error-arcsec", heading_error_arcsec),
        ("--placement-error-deg", placement_error_deg),
    ] {
        if !v.is_finite() {
            return Err(Error::input(
                Location::field(flag),
                "expected a finite number",
            ));
        }
    }
    if placement_error_deg < 0.0 {
        return Err(Error::input(
            Location::argument("placement_error_deg"),
            "expected a standard deviation >= 0",
        ));
    }
    if heading_error_arcsec < 0.0 {
        return Err(Error::input(
            Location::argument("heading_error_arcsec"),
            "expected a standard deviation >= 0",
        ));
    }
    Ok(TableErrors {
        tilt_rad: [tilt[0] * RAD_PER_ARCSEC, tilt[1] * RAD_PER_ARCSEC],
        heading_offset_rad: heading_offset_deg.to_radians(),
        mount_rad: mount.map(|v| v * RAD_PER_ARCSEC),
        heading_error_sigma_rad: heading_error_arcsec * RAD_PER_ARCSEC,
        placement_error_sigma_rad: placement_error_deg.to_radians(),
    })
}

/// Write one session's dataset into `out` (size and free space checked
/// first, inputs never replaced) and describe it.
fn write_session(
    a: &Args,
    cfg: &SimConfig,
    imu_input: Option<&Path>,
    pname: &str,
    out: &Path,
    quiet: bool,
) -> Result<Report> {
    let handheld = cfg.handheld;
    let total = total_samples(cfg)?;
    check_size(total, cfg.gzip, out, a.allow_large)?;
    let mut inputs: Vec<&Path> = Vec::new();
    if let Some(i) = imu_input {
        inputs.push(i);
    }
    let proc_path = Path::new(pname);
    let custom_proc = cfg.procedure_ref.path.is_some();
    // A hand-held dataset's procedure.toml is written by the library (its
    // min_positions may be lowered to N).
    if custom_proc {
        inputs.push(proc_path);
    }
    let mut extra = vec![("README.md".to_string(), readme(cfg).into_bytes())];
    if custom_proc && handheld.is_none() {
        // The manifest names procedure.toml: copy the user's file in.
        let text = strapcal::io::open::read_all(proc_path)?;
        extra.push(("procedure.toml".into(), text));
    }
    let pb = progress_bar(total, "simulating", quiet);
    let (session, written) = write_dataset(cfg, out, a.force, &inputs, &extra, &mut |n| {
        pb.set_position(n)
    })?;
    pb.finish_and_clear();
    let steps: Vec<StepReport> = session
        .averages
        .iter()
        .map(|s| StepReport {
            label: s.label.clone(),
            samples: s.count,
            duration_s: s.duration_s,
            omega_mean_deg_h: (s.omega_rad_s / strapcal::geo::units::RAD_S_PER_DEG_H).into(),
            f_mean_m_s2: s.f_m_s2.into(),
        })
        .collect();
    let truth = session.truth.handheld.as_ref();
    Ok(Report {
        out_dir: Some(out.to_path_buf()),
        instance_file: None,
        imu: cfg.imu.name.clone(),
        preset: cfg.imu.preset.clone(),
        instance_seed: cfg.imu.instance_seed,
        procedure: Some(cfg.procedure.name.clone()),
        seed: Some(a.seed),
        rate_hz: Some(a.rate_hz),
        samples: Some(total),
        files: written.files.clone(),
        steps,
        mode: handheld.map(|_| "handheld"),
        positions: handheld.map(|h| h.positions),
        dwell_s: truth.map(|h| h.dwell_s),
        motion_s: handheld.map(|h| h.motion_s),
        dwell_range_s: handheld.and_then(|h| h.dwell_range_s),
        motion_range_s: handheld.and_then(|h| h.motion_range_s),
        motions: truth.map(|h| {
            h.motion
                .iter()
                .map(|m| MotionReport {
                    from: m.from.clone(),
                    to: m.to.clone(),
                    samples: m.sample_range[1] - m.sample_range[0],
                    duration_s: m.duration_s,
                    angle_deg: m.angle_rad.to_degrees(),
                    axis_body: m.axis_body,
                })
                .collect()
        }),
    })
}

/// The text of a simulated session: what was written where, then one row
/// per step with its mean outputs.
fn session_text(r: &Report, a: &Args) -> String {
    let mut s = String::new();
    let out = r.out_dir.as_deref().unwrap_or(Path::new(""));
    let procedure = r.procedure.as_deref().unwrap_or("");
    let total = r.samples.unwrap_or(0);
    let range = |v: Option<[f64; 2]>, one: f64| {
        v.map_or_else(|| one.to_string(), |[lo, hi]| format!("{lo}–{hi}"))
    };
    let _ = match (&r.motions, r.positions) {
        (Some(motions), Some(positions)) => writeln!(
            s,
            "wrote a hand-held {} session ({} positions of {} s, {} motions of {} s, {} samples at {} Hz, IMU '{}') to {}",
            procedure,
            positions,
            range(r.dwell_range_s, r.dwell_s.unwrap_or(0.0)),
            motions.len(),
            range(r.motion_range_s, r.motion_s.unwrap_or(0.0)),
            total,
            a.rate_hz,
            r.imu,
            out.display()
        ),
        _ => writeln!(
            s,
            "wrote {} ({} steps, {} samples at {} Hz, IMU '{}') to {}",
            procedure,
            r.steps.len(),
            total,
            a.rate_hz,
            r.imu,
            out.display()
        ),
    };
    let _ = writeln!(
        s,
        "{:<10} {:>9} {:>12} {:>12} {:>12} {:>10} {:>10} {:>10}",
        "step", "samples", "ωx deg/h", "ωy deg/h", "ωz deg/h", "fx m/s²", "fy m/s²", "fz m/s²"
    );
    for st in &r.steps {
        let w = st.omega_mean_deg_h;
        let f = st.f_mean_m_s2;
        let _ = writeln!(
            s,
            "{:<10} {:>9} {:>12} {:>12} {:>12} {:>10} {:>10} {:>10}",
            st.label,
            st.samples,
            fixed(w[0], 4),
            fixed(w[1], 4),
            fixed(w[2], 4),
            fixed(f[0], 5),
            fixed(f[1], 5),
            fixed(f[2], 5)
        );
    }
    s
}

/// Refuse a session whose estimated size exceeds the limit (unless
/// `--allow-large`) or the free space where it would be written
/// ([`strapcal::simulate::space::check_space`]).
fn check_size(rows: u64, gzip: bool, out: &Path, allow_large: bool) -> Result<()> {
    use strapcal::simulate::space::{check_space, SpaceProblem, MAX_SESSION_BYTES};
    let gib = |b: u64| b as f64 / f64::from(1u32 << 30);
    match check_space(rows, gzip, out, allow_large) {
        None => Ok(()),
        Some(SpaceProblem::AboveLimit { bytes }) => Err(Error::input(
            Location::argument("allow_large"),
            format!(
                "the session has {rows} samples, about {} GiB: above the {} GiB limit; shorten --dwell-s or lower --rate-hz, or pass --allow-large",
                fixed(gib(bytes), 1),
                fixed(gib(MAX_SESSION_BYTES), 0)
            ),
        )),
        Some(SpaceProblem::NotEnoughSpace { dir, bytes, free }) => Err(Error::io(
            &dir,
            std::io::Error::other(format!(
                "the session needs about {} but only {} are free",
                crate::cli::output::bytes_text(bytes),
                crate::cli::output::bytes_text(free)
            )),
        )),
    }
}
