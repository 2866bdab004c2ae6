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
use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::earth::{Site, EARTH_RATE_RAD_S};
use crate::geo::units::RAD_PER_ARCMIN;
use crate::latitude::estimate::{estimate, sensitivity, Estimator, Gravity, LatitudeOptions};
use crate::sensor::average::StepAverage;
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
}

/// First-harmonic fit of an error curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Harmonic {
    /// Mean m, arc-minutes.
    pub mean_arcmin: f64,
    /// 1σ of the mean.
    pub mean_sigma_arcmin: f64,
    /// Amplitude A, arc-minutes.
    pub amplitude_arcmin: f64,
    /// 1σ of A.
    pub amplitude_sigma_arcmin: f64,
    /// Phase ψ_A (heading of the maximum), degrees in [0, 360).
    pub phase_deg: f64,
    /// 1σ of the phase, degrees (at most 180°: an amplitude within its σ of 0 has no phase).
    pub phase_sigma_deg: f64,
    /// RMS of the residuals about the harmonic, arc-minutes.
    pub residual_rms_arcmin: f64,
    /// Number of points.
    pub n: usize,
    /// What the harmonic implies through the error model.
    pub implied: Implied,
}

/// Sensor errors implied by a harmonic (first order).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Implied {
    /// `|b_a,horizontal| = A γ`, mg.
    pub horizontal_accel_bias_mg: f64,
    /// The vertical-gyro bias that alone would give the mean, deg/h:
    /// nominal `m Ω cos φ`, normalized `m Ω / cos φ`.
    pub vertical_gyro_bias_equivalent_deg_h: f64,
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
    /// Where the calibration of the "after" curve came from.
    pub after: AfterKind,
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

/// Weighted first-harmonic fit of `errors_rad` at `headings_rad` with 1σ
/// `sigmas_rad` (unit weights when `None`). `None` with fewer than 4 points
/// or headings that do not span a harmonic.
pub fn first_harmonic(
    headings_rad: &[f64],
    errors_rad: &[f64],
    sigmas_rad: Option<&[f64]>,
    site: &Site,
    estimator: Estimator,
) -> Option<Harmonic> {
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
    let cov = inv * s2;
    let (m, ca, sb) = (x[0], x[1], x[2]);
    let amp = (ca * ca + sb * sb).sqrt();
    let phase = sb.atan2(ca);
    let (sa, sp) = if amp > 0.0 {
        let g = DVector::from_vec(vec![0.0, ca / amp, sb / amp]);
        let gp = DVector::from_vec(vec![0.0, -sb / (amp * amp), ca / (amp * amp)]);
        (
            (g.transpose() * &cov * &g)[0].sqrt(),
            (gp.transpose() * &cov * &gp)[0].sqrt(),
        )
    } else {
        (cov[(1, 1)].sqrt(), std::f64::consts::PI)
    };
    let raw_resid: Vec<f64> = (0..n)
        .map(|r| {
            let h = headings_rad[r];
            errors_rad[r] - (m + ca * h.cos() + sb * h.sin())
        })
        .collect();
    let rms = (raw_resid.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let lat = site.latitude_rad;
    let gyro_equiv = match estimator {
        Estimator::Nominal => m * EARTH_RATE_RAD_S * lat.cos(),
        Estimator::Normalized => m * EARTH_RATE_RAD_S / lat.cos(),
    };
    Some(Harmonic {
        mean_arcmin: m / RAD_PER_ARCMIN,
        mean_sigma_arcmin: cov[(0, 0)].sqrt() / RAD_PER_ARCMIN,
        amplitude_arcmin: amp / RAD_PER_ARCMIN,
        amplitude_sigma_arcmin: sa / RAD_PER_ARCMIN,
        phase_deg: phase.to_degrees().rem_euclid(360.0),
        phase_sigma_deg: sp.min(std::f64::consts::PI).to_degrees(),
        residual_rms_arcmin: rms / RAD_PER_ARCMIN,
        n,
        implied: Implied {
            horizontal_accel_bias_mg: amp * site.gravity_m_s2
                / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-3),
            vertical_gyro_bias_equivalent_deg_h: gyro_equiv / crate::geo::units::RAD_S_PER_DEG_H,
        },
    })
}

/// How the "after" curve is produced.
pub enum After<'a> {
    /// No calibration.
    None,
    /// Fixed sensor errors (from a calibration file), with its provenance.
    Errors(&'a SensorErrors, AfterKind),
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
    let mut positions = Vec::new();
    let (mut h, mut e_b, mut s_b, mut e_a, mut s_a) = (vec![], vec![], vec![], vec![], vec![]);
    let mut all_sigma = true;
    let kind = match &after {
        After::None => AfterKind::None,
        After::Errors(_, k) => *k,
        After::PerPosition(v) => {
            if v.len() != pos.len() {
                return Err(Error::Computation(
                    "holdout: one calibration per position expected".into(),
                ));
            }
            AfterKind::Holdout
        }
    };
    for (k, (step, avg)) in pos.iter().enumerate() {
        let (lat, sig) = position_latitude(avg, &opts)?;
        let heading = step.table_rad();
        let err = lat - site.latitude_rad;
        let errs = match &after {
            After::None => None,
            After::Errors(e, _) => Some(**e),
            After::PerPosition(v) => Some(v[k]),
        };
        let (lat_a, err_a) = match errs {
            Some(e) => {
                let c = corrected(avg, &e)?;
                let (la, sa) = position_latitude(&c, &opts)?;
                e_a.push(la - site.latitude_rad);
                s_a.push(sa.unwrap_or(0.0));
                (Some(la), Some(la - site.latitude_rad))
            }
            None => (None, None),
        };
        all_sigma &= sig.is_some();
        h.push(heading);
        e_b.push(err);
        s_b.push(sig.unwrap_or(0.0));
        positions.push(SweepPosition {
            label: step.label().to_string(),
            heading_deg: heading.to_degrees(),
            latitude_deg: lat.to_degrees(),
            error_arcmin: err / RAD_PER_ARCMIN,
            sigma_arcmin: sig.map(|s| s / RAD_PER_ARCMIN),
            latitude_after_deg: lat_a.map(f64::to_degrees),
            error_after_arcmin: err_a.map(|e| e / RAD_PER_ARCMIN),
        });
    }
    let rms =
        |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() / RAD_PER_ARCMIN;
    let sig_b = all_sigma.then_some(s_b.as_slice());
    let harmonic_before = first_harmonic(&h, &e_b, sig_b, site, estimator);
    let harmonic_after = if e_a.is_empty() {
        None
    } else {
        first_harmonic(
            &h,
            &e_a,
            all_sigma.then_some(s_a.as_slice()),
            site,
            estimator,
        )
    };
    Ok(SweepReport {
        site_latitude_deg: site.latitude_rad.to_degrees(),
        estimator,
        gravity_m_s2: site.gravity_m_s2,
        harmonic_before,
        harmonic_after,
        rms_before_arcmin: rms(&e_b),
        rms_after_arcmin: (!e_a.is_empty()).then(|| rms(&e_a)),
        noise_sigma_rms_arcmin: all_sigma.then(|| rms(&s_b)),
        positions,
        after: kind,
    })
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
