//! The JSON documents of `strapcal sweep --json` and `strapcal calibrate
//! --json`, as library types so that the commands and the report
//! ([`crate::report`]) serialise exactly the same fields from the same
//! structs. Field names carry their units; see `docs/calibration.md`.

use crate::calibrate::file::CalibrationFile;
use crate::calibrate::free::fixture::FreeCalibration;
use crate::calibrate::free::Split;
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
    /// `--fixture auto`: which fixture was chosen and why (omitted
    /// otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fixture_choice: Option<FixtureChoice>,
    /// The unit's identity and conditions from the manifest (`serial`,
    /// `model`, `lot`, `conditions`; omitted when it declares none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<crate::dataset::conditions::UnitIdentity>,
}

pub use crate::calibrate::fixture_choice::FixtureChoice;

/// The document of `strapcal calibrate --fixture free --json`: the
/// calibration file plus the per-position, per-motion and per-turn
/// figures, the holdout check and the misfit check. Every unit is in its
/// field's name: SI, except the angles between gravity directions and the
/// turns' angles, which are in degrees (`_deg`).
#[derive(Debug, Clone, Serialize)]
pub struct FreeCalibrateDoc {
    /// `strapcal-calibrate`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// `free`.
    pub fixture: &'static str,
    /// The calibration file's document.
    pub calibration: CalibrationFile,
    /// Per static position.
    pub positions: Vec<FreePositionDoc>,
    /// Per motion between consecutive positions.
    pub motions: Vec<FreeMotionDoc>,
    /// Per known-angle turn.
    pub turns: Vec<FreeTurnDoc>,
    /// The accelerometer fit.
    pub accel_fit: FreeAccelFitDoc,
    /// The gyro fit (`null` without a gyro, motions or turns).
    pub gyro_fit: Option<FreeGyroFitDoc>,
    /// `--holdout`: the out-of-sample figures.
    pub holdout: Option<FreeHoldoutDoc>,
    /// The misfit check.
    pub misfit: crate::calibrate::misfit::Misfit,
    /// `--fixture auto`: the choice and its reason.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fixture_choice: Option<FixtureChoice>,
    /// Dataset warnings, the fit's warnings and the misfit warning.
    pub warnings: Vec<String>,
}

impl FreeCalibrateDoc {
    /// The document of a free-fixture calibration `cal` written as `file`,
    /// with its misfit check, `auto`'s choice and the warnings.
    pub fn new(
        file: CalibrationFile,
        cal: &FreeCalibration,
        misfit: crate::calibrate::misfit::Misfit,
        choice: Option<FixtureChoice>,
        warnings: Vec<String>,
    ) -> FreeCalibrateDoc {
        let data = cal.gyro_data.as_ref();
        let positions = cal
            .labels
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let d = data.map_or_else(nalgebra::Vector3::zeros, |d| d.directions[i]);
                FreePositionDoc {
                    label: l.clone(),
                    norm_residual_m_s2: norm_residual(cal, i),
                    up_direction: [d.x, d.y, d.z],
                    held_out: held_out(cal, i),
                }
            })
            .collect();
        let motions = motion_rows(cal)
            .into_iter()
            .map(|(from, to, e, h)| FreeMotionDoc {
                from,
                to,
                direction_error_deg: e.to_degrees(),
                held_out: h,
            })
            .collect();
        let turns = cal
            .turn_angles_rad
            .iter()
            .map(|(l, a)| FreeTurnDoc {
                label: l.clone(),
                angle_deg: a.to_degrees(),
            })
            .collect();
        let acc = &cal.accel;
        let accel_fit = FreeAccelFitDoc {
            stats: FreeStageStats {
                n_residuals: acc.residuals_m_s2.len(),
                n_fitted: acc.fitted.iter().filter(|&&f| f).count(),
                chi2: acc.chi2,
                dof: acc.dof,
                rank: acc.rank,
                condition: acc.condition,
            },
            noise_floor_m_s2: acc.noise_floor_m_s2,
            norm_rms_m_s2: acc.rms_m_s2,
        };
        let gyro_fit = cal.gyro.as_ref().map(|gf| FreeGyroFitDoc {
            stats: FreeStageStats {
                n_residuals: data.map_or(0, |d| 2 * d.motions.len() + 3 * d.turns.len()),
                n_fitted: gf.fitted.iter().filter(|&&f| f).count(),
                chi2: gf.chi2,
                dof: gf.dof,
                rank: gf.rank,
                condition: gf.condition,
            },
            motion_floor_rad: gf.motion_floor_rad,
            direction_rms_deg: rms(&gf.motion_errors_rad).map(f64::to_degrees),
        });
        let holdout = cal.holdout.as_ref().map(|h| FreeHoldoutDoc {
            train_positions: cal.labels.len() - h.test_positions.len(),
            test_positions: h.test_positions.len(),
            train_norm_rms_m_s2: h.train_norm_rms_m_s2,
            test_norm_rms_m_s2: h.test_norm_rms_m_s2,
            train_motion_rms_deg: h.train_motion_rms_rad.map(f64::to_degrees),
            test_motion_rms_deg: h.test_motion_rms_rad.map(f64::to_degrees),
        });
        FreeCalibrateDoc {
            format: "strapcal-calibrate",
            format_version: 1,
            fixture: "free",
            calibration: file,
            positions,
            motions,
            turns,
            accel_fit,
            gyro_fit,
            holdout,
            misfit,
            fixture_choice: choice,
            warnings,
        }
    }
}

/// Root mean square of `v` (`None` when empty).
pub fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// Position `i` was held out of the fit (`--holdout` fits the even
/// positions).
fn held_out(cal: &FreeCalibration, i: usize) -> bool {
    cal.holdout.is_some() && Split::HeldOut.contains(i)
}

/// `|f_cal| − g` at position `i` under the fitted accelerometer (held-out
/// positions included), m/s².
fn norm_residual(cal: &FreeCalibration, i: usize) -> f64 {
    match cal.holdout.as_ref() {
        Some(h) if Split::HeldOut.contains(i) => h.test_norm_residuals_m_s2[Split::HeldOut.rank(i)],
        Some(_) => cal.accel.residuals_m_s2[Split::Training.rank(i)],
        None => cal.accel.residuals_m_s2.get(i).copied().unwrap_or(0.0),
    }
}

/// (from, to, direction error rad, held out) for every motion, in
/// recording order.
fn motion_rows(cal: &FreeCalibration) -> Vec<(String, String, f64, bool)> {
    let Some(gf) = &cal.gyro else {
        return Vec::new();
    };
    let mut rows: Vec<(String, String, f64, bool)> = cal
        .motion_labels
        .iter()
        .zip(&gf.motion_errors_rad)
        .map(|(l, e)| (l.0.clone(), l.1.clone(), *e, false))
        .collect();
    if let Some(h) = &cal.holdout {
        rows.extend(
            h.test_motions
                .iter()
                .zip(&h.test_motion_errors_rad)
                .map(|(l, e)| (l.0.clone(), l.1.clone(), *e, true)),
        );
        let pos = |label: &str| cal.labels.iter().position(|l| l == label).unwrap_or(0);
        rows.sort_by_key(|r| pos(&r.0));
    }
    rows
}

/// One static position of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreePositionDoc {
    /// Step label.
    pub label: String,
    /// `|f_calibrated| − g`, m/s².
    pub norm_residual_m_s2: f64,
    /// Calibrated gravity direction (unit, calibrated frame).
    pub up_direction: [f64; 3],
    /// Held out of the fit (`--holdout`).
    pub held_out: bool,
}

/// One motion of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreeMotionDoc {
    /// Label of the position it starts from.
    pub from: String,
    /// Label of the position it ends at.
    pub to: String,
    /// Angle between the gravity direction predicted by the calibrated
    /// gyro and the measured one, degrees.
    pub direction_error_deg: f64,
    /// Held out of the fit (`--holdout`).
    pub held_out: bool,
}

/// One turn of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreeTurnDoc {
    /// Step label.
    pub label: String,
    /// Calibrated integrated angle about the turn axis, degrees.
    pub angle_deg: f64,
}

/// The fit statistics both stages of [`FreeCalibrateDoc`] share.
#[derive(Debug, Clone, Serialize)]
pub struct FreeStageStats {
    /// Residuals.
    pub n_residuals: usize,
    /// Fitted parameters.
    pub n_fitted: usize,
    /// Weighted χ².
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// Rank of the column-normalised weighted Jacobian.
    pub rank: usize,
    /// Its condition number (`null`: singular).
    pub condition: Option<f64>,
}

/// The accelerometer fit of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreeAccelFitDoc {
    /// χ², dof, rank, condition.
    #[serde(flatten)]
    pub stats: FreeStageStats,
    /// The floor added to the positions' σ, m/s².
    pub noise_floor_m_s2: f64,
    /// RMS of `|f_cal| − g` over the fitted positions, m/s².
    pub norm_rms_m_s2: f64,
}

/// The gyro fit of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreeGyroFitDoc {
    /// χ², dof, rank, condition.
    #[serde(flatten)]
    pub stats: FreeStageStats,
    /// The floor added to the motions' σ, rad.
    pub motion_floor_rad: f64,
    /// RMS gravity-direction error after the fitted motions, degrees
    /// (`null` when the fit had no motions, only known-angle turns).
    pub direction_rms_deg: Option<f64>,
}

/// The holdout figures of [`FreeCalibrateDoc`].
#[derive(Debug, Clone, Serialize)]
pub struct FreeHoldoutDoc {
    /// Positions fitted.
    pub train_positions: usize,
    /// Positions held out.
    pub test_positions: usize,
    /// RMS `|f_cal| − g` over the fitted positions, m/s².
    pub train_norm_rms_m_s2: f64,
    /// RMS `|f_cal| − g` over the held-out positions, m/s².
    pub test_norm_rms_m_s2: f64,
    /// RMS gravity-direction error of the fitted motions, degrees.
    pub train_motion_rms_deg: Option<f64>,
    /// RMS gravity-direction error of the held-out motions, degrees.
    pub test_motion_rms_deg: Option<f64>,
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
    /// `false` when the procedure could separate it but the session's
    /// data did not pin it down (held at 0, not applied); written only
    /// when `false`.
    #[serde(skip_serializing_if = "is_true")]
    pub determined: bool,
}

fn is_true(b: &bool) -> bool {
    *b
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
                .map(|p| {
                    let (unit, value, sigma) = p.display();
                    DisplayParam {
                        name: p.name.clone(),
                        unit: unit.into(),
                        value: p.observable.then_some(value),
                        sigma,
                        observable: p.observable,
                        determined: p.determined,
                    }
                })
                .collect(),
            correlation_names: cal.observability.correlation_names.clone(),
            correlation: cal.observability.correlation.clone(),
            max_abs_residual: cal.max_abs_residual,
            max_residual_step: cal.max_residual_step.clone(),
            misfit: None,
            fixture_choice: None,
            unit: None,
        }
    }

    /// With the identity and conditions the session's manifest declares.
    pub fn with_unit(mut self, manifest: &crate::dataset::manifest::Manifest) -> Self {
        self.unit = crate::dataset::conditions::UnitIdentity::of(manifest);
        self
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
    pub qualification: crate::qualify::Qualification,
}
