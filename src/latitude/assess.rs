//! One latitude assessment: the latitude of a pair of mean outputs with
//! its alignment, magnitude checks and first-order error sensitivities, as
//! `strapcal latitude` prints it (per flag pair or per row of an averages
//! file).
//!
//! Frames and units: body frame = accelerometer axes, ENU navigation frame;
//! inputs SI (rad/s, m/s²); the result carries display units in its field
//! names (degrees, arc-minutes, arc-seconds, deg/h).

use crate::error::Result;
use crate::geo::frames::Face;
use crate::geo::units::{format_dms, RAD_S_PER_DEG_H};
use crate::io::number_format::fixed;
use crate::latitude::alignment::{align, body_attitude, BodyFrame};
use crate::latitude::estimate::{
    estimate, magnitude_warnings, sensitivity, Estimator, Grade, Gravity, LatitudeOptions,
};
use nalgebra::Vector3;
use serde::Serialize;

/// Arc-seconds per radian.
pub const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / std::f64::consts::PI;

/// One latitude result, as printed in JSON.
#[derive(Debug, Clone, Serialize)]
pub struct LatitudeReport {
    /// Row label (averages mode) or `cli`.
    pub label: String,
    /// Latitude, degrees.
    pub latitude_deg: f64,
    /// Latitude as D°M'S".
    pub latitude_dms: String,
    /// `nominal` or `normalized`.
    pub estimator: Estimator,
    /// Gravity in the denominator (nominal) or measured |f| (normalized), m/s².
    pub gravity_m_s2: f64,
    /// Roll γ of the mounting face's platform frame, degrees.
    pub roll_deg: Option<f64>,
    /// Pitch θ, degrees.
    pub pitch_deg: Option<f64>,
    /// Heading (true, clockwise) of the platform y axis, degrees.
    pub heading_deg: Option<f64>,
    /// The face the angles refer to (`rfu`), or `None` for another body
    /// frame convention (see `body_frame`).
    pub up_axis: Option<String>,
    /// The body-frame convention of roll/pitch/heading when not the
    /// paper's platform frame (`flu`, `frd`; heading is then the true
    /// heading of the forward x axis). Omitted for `rfu`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_frame: Option<BodyFrame>,
    /// |ω|, deg/h.
    pub omega_norm_deg_h: f64,
    /// |f|, m/s².
    pub f_norm_m_s2: f64,
    /// Reference latitude, degrees.
    pub reference_deg: Option<f64>,
    /// Estimate − reference, arc-minutes.
    pub error_arcmin: Option<f64>,
    /// Estimate − reference, arc-seconds.
    pub error_arcsec: Option<f64>,
    /// Table heading from the averages file, degrees.
    pub table_heading_deg: Option<f64>,
    /// First-order sensitivity ∂φ/∂ω per body axis (eq. 4.3), arc-seconds per deg/h.
    pub sensitivity_arcsec_per_deg_h: Option<[f64; 3]>,
    /// First-order sensitivity ∂φ/∂f per body axis, arc-seconds per m/s².
    pub sensitivity_arcsec_per_m_s2: Option<[f64; 3]>,
    /// Latitude error from `--gyro-error`/`--accel-error` by the first-order model, arc-seconds.
    pub model_error_arcsec: Option<f64>,
    /// Latitude 1σ from `--gyro-sigma`/`--accel-sigma` by the first-order model, arc-seconds.
    pub model_sigma_arcsec: Option<f64>,
    /// Warnings (consistency checks, clamping, alignment).
    pub warnings: Vec<String>,
}

/// Latitude, alignment, magnitude checks and the first-order sensitivities
/// of one pair of mean outputs (SI, body frame): the paper's estimator
/// (eq. 1.4, or the normalized angle between the vectors), TRIAD alignment of
/// the mounting face, and eq. 4.3's sensitivities. Problems that do not
/// prevent a latitude (clamping, magnitudes, a failed alignment) are
/// warnings in the result.
///
/// # Errors
/// The estimator cannot produce a latitude (a zero or parallel vector).
pub fn assess(
    label: &str,
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    opts: &LatitudeOptions,
    grade: Grade,
    face: Option<Face>,
    reference_deg: Option<f64>,
) -> Result<LatitudeReport> {
    assess_in(
        label,
        omega_rad_s,
        f_m_s2,
        opts,
        grade,
        face,
        reference_deg,
        BodyFrame::Rfu,
    )
}

/// [`assess`] with the attitude in the body-frame convention `frame`
/// ([`body_attitude`]).
///
/// # Errors
/// As [`assess`].
#[allow(clippy::too_many_arguments)]
pub fn assess_in(
    label: &str,
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    opts: &LatitudeOptions,
    grade: Grade,
    face: Option<Face>,
    reference_deg: Option<f64>,
    frame: BodyFrame,
) -> Result<LatitudeReport> {
    let est = estimate(omega_rad_s, f_m_s2, opts)?;
    let mut warnings = Vec::new();
    if est.clamped {
        warnings.push(format!(
            "asin argument {} is outside [-1, 1] and was clamped: the inputs are inconsistent (a unit mistake, motion, or wrong gravity)",
            fixed(est.sin_argument, 6)
        ));
    }
    let g_check = match opts.gravity {
        Gravity::Fixed(g) => g,
        Gravity::Normal { height_m } => {
            crate::geo::earth::normal_gravity_m_s2(est.latitude_rad, height_m)
        }
    };
    warnings.extend(magnitude_warnings(omega_rad_s, f_m_s2, g_check, grade));
    let (roll, pitch, heading, up) = match align(omega_rad_s, f_m_s2, face) {
        Ok(al) => {
            let (r, p, h) = body_attitude(&al, frame);
            (
                Some(r.to_degrees()),
                Some(p.to_degrees()),
                Some(h.to_degrees()),
                (frame == BodyFrame::Rfu).then(|| al.face.to_string()),
            )
        }
        Err(e) => {
            warnings.push(format!("alignment: {e}"));
            (None, None, None, None)
        }
    };
    let sens = match sensitivity(omega_rad_s, f_m_s2, opts) {
        Ok(s) => Some(s),
        Err(e) => {
            warnings.push(format!("error model: {e}"));
            None
        }
    };
    let lat_deg = est.latitude_rad.to_degrees();
    let err_deg = reference_deg.map(|r| lat_deg - r);
    Ok(LatitudeReport {
        label: label.to_string(),
        latitude_deg: lat_deg,
        latitude_dms: format_dms(lat_deg, 1),
        estimator: est.estimator,
        gravity_m_s2: est.gravity_m_s2,
        roll_deg: roll,
        pitch_deg: pitch,
        heading_deg: heading,
        up_axis: up,
        body_frame: (frame != BodyFrame::Rfu).then_some(frame),
        omega_norm_deg_h: omega_rad_s.norm() / RAD_S_PER_DEG_H,
        f_norm_m_s2: f_m_s2.norm(),
        reference_deg,
        error_arcmin: err_deg.map(|e| e * 60.0),
        error_arcsec: err_deg.map(|e| e * 3600.0),
        table_heading_deg: None,
        sensitivity_arcsec_per_deg_h: sens.map(|s| {
            let v = s.d_lat_d_omega * (RAD_S_PER_DEG_H * ARCSEC_PER_RAD);
            [v[0], v[1], v[2]]
        }),
        sensitivity_arcsec_per_m_s2: sens.map(|s| {
            let v = s.d_lat_d_f * ARCSEC_PER_RAD;
            [v[0], v[1], v[2]]
        }),
        model_error_arcsec: None,
        model_sigma_arcsec: None,
        warnings,
    })
}
