//! `strapcal latitude`: latitude and coarse alignment from averaged outputs,
//! either one measurement from flags, every row of an averages CSV, or every
//! static step of a dataset (the computation is [`strapcal::latitude::assess`];
//! attitudes in the body-frame convention of `--body-frame`).

use crate::cli::output::{emit, KeyOrder};
use nalgebra::Vector3;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use strapcal::dataset::averages_csv::read_averages_path;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::frames::Face;
use strapcal::geo::units::{format_dms, parse_triple, AccelUnit, RateUnit};
use strapcal::io::number_format::{fixed, fixed_signed};
use strapcal::latitude::alignment::BodyFrame;
use strapcal::latitude::assess::{assess_in, LatitudeReport, ARCSEC_PER_RAD};
use strapcal::latitude::estimate::{
    published_warnings, sensitivity, Estimator, Grade, Gravity, LatitudeOptions,
};

/// Arguments of `strapcal latitude`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A dataset (`dataset.toml` or its folder): one latitude and attitude
    /// per static step, from the step means.
    #[arg(conflicts_with_all = ["gyro", "accel", "averages"])]
    pub dataset: Option<PathBuf>,
    /// Mean gyro output X,Y,Z (body frame).
    #[arg(
        long,
        allow_hyphen_values = true,
        required_unless_present_any = ["averages", "dataset"],
        conflicts_with = "averages"
    )]
    pub gyro: Option<String>,
    /// Unit of --gyro (deg/h, deg/s, rad/s).
    #[arg(long, default_value = "deg/h")]
    pub gyro_unit: RateUnit,
    /// Mean accelerometer output (specific force) X,Y,Z (body frame).
    #[arg(
        long,
        allow_hyphen_values = true,
        required_unless_present_any = ["averages", "dataset"],
        conflicts_with = "averages"
    )]
    pub accel: Option<String>,
    /// Unit of --accel (m/s2, g, mg).
    #[arg(long, default_value = "m/s2")]
    pub accel_unit: AccelUnit,
    /// A per-position averages CSV (see README, "Averages CSV").
    #[arg(long)]
    pub averages: Option<PathBuf>,
    /// Estimator: nominal (paper eq. 1.4) or normalized (angle between the vectors).
    #[arg(long, default_value = "nominal")]
    pub estimator: Estimator,
    /// Gravity of the nominal estimator: a number in m/s2 (9.81 = the paper) or `normal` (Somigliana at the estimated latitude).
    #[arg(long, default_value = "normal", allow_hyphen_values = true)]
    pub gravity: String,
    /// Height above the ellipsoid for `--gravity normal`, m.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub height_m: f64,
    /// Reference latitude (degrees or D:M:S) for the error.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::args::latitude_deg)]
    pub reference_deg: Option<f64>,
    /// Which body axis is up, for roll/pitch/heading (+x..-z); default: the one closest to measured up.
    #[arg(long, allow_hyphen_values = true)]
    pub up_axis: Option<Face>,
    /// Sensor grade for the magnitude checks: navigation, tactical, industrial, consumer.
    #[arg(long, default_value = "tactical")]
    pub grade: Grade,
    /// Error model (eq. 4.3): per-axis gyro errors X,Y,Z in --gyro-unit; prints the latitude error they cause.
    #[arg(long, allow_hyphen_values = true)]
    pub gyro_error: Option<String>,
    /// Error model: per-axis accelerometer errors X,Y,Z in --accel-unit.
    #[arg(long, allow_hyphen_values = true)]
    pub accel_error: Option<String>,
    /// Error model: independent per-axis 1σ gyro errors X,Y,Z in --gyro-unit; prints the latitude 1σ.
    #[arg(long)]
    pub gyro_sigma: Option<String>,
    /// Error model: independent per-axis 1σ accelerometer errors X,Y,Z in --accel-unit.
    #[arg(long)]
    pub accel_sigma: Option<String>,
    /// Attitude convention of the body axes: rfu (right-forward-up, the
    /// paper's; angles of the face up), flu (forward-left-up, ROS REP-103) or
    /// frd (forward-right-down, NED roll/pitch/yaw). Heading is always the
    /// forward axis's true heading.
    #[arg(long, default_value = "rfu", value_parser = |s: &str| s.parse::<BodyFrame>())]
    pub body_frame: BodyFrame,
    /// With a dataset: treat its warnings as errors (exit 2).
    #[arg(long)]
    pub strict: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_options(a: &Args) -> Result<LatitudeOptions> {
    if !a.height_m.is_finite() {
        return Err(Error::input(
            Location::argument("height_m"),
            "height must be finite",
        ));
    }
    let gravity = Gravity::parse(&a.gravity, a.height_m)
        .map_err(|m| Error::input(Location::argument("gravity"), m))?;
    Ok(LatitudeOptions {
        estimator: a.estimator,
        gravity,
        ..LatitudeOptions::default()
    })
}

/// The text of one assessment: latitude, attitude, magnitudes, the
/// reference's error, the first-order sensitivities and model, warnings.
fn report_text(s: &mut String, r: &LatitudeReport) {
    let _ = writeln!(s, "{}", r.label);
    let _ = writeln!(
        s,
        "  latitude      {:>12}°   {}   ({} estimator, g = {} m/s2)",
        fixed(r.latitude_deg, 6),
        r.latitude_dms,
        r.estimator,
        fixed(r.gravity_m_s2, 6)
    );
    if let (Some(ro), Some(pi), Some(he)) = (r.roll_deg, r.pitch_deg, r.heading_deg) {
        let frame = match (&r.up_axis, r.body_frame) {
            (_, Some(BodyFrame::Flu)) => {
                "body forward-left-up, ENU; heading of the forward axis".to_string()
            }
            (_, Some(BodyFrame::Frd)) => {
                "body forward-right-down, NED; heading of the forward axis".to_string()
            }
            (Some(up), _) => format!("face {up} up"),
            (None, _) => String::new(),
        };
        let _ = writeln!(
            s,
            "  roll          {:>12}°   pitch {}°   heading {}°   ({frame})",
            fixed(ro, 4),
            fixed(pi, 4),
            fixed(he, 4)
        );
    }
    let _ = writeln!(
        s,
        "  |omega|       {:>12} deg/h   |f| {} m/s2",
        fixed(r.omega_norm_deg_h, 4),
        fixed(r.f_norm_m_s2, 5)
    );
    if let (Some(refd), Some(am), Some(as_)) = (r.reference_deg, r.error_arcmin, r.error_arcsec) {
        let _ = writeln!(
            s,
            "  reference     {:>12}°   {}   error {}' = {}\"",
            fixed(refd, 6),
            format_dms(refd, 1),
            fixed_signed(am, 3),
            fixed_signed(as_, 1)
        );
    }
    if let (Some(sw), Some(sf)) = (
        r.sensitivity_arcsec_per_deg_h,
        r.sensitivity_arcsec_per_m_s2,
    ) {
        let _ = writeln!(
            s,
            "  dφ/dω         {:>10} {:>10} {:>10} arcsec per deg/h (x, y, z)",
            fixed_signed(sw[0], 3),
            fixed_signed(sw[1], 3),
            fixed_signed(sw[2], 3)
        );
        let _ = writeln!(
            s,
            "  dφ/df         {:>10} {:>10} {:>10} arcsec per m/s2 (x, y, z)",
            fixed_signed(sf[0], 3),
            fixed_signed(sf[1], 3),
            fixed_signed(sf[2], 3)
        );
    }
    if let Some(e) = r.model_error_arcsec {
        let _ = writeln!(
            s,
            "  model error   {:>12}\"  (first order, eq. 4.3)",
            fixed_signed(e, 2)
        );
    }
    if let Some(e) = r.model_sigma_arcsec {
        let _ = writeln!(
            s,
            "  model 1σ      {:>12}\"  (first order, eq. 4.3)",
            fixed(e, 2)
        );
    }
    if let Some(h) = r.table_heading_deg {
        let _ = writeln!(s, "  table heading {:>12}°", fixed(h, 3));
    }
    for w in &r.warnings {
        let _ = writeln!(s, "  warning: {w}");
    }
}

/// Run `strapcal latitude`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let opts = parse_options(a)?;
    let (grade, face, reference) = (a.grade, a.up_axis, a.reference_deg);
    if let Some(path) = &a.dataset {
        return run_dataset(path, a, &opts, quiet);
    }
    if let Some(path) = &a.averages {
        return run_averages(path, a, &opts, grade, face, reference);
    }
    let (gu, au) = (a.gyro_unit, a.accel_unit);
    let w = parse_triple(a.gyro.as_deref().unwrap_or(""), &Location::argument("gyro"))?;
    let f = parse_triple(
        a.accel.as_deref().unwrap_or(""),
        &Location::argument("accel"),
    )?;
    let w = bounded(Vector3::from(w) * gu.to_rad_s(), true, "gyro")?;
    let f = bounded(Vector3::from(f) * au.to_m_s2(), false, "accel")?;
    let mut rep = assess_in("cli", &w, &f, &opts, grade, face, reference, a.body_frame).map_err(
        |e| match e {
            Error::Input { location, message } => {
                let name = match location.field.as_deref() {
                    Some("gyro") => "gyro",
                    Some("accel") => "accel",
                    _ => "gyro/accel",
                };
                Error::input(Location::argument(name), message)
            }
            other => other,
        },
    )?;
    let triple = |v: &Option<String>, name: &str, gyro: bool| -> Result<Option<Vector3<f64>>> {
        let k = if gyro { gu.to_rad_s() } else { au.to_m_s2() };
        v.as_deref()
            .map(|t| {
                parse_triple(t, &Location::argument(name))
                    .and_then(|x| bounded(Vector3::from(x) * k, gyro, name))
            })
            .transpose()
    };
    let ge = triple(&a.gyro_error, "gyro_error", true)?;
    let ae = triple(&a.accel_error, "accel_error", false)?;
    let gs = triple(&a.gyro_sigma, "gyro_sigma", true)?;
    let as_ = triple(&a.accel_sigma, "accel_sigma", false)?;
    if ge.is_some() || ae.is_some() || gs.is_some() || as_.is_some() {
        let s = sensitivity(&w, &f, &opts)?;
        if ge.is_some() || ae.is_some() {
            let e = s.error_rad(&ge.unwrap_or_default(), &ae.unwrap_or_default());
            rep.model_error_arcsec = Some(e * ARCSEC_PER_RAD);
        }
        if gs.is_some() || as_.is_some() {
            if gs
                .iter()
                .chain(as_.iter())
                .any(|v| v.iter().any(|x| *x < 0.0))
            {
                return Err(Error::input(
                    Location::argument("gyro_sigma/accel_sigma"),
                    "standard deviations must not be negative",
                ));
            }
            let e = s.sigma_rad(&gs.unwrap_or_default(), &as_.unwrap_or_default());
            rep.model_sigma_arcsec = Some(e * ARCSEC_PER_RAD);
        }
    }
    emit(&rep, a.json, KeyOrder::Declared, |r| {
        let mut s = String::new();
        report_text(&mut s, r);
        s
    })
}

#[derive(Serialize)]
struct RowReport {
    #[serde(flatten)]
    report: LatitudeReport,
    /// 1σ latitude from the rows' standard errors, arc-seconds.
    latitude_sigma_arcsec: Option<f64>,
    /// 1-based line in the file.
    line: u64,
}

/// The document of `latitude --averages FILE --json` (keys in
/// alphabetical order).
#[derive(Serialize)]
struct AveragesDoc<'a> {
    /// The averages CSV.
    file: String,
    /// One assessment per row.
    rows: &'a [RowReport],
}

/// One static step of `latitude --dataset --json`.
#[derive(Serialize)]
struct StepRow<'a> {
    #[serde(flatten)]
    report: &'a LatitudeReport,
    /// 1σ latitude from the step's standard errors, arc-seconds.
    latitude_sigma_arcsec: Option<f64>,
}

/// The document of `latitude --dataset DIR --json` (keys in alphabetical
/// order).
#[derive(Serialize)]
struct DatasetDoc<'a> {
    /// The manifest read.
    dataset: String,
    /// Its IMU.
    imu: String,
    /// The body frame of the headings.
    body_frame: BodyFrame,
    /// One assessment per static step.
    rows: Vec<StepRow<'a>>,
    /// The dataset's warnings.
    warnings: &'a [String],
}

/// The averages mode: one latitude per row of an averages CSV.
fn run_averages(
    path: &Path,
    a: &Args,
    opts: &LatitudeOptions,
    grade: Grade,
    face: Option<Face>,
    reference_override: Option<f64>,
) -> Result<()> {
    // Flags give units only to unsuffixed column names.
    let rows = read_averages_path(path, Some(a.gyro_unit), Some(a.accel_unit))?;
    let mut out = Vec::new();
    for row in &rows {
        let reference = reference_override.or(row.reference_latitude_rad.map(f64::to_degrees));
        let mut rep = assess_in(
            &row.step.label,
            &row.step.omega_rad_s,
            &row.step.f_m_s2,
            opts,
            grade,
            face,
            reference,
            a.body_frame,
        )
        .map_err(|e| match e {
            Error::Input { message, .. } => {
                Error::input(Location::file(path).line(row.line), message)
            }
            o => o,
        })?;
        rep.table_heading_deg = row.table_heading_rad.map(f64::to_degrees);
        rep.warnings.extend(published_warnings(row));
        let sigma = match (row.step.omega_sem_rad_s, row.step.f_sem_m_s2) {
            (Some(ws), Some(fs)) => sensitivity(&row.step.omega_rad_s, &row.step.f_m_s2, opts)
                .ok()
                .map(|s| s.sigma_rad(&ws, &fs).to_degrees() * 3600.0),
            _ => None,
        };
        out.push(RowReport {
            report: rep,
            latitude_sigma_arcsec: sigma,
            line: row.line,
        });
    }
    let doc = AveragesDoc {
        file: path.display().to_string(),
        rows: &out,
    };
    emit(&doc, a.json, KeyOrder::Sorted, |d| {
        let mut s = String::new();
        for r in d.rows {
            row_text(&mut s, &r.report, r.latitude_sigma_arcsec);
        }
        s
    })
}

/// One row's assessment, its noise 1σ and a blank line.
fn row_text(s: &mut String, r: &LatitudeReport, sigma_arcsec: Option<f64>) {
    report_text(s, r);
    if let Some(v) = sigma_arcsec {
        let _ = writeln!(s, "  1σ (noise)    {:>12}\"", fixed(v, 2));
    }
    let _ = writeln!(s);
}

/// The dataset mode: one latitude per static step of a dataset, from the
/// step means (the dataset's warnings on stderr and in the JSON).
fn run_dataset(path: &Path, a: &Args, opts: &LatitudeOptions, quiet: bool) -> Result<()> {
    let bar = crate::cli::output::LazyBar::new("reading samples", quiet);
    let ds = strapcal::dataset::load(
        path,
        &strapcal::dataset::LoadOptions {
            strict: a.strict,
            grade: None,
            progress: Some(&|done, total| bar.report(done, total)),
        },
    );
    bar.finish();
    let ds = ds?;
    let mut warnings = crate::cli::output::dataset_warnings(&ds);
    if !ds.gyro_present {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("gyro.absent"),
            "the dataset has no gyro: a latitude needs the Earth rate it measures",
        ));
    }
    warnings.extend(crate::cli::output::earth_rate_sight(&ds, a.strict)?);
    // The manifest's site: its height for normal gravity, its gravity when
    // it gives one, its latitude as the reference.
    let mut opts = *opts;
    if a.gravity.trim() == "normal" {
        opts.gravity = match ds.manifest.site.gravity_m_s2 {
            Some(g) => Gravity::Fixed(g),
            None => Gravity::Normal {
                height_m: if a.height_m != 0.0 {
                    a.height_m
                } else {
                    ds.site.height_m
                },
            },
        };
    }
    let grade = match &ds.manifest.imu_grade {
        Some(g) => g.parse::<Grade>().unwrap_or(a.grade),
        None => a.grade,
    };
    let reference = a
        .reference_deg
        .or(ds.reference_latitude_rad.map(f64::to_degrees));
    let mut out = Vec::new();
    for (step, rep) in ds.procedure.steps.iter().zip(&ds.steps) {
        if !step.is_static() {
            continue;
        }
        let avg = &rep.average;
        // The declared face, unless --up-axis says otherwise.
        let face = a.up_axis.or(Some(step.face()));
        let r = assess_in(
            &avg.label,
            &avg.omega_rad_s,
            &avg.f_m_s2,
            &opts,
            grade,
            face,
            reference,
            a.body_frame,
        )
        .map_err(|e| e.in_file(&ds.manifest_path))?;
        // The step's own dataset warnings are on stderr and in the JSON
        // `warnings` already.
        let _ = rep;
        let sigma = match (avg.omega_sem_rad_s, avg.f_sem_m_s2) {
            (Some(ws), Some(fs)) => sensitivity(&avg.omega_rad_s, &avg.f_m_s2, &opts)
                .ok()
                .map(|s| s.sigma_rad(&ws, &fs) * ARCSEC_PER_RAD),
            _ => None,
        };
        out.push(RowReport {
            report: r,
            latitude_sigma_arcsec: sigma,
            line: 0,
        });
    }
    if out.is_empty() {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("procedure"),
            format!(
                "procedure '{}' has no static step: a latitude needs a position at rest",
                ds.procedure.name
            ),
        ));
    }
    let doc = DatasetDoc {
        dataset: ds.manifest_path.display().to_string(),
        imu: ds.manifest.imu.clone(),
        body_frame: a.body_frame,
        rows: out
            .iter()
            .map(|r| StepRow {
                report: &r.report,
                latitude_sigma_arcsec: r.latitude_sigma_arcsec,
            })
            .collect(),
        warnings: &warnings,
    };
    emit(&doc, a.json, KeyOrder::Sorted, |d| {
        dataset_text(d, &ds.procedure.name)
    })
}

/// The text of the dataset mode: the dataset, then one assessment per
/// static step.
fn dataset_text(doc: &DatasetDoc, procedure: &str) -> String {
    let mut s = format!(
        "dataset {} (IMU {}, procedure {}): {} static step(s)\n\n",
        doc.dataset,
        doc.imu,
        procedure,
        doc.rows.len()
    );
    for r in &doc.rows {
        row_text(&mut s, r.report, r.latitude_sigma_arcsec);
    }
    s
}

/// A vector given on the command line (SI) within the physical bound of
/// its triad ([`strapcal::sensor::limits`]); the error names the flag.
fn bounded(v: Vector3<f64>, gyro: bool, option: &str) -> Result<Vector3<f64>> {
    for x in v.iter() {
        strapcal::sensor::limits::check(gyro, *x)
            .map_err(|m| Error::input(Location::argument(option), m))?;
    }
    Ok(v)
}
