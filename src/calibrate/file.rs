//! The calibration file: a versioned JSON record of one calibration — model,
//! units, procedure, dataset fingerprint, every parameter with its value,
//! σ and `observable` flag, the combinations the procedure could not
//! separate, and the fit statistics.
//!
//! Values are SI (`rad/s`, `m/s2`, dimensionless scale and cross-axis
//! terms, `rad/s per m/s2` for g-sensitivity) and say so in `units` and in
//! each parameter's `unit`. Loading ([`CalibrationFile::from_json_str`])
//! rejects another format, a newer `format_version`, unknown models,
//! parameters that do not belong to the stated model and units other than
//! the SI ones, each with the file and the field.
//!
//! The optional `covariance` block carries the covariance of the sensor
//! parameters the file applies (what `sweep` propagates to the corrected
//! latitudes, [`crate::calibrate::uncertainty`]); files written before it
//! load without it.
//!
//! Applying a calibration uses [`CalibrationFile::sensor_errors`]: every
//! sensor parameter's value, including those held at their prior (0) and
//! those that only absorb a combination (correct for the procedure's
//! attitudes, flagged `observable: false`).

use crate::calibrate::estimate::Estimate;
use crate::calibrate::model::{LatitudeMode, Model, ModelKind, ModelOptions};
use crate::calibrate::observability::Combination;
use crate::calibrate::{CalibrationResult, FitStatistics};
use crate::error::{Error, Location, Result};
use crate::sensor::errors::SensorErrors;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Value of the `format` field.
pub const FORMAT: &str = "strapcal-calibration";
/// The newest format version this build reads and the one it writes.
pub const FORMAT_VERSION: u32 = 1;

/// Units of the file's values.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Units {
    /// Gyro biases: `rad/s`.
    pub gyro: String,
    /// Accelerometer biases: `m/s2`.
    pub accel: String,
    /// Angles (nuisance, latitude): `rad`.
    pub angle: String,
    /// Scale factors and cross-axis terms: `1` (dimensionless).
    pub scale: String,
}

impl Units {
    /// The SI units this build writes and accepts.
    pub fn si() -> Units {
        Units {
            gyro: "rad/s".into(),
            accel: "m/s2".into(),
            angle: "rad".into(),
            scale: "1".into(),
        }
    }
}

/// Which fixture model the calibration used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fixture {
    /// A rotation table: declared faces and table angles, with the table's
    /// nuisance angles ([`crate::calibrate::model`]).
    #[default]
    Table,
    /// Unknown static attitudes and the motions between them
    /// ([`crate::calibrate::free`]): the body frame is the calibrated
    /// accelerometer frame, the accelerometer's lower cross-axis terms are
    /// zero by that definition and not in the file.
    Free,
}

/// The free fixture's own figures (files of `fixture: "free"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileFree {
    /// Static positions used.
    pub positions: usize,
    /// Motions between them integrated.
    pub motions: usize,
    /// Known-angle turns used.
    pub turns: usize,
    /// RMS over the positions of `|f_calibrated| − g`, m/s².
    pub accel_norm_rms_m_s2: f64,
    /// RMS over the motions of the angle between the gravity direction the
    /// calibrated gyro predicts and the one measured, rad (`null` without
    /// motions).
    pub motion_direction_rms_rad: Option<f64>,
    /// Accelerometer weighting (`sem`, `uniform`, `sem-with-floor`).
    pub weighting: String,
}

/// The site of the calibration session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSite {
    /// Latitude, degrees (`null`: not known and not needed, a free-fixture
    /// session without a site latitude).
    pub latitude_deg: Option<f64>,
    /// Height, m.
    pub height_m: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
}

/// Observability summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileObservability {
    /// Number of parameters.
    pub n_params: usize,
    /// Rank of the weighted Jacobian.
    pub rank: usize,
    /// Condition number of the scaled Jacobian of the fitted parameters.
    pub condition: f64,
    /// Parameters marked unobservable.
    pub unobservable: Vec<String>,
    /// Combinations the procedure cannot separate.
    pub combinations: Vec<FileCombination>,
}

/// A combination in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileCombination {
    /// Held parameter.
    pub held: String,
    /// Partners and coefficients.
    pub partners: Vec<(String, f64)>,
    /// In words.
    pub description: String,
}

/// Covariance of the sensor parameters a calibration file applies: every
/// sensor parameter of the model (model order), SI units (products of the
/// named parameters' units), scaled by `fit.sigma_scale²` exactly like the
/// parameters' σ. Parameters held at their prior have zero rows and
/// columns; fitted parameters that only absorb a combination keep the
/// fit's covariance (right for the calibration procedure's attitudes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileCovariance {
    /// Row and column names (`gyro.bias.x`, …).
    pub names: Vec<String>,
    /// The symmetric matrix, rows in `names` order, SI.
    pub matrix: Vec<Vec<f64>>,
}

fn covariance_of(r: &CalibrationResult) -> FileCovariance {
    let sensor: Vec<usize> = (0..r.model.n_params())
        .filter(|&j| r.model.params[j].is_sensor())
        .collect();
    let at = |j: usize| r.covariance.index.iter().position(|&i| i == j);
    FileCovariance {
        names: sensor.iter().map(|&j| r.model.params[j].name()).collect(),
        matrix: sensor
            .iter()
            .map(|&a| {
                sensor
                    .iter()
                    .map(|&b| match (at(a), at(b)) {
                        (Some(p), Some(q)) => r.covariance.matrix[(p, q)],
                        _ => 0.0,
                    })
                    .collect()
            })
            .collect(),
    }
}

/// What every calibration file holds, whichever the fixture: identity,
/// units, site, parameters, observability, fit statistics, covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct FileBody {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version.
    pub format_version: u32,
    /// `bias-scale` or `full`.
    pub model: ModelKind,
    /// Gyro g-sensitivity fitted.
    pub g_sensitivity: bool,
    /// `known` (the site's latitude, in `site.latitude_deg`, was given to
    /// the fit), `free` (estimated with the sensor errors) or `null` (neither:
    /// a free-fixture fit without a site latitude; `site.latitude_deg` is
    /// then `null` too).
    pub latitude_mode: Option<LatitudeMode>,
    /// Units of the values.
    pub units: Units,
    /// Triads the calibration session did not record (`["gyro"]` for an
    /// accelerometer-only session): their terms were not fitted and are
    /// not in `parameters`; applying the file leaves them uncorrected.
    /// Omitted when empty.
    pub absent_triads: Vec<String>,
    /// IMU name from the dataset.
    pub imu: String,
    /// Procedure name.
    pub procedure: String,
    /// Fingerprint of the calibration dataset.
    pub dataset_fingerprint: String,
    /// Site.
    pub site: FileSite,
    /// Parameters, model order.
    pub parameters: Vec<Estimate>,
    /// Observability.
    pub observability: FileObservability,
    /// Fit statistics.
    pub fit: FitStatistics,
    /// Covariance of the sensor parameters (absent in files written before
    /// it was added: the sweep's after-curve σ are then noise-only).
    pub covariance: Option<FileCovariance>,
    /// The ROS recording the dataset read (ROS 1, ROS 2 and MCAP inputs
    /// only; omitted otherwise).
    pub recording: Option<FileRecording>,
    /// Program that wrote the file.
    pub created_by: String,
}

/// A calibration file: one result per fixture (imucal's one class per
/// calibration kind), chosen by the file's `fixture` field when loading.
/// The common part is [`FileBody`] (reached through `Deref`); the free
/// fixture adds its own figures.
///
/// The JSON is the flat format-1 layout: `fixture` after `latitude_mode`
/// (omitted for a table), `free` after `covariance` (free files only), so
/// every file written so far loads and re-serializes to the same bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "Wire", try_from = "Wire")]
pub enum CalibrationFile {
    /// A rotation table's calibration ([`crate::calibrate::model`]).
    Table(FileBody),
    /// A free-fixture calibration ([`crate::calibrate::free`]) with its
    /// figures.
    Free(FileBody, FileFree),
}

impl std::ops::Deref for CalibrationFile {
    type Target = FileBody;
    fn deref(&self) -> &FileBody {
        match self {
            CalibrationFile::Table(b) | CalibrationFile::Free(b, _) => b,
        }
    }
}

impl std::ops::DerefMut for CalibrationFile {
    fn deref_mut(&mut self) -> &mut FileBody {
        match self {
            CalibrationFile::Table(b) | CalibrationFile::Free(b, _) => b,
        }
    }
}

/// The serialized layout of [`CalibrationFile`] (format 1, flat).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Wire {
    format: String,
    format_version: u32,
    model: ModelKind,
    g_sensitivity: bool,
    latitude_mode: Option<LatitudeMode>,
    /// `table` (omitted) or `free`.
    #[serde(default, skip_serializing_if = "is_table")]
    fixture: Fixture,
    units: Units,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    absent_triads: Vec<String>,
    imu: String,
    procedure: String,
    dataset_fingerprint: String,
    site: FileSite,
    parameters: Vec<Estimate>,
    observability: FileObservability,
    fit: FitStatistics,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    covariance: Option<FileCovariance>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    free: Option<FileFree>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    recording: Option<FileRecording>,
    created_by: String,
}

fn is_table(f: &Fixture) -> bool {
    *f == Fixture::Table
}

impl From<CalibrationFile> for Wire {
    fn from(f: CalibrationFile) -> Wire {
        let (fixture, b, free) = match f {
            CalibrationFile::Table(b) => (Fixture::Table, b, None),
            CalibrationFile::Free(b, x) => (Fixture::Free, b, Some(x)),
        };
        Wire {
            format: b.format,
            format_version: b.format_version,
            model: b.model,
            g_sensitivity: b.g_sensitivity,
            latitude_mode: b.latitude_mode,
            fixture,
            units: b.units,
            absent_triads: b.absent_triads,
            imu: b.imu,
            procedure: b.procedure,
            dataset_fingerprint: b.dataset_fingerprint,
            site: b.site,
            parameters: b.parameters,
            observability: b.observability,
            fit: b.fit,
            covariance: b.covariance,
            free,
            recording: b.recording,
            created_by: b.created_by,
        }
    }
}

impl TryFrom<Wire> for CalibrationFile {
    type Error = String;
    fn try_from(w: Wire) -> std::result::Result<CalibrationFile, String> {
        let body = FileBody {
            format: w.format,
            format_version: w.format_version,
            model: w.model,
            g_sensitivity: w.g_sensitivity,
            latitude_mode: w.latitude_mode,
            units: w.units,
            absent_triads: w.absent_triads,
            imu: w.imu,
            procedure: w.procedure,
            dataset_fingerprint: w.dataset_fingerprint,
            site: w.site,
            parameters: w.parameters,
            observability: w.observability,
            fit: w.fit,
            covariance: w.covariance,
            recording: w.recording,
            created_by: w.created_by,
        };
        match (w.fixture, w.free) {
            (Fixture::Table, None) => Ok(CalibrationFile::Table(body)),
            (Fixture::Free, Some(x)) => Ok(CalibrationFile::Free(body, x)),
            (Fixture::Table, Some(_)) => {
                Err("a `free` block in a table calibration (no `fixture: \"free\"`)".into())
            }
            (Fixture::Free, None) => {
                Err("`fixture: \"free\"` without the free fixture's `free` block".into())
            }
        }
    }
}

/// Provenance of a calibration from a ROS recording: which topic of
/// which container, its message type, frame ids and message count.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRecording {
    /// `ros1`, `ros2` or `mcap`.
    pub format: String,
    /// The storage file's name (without its folder).
    pub file: String,
    /// The `sensor_msgs/Imu` topic read.
    pub topic: String,
    /// Its message type as recorded (`sensor_msgs/Imu`,
    /// `sensor_msgs/msg/Imu`).
    pub message_type: String,
    /// Messages of the topic (all read as samples).
    pub messages: u64,
    /// The distinct `header.frame_id`s, in order of first appearance.
    pub frame_ids: Vec<String>,
    /// `header` (header.stamp) or `receive` (log time).
    pub time: String,
    /// Topics in the recording.
    pub topics: usize,
}

impl FileRecording {
    /// The provenance of a dataset's recording.
    pub fn of(r: &crate::dataset::Recording) -> FileRecording {
        FileRecording {
            format: r.format.name().to_string(),
            file: r
                .file
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            topic: r.topic.clone(),
            message_type: r.message_type.clone(),
            messages: r.messages,
            frame_ids: r.frame_ids.clone(),
            time: r.time.clone(),
            topics: r.topics.len(),
        }
    }
}

fn comb(c: &Combination) -> FileCombination {
    FileCombination {
        held: c.held.clone(),
        partners: c.partners.clone(),
        description: c.description.clone(),
    }
}

/// A covariance block names only sensor parameters of the model, is square
/// and finite.
fn check_covariance(c: &FileCovariance, model: &Model, loc: &dyn Fn() -> Location) -> Result<()> {
    for n in &c.names {
        if !model.params.iter().any(|k| k.is_sensor() && k.name() == *n) {
            return Err(Error::input(
                loc().with_field(format!("covariance.names.{n}")),
                format!(
                    "'{n}' is not a sensor parameter of model '{}'",
                    model.options.kind
                ),
            ));
        }
    }
    let n = c.names.len();
    if c.matrix.len() != n || c.matrix.iter().any(|r| r.len() != n) {
        return Err(Error::input(
            loc().with_field("covariance.matrix"),
            format!("expected a {n} × {n} matrix (one row and column per name)"),
        ));
    }
    if c.matrix.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::input(
            loc().with_field("covariance.matrix"),
            "non-finite value",
        ));
    }
    Ok(())
}

impl CalibrationFile {
    /// The file for a calibration result.
    pub fn from_result(
        r: &CalibrationResult,
        imu: &str,
        procedure: &str,
        fingerprint: &str,
    ) -> Self {
        let o = r.model.options;
        CalibrationFile::Table(FileBody {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            model: o.kind,
            g_sensitivity: o.g_sensitivity,
            latitude_mode: Some(o.latitude),
            units: Units::si(),
            absent_triads: if r.model.gyro_absent {
                vec!["gyro".into()]
            } else {
                Vec::new()
            },
            imu: imu.into(),
            procedure: procedure.into(),
            dataset_fingerprint: fingerprint.into(),
            site: FileSite {
                latitude_deg: Some(r.model.site.latitude_rad.to_degrees()),
                height_m: r.model.site.height_m,
                gravity_m_s2: r.model.site.gravity_m_s2,
            },
            parameters: r.parameters.clone(),
            observability: FileObservability {
                n_params: r.observability.n_params,
                rank: r.observability.rank,
                condition: r.observability.condition,
                unobservable: r.observability.unobservable.clone(),
                combinations: r.observability.combinations.iter().map(comb).collect(),
            },
            fit: r.statistics.clone(),
            covariance: Some(covariance_of(r)),
            recording: None,
            created_by: format!("strapcal {}", env!("CARGO_PKG_VERSION")),
        })
    }

    /// The file for a free-fixture calibration ([`crate::calibrate::free::fixture`]):
    /// model `full`, `fixture: "free"`, the sensor estimates of
    /// [`crate::calibrate::free::fixture::FreeCalibration::estimates`]
    /// (those without σ flagged `observable: false` and held at 0) and
    /// their covariance.
    pub fn from_free(
        cal: &crate::calibrate::free::fixture::FreeCalibration,
        imu: &str,
        procedure: &str,
        fingerprint: &str,
        site: &crate::geo::earth::Site,
        latitude_known: bool,
    ) -> Self {
        let gyro = cal.gyro_bias.is_some();
        let gs = cal
            .gyro_bias
            .as_ref()
            .is_some_and(|b| b.g_sensitivity.is_some());
        let parameters = cal.estimates.clone();
        let unobservable: Vec<String> = parameters
            .iter()
            .filter(|p| !p.observable)
            .map(|p| p.name.clone())
            .collect();
        let a = &cal.accel;
        let gf = cal.gyro.as_ref();
        let n_acc = a.fitted.iter().filter(|&&f| f).count();
        let n_gy = gf.map_or(0, |g| g.fitted.iter().filter(|&&f| f).count())
            + if gyro { 3 } else { 0 }
            + if gs { 9 } else { 0 };
        let n_obs_gyro = cal
            .gyro_data
            .as_ref()
            .map_or(0, |d| 2 * d.motions.len() + 3 * d.turns.len());
        let chi2 = a.chi2 + gf.map_or(0.0, |g| g.chi2);
        let dof = a.dof + gf.map_or(0, |g| g.dof);
        let conds: Vec<f64> = [a.condition, gf.and_then(|g| g.condition)]
            .into_iter()
            .flatten()
            .collect();
        let motion_rms = gf.and_then(|g| {
            (!g.motion_errors_rad.is_empty()).then(|| {
                (g.motion_errors_rad.iter().map(|e| e * e).sum::<f64>()
                    / g.motion_errors_rad.len() as f64)
                    .sqrt()
            })
        });
        let n = cal.estimates.len();
        let body = FileBody {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            model: ModelKind::Full,
            g_sensitivity: gs,
            latitude_mode: latitude_known.then_some(LatitudeMode::Known),
            units: Units::si(),
            absent_triads: if gyro {
                Vec::new()
            } else {
                vec!["gyro".into()]
            },
            imu: imu.into(),
            procedure: procedure.into(),
            dataset_fingerprint: fingerprint.into(),
            site: FileSite {
                latitude_deg: latitude_known.then(|| site.latitude_rad.to_degrees()),
                height_m: site.height_m,
                gravity_m_s2: site.gravity_m_s2,
            },
            observability: FileObservability {
                n_params: n,
                rank: a.rank
                    + gf.map_or(0, |g| g.rank)
                    + if gyro { 3 } else { 0 }
                    + if gs { 9 } else { 0 },
                condition: conds.into_iter().fold(0.0, f64::max),
                unobservable,
                combinations: Vec::new(),
            },
            fit: FitStatistics {
                n_observations: a.residuals_m_s2.len() + n_obs_gyro,
                n_fitted: n_acc + n_gy,
                chi2,
                dof: dof as i64,
                sigma_scale: if dof > 0 {
                    (chi2 / dof as f64).sqrt()
                } else {
                    1.0
                },
                iterations: a.iterations + gf.map_or(0, |g| g.iterations),
                status: format!(
                    "accelerometer {:?}{}",
                    a.termination,
                    gf.map_or(String::new(), |g| format!(", gyro {:?}", g.termination))
                ),
                default_sems_used: false,
                noise_floor: crate::calibrate::NoiseFloors {
                    gyro_rad_s: 0.0,
                    accel_m_s2: a.noise_floor_m_s2,
                    angle_rad: gf.map_or(0.0, |g| g.motion_floor_rad),
                },
            },
            covariance: Some(FileCovariance {
                names: parameters.iter().map(|p| p.name.clone()).collect(),
                matrix: (0..n)
                    .map(|r| {
                        (0..n)
                            .map(|c| {
                                if parameters[r].observable && parameters[c].observable {
                                    cal.covariance[(r, c)]
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect(),
            }),
            parameters,
            recording: None,
            created_by: format!("strapcal {}", env!("CARGO_PKG_VERSION")),
        };
        CalibrationFile::Free(
            body,
            FileFree {
                positions: cal.labels.len(),
                motions: cal.gyro_data.as_ref().map_or(0, |d| d.motions.len()),
                turns: cal.gyro_data.as_ref().map_or(0, |d| d.turns.len()),
                accel_norm_rms_m_s2: a.rms_m_s2,
                motion_direction_rms_rad: motion_rms,
                weighting: a.weighting.name().into(),
            },
        )
    }

    /// Which fixture the calibration used.
    pub fn fixture(&self) -> Fixture {
        match self {
            CalibrationFile::Table(_) => Fixture::Table,
            CalibrationFile::Free(..) => Fixture::Free,
        }
    }

    /// The free fixture's figures (`None` for a table calibration).
    pub fn free(&self) -> Option<&FileFree> {
        match self {
            CalibrationFile::Table(_) => None,
            CalibrationFile::Free(_, f) => Some(f),
        }
    }

    /// A warning when this calibration, of IMU `self.imu`, is applied to
    /// a dataset of another IMU (`dataset_imu`; a dataset written by
    /// `apply` carries the name with " (corrected)"). Names are compared
    /// trimmed and case-insensitively.
    pub fn other_imu_warning(&self, dataset_imu: &str) -> Option<String> {
        let norm = |s: &str| {
            s.trim()
                .trim_end_matches(" (corrected)")
                .trim()
                .to_lowercase()
        };
        (norm(&self.imu) != norm(dataset_imu)).then(|| {
            format!(
                "the calibration is of IMU '{}' but the dataset is of IMU '{}': another unit's errors would be removed",
                self.imu, dataset_imu
            )
        })
    }

    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> Result<String> {
        crate::io::json::to_json(self)
    }

    /// Parse and check a calibration file; `origin` names it in errors.
    ///
    /// # Errors
    /// Not JSON / not a calibration file, a newer format version, an
    /// unknown model, a parameter that is not part of the model or has a
    /// non-SI unit, non-finite values — with the field.
    pub fn from_json_str(text: &str, origin: &Path) -> Result<CalibrationFile> {
        let loc = || Location::file(origin);
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            Error::input(
                loc().at(e.line() as u64, e.column() as u64),
                format!("not a JSON calibration file: {e}"),
            )
        })?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            other => {
                return Err(Error::input(
                    loc().with_field("format"),
                    format!(
                        "expected \"{FORMAT}\", found {}",
                        other.map_or("nothing".into(), |s| format!("\"{s}\""))
                    ),
                ))
            }
        }
        let version = v
            .get("format_version")
            .and_then(|f| f.as_u64())
            .ok_or_else(|| {
                Error::input(
                    loc().with_field("format_version"),
                    "missing or not a whole number",
                )
            })?;
        if version > FORMAT_VERSION as u64 {
            return Err(Error::input(
                loc().with_field("format_version"),
                format!("calibration file format {version} is newer than this strapcal reads ({FORMAT_VERSION}); upgrade strapcal"),
            ));
        }
        if let Some(m) = v.get("model").and_then(|m| m.as_str()) {
            m.parse::<ModelKind>()
                .map_err(|e| Error::input(loc().with_field("model"), e))?;
        }
        // Typed from the text (not the value) so that a bad value is named
        // by its line, column and JSON path.
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: CalibrationFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let mut l = loc().at(inner.line() as u64, inner.column() as u64);
            if path != "." {
                l = l.with_field(path);
            }
            Error::input(l, format!("malformed calibration file: {inner}"))
        })?;
        if file.units != Units::si() {
            return Err(Error::input(
                loc().with_field("units"),
                format!(
                    "units {{gyro: {}, accel: {}, angle: {}, scale: {}}} are not the SI units this strapcal uses (rad/s, m/s2, rad, 1)",
                    file.units.gyro, file.units.accel, file.units.angle, file.units.scale
                ),
            ));
        }
        if file.fixture() == Fixture::Table && file.site.latitude_deg.is_none() {
            return Err(Error::input(
                loc().with_field("site.latitude_deg"),
                "null in a table calibration: the table model always has a site latitude",
            ));
        }
        for (k, t) in file.absent_triads.iter().enumerate() {
            if t != "gyro" {
                return Err(Error::input(
                    loc().with_field(format!("absent_triads[{k}]")),
                    format!("'{t}': expected \"gyro\" (the accelerometer defines the body frame and is never absent)"),
                ));
            }
        }
        let model = file.model_template();
        let names = model.names();
        for p in &file.parameters {
            let Some(k) = names.iter().position(|n| *n == p.name) else {
                return Err(Error::input(
                    loc().with_field(format!("parameters.{}", p.name)),
                    format!(
                        "parameter '{}' is not part of model '{}'",
                        p.name, file.model
                    ),
                ));
            };
            let unit = model.params[k].si_unit();
            if p.unit != unit {
                return Err(Error::input(
                    loc().with_field(format!("parameters.{}.unit", p.name)),
                    format!("unit '{}' where '{unit}' is expected", p.unit),
                ));
            }
            if !p.value.is_finite() || p.sigma.is_some_and(|s| !s.is_finite()) {
                return Err(Error::input(
                    loc().with_field(format!("parameters.{}", p.name)),
                    "non-finite value",
                ));
            }
        }
        for n in &names {
            if !file.parameters.iter().any(|p| p.name == *n) {
                return Err(Error::input(
                    loc().with_field("parameters"),
                    format!(
                        "model '{}' needs parameter '{n}', which the file lacks",
                        file.model
                    ),
                ));
            }
        }
        if let Some(c) = &file.covariance {
            check_covariance(c, &model, &loc)?;
        }
        Ok(file)
    }

    /// Read a calibration file.
    pub fn from_path(path: &Path) -> Result<CalibrationFile> {
        let text = crate::io::open::read_text(path)?;
        Self::from_json_str(&text, path)
    }

    fn model_template(&self) -> Model {
        let site = crate::geo::earth::Site {
            latitude_rad: self.site.latitude_deg.unwrap_or(0.0).to_radians(),
            height_m: self.site.height_m,
            gravity_m_s2: self.site.gravity_m_s2,
        };
        let model = Model::new(
            ModelOptions {
                kind: self.model,
                g_sensitivity: self.g_sensitivity,
                latitude: self.latitude_mode.unwrap_or(LatitudeMode::Known),
            },
            Vec::new(),
            Vec::new(),
            site,
        );
        let mut model = if self.gyro_absent() {
            model.without_gyro()
        } else {
            model
        };
        if self.fixture() == Fixture::Free {
            model.params = crate::calibrate::free::fixture::sensor_param_kinds_with(
                !self.gyro_absent(),
                self.g_sensitivity,
            );
        }
        model
    }

    /// `true` when the calibration session had no gyro: the file corrects
    /// the accelerometer only.
    pub fn gyro_absent(&self) -> bool {
        self.absent_triads.iter().any(|t| t == "gyro")
    }

    /// A warning when this accelerometer-only calibration is applied to a
    /// dataset that has a gyro: its outputs stay uncorrected.
    pub fn absent_triad_warning(&self, dataset_has_gyro: bool) -> Option<String> {
        (self.gyro_absent() && dataset_has_gyro).then(|| {
            "the calibration is accelerometer-only (its session had no gyro): the gyro outputs are left uncorrected".to_string()
        })
    }

    /// The sensor errors to apply.
    pub fn sensor_errors(&self) -> SensorErrors {
        let model = self.model_template();
        let mut theta = model.prior();
        for (j, n) in model.names().iter().enumerate() {
            // A term the data did not determine is never applied, whatever
            // value a (hand-edited or older) file carries.
            if let Some(p) = self
                .parameters
                .iter()
                .find(|p| p.name == *n && p.determined)
            {
                theta[j] = p.value;
            }
        }
        model.decode(&theta).errors
    }

    /// The sensor terms the calibration did not determine (held at 0, not
    /// applied), with their reasons.
    pub fn undetermined_sensor_terms(&self) -> Vec<&Estimate> {
        self.parameters.iter().filter(|p| !p.determined).collect()
    }

    /// The one line `apply`, `sweep` and `report` print when the file holds
    /// undetermined terms: they stay uncorrected.
    pub fn undetermined_warning(&self) -> Option<String> {
        let names: Vec<&str> = self
            .undetermined_sensor_terms()
            .iter()
            .map(|p| p.name.as_str())
            .collect();
        (!names.is_empty()).then(|| {
            format!(
                "the calibration did not determine {} ({}): these terms are left uncorrected",
                if names.len() == 1 {
                    "one term"
                } else {
                    "some terms"
                },
                names.join(", ")
            )
        })
    }

    /// `true` when a parameter of the sensor model is flagged unobservable.
    pub fn has_unobservable_sensor_terms(&self) -> bool {
        let model = self.model_template();
        model.params.iter().any(|k| {
            k.is_sensor()
                && self
                    .parameters
                    .iter()
                    .any(|p| p.name == k.name() && !p.observable)
        })
    }
}
