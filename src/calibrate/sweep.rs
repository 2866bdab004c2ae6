//! Latitude error versus table heading over a heading sweep, before and
//! after calibration — the source paper's Fig. 3 (`docs/method.md` §3).
//!
//! Per static position: the latitude from the step's mean outputs
//! ([`crate::latitude::estimate::estimate`], paper eq. 1.4 or the normalized form),
//! its error against the site latitude, and the noise-limited σ from the
//! step's own standard errors through the first-order model (eq. 4.3,
//! [`crate::latitude::estimate::sensitivity`]). With sensor errors from a calibration
//! the outputs are corrected first ([`SensorErrors::correct`]).
//!
//! The error curve is fitted with its first harmonic
//! `δφ(ψ) = m + a cos ψ + b sin ψ = m + A cos(ψ − ψ_A)` (weighted least
//! squares). Through the error model (method (`docs/method.md`), "Latitude error per
//! position"): `A ≈ |b_a,horizontal|/γ` — the horizontal accelerometer bias
//! turning with the table — and the mean `m` comes from the vertical gyro
//! and accelerometer: nominal estimator
//! `m = [b_gU/Ω + sin φ (b_aU/γ + s_gU + s_aU + Δγ/γ)]/cos φ`, normalized
//! `m ≈ cos φ (b_gU/Ω + Δs_g sin φ)`.
//!
//! Units: headings in degrees clockwise from the table zero, errors in
//! arc-minutes in reports; SI inside.

use crate::calibrate::correct::corrected;
use crate::calibrate::model::ParamKind;
use crate::calibrate::uncertainty::{
    latitude_jacobian, parameter_values, sensor_kinds, SensorCovariance,
};
use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::earth::{Site, EARTH_RATE_RAD_S};
use crate::geo::units::RAD_PER_ARCMIN;
use crate::latitude::estimate::{estimate, sensitivity, Estimator, Gravity, LatitudeOptions};
use crate::sensor::average::StepAverage;
use crate::sensor::drift::BiasDrift;
use crate::sensor::errors::SensorErrors;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Where the "after" curve's calibration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AfterKind {
    /// No calibration applied.
    None,
    /// Calibration fitted on another session (the honest evaluation).
    OutOfSample,
    /// Calibration fitted on this same session (optimistic).
    InSample,
    /// Leave-one-position-out on this session: each position corrected by a
    /// calibration fitted on the other positions.
    Holdout,
}

/// One sweep position.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPosition {
    /// Step label.
    pub label: String,
    /// Table heading, degrees.
    pub heading_deg: f64,
    /// Latitude from the raw outputs, degrees.
    pub latitude_deg: f64,
    /// Latitude − site latitude, arc-minutes.
    pub error_arcmin: f64,
    /// Noise-limited 1σ of the point, arc-minutes (`None` without SEMs).
    pub sigma_arcmin: Option<f64>,
    /// Latitude after calibration, degrees.
    pub latitude_after_deg: Option<f64>,
    /// Error after calibration, arc-minutes.
    pub error_after_arcmin: Option<f64>,
    /// 1σ of the error after calibration, arc-minutes: the noise part and,
    /// when the calibration carries its covariance, the calibration part in
    /// quadrature (`None` without an after curve or without SEMs).
    pub sigma_after_arcmin: Option<f64>,
    /// Noise part of `sigma_after_arcmin` (the corrected step's SEMs through
    /// eq. 4.3), arc-minutes.
    pub sigma_after_noise_arcmin: Option<f64>,
    /// Calibration part of `sigma_after_arcmin` (`√(J Σ_cal Jᵀ)ᵢᵢ`),
    /// arc-minutes; `None` when the calibration has no covariance.
    pub sigma_after_calibration_arcmin: Option<f64>,
    /// Bias-drift part of `sigma_after_arcmin` (`√(J_b D J_bᵀ)ᵢᵢ`, the
    /// biases' change since the calibration session,
    /// [`crate::sensor::drift`]), arc-minutes; absent when no noise model
    /// was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_after_drift_arcmin: Option<f64>,
}

/// The two parts of a harmonic's σ (each alone; the harmonic's σ are their
/// quadrature sum through the full position-to-position covariance).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarmonicSigmaParts {
    /// Noise part of the mean's σ, arc-minutes.
    pub mean_noise_arcmin: f64,
    /// Calibration part of the mean's σ, arc-minutes.
    pub mean_calibration_arcmin: f64,
    /// Noise part of the amplitude's σ, arc-minutes.
    pub amplitude_noise_arcmin: f64,
    /// Calibration part of the amplitude's σ, arc-minutes.
    pub amplitude_calibration_arcmin: f64,
    /// Noise part of the phase's σ, degrees (at most 180°).
    pub phase_noise_deg: f64,
    /// Calibration part of the phase's σ, degrees (at most 180°).
    pub phase_calibration_deg: f64,
    /// Bias-drift part of the mean's σ, arc-minutes (absent without a
    /// noise model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_drift_arcmin: Option<f64>,
    /// Bias-drift part of the amplitude's σ, arc-minutes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude_drift_arcmin: Option<f64>,
    /// Bias-drift part of the phase's σ, degrees (at most 180°).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_drift_deg: Option<f64>,
}

/// First-harmonic fit of an error curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Harmonic {
    /// Mean m, arc-minutes.
    pub mean_arcmin: f64,
    /// 1σ of the mean (total: noise and, after a calibration with a
    /// covariance, the calibration part).
    pub mean_sigma_arcmin: f64,
    /// Amplitude A, arc-minutes.
    pub amplitude_arcmin: f64,
    /// 1σ of A (total).
    pub amplitude_sigma_arcmin: f64,
    /// Phase ψ_A (heading of the maximum), degrees in [0, 360).
    pub phase_deg: f64,
    /// 1σ of the phase, degrees (at most 180°: an amplitude within its σ of 0 has no phase).
    pub phase_sigma_deg: f64,
    /// RMS of the residuals about the harmonic, arc-minutes.
    pub residual_rms_arcmin: f64,
    /// Number of points.
    pub n: usize,
    /// The σ split into noise and calibration parts (`None` when there is
    /// no calibration part: before calibration, or a calibration without
    /// covariance).
    pub sigma_parts: Option<HarmonicSigmaParts>,
    /// What the harmonic implies through the error model.
    pub implied: Implied,
}

/// How [`Implied`] was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImpliedBasis {
    /// Only biases: `|b_a,h| = A γ`, vertical gyro bias from the mean
    /// alone. Scale and cross-axis terms also add to the harmonic, so this
    /// is an approximation.
    BiasOnlyApproximation,
    /// The full first-order model at the positions' attitudes with the
    /// calibration's scale, cross-axis (and g-sensitivity) terms: their
    /// predicted contribution is removed from the harmonic before it is
    /// read as biases.
    FirstOrderModel,
}

/// Sensor errors implied by a harmonic (first order).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Implied {
    /// Which model the figures below come from.
    pub basis: ImpliedBasis,
    /// Horizontal accelerometer bias |b_a,h|, mg: `A γ` (bias-only), or
    /// the bias that explains the harmonic once the calibration's other
    /// terms are removed (first-order model).
    pub horizontal_accel_bias_mg: f64,
    /// 1σ of `horizontal_accel_bias_mg`, mg (the harmonic's σ, plus the
    /// calibration's σ of the removed terms when it has a covariance).
    pub horizontal_accel_bias_sigma_mg: f64,
    /// `A γ`, mg: the bias-only figure, always given for comparison.
    pub bias_only_horizontal_accel_bias_mg: f64,
    /// The vertical-gyro bias that would give the mean, deg/h: bias-only,
    /// nominal `m Ω cos φ`, normalized `m Ω / cos φ`; first-order model,
    /// the vertical gyro bias once the calibration's other terms are
    /// removed from the mean.
    pub vertical_gyro_bias_equivalent_deg_h: f64,
    /// Amplitude of the before-curve harmonic the calibration's parameters
    /// predict through the first-order model, arc-minutes (`None` for the
    /// bias-only basis).
    pub calibration_predicted_amplitude_arcmin: Option<f64>,
}

/// How the after curve's σ were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AfterSigma {
    /// No after curve.
    None,
    /// Noise and the calibration's covariance (first-order propagation
    /// with the correlation between positions).
    NoiseAndCalibration,
    /// Noise only: the calibration file carries no covariance (written
    /// before it was added).
    NoiseOnlyNoCovariance,
    /// Noise only: leave-one-out calibrations are not propagated.
    NoiseOnlyHoldout,
    /// Noise only: the first-order latitude model is undefined at some
    /// position (a pole or a clamped asin), so nothing is propagated.
    NoiseOnlyModelUndefined,
}

/// The sweep report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// Site latitude (reference), degrees.
    pub site_latitude_deg: f64,
    /// Estimator.
    pub estimator: Estimator,
    /// Gravity in the nominal estimator, m/s².
    pub gravity_m_s2: f64,
    /// The positions in procedure order.
    pub positions: Vec<SweepPosition>,
    /// First harmonic of the errors before calibration.
    pub harmonic_before: Option<Harmonic>,
    /// First harmonic after.
    pub harmonic_after: Option<Harmonic>,
    /// RMS error before, arc-minutes.
    pub rms_before_arcmin: f64,
    /// RMS error after, arc-minutes.
    pub rms_after_arcmin: Option<f64>,
    /// RMS of the points' noise-limited σ, arc-minutes.
    pub noise_sigma_rms_arcmin: Option<f64>,
    /// RMS of the points' calibration σ after calibration, arc-minutes
    /// (`None` without a calibration covariance).
    pub calibration_sigma_rms_arcmin: Option<f64>,
    /// Where the calibration of the "after" curve came from.
    pub after: AfterKind,
    /// What the after curve's σ include.
    pub after_sigma: AfterSigma,
    /// The biases' drift since the calibration session that the after
    /// curve's σ include (absent: no noise model given, nothing included).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_drift: Option<BiasDrift>,
    /// RMS of the points' drift σ after calibration, arc-minutes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_sigma_rms_arcmin: Option<f64>,
}

/// Latitude options of the sweep: the chosen estimator, the site's gravity.
pub fn latitude_options(site: &Site, estimator: Estimator) -> LatitudeOptions {
    LatitudeOptions {
        estimator,
        gravity: Gravity::Fixed(site.gravity_m_s2),
        earth_rate_rad_s: EARTH_RATE_RAD_S,
    }
}

/// Latitude (rad) and noise-limited σ (rad) of one step.
pub fn position_latitude(avg: &StepAverage, opts: &LatitudeOptions) -> Result<(f64, Option<f64>)> {
    let e = estimate(&avg.omega_rad_s, &avg.f_m_s2, opts)?;
    let sigma = match (avg.omega_sem_rad_s, avg.f_sem_m_s2) {
        (Some(sw), Some(sf)) => sensitivity(&avg.omega_rad_s, &avg.f_m_s2, opts)
            .ok()
            .map(|s| s.sigma_rad(&sw, &sf)),
        _ => None,
    };
    Ok((e.latitude_rad, sigma))
}

/// A weighted first-harmonic fit: the estimate `x = (m, a, b)`, its
/// linear map `x = P y` (3 × n) and the noise covariance of `x`.
struct HarmonicFit {
    x: DVector<f64>,
    p: DMatrix<f64>,
    cov_noise: DMatrix<f64>,
    rms_rad: f64,
}

fn fit_harmonic(
    headings_rad: &[f64],
    errors_rad: &[f64],
    sigmas_rad: Option<&[f64]>,
) -> Option<HarmonicFit> {
    let n = headings_rad.len();
    if n < 4 {
        return None;
    }
    let w: Vec<f64> = (0..n)
        .map(|i| sigmas_rad.map_or(1.0, |s| if s[i] > 0.0 { 1.0 / s[i] } else { 1.0 }))
        .collect();
    let a = DMatrix::from_fn(n, 3, |r, c| {
        let h = headings_rad[r];
        w[r] * [1.0, h.cos(), h.sin()][c]
    });
    let y = DVector::from_fn(n, |r, _| w[r] * errors_rad[r]);
    let nt = a.transpose() * &a;
    let inv = nt.clone().cholesky()?.inverse();
    let x = &inv * (a.transpose() * &y);
    let resid = &y - &a * &x;
    let dof = n as f64 - 3.0;
    let chi2 = resid.norm_squared();
    // σ from the points' σ, scaled by the scatter when it exceeds them
    // (unit weights: scaled by the scatter).
    let s2 = if sigmas_rad.is_some() {
        (chi2 / dof).max(1.0)
    } else {
        chi2 / dof
    };
    // x = inv Aᵀ W y: P = inv · Aᵀ · diag(w).
    let mut p = &inv * a.transpose();
    for (c, wc) in w.iter().enumerate() {
        p.column_mut(c).scale_mut(*wc);
    }
    let raw_resid: Vec<f64> = (0..n)
        .map(|r| {
            let h = headings_rad[r];
            errors_rad[r] - (x[0] + x[1] * h.cos() + x[2] * h.sin())
        })
        .collect();
    let rms_rad = (raw_resid.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    Some(HarmonicFit {
        x,
        p,
        cov_noise: inv * s2,
        rms_rad,
    })
}

/// σ of the mean, amplitude and phase (rad) from a covariance of
/// `(m, a, b)`; a negative or non-finite variance gives 0.
fn harmonic_sigmas(cov: &DMatrix<f64>, x: &DVector<f64>) -> (f64, f64, f64) {
    let sq = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v.sqrt()
        } else {
            0.0
        }
    };
    let (ca, sb) = (x[1], x[2]);
    let amp = ca.hypot(sb);
    let (sa, sp) = if amp > 0.0 {
        let g = DVector::from_vec(vec![0.0, ca / amp, sb / amp]);
        let gp = DVector::from_vec(vec![0.0, -sb / (amp * amp), ca / (amp * amp)]);
        (
            sq((g.transpose() * cov * &g)[0]),
            sq((gp.transpose() * cov * &gp)[0]),
        )
    } else {
        (sq(cov[(1, 1)]), std::f64::consts::PI)
    };
    (sq(cov[(0, 0)]), sa, sp.min(std::f64::consts::PI))
}

fn mg(accel_m_s2: f64) -> f64 {
    accel_m_s2 / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-3)
}

/// Bias-only reading of a harmonic.
fn implied_bias_only(fit: &HarmonicFit, site: &Site, estimator: Estimator) -> Implied {
    let (m, amp) = (fit.x[0], fit.x[1].hypot(fit.x[2]));
    let (_, sa, _) = harmonic_sigmas(&fit.cov_noise, &fit.x);
    let lat = site.latitude_rad;
    let gyro_equiv = match estimator {
        Estimator::Nominal => m * EARTH_RATE_RAD_S * lat.cos(),
        Estimator::Normalized => m * EARTH_RATE_RAD_S / lat.cos(),
    };
    Implied {
        basis: ImpliedBasis::BiasOnlyApproximation,
        horizontal_accel_bias_mg: mg(amp * site.gravity_m_s2),
        horizontal_accel_bias_sigma_mg: mg(sa * site.gravity_m_s2),
        bias_only_horizontal_accel_bias_mg: mg(amp * site.gravity_m_s2),
        vertical_gyro_bias_equivalent_deg_h: gyro_equiv / crate::geo::units::RAD_S_PER_DEG_H,
        calibration_predicted_amplitude_arcmin: None,
    }
}

/// The calibration's first-order model at the sweep's positions: the
/// parameters, their values, `J = ∂φᵢ/∂θ` (positions × parameters) and,
/// when known, their covariance.
struct CalibrationLinearization<'a> {
    params: Vec<ParamKind>,
    theta: DVector<f64>,
    j: DMatrix<f64>,
    cov: Option<&'a SensorCovariance>,
}

/// Full first-order reading of the before-curve harmonic with the
/// calibration's parameters: the before error is `−J θ_true` to first
/// order, so the harmonic is `C θ` with `C = −P J`. The terms other than
/// the accelerometer biases (scale, cross-axis, g-sensitivity, gyro
/// biases) are removed with the calibration's values; the horizontal
/// accelerometer bias is the least-squares (minimum-norm) solution of the
/// remaining `(a, b)` on the accelerometer-bias columns, and the vertical
/// gyro bias the remaining mean over its column. `None` when the columns
/// do not determine them (then the bias-only reading is used).
fn implied_first_order(
    fit: &HarmonicFit,
    lin: &CalibrationLinearization<'_>,
    site: &Site,
    estimator: Estimator,
) -> Option<Implied> {
    let bias_only = implied_bias_only(fit, site, estimator);
    let c = -(&fit.p * &lin.j);
    let np = lin.params.len();
    let accel_bias: Vec<usize> = (0..np)
        .filter(|&k| matches!(lin.params[k], ParamKind::AccelBias(_)))
        .collect();
    let others: Vec<usize> = (0..np).filter(|k| !accel_bias.contains(k)).collect();
    if accel_bias.is_empty() {
        return None;
    }
    let predicted = &c * &lin.theta;
    let q: DVector<f64> = others.iter().fold(DVector::zeros(3), |acc, &k| {
        acc + c.column(k) * lin.theta[k]
    });
    let r = DVector::from_vec(vec![fit.x[1] - q[1], fit.x[2] - q[2]]);
    let cb = DMatrix::from_fn(2, accel_bias.len(), |row, k| c[(row + 1, accel_bias[k])]);
    let svd = cb.clone().svd(true, true);
    let smax = svd.singular_values.max();
    if !(smax.is_finite() && smax > 0.0) {
        return None;
    }
    let pinv = svd.pseudo_inverse(1e-6 * smax).ok()?;
    let b = &pinv * &r;
    let b_norm = b.norm();
    // Covariance of r: the harmonic's (noise) plus the removed terms'
    // calibration covariance.
    let mut cov_r = DMatrix::from_fn(2, 2, |i, k| fit.cov_noise[(i + 1, k + 1)]);
    if let Some(s) = lin.cov {
        let co = DMatrix::from_fn(2, others.len(), |row, k| c[(row + 1, others[k])]);
        let so = DMatrix::from_fn(others.len(), others.len(), |i, k| {
            s.matrix[(others[i], others[k])]
        });
        cov_r += &co * so * co.transpose();
    }
    let cov_b = &pinv * cov_r * pinv.transpose();
    let sigma_b = if b_norm > 0.0 {
        let u = &b / b_norm;
        (u.transpose() * &cov_b * &u)[0].max(0.0).sqrt()
    } else {
        cov_b.trace().max(0.0).sqrt()
    };
    // Vertical gyro: the gyro bias with the largest effect on the mean.
    let gyro_equiv = (0..np)
        .filter(|&k| matches!(lin.params[k], ParamKind::GyroBias(_)))
        .max_by(|&a, &b| c[(0, a)].abs().total_cmp(&c[(0, b)].abs()))
        .filter(|&k| c[(0, k)].abs() > 0.0)
        .map(|k| {
            let rest: f64 = (0..np)
                .filter(|&j| j != k)
                .map(|j| c[(0, j)] * lin.theta[j])
                .sum();
            (fit.x[0] - rest) / c[(0, k)] / crate::geo::units::RAD_S_PER_DEG_H
        })
        .unwrap_or(bias_only.vertical_gyro_bias_equivalent_deg_h);
    let values = [
        b_norm,
        sigma_b,
        gyro_equiv,
        predicted[1].hypot(predicted[2]),
    ];
    if !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Implied {
        basis: ImpliedBasis::FirstOrderModel,
        horizontal_accel_bias_mg: mg(b_norm),
        horizontal_accel_bias_sigma_mg: mg(sigma_b),
        bias_only_horizontal_accel_bias_mg: bias_only.horizontal_accel_bias_mg,
        vertical_gyro_bias_equivalent_deg_h: gyro_equiv,
        calibration_predicted_amplitude_arcmin: Some(
            predicted[1].hypot(predicted[2]) / RAD_PER_ARCMIN,
        ),
    })
}

/// The harmonic from a fit, with optional calibration and bias-drift parts
/// of the covariance of `(m, a, b)` and the implied errors.
fn harmonic_of(
    fit: &HarmonicFit,
    cov_cal: Option<&DMatrix<f64>>,
    cov_drift: Option<&DMatrix<f64>>,
    implied: Implied,
) -> Harmonic {
    let x = &fit.x;
    let mut total = fit.cov_noise.clone();
    for c in [cov_cal, cov_drift].into_iter().flatten() {
        total += c;
    }
    let (sm, sa, sp) = harmonic_sigmas(&total, x);
    let sigma_parts = (cov_cal.is_some() || cov_drift.is_some()).then(|| {
        let (nm, na, np) = harmonic_sigmas(&fit.cov_noise, x);
        let (cm, ca, cp) = cov_cal.map_or((0.0, 0.0, 0.0), |c| harmonic_sigmas(c, x));
        let drift = cov_drift.map(|c| harmonic_sigmas(c, x));
        HarmonicSigmaParts {
            mean_noise_arcmin: nm / RAD_PER_ARCMIN,
            mean_calibration_arcmin: cm / RAD_PER_ARCMIN,
            amplitude_noise_arcmin: na / RAD_PER_ARCMIN,
            amplitude_calibration_arcmin: ca / RAD_PER_ARCMIN,
            phase_noise_deg: np.to_degrees(),
            phase_calibration_deg: cp.to_degrees(),
            mean_drift_arcmin: drift.map(|d| d.0 / RAD_PER_ARCMIN),
            amplitude_drift_arcmin: drift.map(|d| d.1 / RAD_PER_ARCMIN),
            phase_drift_deg: drift.map(|d| d.2.to_degrees()),
        }
    });
    Harmonic {
        mean_arcmin: x[0] / RAD_PER_ARCMIN,
        mean_sigma_arcmin: sm / RAD_PER_ARCMIN,
        amplitude_arcmin: x[1].hypot(x[2]) / RAD_PER_ARCMIN,
        amplitude_sigma_arcmin: sa / RAD_PER_ARCMIN,
        phase_deg: x[2].atan2(x[1]).to_degrees().rem_euclid(360.0),
        phase_sigma_deg: sp.to_degrees(),
        residual_rms_arcmin: fit.rms_rad / RAD_PER_ARCMIN,
        n: fit.p.ncols(),
        sigma_parts,
        implied,
    }
}

/// The biases' drift between a calibration session and this sweep from
/// the IMU's noise model ([`crate::sensor::drift`]): the sweep's static
/// time is the sum of its static positions' durations; a calibration file
/// records neither its session's static time nor its date, so the
/// calibration session is taken as long as this one and the time between
/// them as unknown ([`crate::sensor::drift::BiasDriftBasis::SessionsOnly`]).
///
/// # Errors
/// Those of [`static_positions`].
pub fn drift_since_calibration(
    noise: &crate::sensor::imu::NoiseModel,
    procedure: &Procedure,
    averages: &[StepAverage],
) -> Result<BiasDrift> {
    let static_s: f64 = static_positions(procedure, averages)?
        .iter()
        .map(|(_, a)| a.duration_s.max(0.0))
        .sum();
    Ok(BiasDrift::between(
        noise,
        &crate::sensor::drift::SessionPair {
            first_s: static_s,
            second_s: static_s,
            gap_s: None,
        },
    ))
}

/// `J_b D J_bᵀ` over the positions (rad²): the latitude's sensitivity to
/// the six biases at each corrected position times the drift's diagonal
/// covariance ([`sweep_with_drift`]); `None` where the first-order model
/// is undefined.
fn drift_covariance(
    pos: &[(&Step, &StepAverage)],
    errors: &SensorErrors,
    drift: &BiasDrift,
    opts: &LatitudeOptions,
) -> Option<DMatrix<f64>> {
    let kinds: Vec<ParamKind> = (0..3)
        .map(ParamKind::GyroBias)
        .chain((0..3).map(ParamKind::AccelBias))
        .collect();
    let var = |k: &ParamKind| match k {
        ParamKind::GyroBias(_) => drift.gyro_bias_sigma_rad_s.powi(2),
        _ => drift.accel_bias_sigma_m_s2.powi(2),
    };
    let mut j = DMatrix::zeros(pos.len(), kinds.len());
    for (i, (_, avg)) in pos.iter().enumerate() {
        let row = latitude_jacobian(avg, errors, &kinds, opts).ok()?;
        if !row.iter().all(|v| v.is_finite()) {
            return None;
        }
        j.row_mut(i).copy_from(&row.transpose());
    }
    let d = DMatrix::from_diagonal(&DVector::from_iterator(kinds.len(), kinds.iter().map(var)));
    Some(&j * d * j.transpose())
}

/// How the "after" curve is produced.
pub enum After<'a> {
    /// No calibration.
    None,
    /// Fixed sensor errors (from a calibration file), the covariance of
    /// its sensor parameters when the file carries one, and its provenance.
    Errors(&'a SensorErrors, Option<&'a SensorCovariance>, AfterKind),
    /// Per-position sensor errors (leave-one-out), one per static step in
    /// procedure order.
    PerPosition(Vec<SensorErrors>),
}

/// The procedure a heading sweep is computed on: `procedure` restricted
/// to the static steps named in `positions` (all its steps when `None`),
/// which must turn about one body axis (one face up, or that face and its
/// flip) at three or more table headings.
///
/// # Errors
/// A name in `positions` that is not a static step; static steps with
/// different up axes (a tumble is not a heading sweep: the message lists
/// the axes and how to pick one face); fewer than three headings.
pub fn heading_sweep_steps(
    procedure: &Procedure,
    positions: Option<&[String]>,
) -> Result<Procedure> {
    let steps: Vec<Step> = match positions {
        Some(names) => {
            let mut v = Vec::new();
            for n in names {
                let Some(s) = procedure
                    .steps
                    .iter()
                    .find(|s| s.is_static() && s.label() == n.trim())
                else {
                    return Err(Error::input(
                        Location::argument("positions"),
                        format!(
                            "'{}' is not a static position of procedure '{}'",
                            n.trim(),
                            procedure.name
                        ),
                    ));
                };
                v.push(s.clone());
            }
            v
        }
        None => procedure
            .steps
            .iter()
            .filter(|s| s.is_static())
            .cloned()
            .collect(),
    };
    let mut axes: Vec<String> = Vec::new();
    for s in &steps {
        let a = s.face().axis.name().to_string();
        if !axes.contains(&a) {
            axes.push(a);
        }
    }
    if axes.len() > 1 {
        let example: Vec<&str> = steps
            .iter()
            .filter(|s| s.face() == steps[0].face())
            .map(|s| s.label())
            .collect();
        return Err(Error::input(
            Location::argument("positions"),
            format!(
                "procedure '{}' is not a heading sweep: its static positions have the up axes {} — a sweep turns the table about one face up; name that face's positions, e.g. --positions \"{}\"",
                procedure.name,
                axes.join(", "),
                example.join(",")
            ),
        ));
    }
    let mut headings: Vec<f64> = Vec::new();
    for s in &steps {
        let h = s.table_rad().rem_euclid(std::f64::consts::TAU);
        if !headings.iter().any(|x| (x - h).abs() < 1e-9) {
            headings.push(h);
        }
    }
    if headings.len() < 3 {
        return Err(Error::input(
            Location::argument("positions"),
            format!(
                "{} table heading(s): a heading sweep needs at least three (the first harmonic has three unknowns)",
                headings.len()
            ),
        ));
    }
    Ok(Procedure {
        name: procedure.name.clone(),
        description: procedure.description.clone(),
        steps,
        free: None,
    })
}

/// The static steps of a procedure with their averages, in procedure order.
pub fn static_positions<'a>(
    procedure: &'a Procedure,
    averages: &'a [StepAverage],
) -> Result<Vec<(&'a Step, &'a StepAverage)>> {
    let mut out = Vec::new();
    for s in procedure.steps.iter().filter(|s| s.is_static()) {
        let a = averages
            .iter()
            .find(|a| a.label == s.label())
            .ok_or_else(|| {
                Error::input(
                    Location::field(s.label().to_string()),
                    format!(
                        "procedure '{}' step '{}' has no data in the dataset",
                        procedure.name,
                        s.label()
                    ),
                )
            })?;
        out.push((s, a));
    }
    Ok(out)
}

/// Compute the sweep report.
///
/// With fixed sensor errors (a calibration file) the after curve's σ are
/// the noise part (the corrected steps' SEMs) and, when the calibration
/// carries its covariance Σ, the calibration part: the positions'
/// latitude covariance `J Σ Jᵀ` ([`crate::calibrate::uncertainty`]), full
/// because all positions share the calibration's errors. The after
/// harmonic keeps its noise-weighted estimate; its covariance is
/// `σ²-scaled (AᵀWA)⁻¹ + P J Σ Jᵀ Pᵀ` with `P` the fit's linear map. The
/// before harmonic's implied errors use the full first-order model with
/// the calibration's parameters when a calibration is given, else the
/// bias-only approximation.
///
/// # Errors
/// A static step without averages; fewer than two static positions;
/// non-finite or zero outputs.
pub fn sweep(
    procedure: &Procedure,
    site: &Site,
    averages: &[StepAverage],
    estimator: Estimator,
    after: After<'_>,
) -> Result<SweepReport> {
    sweep_with_drift(procedure, site, averages, estimator, after, None)
}

/// [`sweep`] whose after curve's σ also include the biases' drift between
/// the calibration session and this one ([`BiasDrift`], from the IMU's
/// noise model): a common change of the gyro and accelerometer biases,
/// per axis independent, `D = diag(σ_b,g², σ_b,a²)`, propagated like the
/// calibration's covariance, `J_b D J_bᵀ` with `J_b` the latitude's
/// first-order sensitivity to the six biases at each position (the same
/// change at every position: exact for the sweep mean, which is what a
/// session's bias drift moves; the drift within the session is left to
/// the steps' SEMs). Only for a calibration from a file
/// ([`After::Errors`]); ignored otherwise.
///
/// # Errors
/// Those of [`sweep`].
pub fn sweep_with_drift(
    procedure: &Procedure,
    site: &Site,
    averages: &[StepAverage],
    estimator: Estimator,
    after: After<'_>,
    drift: Option<&BiasDrift>,
) -> Result<SweepReport> {
    let opts = latitude_options(site, estimator);
    let pos = static_positions(procedure, averages)?;
    if pos.len() < 2 {
        return Err(Error::input(
            Location::field("steps"),
            format!(
                "a sweep needs at least two static positions; the dataset has {}",
                pos.len()
            ),
        ));
    }
    let (kind, after_sigma) = after_provenance(&after, pos.len())?;
    let lin = linearization(&after, &pos, &opts);
    let after_sigma = match (after_sigma, &lin) {
        (AfterSigma::NoiseAndCalibration, None) => AfterSigma::NoiseOnlyModelUndefined,
        (a, _) => a,
    };
    // Positions' latitude covariance from the calibration, rad².
    let cov_cal_pos = lin
        .as_ref()
        .and_then(|l| l.cov.map(|c| &l.j * &c.matrix * l.j.transpose()));
    // Positions' latitude covariance from the biases' drift, rad².
    let drift = match &after {
        After::Errors(..) => drift.filter(|d| !d.is_zero()),
        _ => None,
    };
    let cov_drift_pos = match (&after, drift) {
        (After::Errors(e, _, _), Some(d)) => drift_covariance(&pos, e, d, &opts),
        _ => None,
    };
    let mut curves = Curves::new();
    let cx = PositionContext {
        site,
        opts: &opts,
        after: &after,
        cov_cal_pos: cov_cal_pos.as_ref(),
        cov_drift_pos: cov_drift_pos.as_ref(),
    };
    for (k, (step, avg)) in pos.iter().enumerate() {
        curves.push(&cx, k, step, avg)?;
    }
    let Curves {
        positions,
        h,
        e_b,
        s_b,
        e_a,
        s_a,
        all_sigma,
    } = curves;
    let rms =
        |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() / RAD_PER_ARCMIN;
    let sig_b = all_sigma.then_some(s_b.as_slice());
    let harmonic_before = fit_harmonic(&h, &e_b, sig_b).map(|fit| {
        let implied = lin
            .as_ref()
            .and_then(|l| implied_first_order(&fit, l, site, estimator))
            .unwrap_or_else(|| implied_bias_only(&fit, site, estimator));
        harmonic_of(&fit, None, None, implied)
    });
    let harmonic_after = if e_a.is_empty() {
        None
    } else {
        fit_harmonic(&h, &e_a, all_sigma.then_some(s_a.as_slice())).map(|fit| {
            let cov_cal = cov_cal_pos.as_ref().map(|c| &fit.p * c * fit.p.transpose());
            let cov_drift = cov_drift_pos
                .as_ref()
                .map(|c| &fit.p * c * fit.p.transpose());
            let implied = implied_bias_only(&fit, site, estimator);
            harmonic_of(&fit, cov_cal.as_ref(), cov_drift.as_ref(), implied)
        })
    };
    let diag_rms = |c: &DMatrix<f64>| {
        let n = c.nrows().max(1) as f64;
        (c.diagonal().iter().map(|v| v.max(0.0)).sum::<f64>() / n).sqrt() / RAD_PER_ARCMIN
    };
    let calibration_sigma_rms_arcmin = cov_cal_pos.as_ref().map(diag_rms);
    let drift_sigma_rms_arcmin = cov_drift_pos.as_ref().map(diag_rms);
    Ok(SweepReport {
        site_latitude_deg: site.latitude_rad.to_degrees(),
        estimator,
        gravity_m_s2: site.gravity_m_s2,
        harmonic_before,
        harmonic_after,
        rms_before_arcmin: rms(&e_b),
        rms_after_arcmin: (!e_a.is_empty()).then(|| rms(&e_a)),
        noise_sigma_rms_arcmin: all_sigma.then(|| rms(&s_b)),
        calibration_sigma_rms_arcmin: calibration_sigma_rms_arcmin.filter(|v| v.is_finite()),
        positions,
        after: kind,
        after_sigma,
        bias_drift: drift.copied(),
        drift_sigma_rms_arcmin: drift_sigma_rms_arcmin.filter(|v| v.is_finite()),
    })
}

/// Where the after curve's corrections come from and which σ it carries.
///
/// # Errors
/// Per-position corrections whose count is not one per position.
fn after_provenance(after: &After<'_>, positions: usize) -> Result<(AfterKind, AfterSigma)> {
    Ok(match after {
        After::None => (AfterKind::None, AfterSigma::None),
        After::Errors(_, Some(_), k) => (*k, AfterSigma::NoiseAndCalibration),
        After::Errors(_, None, k) => (*k, AfterSigma::NoiseOnlyNoCovariance),
        After::PerPosition(v) => {
            if v.len() != positions {
                return Err(Error::Computation(
                    "holdout: one calibration per position expected".into(),
                ));
            }
            (AfterKind::Holdout, AfterSigma::NoiseOnlyHoldout)
        }
    })
}

/// The calibration's first-order model at these positions (fixed
/// errors); `None` where the model is undefined at some position (a
/// pole, a clamped asin: implausible outputs, which only warn), or
/// without a calibration file.
fn linearization<'a>(
    after: &After<'a>,
    pos: &[(&Step, &StepAverage)],
    opts: &LatitudeOptions,
) -> Option<CalibrationLinearization<'a>> {
    let After::Errors(e, cov, _) = after else {
        return None;
    };
    let params = cov.map_or_else(sensor_kinds, |c| c.params.clone());
    let mut j = DMatrix::zeros(pos.len(), params.len());
    let mut ok = true;
    for (i, (_, avg)) in pos.iter().enumerate() {
        match latitude_jacobian(avg, e, &params, opts) {
            Ok(row) if row.iter().all(|v| v.is_finite()) => {
                j.row_mut(i).copy_from(&row.transpose())
            }
            _ => ok = false,
        }
    }
    ok.then(|| CalibrationLinearization {
        theta: parameter_values(e, &params),
        params,
        j,
        cov: *cov,
    })
}

/// What every position of a sweep shares.
struct PositionContext<'a> {
    site: &'a Site,
    opts: &'a LatitudeOptions,
    after: &'a After<'a>,
    /// Positions' latitude covariance from the calibration, rad².
    cov_cal_pos: Option<&'a DMatrix<f64>>,
    /// Positions' latitude covariance from the biases' drift, rad².
    cov_drift_pos: Option<&'a DMatrix<f64>>,
}

/// The before and after curves, position by position.
#[derive(Default)]
struct Curves {
    positions: Vec<SweepPosition>,
    /// Headings, rad.
    h: Vec<f64>,
    /// Latitude errors and their σ (noise), rad, before the correction.
    e_b: Vec<f64>,
    s_b: Vec<f64>,
    /// The same after it.
    e_a: Vec<f64>,
    s_a: Vec<f64>,
    /// Whether every position has a noise σ.
    all_sigma: bool,
}

impl Curves {
    fn new() -> Curves {
        Curves {
            all_sigma: true,
            ..Curves::default()
        }
    }

    /// Position `k`: its latitude and error before and (with a correction)
    /// after, with the after σ's noise, calibration and drift parts.
    fn push(
        &mut self,
        cx: &PositionContext<'_>,
        k: usize,
        step: &Step,
        avg: &StepAverage,
    ) -> Result<()> {
        let (site, opts) = (cx.site, cx.opts);
        let (lat, sig) = position_latitude(avg, opts)?;
        let heading = step.table_rad();
        let err = lat - site.latitude_rad;
        let errs = match cx.after {
            After::None => None,
            After::Errors(e, _, _) => Some(**e),
            After::PerPosition(v) => Some(v[k]),
        };
        let (lat_a, err_a, sig_a) = match errs {
            Some(e) => {
                let c = corrected(avg, &e)?;
                let (la, sa) = position_latitude(&c, opts)?;
                self.e_a.push(la - site.latitude_rad);
                self.s_a.push(sa.unwrap_or(0.0));
                (Some(la), Some(la - site.latitude_rad), sa)
            }
            None => (None, None, None),
        };
        let sig_cal = cx
            .cov_cal_pos
            .map(|c| c[(k, k)])
            .filter(|v| v.is_finite())
            .map(|v| v.max(0.0).sqrt());
        let sig_drift = cx
            .cov_drift_pos
            .map(|c| c[(k, k)])
            .filter(|v| v.is_finite())
            .map(|v| v.max(0.0).sqrt());
        self.all_sigma &= sig.is_some();
        self.h.push(heading);
        self.e_b.push(err);
        self.s_b.push(sig.unwrap_or(0.0));
        self.positions.push(SweepPosition {
            label: step.label().to_string(),
            heading_deg: heading.to_degrees(),
            latitude_deg: lat.to_degrees(),
            error_arcmin: err / RAD_PER_ARCMIN,
            sigma_arcmin: sig.map(|s| s / RAD_PER_ARCMIN),
            latitude_after_deg: lat_a.map(f64::to_degrees),
            error_after_arcmin: err_a.map(|e| e / RAD_PER_ARCMIN),
            sigma_after_arcmin: sig_a.map(|n| {
                n.hypot(sig_cal.unwrap_or(0.0))
                    .hypot(sig_drift.unwrap_or(0.0))
                    / RAD_PER_ARCMIN
            }),
            sigma_after_noise_arcmin: sig_a.map(|n| n / RAD_PER_ARCMIN),
            sigma_after_calibration_arcmin: sig_a.and(sig_cal).map(|c| c / RAD_PER_ARCMIN),
            sigma_after_drift_arcmin: sig_a.and(sig_drift).map(|c| c / RAD_PER_ARCMIN),
        });
        Ok(())
    }
}

/// Leave-one-position-out calibrations: for each static position, the
/// sensor errors fitted on all the other steps of the session.
///
/// # Errors
/// As [`crate::calibrate::calibrate`] for any of the reduced sessions.
pub fn holdout_errors(
    procedure: &Procedure,
    site: &Site,
    averages: &[StepAverage],
    opts: &crate::calibrate::CalibrationOptions,
) -> Result<Vec<SensorErrors>> {
    let mut out = Vec::new();
    for s in procedure.steps.iter().filter(|s| s.is_static()) {
        let reduced = Procedure {
            name: format!("{} without '{}'", procedure.name, s.label()),
            description: procedure.description.clone(),
            steps: procedure
                .steps
                .iter()
                .filter(|t| t.label() != s.label())
                .cloned()
                .collect(),
            free: None,
        };
        let avgs: Vec<StepAverage> = averages
            .iter()
            .filter(|a| a.label != s.label())
            .cloned()
            .collect();
        let cal = crate::calibrate::calibrate(&reduced, *site, &avgs, opts)?;
        out.push(cal.sensor_errors());
    }
    Ok(out)
}
