//! `strapcal report`: one document per calibration run (HTML, Markdown,
//! JSON, optionally PDF) from a heading sweep and a calibration — a file,
//! or fitted here on the calibration session(s). The document is built by
//! [`strapcal::report`]; this module loads the inputs and names the flags.
//! Sections and JSON fields in `docs/report.md`.

use crate::cli::args::{self, LogArgs};
use crate::cli::output::{emit, warn_line, KeyOrder, LazyBar};
use std::path::{Path, PathBuf};
use strapcal::allan::analysis::analyse_log;
use strapcal::allan::report::AllanDoc;
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use strapcal::calibrate::session::{combine_sessions, site_for};
use strapcal::calibrate::{calibrate, CalibrationOptions, CalibrationResult};
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::error::{Error, Location, Result};
use strapcal::latitude::estimate::Estimator;
use strapcal::report::spec::Spec;
use strapcal::report::{
    build, declared_grade, parameter_magnitudes, CalibrationInput, Inputs, NoiseInput,
    QualificationInput, Report, Session,
};

/// Arguments of `strapcal report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The heading-sweep session (a `dataset.toml` or its folder); omit for
    /// a calibration-only session.
    #[arg(long)]
    pub sweep: Option<PathBuf>,
    /// A calibration file (from `strapcal calibrate`) for the "after" curve.
    #[arg(long, conflicts_with = "calibrate_on")]
    pub calibration: Option<PathBuf>,
    /// Fit the calibration here on these session(s) and report the fit too.
    #[arg(long, num_args = 1..)]
    pub calibrate_on: Vec<PathBuf>,
    /// Model of the calibration fitted with --calibrate-on: bias-scale or
    /// full (+ all cross-axis terms); bias-scale like `calibrate`.
    #[arg(long, default_value = "bias-scale")]
    pub model: ModelKind,
    /// Latitude estimator of the sweep: nominal (paper eq. 1.4) or normalized.
    #[arg(long, default_value = "nominal")]
    pub estimator: Estimator,
    /// Site latitude (degrees or D:M:S) when the datasets give none.
    #[arg(long, allow_hyphen_values = true, value_parser = args::latitude_deg)]
    pub latitude_deg: Option<f64>,
    /// A specification of limits (TOML, see docs/report.md): PASS/FAIL per line.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Noise section: static logs (analysed here with the log flags below)
    /// or `strapcal allan --json` files.
    #[arg(long, num_args = 1..)]
    pub allan: Vec<PathBuf>,
    /// How to read the --allan logs (as for `strapcal allan`).
    #[command(flatten)]
    pub log_options: LogArgs,
    /// Qualification section: the target latitude 1σ, arc-minutes.
    #[arg(long)]
    pub target_arcmin: Option<f64>,
    /// Noise model of the qualification: a preset, an IMU file or a
    /// `strapcal allan --json` file (default: the first --allan analysis);
    /// when given, also the biases' drift since the calibration session in
    /// the sweep's after σ (as `strapcal sweep --imu`).
    #[arg(long)]
    pub imu: Option<String>,
    /// Dwell per position of the qualification, s (default: the dataset's
    /// mean static step, else the procedure's).
    #[arg(long)]
    pub dwell_s: Option<f64>,
    /// Time between positions of the qualification, s.
    #[arg(long, default_value_t = 30.0)]
    pub transition_s: f64,
    /// Also print the HTML to report.pdf with headless Chromium.
    #[arg(long)]
    pub pdf: bool,
    /// Paper of the printed report (the HTML's `@page` size and the PDF):
    /// a4 or letter.
    #[arg(long, default_value = "a4")]
    pub paper: strapcal::report::Paper,
    /// Units of the parameter table: auto (by the declared grade, else by
    /// magnitude), nav (°/h, ppm) or mems (°/s, %), as `calibrate --units`.
    #[arg(long, value_enum, default_value = "auto")]
    pub units: crate::cli::args::UnitsArg,
    /// The report folder (created; an existing non-empty one needs --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing non-empty --out folder.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// Apply a `--calibration` of another IMU without the warning.
    #[arg(long)]
    pub allow_other_imu: bool,
    /// Also write the ISO/IEC 17025 calibration certificate
    /// (certificate.html, .md, .json; .pdf with --pdf).
    #[arg(long)]
    pub certificate: bool,
    /// The laboratory file of the certificate (lab.toml, see docs/report.md).
    #[arg(long, requires = "certificate")]
    pub lab: Option<PathBuf>,
    /// The certificate's date of issue, RFC 3339 (overrides lab.toml's
    /// issue_date; never taken from the clock).
    #[arg(long, requires = "certificate")]
    pub issue_date: Option<String>,
    /// Record the run in the records database (--db or STRAPCAL_DB); the
    /// record number is the certificate number.
    #[arg(long)]
    pub record: bool,
    #[command(flatten)]
    pub db: args::DbArgs,
}

/// The `--allan` inputs: an `allan --json` file is read back, anything
/// else is analysed as a static log with the log options.
fn noise_inputs(a: &Args) -> Result<Vec<NoiseInput>> {
    let mut out = Vec::new();
    for p in &a.allan {
        // Fingerprinted in blocks; only a small file can be an `allan
        // --json` document, a log is streamed by the analysis.
        let fingerprint = format!("{:016x}", strapcal::io::open::file_fingerprint(p)?);
        let small = std::fs::metadata(p)
            .is_ok_and(|m| m.is_file() && m.len() <= strapcal::io::open::MAX_SMALL_FILE_BYTES);
        let text = if small {
            strapcal::io::open::read_text(p).ok()
        } else {
            None
        };
        let (kind, doc) = match text.as_deref().filter(|t| AllanDoc::is_allan_json(t)) {
            Some(t) => ("allan-json", AllanDoc::from_json_str(t, p)?),
            None => {
                let opts = a.log_options.options()?;
                let analysis = analyse_log(p, &opts, &|_, _, _| {})?;
                ("log", AllanDoc::new(&analysis, opts.confidence))
            }
        };
        out.push(NoiseInput {
            path: p.clone(),
            fingerprint,
            kind,
            doc,
        });
    }
    Ok(out)
}

/// The qualification's noise model: `--imu`, else the first `--allan` analysis.
fn qualification_input(a: &Args, noise: &[NoiseInput]) -> Result<Option<QualificationInput>> {
    let Some(target) = a.target_arcmin else {
        return Ok(None);
    };
    if !(target.is_finite() && target > 0.0) {
        return Err(Error::input(
            Location::argument("target_arcmin"),
            format!("{target}: expected a positive number of arc-minutes"),
        ));
    }
    if let Some(d) = a.dwell_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::input(
                Location::argument("dwell_s"),
                format!("{d}: expected a positive number of seconds"),
            ));
        }
    }
    if !(a.transition_s.is_finite() && a.transition_s >= 0.0) {
        return Err(Error::input(
            Location::argument("transition_s"),
            format!("{}: expected a number of seconds >= 0", a.transition_s),
        ));
    }
    let (source, model, notes) = match (&a.imu, noise.first()) {
        (Some(name), _) => strapcal::allan::report::noise_model_named(name)?,
        (None, Some(n)) => {
            let (m, notes) = n.doc.noise_model(&n.path)?;
            (format!("allan:{}", n.path.display()), m, notes)
        }
        (None, None) => {
            return Err(Error::input(
                Location::argument("target_arcmin"),
                "the qualification needs a noise model: give --allan (a static log or allan --json) or --imu",
            ))
        }
    };
    Ok(Some(QualificationInput {
        noise_source: source,
        noise: model,
        target_arcmin: target,
        dwell_s: a.dwell_s,
        transition_s: a.transition_s,
        notes,
    }))
}

/// Run `strapcal report`: check the request ([`check_request`]), read
/// the datasets ([`load_sessions`]), fit the calibration when asked
/// ([`fit_calibration`]), build the report, record it ([`record_report`]),
/// build the certificate, publish the folder and say what was written.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    check_request(a)?;
    let (lab, issue_date) = certificate_flags(a)?;
    let db = if a.record { Some(a.db.target()?) } else { None };
    let created = crate::cli::output::created_unix_s()?;
    let (spec, sweep_ds, cal_sets) = load_sessions(a, quiet)?;
    let combined = if cal_sets.is_empty() {
        None
    } else {
        let c = combine_sessions(cal_sets.clone())?;
        args::require_site_latitude(&c, a.latitude_deg.is_some(), c.gyro_present)?;
        Some(c)
    };
    let fitted = match &combined {
        Some(ds) => Some(fit_calibration(a, ds)?),
        None => None,
    };
    let cal_bytes = match &a.calibration {
        Some(p) => Some(strapcal::io::open::read_all(p)?),
        None => None,
    };
    let mut identity = Vec::new();
    let calibration = match (&fitted, &combined, &a.calibration, &cal_bytes) {
        (Some((result, file, json)), Some(c), _, _) => Some(CalibrationInput::Fitted {
            sessions: a
                .calibrate_on
                .iter()
                .zip(cal_sets.iter())
                .map(|(p, d)| Session {
                    path: p.as_path(),
                    dataset: d,
                })
                .collect(),
            combined: c,
            result,
            file: file.clone(),
            file_name: PathBuf::from("calibration.json"),
            file_bytes: json.as_bytes(),
        }),
        (_, _, Some(p), Some(bytes)) => {
            let file = CalibrationFile::from_path(p)?;
            if let Some(ds) = &sweep_ds {
                identity =
                    crate::cli::output::other_imu(&file, ds, a.checks.strict, a.allow_other_imu)?;
            }
            Some(CalibrationInput::File {
                path: p.as_path(),
                file,
                bytes,
            })
        }
        _ => None,
    };
    let noise = noise_inputs(a)?;
    let qualification = qualification_input(a, &noise)?;
    let datasets: Vec<&Dataset> = sweep_ds.iter().chain(cal_sets.iter()).collect();
    let grade = declared_grade(a.checks.grade, &datasets);
    let (rate, ratio) = match &calibration {
        Some(CalibrationInput::Fitted { file, .. } | CalibrationInput::File { file, .. }) => {
            parameter_magnitudes(file)
        }
        None => (0.0, 0.0),
    };
    let units = a.units.resolve(grade.map(|g| g.grade), rate, ratio);
    // The drift of the sweep's after σ from the same --imu as the
    // qualification (an Allan log given with --allan is not used for it).
    let drift_noise = match &a.imu {
        Some(name) => Some(strapcal::allan::report::noise_model_named(name)?.1),
        None => None,
    };
    let report = build(Inputs {
        grade,
        units,
        paper: a.paper,
        warnings: identity,
        noise,
        qualification,
        sweep: a
            .sweep
            .as_deref()
            .zip(sweep_ds.as_ref())
            .map(|(path, dataset)| Session { path, dataset }),
        calibration,
        estimator: a.estimator,
        latitude_deg: a.latitude_deg,
        spec,
        command_line: crate::cli::output::command_line(),
        created_unix_s: created,
        drift_noise,
    })?;
    // The record first: its number is the certificate's.
    let record_id = match &db {
        Some(target) => Some(record_report(target, &report)?),
        None => None,
    };
    let certificate = a.certificate.then(|| {
        strapcal::report::certificate::build(
            &report,
            &strapcal::report::certificate::CertificateInputs {
                lab: lab.as_ref().map(|(p, l)| (*p, l)),
                issue_date,
                record_id,
            },
        )
    });
    if let Some(c) = &certificate {
        certificate_notes(c);
    }
    let inputs = input_paths(a, sweep_ds.as_ref(), &cal_sets);
    let extra: Vec<(&str, &[u8])> = fitted
        .as_ref()
        .map(|(_, _, json)| vec![("calibration.json", json.as_bytes())])
        .unwrap_or_default();
    strapcal::report::publish::write_report(
        &report,
        &extra,
        &a.out,
        &inputs,
        a.force,
        a.pdf,
        certificate.as_ref(),
    )?;
    report_notes(&report);
    emit(&report, false, KeyOrder::Declared, |_| {
        wrote_line(a, fitted.is_some(), certificate.is_some())
    })
}

/// Refuse a request with nothing to report, or `--pdf` without Chromium.
fn check_request(a: &Args) -> Result<()> {
    if a.sweep.is_none() && a.calibration.is_none() && a.calibrate_on.is_empty() {
        return Err(Error::input(
            Location::argument("sweep"),
            "nothing to report: give --sweep and/or --calibrate-on (or --calibration)",
        ));
    }
    if a.pdf {
        strapcal::report::pdf::require_chromium()?;
    }
    Ok(())
}

/// The certificate's `--lab` file (read) and `--issue-date` (parsed).
#[allow(clippy::type_complexity)]
fn certificate_flags(
    a: &Args,
) -> Result<(
    Option<(&Path, strapcal::report::certificate::Lab)>,
    Option<strapcal::dataset::conditions::Timestamp>,
)> {
    let lab = match &a.lab {
        Some(p) => Some((
            p.as_path(),
            strapcal::report::certificate::Lab::from_path(p)?,
        )),
        None => None,
    };
    let issue_date = match &a.issue_date {
        Some(t) => Some(
            strapcal::dataset::conditions::Timestamp::parse(t)
                .map_err(|e| Error::input(Location::argument("issue_date"), e))?,
        ),
        None => None,
    };
    Ok((lab, issue_date))
}

/// The specification, the sweep session (its warnings and latitude
/// checked) and the calibration sessions, read under one progress bar.
#[allow(clippy::type_complexity)]
fn load_sessions(
    a: &Args,
    quiet: bool,
) -> Result<(Option<(&Path, Spec)>, Option<Dataset>, Vec<Dataset>)> {
    let bar = LazyBar::new("reading samples", quiet);
    let report_bytes = |done, total| bar.report(done, total);
    let opts = LoadOptions {
        strict: a.checks.strict,
        grade: a.checks.grade,
        progress: Some(&report_bytes),
    };
    let spec = match &a.spec {
        Some(p) => Some((p.as_path(), Spec::from_path(p)?)),
        None => None,
    };
    let sweep_ds = match &a.sweep {
        Some(p) => {
            let ds = load(p, &opts)?;
            crate::cli::output::dataset_warnings(&ds);
            crate::cli::output::earth_rate_sight(&ds, a.checks.strict)?;
            args::require_site_latitude(&ds, a.latitude_deg.is_some(), true)?;
            Some(ds)
        }
        None => None,
    };
    let mut cal_sets = Vec::new();
    for p in &a.calibrate_on {
        let ds = load(p, &opts)?;
        crate::cli::output::dataset_warnings(&ds);
        cal_sets.push(ds);
    }
    bar.finish();
    Ok((spec, sweep_ds, cal_sets))
}

/// The calibration fitted on the combined `--calibrate-on` sessions
/// (`--model`, latitude known), its file and the file's JSON.
fn fit_calibration(a: &Args, ds: &Dataset) -> Result<(CalibrationResult, CalibrationFile, String)> {
    let site = site_for(ds, a.latitude_deg, ds.gyro_present)?;
    let copts = CalibrationOptions {
        model: ModelOptions {
            kind: a.model,
            g_sensitivity: false,
            latitude: LatitudeMode::Known,
        },
        gyro_absent: !ds.gyro_present,
        ..CalibrationOptions::default()
    };
    let result = calibrate(&ds.procedure, site, &ds.averages(), &copts)
        .map_err(|e| e.in_file(&ds.manifest_path))?;
    let file = CalibrationFile::from_result(
        &result,
        &ds.manifest.imu,
        &ds.procedure.name,
        &ds.fingerprint,
    );
    let json = file.to_json()?;
    Ok((result, file, json))
}

/// Record the report and return its record number. A run whose
/// publication fails is recorded all the same; run again, it finds its
/// record (same inputs, same key) and keeps the number.
fn record_report(target: &strapcal::records::Target, report: &Report) -> Result<i64> {
    let json = strapcal::io::json::to_json(report)?;
    let rec = strapcal::records::report_record(report, crate::cli::output::command_line(), json);
    let r = strapcal::records::open(target)?.insert(&rec)?;
    warn_line(&args::recorded_line(r));
    Ok(r.id())
}

/// The certificate's warnings and what it lacks, on stderr.
fn certificate_notes(c: &strapcal::report::certificate::Certificate) {
    for w in &c.warnings {
        warn_line(&format!("warning: {}", strapcal::error::one_line(w)));
    }
    if !c.missing.is_empty() {
        warn_line(&format!(
            "strapcal: note: the certificate {} lacks {} item(s) of ISO/IEC 17025 §7.8, listed on its first page",
            c.number,
            c.missing.len()
        ));
    }
}

/// Every input the report must not replace: the named paths, each
/// dataset's manifest and folder, the calibration, spec, lab and Allan
/// files.
fn input_paths<'a>(
    a: &'a Args,
    sweep_ds: Option<&'a Dataset>,
    cal_sets: &'a [Dataset],
) -> Vec<&'a Path> {
    let mut inputs: Vec<&Path> = Vec::new();
    for p in a.sweep.iter().chain(a.calibrate_on.iter()) {
        inputs.push(p);
    }
    for d in sweep_ds.into_iter().chain(cal_sets.iter()) {
        inputs.push(&d.manifest_path);
        inputs.push(&d.dir);
    }
    inputs.extend(a.calibration.as_deref());
    inputs.extend(a.spec.as_deref());
    inputs.extend(a.lab.as_deref());
    inputs.extend(a.allan.iter().map(PathBuf::as_path));
    inputs
}

/// The misfit warning (as `strapcal calibrate` prints it) and the
/// qualification's notes, on stderr.
fn report_notes(report: &Report) {
    let attention = &report.summary.attention;
    if let (Some(true), Some(w)) = (attention.misfit_flagged, &attention.misfit_summary) {
        warn_line(&format!("warning: {}", strapcal::error::one_line(w)));
    }
    if let Some(q) = &report.qualification {
        for n in &q.notes {
            warn_line(&format!("strapcal: note: {n}"));
        }
    }
}

/// The text of `strapcal report`: the folder and the files written.
fn wrote_line(a: &Args, fitted: bool, certificate: bool) -> String {
    format!(
        "wrote {}: report.html, report.md, report.json{}{}{}\n",
        a.out.display(),
        if fitted { ", calibration.json" } else { "" },
        if a.pdf { ", report.pdf" } else { "" },
        match (certificate, a.pdf) {
            (true, false) => ", certificate.html, certificate.md, certificate.json",
            (true, true) => {
                ", certificate.html, certificate.md, certificate.json, certificate.pdf"
            }
            (false, _) => "",
        }
    )
}
