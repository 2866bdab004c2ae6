//! The JSON documents of `strapcal sweep --json` and `strapcal calibrate
//! --json`, as library types so that the commands and the report
//! ([`crate::report`]) serialise exactly the same fields from the same
//! structs. Field names carry their units; see `docs/calibration.md`.

use crate::calibrate::file::CalibrationFile;
use crate::calibrate::sweep::SweepReport;
use crate::calibrate::CalibrationResult;
use crate::dataset::Dataset;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The document of `strapcal sweep --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SweepDoc {
    /// `strapcal-sweep`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// Fingerprint of the sweep dataset.
    pub dataset_fingerprint: String,
    /// IMU name of the sweep dataset.
    pub imu: String,
    /// Procedure of the sweep dataset.
    pub procedure: String,
    /// The calibration applied for the "after" curve, if a file was.
    pub calibration: Option<CalibrationRef>,
    /// The per-position results, harmonics and RMS (flattened).
    #[serde(flatten)]
    pub report: SweepReport,
    /// The sweep dataset's warnings (each names its step; empty when its
    /// checks passed).
    pub warnings: Vec<String>,
}

/// Which calibration file produced a sweep's "after" curve.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationRef {
    /// The file, as named by the user.
    pub file: PathBuf,
    /// Procedure the calibration was fitted on.
    pub procedure: String,
    /// IMU of the calibration.
    pub imu: String,
    /// Fingerprint of the calibration session.
    pub dataset_fingerprint: String,
    /// Model tag (`bias-scale`, `full`).
    pub model: String,
}

impl SweepDoc {
    /// The document of a sweep of `ds`, corrected with the calibration file
    /// `cal` (read from `path`) if any.
    pub fn new(ds: &Dataset, cal: Option<(&CalibrationFile, &Path)>, report: SweepReport) -> Self {
        SweepDoc {
            format: "strapcal-sweep",
            format_version: 1,
            dataset_fingerprint: ds.fingerprint.clone(),
            imu: ds.manifest.imu.clone(),
            procedure: ds.procedure.name.clone(),
            calibration: cal.map(|(c, p)| CalibrationRef {
                file: p.to_path_buf(),
                procedure: c.procedure.clone(),
                imu: c.imu.clone(),
                dataset_fingerprint: c.dataset_fingerprint.clone(),
                model: c.model.to_string(),
            }),
            report,
            warnings: ds.all_warnings(),
        }
    }
}

/// The document of `strapcal calibrate --json`: the calibration file plus
/// the parameters in display units, the correlation matrix and the
/// largest residual.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrateDoc {
    /// `strapcal-calibrate`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// The calibration file's document.
    pub calibration: CalibrationFile,
    /// Every parameter in its display unit.
    pub parameters_display: Vec<DisplayParam>,
    /// Names of the rows/columns of `correlation`.
    pub correlation_names: Vec<String>,
    /// Correlation matrix of the fitted parameters.
    pub correlation: Vec<Vec<f64>>,
    /// Largest |standardized residual|.
    pub max_abs_residual: f64,
    /// Step of the largest residual.
    pub max_residual_step: String,
    /// The sessions' dataset warnings (each names its step; empty when
    /// their checks passed) and the misfit warning.
    pub warnings: Vec<String>,
    /// The misfit check: the noise floors the fit needed against what the
    /// data support, the worst steps, outliers
    /// ([`crate::calibrate::misfit`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub misfit: Option<crate::calibrate::misfit::Misfit>,
}

/// One parameter in its display unit (`deg/h`, `mg`, `ppm`, `arcsec`).
#[derive(Debug, Clone, Serialize)]
pub struct DisplayParam {
    /// Stable name (`gyro.bias.x`, …).
    pub name: String,
    /// Display unit.
    pub unit: String,
    /// Value, display unit; `None` when not observable.
    pub value: Option<f64>,
    /// 1σ, display unit.
    pub sigma: Option<f64>,
    /// Determined individually by the procedure.
    pub observable: bool,
}

impl CalibrateDoc {
    /// The document of a calibration result and its file.
    pub fn new(file: CalibrationFile, cal: &CalibrationResult, warnings: Vec<String>) -> Self {
        CalibrateDoc {
            warnings,
            format: "strapcal-calibrate",
            format_version: 1,
            calibration: file,
            parameters_display: cal
                .parameters
                .iter()
                .map(|p| DisplayParam {
                    name: p.name.clone(),
                    unit: p.display_unit.clone(),
                    value: p.observable.then_some(p.display_value),
                    sigma: p.display_sigma,
                    observable: p.observable,
                })
                .collect(),
            correlation_names: cal.observability.correlation_names.clone(),
            correlation: cal.observability.correlation.clone(),
            max_abs_residual: cal.statistics.max_abs_residual,
            max_residual_step: cal.statistics.max_residual_step.clone(),
            misfit: None,
        }
    }

    /// With the misfit check.
    pub fn with_misfit(mut self, misfit: crate::calibrate::misfit::Misfit) -> Self {
        self.misfit = Some(misfit);
        self
    }
}

/// The document of `strapcal qualify --json`.
#[derive(Debug, Clone, Serialize)]
pub struct QualifyDoc {
    /// The IMU or noise source (`allan:FILE` for an Allan analysis).
    pub imu: String,
    /// The procedure.
    pub procedure: String,
    /// The prediction.
    pub qualification: crate::latitude::qualify::Qualification,
}
