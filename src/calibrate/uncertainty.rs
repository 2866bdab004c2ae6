//! What a calibration's own uncertainty does to a corrected latitude:
//! first-order propagation of the covariance of the applied sensor
//! parameters (the calibration file's `covariance` block) through the
//! correction and the latitude estimator.
//!
//! For a step with outputs (ω̃, f̃) corrected with parameters θ
//! ([`crate::calibrate::correct::corrected`]):
//!
//! ```text
//! f = (I + M_a)⁻¹ (f̃ − b_a)          ω = (I + M_g)⁻¹ (ω̃ − b_g − G_g f)
//! ∂f/∂b_a,k   = −(I + M_a)⁻¹ e_k       ∂f/∂M_a,ij = −(I + M_a)⁻¹ E_ij f
//! ∂ω/∂b_g,k   = −(I + M_g)⁻¹ e_k       ∂ω/∂M_g,ij = −(I + M_g)⁻¹ E_ij ω
//! ∂ω/∂G_g,ij  = −(I + M_g)⁻¹ E_ij f    ∂ω/∂(accel θ) = −(I + M_g)⁻¹ G_g ∂f/∂θ
//! ∂φ/∂θ       = (∂φ/∂ω)·∂ω/∂θ + (∂φ/∂f)·∂f/∂θ
//! ```
//!
//! with `∂φ/∂ω`, `∂φ/∂f` the estimator's first-order model at the corrected
//! outputs (paper eq. 4.3, [`crate::latitude::estimate::sensitivity`]).
//! Stacking the rows of all positions gives J (positions × parameters) and
//! the positions' latitude covariance from the calibration,
//! `C_cal = J Σ_cal Jᵀ` — full, because every position is corrected with
//! the same parameters (the standard law of propagation of uncertainty,
//! JCGM 100:2008 (GUM) §5.2, in matrix form). The derivation of
//! `d(A⁻¹)/dA = −A⁻¹ (dA) A⁻¹` is the textbook one (e.g. Petersen &
//! Pedersen, *The Matrix Cookbook*, eq. 59). `tests/it/sweep_uncertainty.rs`
//! checks J against central differences of the corrected latitude.

use crate::calibrate::file::CalibrationFile;
use crate::calibrate::model::ParamKind;
use crate::error::{Error, Result};
use crate::latitude::estimate::{sensitivity, LatitudeOptions};
use crate::sensor::average::StepAverage;
use crate::sensor::errors::SensorErrors;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The covariance of a calibration's sensor parameters, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorCovariance {
    /// The parameters of the rows and columns.
    pub params: Vec<ParamKind>,
    /// The covariance (scaled like the calibration's σ).
    pub matrix: DMatrix<f64>,
}

/// Every sensor parameter kind the calibration model knows (the names a
/// covariance block may use).
pub fn sensor_kinds() -> Vec<ParamKind> {
    let mut v = Vec::new();
    for i in 0..3 {
        v.extend([
            ParamKind::GyroBias(i),
            ParamKind::GyroScale(i),
            ParamKind::AccelBias(i),
            ParamKind::AccelScale(i),
        ]);
        for j in 0..3 {
            if i != j {
                v.extend([ParamKind::AccelCross(i, j), ParamKind::GyroCross(i, j)]);
            }
            v.push(ParamKind::GyroGSens(i, j));
        }
    }
    v
}

impl SensorCovariance {
    /// The covariance block of a calibration file; `None` for a file
    /// without one (written before the block existed).
    ///
    /// # Errors
    /// A name that is not a sensor parameter (loading already refuses it)
    /// or a matrix that is not square.
    pub fn from_file(file: &CalibrationFile) -> Result<Option<SensorCovariance>> {
        let Some(c) = &file.covariance else {
            return Ok(None);
        };
        let kinds = sensor_kinds();
        let mut params = Vec::with_capacity(c.names.len());
        for n in &c.names {
            let k = kinds.iter().find(|k| k.name() == *n).ok_or_else(|| {
                Error::Computation(format!("covariance: '{n}' is not a sensor parameter"))
            })?;
            params.push(*k);
        }
        let n = params.len();
        if c.matrix.len() != n || c.matrix.iter().any(|r| r.len() != n) {
            return Err(Error::Computation(
                "covariance: the matrix is not square in its names".into(),
            ));
        }
        // Symmetrised: the file's rounding may leave last-digit asymmetry.
        let m = DMatrix::from_fn(n, n, |r, k| 0.5 * (c.matrix[r][k] + c.matrix[k][r]));
        Ok(Some(SensorCovariance { params, matrix: m }))
    }
}

/// The values of `params` in `errors`, SI.
pub fn parameter_values(errors: &SensorErrors, params: &[ParamKind]) -> DVector<f64> {
    DVector::from_iterator(
        params.len(),
        params.iter().map(|p| match *p {
            ParamKind::GyroBias(i) => errors.gyro.bias[i],
            ParamKind::GyroScale(i) => errors.gyro.m[(i, i)],
            ParamKind::AccelBias(i) => errors.accel.bias[i],
            ParamKind::AccelScale(i) => errors.accel.m[(i, i)],
            ParamKind::AccelCross(i, j) => errors.accel.m[(i, j)],
            ParamKind::GyroCross(i, j) => errors.gyro.m[(i, j)],
            ParamKind::GyroGSens(i, j) => errors.gyro_g_sensitivity[(i, j)],
            _ => 0.0,
        }),
    )
}

fn unit(i: usize, j: usize) -> Matrix3<f64> {
    let mut e = Matrix3::zeros();
    e[(i, j)] = 1.0;
    e
}

/// `∂φ/∂θ` (rad per SI unit of each parameter) of the latitude of step
/// `avg` corrected with `errors`, for the parameters `params` (zero for
/// parameters that are not sensor errors). Formula in the module docs.
///
/// # Errors
/// A singular `I + M`; the estimator's first-order model undefined at the
/// corrected outputs (a pole, a clamped asin).
pub fn latitude_jacobian(
    avg: &StepAverage,
    errors: &SensorErrors,
    params: &[ParamKind],
    opts: &LatitudeOptions,
) -> Result<DVector<f64>> {
    let singular = || Error::Computation("the calibration's scale matrix I + M is singular".into());
    let ia = (Matrix3::identity() + errors.accel.m)
        .try_inverse()
        .ok_or_else(singular)?;
    let ig = (Matrix3::identity() + errors.gyro.m)
        .try_inverse()
        .ok_or_else(singular)?;
    let (w, f) = errors
        .correct(&avg.omega_rad_s, &avg.f_m_s2)
        .ok_or_else(singular)?;
    let s = sensitivity(&w, &f, opts)?;
    let g = errors.gyro_g_sensitivity;
    // An accelerometer parameter moves f by df, and ω through −(I+M_g)⁻¹ G df.
    let accel = |df: Vector3<f64>| (-ig * g * df, df);
    let row = params.iter().map(|p| {
        let (dw, df) = match *p {
            ParamKind::AccelBias(k) => accel(-ia * Vector3::ith(k, 1.0)),
            ParamKind::AccelScale(i) => accel(-ia * unit(i, i) * f),
            ParamKind::AccelCross(i, j) => accel(-ia * unit(i, j) * f),
            ParamKind::GyroBias(k) => (-ig * Vector3::ith(k, 1.0), Vector3::zeros()),
            ParamKind::GyroScale(i) => (-ig * unit(i, i) * w, Vector3::zeros()),
            ParamKind::GyroCross(i, j) => (-ig * unit(i, j) * w, Vector3::zeros()),
            ParamKind::GyroGSens(i, j) => (-ig * unit(i, j) * f, Vector3::zeros()),
            _ => (Vector3::zeros(), Vector3::zeros()),
        };
        s.error_rad(&dw, &df)
    });
    Ok(DVector::from_iterator(params.len(), row))
}
