//! The heading-sweep report (`strapcal report`): one typed document per
//! calibration run — summary, provenance, data quality per step, the
//! calibration with its observability, the paper's Fig. 3 with the
//! per-position table, the noise (Allan deviation per axis, with `--allan`),
//! the qualification against a latitude target (with `--target-arcmin`),
//! and (with a specification) PASS/FAIL per limit.
//!
//! [`build`] turns loaded inputs into a [`Report`]; the same struct is
//! serialised as `report.json` and rendered as `report.html`
//! ([`html`]) and `report.md` ([`markdown`]), so every number in the
//! documents comes from one place. The sweep and calibration parts are the
//! documents of `strapcal sweep --json` and `strapcal calibrate --json`
//! ([`documents`]). Output is deterministic: the creation time is a
//! parameter (the CLI honours `SOURCE_DATE_EPOCH`), maps are ordered, and
//! no number is printed as NaN (`—` instead). Publishing the folder is in
//! [`publish`]; printing to PDF with headless Chromium in [`pdf`].

pub mod attention;
pub mod certificate;
pub mod documents;
pub mod html;
pub mod layout;
pub mod markdown;
pub mod paper;
pub mod pdf;
pub mod publish;
pub mod qualification_table;
pub mod spec;

use crate::allan::report::AllanDoc;
use crate::calibrate::file::CalibrationFile;
use crate::calibrate::session::site_for;
use crate::calibrate::sweep::{drift_since_calibration, sweep_with_drift, After, AfterKind};
use crate::calibrate::CalibrationResult;
use crate::dataset::Dataset;
use crate::error::Result;
use crate::geo::units::{DisplayUnits, RAD_S_PER_DEG_H};
use crate::io::fingerprint::Fingerprint;
use crate::latitude::estimate::{Estimator, Grade};
use crate::qualify::qualify;
use crate::sensor::imu::NoiseModel;
use attention::{Attention, WarningList};
use documents::{CalibrateDoc, QualifyDoc, SweepDoc};
pub use paper::Paper;
use serde::Serialize;
use spec::{Spec, SpecReport};
use std::path::{Path, PathBuf};

/// Version of the `strapcal-report` JSON document.
pub const FORMAT_VERSION: u32 = 1;

/// The git commit strapcal was built from (`unknown` outside a checkout).
pub const GIT_COMMIT: &str = env!("STRAPCAL_GIT_COMMIT");

/// A dataset given to the report, with the path the user named.
#[derive(Debug, Clone, Copy)]
pub struct Session<'a> {
    /// Path as given on the command line.
    pub path: &'a Path,
    /// The loaded dataset.
    pub dataset: &'a Dataset,
}

/// Where the calibration of the report comes from.
#[derive(Debug)]
pub enum CalibrationInput<'a> {
    /// Fitted by the report on these sessions (combined into `combined`).
    Fitted {
        /// The sessions as given.
        sessions: Vec<Session<'a>>,
        /// The sessions combined (one dataset when one session).
        combined: &'a Dataset,
        /// The fit.
        result: &'a CalibrationResult,
        /// The calibration file written beside the report.
        file: CalibrationFile,
        /// Its name inside the report folder.
        file_name: PathBuf,
        /// Its bytes (for the fingerprint).
        file_bytes: &'a [u8],
    },
    /// Read from a calibration file.
    File {
        /// Path as given.
        path: &'a Path,
        /// The file.
        file: CalibrationFile,
        /// Its bytes (for the fingerprint).
        bytes: &'a [u8],
    },
}

impl CalibrationInput<'_> {
    fn file(&self) -> &CalibrationFile {
        match self {
            CalibrationInput::Fitted { file, .. } | CalibrationInput::File { file, .. } => file,
        }
    }
    fn path(&self) -> &Path {
        match self {
            CalibrationInput::Fitted { file_name, .. } => file_name,
            CalibrationInput::File { path, .. } => path,
        }
    }
    fn bytes(&self) -> &[u8] {
        match self {
            CalibrationInput::Fitted { file_bytes, .. } => file_bytes,
            CalibrationInput::File { bytes, .. } => bytes,
        }
    }
}

/// A noise analysis given to the report (`--allan`).
#[derive(Debug, Clone)]
pub struct NoiseInput {
    /// Path as given.
    pub path: PathBuf,
    /// Fingerprint of the file's bytes.
    pub fingerprint: String,
    /// `log` (analysed by the report) or `allan-json` (read back).
    pub kind: &'static str,
    /// The analysis.
    pub doc: AllanDoc,
}

/// What the qualification needs besides the procedure and the site.
#[derive(Debug, Clone)]
pub struct QualificationInput {
    /// Where the noise model came from (`--imu` value or `allan:FILE`).
    pub noise_source: String,
    /// The noise model.
    pub noise: NoiseModel,
    /// Target latitude 1σ, arc-minutes.
    pub target_arcmin: f64,
    /// Dwell per position, s (`None`: the procedure's, else the data's).
    pub dwell_s: Option<f64>,
    /// Time between positions, s.
    pub transition_s: f64,
    /// Notes on how the noise model was derived.
    pub notes: Vec<String>,
}

/// The IMU's grade and where it was declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeclaredGrade {
    /// The grade.
    pub grade: Grade,
    /// `true`: given on the command line (`--grade`); `false`: the
    /// manifest's `imu_grade`.
    pub from_flag: bool,
}

/// The grade of a report: `flag` (`--grade`) when given, else the first
/// `imu_grade` among the manifests of `datasets` (the sweep first, then
/// the calibration sessions).
pub fn declared_grade(flag: Option<Grade>, datasets: &[&Dataset]) -> Option<DeclaredGrade> {
    match flag {
        Some(grade) => Some(DeclaredGrade {
            grade,
            from_flag: true,
        }),
        None => datasets.iter().find_map(|d| {
            d.manifest
                .imu_grade
                .as_deref()
                .and_then(|g| g.parse::<Grade>().ok())
                .map(|grade| DeclaredGrade {
                    grade,
                    from_flag: false,
                })
        }),
    }
}

/// The name of a grade as the manifests write it.
pub fn grade_name(g: Grade) -> &'static str {
    match g {
        Grade::Navigation => "navigation",
        Grade::Tactical => "tactical",
        Grade::Industrial => "industrial",
        Grade::Consumer => "consumer",
    }
}

/// The largest gyro bias (rad/s) and the largest scale or cross-axis term
/// (dimensionless) of a calibration file: what `--units auto` decides from
/// when no grade is declared (as `strapcal calibrate --units auto`).
pub fn parameter_magnitudes(file: &CalibrationFile) -> (f64, f64) {
    let (mut rate, mut ratio) = (0.0f64, 0.0f64);
    for p in file.parameters.iter().filter(|p| p.value.is_finite()) {
        if p.name.starts_with("gyro.bias.") {
            rate = rate.max(p.value.abs());
        } else if p.unit == "1" {
            ratio = ratio.max(p.value.abs());
        }
    }
    (rate, ratio)
}

/// Everything the report is made from.
#[derive(Debug)]
pub struct Inputs<'a> {
    /// The IMU's grade (`--grade` or a manifest's `imu_grade`).
    pub grade: Option<DeclaredGrade>,
    /// Units of the parameter table: gyro biases °/h or °/s, scale and
    /// cross-axis terms ppm or %.
    pub units: DisplayUnits,
    /// The paper the HTML is laid out for in print.
    pub paper: Paper,
    /// Warnings the command printed itself (the calibration file's
    /// identity check), for the first page.
    pub warnings: Vec<String>,
    /// Noise analyses (`--allan`), in the order given.
    pub noise: Vec<NoiseInput>,
    /// The qualification (`--target-arcmin`).
    pub qualification: Option<QualificationInput>,
    /// The heading sweep, if the session has one.
    pub sweep: Option<Session<'a>>,
    /// The calibration, if any.
    pub calibration: Option<CalibrationInput<'a>>,
    /// Latitude estimator of the sweep.
    pub estimator: Estimator,
    /// Site latitude override (degrees).
    pub latitude_deg: Option<f64>,
    /// A specification and the path it was read from.
    pub spec: Option<(&'a Path, Spec)>,
    /// The command line, for the record.
    pub command_line: String,
    /// Creation time, seconds since 1970-01-01 UTC.
    pub created_unix_s: u64,
    /// The IMU's noise model (`--imu`) for the biases' drift since the
    /// calibration session in the sweep's after σ
    /// ([`crate::calibrate::sweep::sweep_with_drift`]); `None`: left out.
    pub drift_noise: Option<crate::sensor::imu::NoiseModel>,
}

/// The report document (`report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `strapcal-report`.
    pub format: &'static str,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Title (site and IMU).
    pub title: String,
    /// Section 1.
    pub summary: Summary,
    /// Section 2.
    pub provenance: Provenance,
    /// Section 3: one entry per dataset.
    pub data_quality: Vec<DatasetQuality>,
    /// Section 4.
    pub calibration: Option<CalibrationSection>,
    /// Section 5: exactly the document of `strapcal sweep --json`.
    pub sweep: Option<SweepDoc>,
    /// Section 6 (with `--allan`): one entry per analysis.
    pub noise: Vec<NoiseSection>,
    /// Section 7 (with `--target-arcmin`).
    pub qualification: Option<QualificationSection>,
    /// Section 8 (with a specification).
    pub specification: Option<SpecReport>,
    /// Sections not produced for this run, and why.
    pub not_included: Vec<String>,
    /// Units of the calibration's parameter table (`nav`: °/h and ppm,
    /// `mems`: °/s and %; `--units`).
    pub parameter_units: DisplayUnits,
    /// The paper `report.html`'s print CSS declares (`a4`, `letter`).
    pub paper: Paper,
}

/// One noise analysis.
#[derive(Debug, Clone, Serialize)]
pub struct NoiseSection {
    /// Path as given.
    pub path: PathBuf,
    /// Fingerprint of the file's bytes.
    pub fingerprint: String,
    /// `log` or `allan-json`.
    pub kind: &'static str,
    /// Exactly the document of `strapcal allan --json`.
    pub allan: AllanDoc,
}

/// The qualification section.
#[derive(Debug, Clone, Serialize)]
pub struct QualificationSection {
    /// Where the noise model came from.
    pub noise_source: String,
    /// How it was derived (e.g. B from the Allan minimum).
    pub notes: Vec<String>,
    /// Exactly the document of `strapcal qualify --json`.
    pub qualify: QualifyDoc,
}

/// The headline numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// What the reader must see first: the misfit check, every warning,
    /// every parameter not determined.
    pub attention: Attention,
    /// `true` when the session has a heading sweep.
    pub has_sweep: bool,
    /// RMS latitude error over the sweep before calibration, arc-minutes.
    pub rms_before_arcmin: Option<f64>,
    /// RMS latitude error after calibration, arc-minutes.
    pub rms_after_arcmin: Option<f64>,
    /// How "after" was obtained (`out-of-sample`, `in-sample`, `holdout`, `none`).
    pub after: AfterKind,
    /// The same in words.
    pub after_description: String,
    /// Noise-limited σ of the points (RMS), arc-minutes.
    pub noise_sigma_rms_arcmin: Option<f64>,
    /// First-harmonic amplitude of the error before calibration, arc-minutes.
    pub harmonic_amplitude_before_arcmin: Option<f64>,
    /// Horizontal accelerometer bias the before harmonic implies, mg:
    /// with a calibration, through the first-order model once the
    /// calibration's scale and cross-axis terms are removed; without one,
    /// the bias-only approximation `A γ` (see `implied_basis`).
    pub implied_horizontal_accel_bias_mg: Option<f64>,
    /// How `implied_horizontal_accel_bias_mg` was obtained
    /// (`first-order-model` or `bias-only-approximation`).
    pub implied_basis: Option<crate::calibrate::sweep::ImpliedBasis>,
    /// First-harmonic amplitude after calibration, arc-minutes.
    pub harmonic_amplitude_after_arcmin: Option<f64>,
    /// Qualification verdict of the sweep's estimator on the procedure as
    /// given (`meets`, `meets-with-longer-dwell`, `cannot-meet`), with a target.
    pub qualification_verdict: Option<String>,
    /// The same in words, with the σ and the dwell needed.
    pub qualification_reason: Option<String>,
    /// The target, arc-minutes.
    pub qualification_target_arcmin: Option<f64>,
    /// Specification verdict (`PASS`, `FAIL`, `INCOMPLETE`), with a specification.
    pub specification_verdict: Option<String>,
}

/// Where every number came from.
#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    /// strapcal's version.
    pub strapcal_version: &'static str,
    /// Git commit of the build, or `unknown`.
    pub git_commit: &'static str,
    /// The command line.
    pub command_line: String,
    /// Creation time, ISO 8601 UTC.
    pub created_utc: String,
    /// Site name (may be empty).
    pub site_name: String,
    /// Site latitude used, degrees.
    pub site_latitude_deg: f64,
    /// Site height, m.
    pub site_height_m: f64,
    /// Gravity used, m/s².
    pub site_gravity_m_s2: f64,
    /// IMU name.
    pub imu: String,
    /// Calibration model tag, when there is a calibration.
    pub model: Option<String>,
    /// The IMU's grade (`--grade`, else a manifest's `imu_grade`; `null`
    /// when neither declares one).
    pub grade: Option<Grade>,
    /// Where the grade was declared: `--grade` or `manifest imu_grade`.
    pub grade_source: Option<&'static str>,
    /// The unit's identity and conditions from the primary dataset's
    /// manifest (omitted when it declares none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<crate::dataset::conditions::UnitIdentity>,
    /// Every dataset.
    pub datasets: Vec<DatasetRef>,
    /// The calibration file.
    pub calibration_file: Option<FileRef>,
    /// The specification file.
    pub specification_file: Option<FileRef>,
}

/// A dataset named in the report.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetRef {
    /// `sweep` or `calibration`.
    pub role: &'static str,
    /// Path as given.
    pub path: PathBuf,
    /// Dataset fingerprint.
    pub fingerprint: String,
    /// Procedure name.
    pub procedure: String,
    /// IMU name.
    pub imu: String,
}

/// A file named in the report, with the fingerprint of its bytes
/// ([`crate::io::fingerprint`], 16 hex digits).
#[derive(Debug, Clone, Serialize)]
pub struct FileRef {
    /// Path as given (or inside the report folder).
    pub path: PathBuf,
    /// Fingerprint of the bytes.
    pub fingerprint: String,
    /// `true` when the report wrote it (fitted by the report).
    pub written_by_report: bool,
}

/// Data quality of one dataset.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetQuality {
    /// `sweep` or `calibration`.
    pub role: &'static str,
    /// Path as given.
    pub path: PathBuf,
    /// Per step.
    pub steps: Vec<StepQuality>,
    /// Dataset-level warnings (not tied to a step).
    pub warnings: Vec<String>,
}

/// Data quality of one step.
#[derive(Debug, Clone, Serialize)]
pub struct StepQuality {
    /// Step label.
    pub label: String,
    /// `static`, `rate` or `turn`.
    pub kind: String,
    /// Samples averaged.
    pub samples: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Largest static-check drift ratio over the six channels (≈ 1 at
    /// rest; flagged above [`crate::dataset::DRIFT_RATIO_MAX`] with a large peak-to-peak).
    pub drift_ratio_max: Option<f64>,
    /// Motion detected by the static check.
    pub moving: bool,
    /// |mean f|, m/s².
    pub norm_f_m_s2: f64,
    /// Gravity |f| was compared with, m/s².
    pub gravity_m_s2: f64,
    /// |mean ω|, deg/h.
    pub norm_omega_deg_h: Option<f64>,
    /// Magnitude checks passed.
    pub magnitude_ok: bool,
    /// `ok`, `drift` (drift ratio above [`crate::dataset::DRIFT_RATIO_MAX`]
    /// with a peak-to-peak below the motion floor), `warning` or `error`.
    pub mark: &'static str,
    /// Warnings about this step.
    pub warnings: Vec<String>,
}

/// The calibration section.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationSection {
    /// `fitted` (by this report, on `calibration` datasets) or `file`.
    pub source: &'static str,
    /// Exactly `strapcal calibrate --json`'s document (fitted only).
    pub calibrate: Option<CalibrateDoc>,
    /// The calibration file read (file only; SI units).
    pub file: Option<CalibrationFile>,
    /// Standardized residuals per step (fitted only).
    pub residuals: Option<Vec<StepResidual>>,
}

/// Standardized residuals `(predicted − measured)/σ` of one step's
/// observations (σ includes the estimated noise floors).
#[derive(Debug, Clone, Serialize)]
pub struct StepResidual {
    /// Step label.
    pub step: String,
    /// Observations of the step.
    pub n: usize,
    /// RMS of the standardized residuals.
    pub rms: f64,
    /// Largest |standardized residual|.
    pub max_abs: f64,
}

/// Fingerprint of a file's bytes, 16 hex digits.
pub fn bytes_fingerprint(bytes: &[u8]) -> String {
    let mut f = Fingerprint::new();
    f.update_framed(bytes);
    format!("{:016x}", f.value())
}

/// `YYYY-MM-DDTHH:MM:SSZ` for seconds since the Unix epoch (proleptic
/// Gregorian; H. Hinnant's `civil_from_days`).
pub fn iso8601_utc(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let sod = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        sod / 3600,
        sod % 3600 / 60,
        sod % 60
    )
}

fn quality(role: &'static str, s: &Session<'_>) -> DatasetQuality {
    let ds = s.dataset;
    let steps = ds
        .steps
        .iter()
        .map(|st| {
            let drift = st.static_check.as_ref().and_then(|c| {
                c.drift_ratio_f
                    .iter()
                    .chain(c.drift_ratio_omega.iter().flatten())
                    .flatten()
                    .copied()
                    .filter(|v| v.is_finite())
                    .reduce(f64::max)
            });
            let moving = st.static_check.as_ref().is_some_and(|c| c.moving);
            let mark = if !st.magnitude.ok {
                "error"
            } else if !st.warnings.is_empty() || moving {
                "warning"
            } else if drift.is_some_and(|d| d > crate::dataset::DRIFT_RATIO_MAX) {
                // Above the legend's threshold but with a peak-to-peak
                // below the motion floor: slow drift, not motion.
                "drift"
            } else {
                "ok"
            };
            StepQuality {
                label: st.average.label.clone(),
                kind: st.kind.clone(),
                samples: st.average.count,
                duration_s: st.average.duration_s,
                drift_ratio_max: drift,
                moving,
                norm_f_m_s2: st.magnitude.norm_f_m_s2,
                gravity_m_s2: st.magnitude.gravity_m_s2,
                norm_omega_deg_h: st.magnitude.norm_omega_rad_s.map(|w| w / RAD_S_PER_DEG_H),
                magnitude_ok: st.magnitude.ok,
                mark,
                warnings: st.warnings.clone(),
            }
        })
        .collect();
    let mut warnings = ds.warnings.clone();
    // The sweep's latitudes need a gyro that sees the Earth turn.
    if role == "sweep" {
        warnings.extend(ds.earth_rate_sight_warning());
    }
    DatasetQuality {
        role,
        path: s.path.to_path_buf(),
        steps,
        warnings,
    }
}

fn residuals(cal: &CalibrationResult) -> Vec<StepResidual> {
    let r = cal.model.residuals(&cal.theta, &cal.observations);
    let mut out: Vec<StepResidual> = Vec::new();
    for (k, label) in cal.model.labels.iter().enumerate() {
        let vals: Vec<f64> = cal
            .observations
            .iter()
            .zip(r.iter())
            .filter(|(o, _)| o.step == k)
            .map(|(_, v)| *v)
            .collect();
        if vals.is_empty() {
            continue;
        }
        let n = vals.len();
        out.push(StepResidual {
            step: label.clone(),
            n,
            rms: (vals.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt(),
            max_abs: vals.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        });
    }
    out
}

fn after_description(kind: AfterKind, has_cal: bool) -> String {
    match kind {
        AfterKind::OutOfSample => {
            "out-of-sample: the calibration was fitted on a different session of the same IMU"
                .into()
        }
        AfterKind::InSample => {
            "in-sample: the calibration was fitted on this same session (optimistic)".into()
        }
        AfterKind::Holdout => {
            "hold-out: each position corrected by a calibration fitted on the other positions"
                .into()
        }
        AfterKind::None if has_cal => {
            "no heading sweep: the calibration is reported without a latitude check".into()
        }
        AfterKind::None => "no calibration applied".into(),
    }
}

/// Build the report, step by step: the sweep's document, the datasets and
/// their quality, the calibration, the site and provenance, the noise, the
/// qualification, the specification, and the summary of them all.
///
/// # Errors
/// A sweep dataset without a site latitude (and no override), a sweep
/// with fewer than two static positions, or a calibration that cannot be
/// applied.
pub fn build(inp: Inputs<'_>) -> Result<Report> {
    let cal_file = inp.calibration.as_ref().map(|c| c.file());
    let sweep_doc = sweep_document(&inp, cal_file)?;
    let (datasets, data_quality) = datasets_and_quality(&inp);
    let calibration = calibration_section(&inp);
    let primary = primary_dataset(&inp);
    let site = ReportSite::of(sweep_doc.as_ref(), primary, cal_file);
    let imu = primary
        .map(|d| d.manifest.imu.clone())
        .or(cal_file.map(|c| c.imu.clone()))
        .unwrap_or_default();
    let mut provenance = provenance(&inp, primary, &site, &imu, datasets);
    let noise = noise_sections(&inp);
    let qualification = qualification_section(&inp, primary, site.latitude_deg)?;
    let specification = inp.spec.as_ref().map(|(_, spec)| {
        spec::evaluate(
            spec,
            cal_file,
            sweep_doc.as_ref().and_then(|s| s.report.rms_after_arcmin),
            &noise,
        )
    });
    if let Some((p, _)) = &inp.spec {
        provenance.specification_file = Some(FileRef {
            path: p.to_path_buf(),
            fingerprint: format!("{:016x}", crate::io::open::file_fingerprint(p)?),
            written_by_report: false,
        });
    }
    let attention = attention_of(
        &inp,
        &data_quality,
        calibration.as_ref(),
        sweep_doc.as_ref(),
        &noise,
    );
    let summary = summary_of(
        attention,
        sweep_doc.as_ref().map(|s| &s.report),
        cal_file.is_some(),
        headline_variant(&qualification, inp.estimator),
        &qualification,
        specification.as_ref(),
    );
    let not_included = not_included(&noise, &qualification, &specification);
    let title = if site.name.is_empty() {
        format!("Calibration report — IMU {imu}")
    } else {
        format!("Calibration report — {}, IMU {imu}", site.name)
    };
    Ok(Report {
        format: "strapcal-report",
        format_version: FORMAT_VERSION,
        title,
        summary,
        provenance,
        data_quality,
        calibration,
        sweep: sweep_doc,
        noise,
        qualification,
        specification,
        not_included,
        parameter_units: inp.units,
        paper: inp.paper,
    })
}

/// The sweep's part: `strapcal sweep --json`'s document of the heading
/// sweep, with the calibration's "after" curve (in or out of sample) and,
/// out of sample with `--imu`, the biases' drift since the calibration.
fn sweep_document(
    inp: &Inputs<'_>,
    cal_file: Option<&CalibrationFile>,
) -> Result<Option<SweepDoc>> {
    let Some(s) = &inp.sweep else {
        return Ok(None);
    };
    let ds = s.dataset;
    let site = site_for(ds, inp.latitude_deg, true)?;
    let errors = cal_file.map(|c| c.sensor_errors());
    let covariance = match cal_file {
        Some(c) => crate::calibrate::uncertainty::SensorCovariance::from_file(c)?,
        None => None,
    };
    let after = match (cal_file, &errors) {
        (Some(c), Some(e)) => After::Errors(
            e,
            covariance.as_ref(),
            if c.dataset_fingerprint == ds.fingerprint {
                AfterKind::InSample
            } else {
                AfterKind::OutOfSample
            },
        ),
        _ => After::None,
    };
    let averages = ds.averages();
    let drift = match (&inp.drift_noise, &after) {
        (Some(n), After::Errors(_, _, AfterKind::OutOfSample)) => {
            Some(drift_since_calibration(n, &ds.procedure, &averages)?)
        }
        _ => None,
    };
    let r = sweep_with_drift(
        &ds.procedure,
        &site,
        &averages,
        inp.estimator,
        after,
        drift.as_ref(),
    )?;
    let cref = inp.calibration.as_ref().map(|c| (c.file(), c.path()));
    let mut doc = SweepDoc::new(ds, cref, r);
    // As `strapcal sweep --json`: the identity check's warnings.
    doc.warnings.extend(inp.warnings.iter().cloned());
    Ok(Some(doc))
}

/// Every dataset read (the sweep, then the calibration sessions) with its
/// per-step quality, in that order.
fn datasets_and_quality(inp: &Inputs<'_>) -> (Vec<DatasetRef>, Vec<DatasetQuality>) {
    let mut datasets = Vec::new();
    let mut data_quality = Vec::new();
    if let Some(s) = &inp.sweep {
        datasets.push(dataset_ref("sweep", s));
        data_quality.push(quality("sweep", s));
    }
    if let Some(CalibrationInput::Fitted { sessions, .. }) = &inp.calibration {
        for s in sessions {
            datasets.push(dataset_ref("calibration", s));
            data_quality.push(quality("calibration", s));
        }
    }
    (datasets, data_quality)
}

/// The calibration's part: `strapcal calibrate --json`'s document with the
/// misfit check and the residuals per step when fitted here, the file when
/// read.
fn calibration_section(inp: &Inputs<'_>) -> Option<CalibrationSection> {
    inp.calibration.as_ref().map(|c| match c {
        CalibrationInput::Fitted {
            result,
            file,
            sessions,
            combined,
            ..
        } => CalibrationSection {
            source: "fitted",
            calibrate: Some({
                let misfit = crate::calibrate::misfit::assess(
                    result,
                    &crate::calibrate::misfit::Supported::from_dataset(combined),
                );
                let mut warnings: Vec<String> = sessions
                    .iter()
                    .flat_map(|s| s.dataset.all_warnings())
                    .collect();
                warnings.extend(misfit.warning());
                CalibrateDoc::new(file.clone(), result, warnings)
                    .with_misfit(misfit)
                    .with_unit(&combined.manifest)
            }),
            file: None,
            residuals: Some(residuals(result)),
        },
        CalibrationInput::File { file, .. } => CalibrationSection {
            source: "file",
            calibrate: None,
            file: Some(file.clone()),
            residuals: None,
        },
    })
}

/// The dataset that gives the site and the IMU: the sweep if any, else the
/// calibration sessions combined.
fn primary_dataset<'a>(inp: &Inputs<'a>) -> Option<&'a Dataset> {
    inp.sweep
        .as_ref()
        .map(|s| s.dataset)
        .or(match &inp.calibration {
            Some(CalibrationInput::Fitted { combined, .. }) => Some(*combined),
            _ => None,
        })
}

/// The site the report states (its provenance and title).
struct ReportSite {
    name: String,
    latitude_deg: f64,
    height_m: f64,
    gravity_m_s2: f64,
}

impl ReportSite {
    /// From the sweep's result if any, else from the calibration file,
    /// else from the primary dataset's manifest.
    fn of(
        sweep_doc: Option<&SweepDoc>,
        primary: Option<&Dataset>,
        cal_file: Option<&CalibrationFile>,
    ) -> Self {
        let (name, latitude_deg, height_m, gravity_m_s2) = match (sweep_doc, primary, cal_file) {
            (Some(sd), Some(ds), _) => (
                ds.manifest.site.name.clone(),
                sd.report.site_latitude_deg,
                ds.site.height_m,
                sd.report.gravity_m_s2,
            ),
            (_, _, Some(c)) => (
                primary
                    .map(|d| d.manifest.site.name.clone())
                    .unwrap_or_default(),
                c.site.latitude_deg.unwrap_or(f64::NAN),
                c.site.height_m,
                c.site.gravity_m_s2,
            ),
            (_, Some(ds), None) => (
                ds.manifest.site.name.clone(),
                ds.site.latitude_rad.to_degrees(),
                ds.site.height_m,
                ds.site.gravity_m_s2,
            ),
            _ => (String::new(), f64::NAN, f64::NAN, f64::NAN),
        };
        ReportSite {
            name,
            latitude_deg,
            height_m,
            gravity_m_s2,
        }
    }
}

/// Where every number comes from (the specification file is added once
/// it has been evaluated).
fn provenance(
    inp: &Inputs<'_>,
    primary: Option<&Dataset>,
    site: &ReportSite,
    imu: &str,
    datasets: Vec<DatasetRef>,
) -> Provenance {
    let cal_file = inp.calibration.as_ref().map(|c| c.file());
    Provenance {
        strapcal_version: env!("CARGO_PKG_VERSION"),
        git_commit: GIT_COMMIT,
        command_line: inp.command_line.clone(),
        created_utc: iso8601_utc(inp.created_unix_s),
        site_name: site.name.clone(),
        site_latitude_deg: site.latitude_deg,
        site_height_m: site.height_m,
        site_gravity_m_s2: site.gravity_m_s2,
        imu: imu.to_string(),
        model: cal_file.map(|c| c.model.to_string()),
        grade: inp.grade.map(|g| g.grade),
        grade_source: inp.grade.map(|g| {
            if g.from_flag {
                "--grade"
            } else {
                "manifest imu_grade"
            }
        }),
        unit: primary.and_then(|d| crate::dataset::conditions::UnitIdentity::of(&d.manifest)),
        datasets,
        calibration_file: inp.calibration.as_ref().map(|c| FileRef {
            path: c.path().to_path_buf(),
            fingerprint: bytes_fingerprint(c.bytes()),
            written_by_report: matches!(c, CalibrationInput::Fitted { .. }),
        }),
        specification_file: None,
    }
}

/// The noise part: each `--allan` analysis as given.
fn noise_sections(inp: &Inputs<'_>) -> Vec<NoiseSection> {
    inp.noise
        .iter()
        .map(|n| NoiseSection {
            path: n.path.clone(),
            fingerprint: n.fingerprint.clone(),
            kind: n.kind,
            allan: n.doc.clone(),
        })
        .collect()
}

/// The qualification part (`--target-arcmin`): `strapcal qualify`'s
/// document for the primary dataset's procedure at the site's latitude
/// (`latitude_deg`, else the dataset's), with the recorded dwell.
fn qualification_section(
    inp: &Inputs<'_>,
    primary: Option<&Dataset>,
    latitude_deg: f64,
) -> Result<Option<QualificationSection>> {
    match (&inp.qualification, primary) {
        (Some(q), Some(ds)) => {
            let dwell = q.dwell_s.unwrap_or_else(|| procedure_dwell_s(ds));
            let lat_rad = if latitude_deg.is_finite() {
                latitude_deg * crate::geo::units::RAD_PER_DEG
            } else {
                ds.site.latitude_rad
            };
            let result = qualify(
                &q.noise,
                &ds.procedure,
                lat_rad,
                q.target_arcmin * crate::geo::units::RAD_PER_ARCMIN,
                dwell,
                q.transition_s,
            )?;
            Ok(Some(QualificationSection {
                noise_source: q.noise_source.clone(),
                notes: q.notes.clone(),
                qualify: QualifyDoc {
                    imu: q.noise_source.clone(),
                    procedure: ds.procedure.name.clone(),
                    qualification: result,
                },
            }))
        }
        (Some(_), None) => Err(crate::error::Error::input(
            crate::error::Location::field("target_arcmin"),
            "the qualification needs a procedure: give a sweep or calibration dataset",
        )),
        _ => Ok(None),
    }
}

/// The first page's numbers, from the parts already built: the sweep's
/// RMS and first harmonics, the qualification's headline variant, the
/// specification's verdict.
fn summary_of(
    attention: Attention,
    sr: Option<&crate::calibrate::sweep::SweepReport>,
    has_calibration: bool,
    headline: Option<&crate::qualify::Variant>,
    qualification: &Option<QualificationSection>,
    specification: Option<&SpecReport>,
) -> Summary {
    Summary {
        attention,
        has_sweep: sr.is_some(),
        rms_before_arcmin: sr.map(|r| r.rms_before_arcmin),
        rms_after_arcmin: sr.and_then(|r| r.rms_after_arcmin),
        after: sr.map_or(AfterKind::None, |r| r.after),
        after_description: after_description(
            sr.map_or(AfterKind::None, |r| r.after),
            has_calibration,
        ),
        noise_sigma_rms_arcmin: sr.and_then(|r| r.noise_sigma_rms_arcmin),
        harmonic_amplitude_before_arcmin: sr
            .and_then(|r| r.harmonic_before.as_ref())
            .map(|h| h.amplitude_arcmin),
        implied_horizontal_accel_bias_mg: sr
            .and_then(|r| r.harmonic_before.as_ref())
            .map(|h| h.implied.horizontal_accel_bias_mg),
        implied_basis: sr
            .and_then(|r| r.harmonic_before.as_ref())
            .map(|h| h.implied.basis),
        harmonic_amplitude_after_arcmin: sr
            .and_then(|r| r.harmonic_after.as_ref())
            .map(|h| h.amplitude_arcmin),
        qualification_verdict: headline.map(|v| v.verdict.clone()),
        qualification_reason: headline.map(|v| v.reason.clone()),
        qualification_target_arcmin: qualification
            .as_ref()
            .map(|q| q.qualify.qualification.target_arcmin),
        specification_verdict: specification.map(|s| s.verdict.clone()),
    }
}

/// The optional sections left out, each with the reason.
fn not_included(
    noise: &[NoiseSection],
    qualification: &Option<QualificationSection>,
    specification: &Option<SpecReport>,
) -> Vec<String> {
    let mut not_included = Vec::new();
    if noise.is_empty() {
        not_included.push(
            "6. Noise: no Allan analysis (a static log or the JSON of strapcal allan) was given"
                .to_string(),
        );
    }
    if qualification.is_none() {
        not_included.push("7. Qualification: no latitude target was given".to_string());
    }
    if specification.is_none() {
        not_included.push("8. Specification: no specification was given".to_string());
    }
    not_included
}

/// The first page's block, from the documents the report embeds: each
/// dataset's warnings (as the commands print them on loading), the
/// calibration's (identity check, misfit), the sweep's, the noise
/// analyses'; the misfit verdict; the parameters not determined.
fn attention_of(
    inp: &Inputs<'_>,
    data_quality: &[DatasetQuality],
    calibration: Option<&CalibrationSection>,
    sweep: Option<&SweepDoc>,
    noise: &[NoiseSection],
) -> Attention {
    let mut w = WarningList::default();
    for q in data_quality {
        let source = format!("{} dataset {}", q.role, q.path.display());
        w.extend(&source, &q.warnings);
        for s in &q.steps {
            w.extend(&source, &s.warnings);
        }
    }
    w.extend("calibration", &inp.warnings);
    let doc = calibration.and_then(|c| c.calibrate.as_ref());
    if let Some(d) = doc {
        w.extend("calibration", &d.warnings);
    }
    if let Some(s) = sweep {
        w.extend("sweep", &s.warnings);
    }
    for n in noise {
        w.extend(&format!("noise {}", n.path.display()), &n.allan.warnings);
    }
    let misfit = doc.and_then(|d| d.misfit.as_ref());
    Attention {
        misfit_flagged: misfit.map(|m| m.flagged),
        misfit_summary: misfit.map(attention::misfit_summary),
        warnings: w.into_vec(),
        undetermined: inp
            .calibration
            .as_ref()
            .map(|c| attention::undetermined(c.file()))
            .unwrap_or_default(),
    }
}

/// The variant the summary quotes: the report's estimator, procedure as given.
fn headline_variant(
    q: &Option<QualificationSection>,
    estimator: Estimator,
) -> Option<&crate::qualify::Variant> {
    q.as_ref().and_then(|q| {
        q.qualify
            .qualification
            .variants
            .iter()
            .find(|v| v.estimator == estimator && !v.flipped)
    })
}

/// Dwell per position for the qualification: the mean duration of the
/// dataset's static steps (what was recorded), else the procedure's
/// declared dwell, else 300 s.
pub fn procedure_dwell_s(ds: &Dataset) -> f64 {
    use crate::dataset::procedure::Step;
    let statics: Vec<&str> = ds
        .procedure
        .steps
        .iter()
        .filter(|s| s.is_static())
        .map(|s| s.label())
        .collect();
    let d: Vec<f64> = ds
        .averages()
        .iter()
        .filter(|a| statics.contains(&a.label.as_str()) && a.duration_s > 0.0)
        .map(|a| a.duration_s)
        .collect();
    if !d.is_empty() {
        return d.iter().sum::<f64>() / d.len() as f64;
    }
    ds.procedure
        .steps
        .iter()
        .find_map(|s| match s {
            Step::Static { dwell_s, .. } => *dwell_s,
            _ => None,
        })
        .unwrap_or(300.0)
}

fn dataset_ref(role: &'static str, s: &Session<'_>) -> DatasetRef {
    DatasetRef {
        role,
        path: s.path.to_path_buf(),
        fingerprint: s.dataset.fingerprint.clone(),
        procedure: s.dataset.procedure.name.clone(),
        imu: s.dataset.manifest.imu.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_dates() {
        // Reference values: `date -u -d @N +%FT%TZ` (GNU coreutils).
        assert_eq!(iso8601_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(iso8601_utc(1_781_568_000), "2026-06-16T00:00:00Z");
        assert_eq!(iso8601_utc(951_782_400), "2000-02-29T00:00:00Z");
    }
}
