//! Analytic coarse alignment on a fixed base: roll, pitch and heading from
//! averaged ω and f (TRIAD on the vertical and the Earth-rate direction).
//!
//! Frames: ENU navigation frame, body = accelerometer axes. The attitude is
//! first found as `C = r_bn` (the paper's matrix of eq. 2.1), then expressed
//! for the IMU's mounting *face* (which body axis is up, [`Face`]): the
//! reported angles are those of the platform frame `p` (`r_pn = r_pb · r_bn`)
//! in the paper's convention `C(ψ, θ, γ)`, with **heading = −ψ** (true,
//! clockwise from north, of the platform's y axis), **pitch = θ** and
//! **roll = γ**. For the paper's IMU (+y up) the platform y axis is the body
//! −z axis.
//!
//! Heading needs the horizontal Earth rate `Ω cos φ`: it is undefined at the
//! poles and noisy for gyros that cannot see Earth rate (consumer MEMS).

use crate::error::{Error, Location, Result};
use crate::geo::frames::{paper_angles, Face};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// An alignment solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alignment {
    /// The face the angles refer to.
    pub face: Face,
    /// ENU → body rotation (the paper's C), row-major.
    pub c_bn: Matrix3<f64>,
    /// Roll γ of the platform frame, rad.
    pub roll_rad: f64,
    /// Pitch θ of the platform frame, rad.
    pub pitch_rad: f64,
    /// Heading −ψ of the platform frame, rad in [0, 2π).
    pub heading_rad: f64,
    /// The paper's ψ, θ, γ of the *body* frame's C (eq. 2.1), rad.
    pub paper_psi_theta_gamma_rad: [f64; 3],
    /// `true` when the body-frame angles are at gimbal lock (θ = ±90°, as
    /// for the paper's +y-up IMU): then only ψ ± γ is defined and γ = 0.
    pub body_gimbal_lock: bool,
}

/// Coarse alignment from mean ω (rad/s) and f (m/s²), body frame.
/// `face = None` picks the face whose up axis is closest to measured up.
///
/// # Formula
/// `u = f/|f|`, `n = (ω − (ω·u) u)/|ω − (ω·u) u|`, `e = n × u`;
/// `C = r_bn = [e n u]` (columns are ENU axes in body components).
///
/// # Errors
/// Non-finite input, zero f, or ω parallel to f (no horizontal Earth rate:
/// a pole, or a gyro that does not sense Earth rate).
pub fn align(
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    face: Option<Face>,
) -> Result<Alignment> {
    if omega_rad_s
        .iter()
        .chain(f_m_s2.iter())
        .any(|v| !v.is_finite())
    {
        return Err(Error::input(
            Location::field("gyro/accel"),
            "non-finite component",
        ));
    }
    let fnorm = f_m_s2.norm();
    if fnorm == 0.0 {
        return Err(Error::input(
            Location::field("accel"),
            "zero specific force: no vertical",
        ));
    }
    let u = f_m_s2 / fnorm;
    let horiz = omega_rad_s - u * omega_rad_s.dot(&u);
    if horiz.norm() <= 1e-9 * omega_rad_s.norm().max(1e-300) || horiz.norm() == 0.0 {
        return Err(Error::Computation(
            "the gyro vector is parallel to the vertical: heading is undefined".into(),
        ));
    }
    let n = horiz.normalize();
    let e = n.cross(&u);
    let c_bn = Matrix3::from_columns(&[e, n, u]);
    let face = face.unwrap_or_else(|| Face::closest_to(&u));
    let r_pn = face.r_pb() * c_bn;
    let ((psi, theta, gamma), _) = paper_angles(&r_pn);
    let ((bpsi, btheta, bgamma), lock) = paper_angles(&c_bn);
    let heading = (-psi).rem_euclid(2.0 * std::f64::consts::PI);
    Ok(Alignment {
        face,
        c_bn,
        roll_rad: gamma,
        pitch_rad: theta,
        heading_rad: heading,
        paper_psi_theta_gamma_rad: [bpsi, btheta, bgamma],
        body_gimbal_lock: lock,
    })
}

/// The convention of a body frame's attitude output (`--body-frame`).
///
/// Whatever the convention, **heading** is the true heading (clockwise
/// from north, degrees in [0, 360)) of the frame's *forward* axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BodyFrame {
    /// Right-forward-up (the paper's, in ENU): the angles of the mounting
    /// face's platform frame, [`align`]'s own output.
    Rfu,
    /// Forward-left-up (ROS REP-103): roll about x (forward), pitch about y
    /// (left; positive = nose down), yaw about z, Z-Y-X Euler angles of the
    /// body in ENU.
    Flu,
    /// Forward-right-down (aerospace): Z-Y-X Euler angles of the body in
    /// NED — roll positive right wing down, pitch positive nose up, yaw =
    /// heading.
    Frd,
}

impl std::str::FromStr for BodyFrame {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rfu" => Ok(BodyFrame::Rfu),
            "flu" => Ok(BodyFrame::Flu),
            "frd" => Ok(BodyFrame::Frd),
            o => Err(format!(
                "unknown body frame '{o}': expected rfu (right-forward-up), flu (forward-left-up, ROS REP-103) or frd (forward-right-down)"
            )),
        }
    }
}

impl std::fmt::Display for BodyFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BodyFrame::Rfu => "rfu",
            BodyFrame::Flu => "flu",
            BodyFrame::Frd => "frd",
        })
    }
}

/// Roll, pitch and heading (rad; heading in [0, 2π)) of the body frame in
/// the convention `frame`, from the alignment's `c_bn` (columns: E, N, U in
/// body components; so row j is body axis j in ENU components).
///
/// `Rfu` returns the platform-frame angles of [`align`] (the face's).
/// For `Flu` and `Frd` the body axes are the accelerometer axes as the
/// convention names them (x forward): heading = atan2(x·E, x·N); FLU: roll
/// = atan2(y·U, z·U), pitch = −asin(x·U); FRD (NED, D = −U): roll =
/// atan2(−y·U, −z·U), pitch = asin(x·U).
pub fn body_attitude(al: &Alignment, frame: BodyFrame) -> (f64, f64, f64) {
    let c = &al.c_bn;
    let axis = |j: usize| Vector3::new(c[(j, 0)], c[(j, 1)], c[(j, 2)]);
    let (x, y, z) = (axis(0), axis(1), axis(2));
    let heading = x.x.atan2(x.y).rem_euclid(2.0 * std::f64::consts::PI);
    match frame {
        BodyFrame::Rfu => (al.roll_rad, al.pitch_rad, al.heading_rad),
        BodyFrame::Flu => (y.z.atan2(z.z), -x.z.clamp(-1.0, 1.0).asin(), heading),
        BodyFrame::Frd => ((-y.z).atan2(-z.z), x.z.clamp(-1.0, 1.0).asin(), heading),
    }
}

#[cfg(test)]
mod body_frame_tests {
    use super::*;
    use crate::geo::earth::earth_rate_enu;

    /// Body outputs for a body whose axes (ENU components) are the rows
    /// of `r_bn_rows`, at 51° N.
    fn outputs(rows: [[f64; 3]; 3]) -> (Vector3<f64>, Vector3<f64>) {
        let r_bn = Matrix3::from_rows(&[
            Vector3::from(rows[0]).transpose(),
            Vector3::from(rows[1]).transpose(),
            Vector3::from(rows[2]).transpose(),
        ]);
        let w = r_bn * earth_rate_enu(51f64.to_radians());
        let f = r_bn * Vector3::new(0.0, 0.0, 9.81);
        (w, f)
    }

    #[test]
    fn frd_level_facing_east_is_heading_90_roll_pitch_0() {
        // Forward = E, right = S, down = −U.
        let (w, f) = outputs([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
        let al = align(&w, &f, None).unwrap();
        let (r, p, h) = body_attitude(&al, BodyFrame::Frd);
        assert!(r.abs() < 1e-9 && p.abs() < 1e-9, "{r} {p}");
        assert!((h.to_degrees() - 90.0).abs() < 1e-9, "{h}");
    }

    #[test]
    fn frd_nose_up_is_positive_pitch_flu_negative() {
        // Forward = N tilted up by 10°, right = E.
        let a = 10f64.to_radians();
        let fwd = [0.0, a.cos(), a.sin()];
        let right = [1.0, 0.0, 0.0];
        let down = [0.0, a.sin(), -a.cos()]; // fwd × right… = −up of the body
        let (w, f) = outputs([fwd, right, down]);
        let al = align(&w, &f, None).unwrap();
        let (r, p, h) = body_attitude(&al, BodyFrame::Frd);
        assert!(
            (p - a).abs() < 1e-9 && r.abs() < 1e-9 && h.abs() < 1e-9,
            "{r} {p} {h}"
        );
        // The same body as FLU: left = −right, up = −down.
        let (w, f) = outputs([fwd, [-1.0, 0.0, 0.0], [0.0, -a.sin(), a.cos()]]);
        let al = align(&w, &f, None).unwrap();
        let (r, p, h) = body_attitude(&al, BodyFrame::Flu);
        assert!(
            (p + a).abs() < 1e-9 && r.abs() < 1e-9 && h.abs() < 1e-9,
            "{r} {p} {h}"
        );
    }

    #[test]
    fn frd_right_wing_down_is_positive_roll() {
        // Forward = N, right wing dipped by 20° about forward.
        let a = 20f64.to_radians();
        let right = [a.cos(), 0.0, -a.sin()];
        let down = [-a.sin(), 0.0, -a.cos()];
        let (w, f) = outputs([[0.0, 1.0, 0.0], right, down]);
        let al = align(&w, &f, None).unwrap();
        let (r, p, _) = body_attitude(&al, BodyFrame::Frd);
        assert!((r - a).abs() < 1e-9 && p.abs() < 1e-9, "{r} {p}");
    }
}
