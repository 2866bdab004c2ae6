//! The calibration model: parameters, the expected averaged output of every
//! procedure step, and its analytic Jacobian.
//!
//! Frames: ENU navigation frame, body = the frame the procedure's faces refer
//! to (the IMU case). Per step k (method (`docs/method.md`), "Frames"):
//!
//! ```text
//! R_nb,k = R_tilt · R_z(−(table_k + ψ₀)) · R_mount · R_pb(face_k)
//! R_tilt  = R_x(τ_x) · R_y(τ_y)      table axis tilt from the vertical
//! R_mount = R_x(μ_x) · R_y(μ_y)      IMU mounting on the table top
//! ```
//!
//! (a mounting rotation about the table axis is the same as the zero-heading
//! offset ψ₀, so the mount has two angles). The sensors follow
//! [`crate::sensor::errors`]: `ω̃ = b_g + (I + M_g) ω + G_g f`,
//! `f̃ = b_a + (I + M_a) f`. Model `bias-scale` fits the biases and the
//! diagonals of `M`; model `full` adds **all six off-diagonal terms of both
//! `M_a` and `M_g`** — with the faces known, the accelerometer triad's
//! misalignment relative to the case is observable, which is the 29-parameter
//! set of the method (`docs/method.md`)' observability table (a lower-triangular `M_a`
//! would fix the body frame to the accelerometers instead and leave only 26).
//!
//! Expected step outputs (SI):
//! * static: `ω = R_nbᵀ W_n`, `f = R_nbᵀ f_n` through the sensor model;
//! * rate segment at table rate `r` about the table axis: the mean over whole
//!   revolutions keeps only the components along the table axis,
//!   `ω = R_pbᵀ R_mountᵀ (e_z e_zᵀ R_tiltᵀ W_n + r e_z)`,
//!   `f = R_pbᵀ R_mountᵀ e_z e_zᵀ R_tiltᵀ f_n`;
//! * turn through angle `A` about body axis `a` in time `T`, with the
//!   start–stop profile `θ(t) = A p(t/T)`, `p(s) = s − sin(2πs)/(2π)`
//!   ([`turn_profile`], the simulator's): the integrated gyro is
//!   `θ̃ = b_g T + (I + M_g) ∫ω dt + G_g ∫f dt`. About a horizontal body axis
//!   (`R_nb(t) = R₀ Rot(a, θ)`): `∫ω dt = A a + T M̄ᵀ R₀ᵀ W_n`; about the face's
//!   vertical axis the turn is a table rotation by `Δ = ±A` about the tilted
//!   table axis: `∫ω dt = T R_pbᵀ R_mountᵀ (M̄_zᵀ R_z(α₀)ᵀ R_tiltᵀ W_n + (Δ/T) e_z)`.
//!   `M̄ = ⟨Rot(axis, θ(t))⟩ = C I + S [a×] + (1 − C) a aᵀ`, `C = ⟨cos θ⟩`,
//!   `S = ⟨sin θ⟩` over the profile. The profile only enters the Earth-rate
//!   and g-sensitivity terms.
//!
//! Residuals are weighted by each step's standard error (SEM); see
//! [`DefaultSems`] for what is used when a step has none.

use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::earth::{Site, EARTH_RATE_RAD_S};
use crate::geo::frames::Face;
use crate::geo::units::{RAD_PER_ARCSEC, RAD_PER_DEG, RAD_S_PER_DEG_H};
use crate::sensor::average::StepAverage;
use crate::sensor::errors::{SensorErrors, TriadErrors};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Which sensor errors are fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ModelKind {
    /// Per-triad bias and scale factor (12 sensor parameters).
    #[serde(rename = "bias-scale")]
    BiasScale,
    /// Bias, scale and all off-diagonal cross-axis terms (24 sensor parameters).
    #[serde(rename = "full")]
    Full,
}

impl FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "bias-scale" | "bias_scale" => Ok(ModelKind::BiasScale),
            "full" => Ok(ModelKind::Full),
            o => Err(format!("unknown model '{o}': expected bias-scale or full")),
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ModelKind::BiasScale => "bias-scale",
            ModelKind::Full => "full",
        })
    }
}

/// What a model parameter is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// Gyro bias on an axis, rad/s.
    GyroBias(usize),
    /// Gyro scale-factor error on an axis (M_g diagonal).
    GyroScale(usize),
    /// Accelerometer bias, m/s².
    AccelBias(usize),
    /// Accelerometer scale-factor error.
    AccelScale(usize),
    /// Table-axis tilt about ENU x (τ_x), rad.
    TiltX,
    /// Table-axis tilt about ENU y (τ_y), rad.
    TiltY,
    /// Zero-heading offset ψ₀, rad (heading sense, clockwise).
    HeadingOffset,
    /// Mounting angle about platform x (μ_x), rad.
    MountX,
    /// Mounting angle about platform y (μ_y), rad.
    MountY,
    /// Accelerometer cross-axis term `M_a[i][j]` (output i, input j).
    AccelCross(usize, usize),
    /// Gyro cross-axis term `M_g[i][j]`.
    GyroCross(usize, usize),
    /// Gyro g-sensitivity `G_g[i][j]`, (rad/s)/(m/s²).
    GyroGSens(usize, usize),
    /// Site latitude, rad (latitude `free`).
    Latitude,
}

const AX: [&str; 3] = ["x", "y", "z"];

impl ParamKind {
    /// Stable parameter name, e.g. `gyro.bias.x`, `accel.cross.yx`.
    pub fn name(self) -> String {
        match self {
            ParamKind::GyroBias(i) => format!("gyro.bias.{}", AX[i]),
            ParamKind::GyroScale(i) => format!("gyro.scale.{}", AX[i]),
            ParamKind::AccelBias(i) => format!("accel.bias.{}", AX[i]),
            ParamKind::AccelScale(i) => format!("accel.scale.{}", AX[i]),
            ParamKind::TiltX => "table.tilt.x".into(),
            ParamKind::TiltY => "table.tilt.y".into(),
            ParamKind::HeadingOffset => "table.heading_offset".into(),
            ParamKind::MountX => "mount.x".into(),
            ParamKind::MountY => "mount.y".into(),
            ParamKind::AccelCross(i, j) => format!("accel.cross.{}{}", AX[i], AX[j]),
            ParamKind::GyroCross(i, j) => format!("gyro.cross.{}{}", AX[i], AX[j]),
            ParamKind::GyroGSens(i, j) => format!("gyro.g_sensitivity.{}{}", AX[i], AX[j]),
            ParamKind::Latitude => "site.latitude".into(),
        }
    }
    /// SI unit of the value.
    pub fn si_unit(self) -> &'static str {
        match self {
            ParamKind::GyroBias(_) => "rad/s",
            ParamKind::AccelBias(_) => "m/s2",
            ParamKind::GyroScale(_)
            | ParamKind::AccelScale(_)
            | ParamKind::AccelCross(..)
            | ParamKind::GyroCross(..) => "1",
            ParamKind::GyroGSens(..) => "rad/s per m/s2",
            _ => "rad",
        }
    }
    /// Display unit and the factor SI → display.
    pub fn display(self) -> (&'static str, f64) {
        match self {
            ParamKind::GyroBias(_) => ("deg/h", 1.0 / RAD_S_PER_DEG_H),
            ParamKind::AccelBias(_) => (
                "mg",
                1.0 / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-3),
            ),
            ParamKind::GyroScale(_)
            | ParamKind::AccelScale(_)
            | ParamKind::AccelCross(..)
            | ParamKind::GyroCross(..) => ("ppm", 1e6),
            ParamKind::GyroGSens(..) => (
                "deg/h/g",
                crate::geo::units::STANDARD_GRAVITY_M_S2 / RAD_S_PER_DEG_H,
            ),
            ParamKind::Latitude => ("deg", 1.0 / RAD_PER_DEG),
            _ => ("arcsec", 1.0 / RAD_PER_ARCSEC),
        }
    }
    /// [`ParamKind::display`] in the text units `units`: gyro biases in
    /// °/h or °/s, scale and cross-axis terms in ppm or %, g-sensitivity in
    /// °/h/g or °/s/g; the rest unchanged.
    pub fn display_in(self, units: crate::geo::units::DisplayUnits) -> (&'static str, f64) {
        use crate::geo::units::DisplayUnits;
        match (self, units) {
            (_, DisplayUnits::Nav) => self.display(),
            (ParamKind::GyroBias(_), DisplayUnits::Mems) => ("deg/s", 1.0 / RAD_PER_DEG),
            (
                ParamKind::GyroScale(_)
                | ParamKind::AccelScale(_)
                | ParamKind::AccelCross(..)
                | ParamKind::GyroCross(..),
                DisplayUnits::Mems,
            ) => ("%", 1e2),
            (ParamKind::GyroGSens(..), DisplayUnits::Mems) => (
                "deg/s/g",
                crate::geo::units::STANDARD_GRAVITY_M_S2 / RAD_PER_DEG,
            ),
            _ => self.display(),
        }
    }
    /// The magnitudes `auto` text units are chosen from
    /// ([`crate::geo::units::DisplayUnits::auto`]): the largest |gyro bias|
    /// (rad/s) and the largest |scale or cross-axis term| (dimensionless)
    /// among `params` (kind, value in SI), for either fixture's estimates.
    pub fn display_magnitudes<'a>(
        params: impl IntoIterator<Item = (&'a ParamKind, f64)>,
    ) -> (f64, f64) {
        let (mut rate, mut ratio) = (0.0f64, 0.0f64);
        for (k, v) in params {
            match k {
                ParamKind::GyroBias(_) => rate = rate.max(v.abs()),
                ParamKind::GyroScale(_)
                | ParamKind::AccelScale(_)
                | ParamKind::GyroCross(..)
                | ParamKind::AccelCross(..) => ratio = ratio.max(v.abs()),
                _ => {}
            }
        }
        (rate, ratio)
    }
    /// `true` for sensor-error parameters (what a calibration file applies).
    pub fn is_sensor(self) -> bool {
        !matches!(
            self,
            ParamKind::TiltX
                | ParamKind::TiltY
                | ParamKind::HeadingOffset
                | ParamKind::MountX
                | ParamKind::MountY
                | ParamKind::Latitude
        )
    }
    /// Every kind of parameter any model has, in no particular order (what
    /// [`ParamKind::from_name`] searches).
    pub fn all() -> Vec<ParamKind> {
        use ParamKind as P;
        let mut v: Vec<ParamKind> = Vec::with_capacity(50);
        for i in 0..3 {
            v.extend([
                P::GyroBias(i),
                P::GyroScale(i),
                P::AccelBias(i),
                P::AccelScale(i),
            ]);
            for j in 0..3 {
                v.extend([P::AccelCross(i, j), P::GyroCross(i, j), P::GyroGSens(i, j)]);
            }
        }
        v.extend([
            P::TiltX,
            P::TiltY,
            P::HeadingOffset,
            P::MountX,
            P::MountY,
            P::Latitude,
        ]);
        v
    }
    /// The kind whose [`ParamKind::name`] is `name` (`None`: no model has
    /// such a parameter).
    pub fn from_name(name: &str) -> Option<ParamKind> {
        ParamKind::all().into_iter().find(|k| k.name() == name)
    }
    /// `true` for the parameters only the gyro observes: its sensor terms,
    /// the table's heading offset and the latitude.
    pub fn needs_gyro(self) -> bool {
        matches!(
            self,
            ParamKind::GyroBias(_)
                | ParamKind::GyroScale(_)
                | ParamKind::GyroCross(..)
                | ParamKind::GyroGSens(..)
                | ParamKind::HeadingOffset
                | ParamKind::Latitude
        )
    }
    /// Preference when choosing which of several indistinguishable
    /// parameters keeps the combination (lower = kept first).
    pub fn keep_priority(self) -> u8 {
        match self {
            ParamKind::GyroBias(_) | ParamKind::AccelBias(_) => 0,
            ParamKind::TiltX | ParamKind::TiltY | ParamKind::HeadingOffset => 1,
            ParamKind::GyroScale(_) | ParamKind::AccelScale(_) => 2,
            ParamKind::Latitude => 3,
            ParamKind::MountX | ParamKind::MountY => 4,
            ParamKind::AccelCross(..) | ParamKind::GyroCross(..) => 5,
            ParamKind::GyroGSens(..) => 6,
        }
    }
}

/// How the site latitude enters the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LatitudeMode {
    /// The site's latitude is known (calibration).
    Known,
    /// The latitude is estimated with the sensor errors.
    Free,
}

impl FromStr for LatitudeMode {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "known" => Ok(LatitudeMode::Known),
            "free" => Ok(LatitudeMode::Free),
            o => Err(format!(
                "unknown latitude mode '{o}': expected known or free"
            )),
        }
    }
}

/// Standard errors used for steps whose averages carry none.
///
/// Defaults: gyro 1e-7 rad/s (0.02 deg/h), accelerometer 1e-4 m/s² (≈ 10 µg),
/// integrated turn angle 1e-5 rad (2 arcsec). Only the *relative* weights
/// matter for the estimates; the reported σ are rescaled by the fit's
/// residuals (see [`crate::calibrate::observability`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DefaultSems {
    /// Gyro mean, rad/s.
    pub gyro_rad_s: f64,
    /// Accelerometer mean, m/s².
    pub accel_m_s2: f64,
    /// Turn angle, rad.
    pub angle_rad: f64,
}

impl Default for DefaultSems {
    fn default() -> Self {
        DefaultSems {
            gyro_rad_s: 1e-7,
            accel_m_s2: 1e-4,
            angle_rad: 1e-5,
        }
    }
}

/// Options of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// Sensor-error model.
    pub kind: ModelKind,
    /// Fit the gyro g-sensitivity (9 terms).
    pub g_sensitivity: bool,
    /// Latitude known or free.
    pub latitude: LatitudeMode,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            kind: ModelKind::BiasScale,
            g_sensitivity: false,
            latitude: LatitudeMode::Known,
        }
    }
}

/// The kind of one observation row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsKind {
    /// Mean gyro output, rad/s, on an axis.
    GyroMean(usize),
    /// Mean accelerometer output, m/s².
    AccelMean(usize),
    /// Integrated gyro over a turn, rad.
    TurnAngle(usize),
}

/// One scalar observation: a measured value, its standard error, and the
/// step it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Index of the step in the model.
    pub step: usize,
    /// Which output.
    pub kind: ObsKind,
    /// Measured value, SI.
    pub value: f64,
    /// Standard error, SI (> 0).
    pub sigma: f64,
    /// `true` when `sigma` is the stated default (no SEM in the data).
    pub default_sigma: bool,
}

/// A step as the model sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelStep {
    /// At rest.
    Static {
        /// Face up.
        face: Face,
        /// Table heading, rad.
        table_rad: f64,
    },
    /// Constant table rate (rad/s, positive counter-clockwise from above).
    Rate {
        /// Face up.
        face: Face,
        /// Table rate, rad/s.
        rate_rad_s: f64,
    },
    /// Turn about a body axis.
    Turn {
        /// Face up at the start.
        face: Face,
        /// Table heading at the start, rad.
        table_rad: f64,
        /// Body axis (unit vector).
        axis: Vector3<f64>,
        /// Signed angle, rad.
        angle_rad: f64,
        /// Duration, s.
        duration_s: f64,
        /// ⟨cos θ(t)⟩ over the turn profile.
        mean_cos: f64,
        /// ⟨sin θ(t)⟩ over the turn profile.
        mean_sin: f64,
    },
}

impl ModelStep {
    /// From a procedure step; turns need the measured duration.
    pub fn from_step(step: &Step, duration_s: f64) -> ModelStep {
        match step {
            Step::Static {
                face, table_deg, ..
            } => ModelStep::Static {
                face: *face,
                table_rad: table_deg.to_radians(),
            },
            Step::Rate {
                face, rate_deg_s, ..
            } => ModelStep::Rate {
                face: *face,
                rate_rad_s: rate_deg_s.to_radians(),
            },
            Step::Turn {
                face,
                table_deg,
                axis,
                angle_deg,
                ..
            } => {
                let (mean_cos, mean_sin) = turn_profile_means(angle_deg.to_radians());
                ModelStep::Turn {
                    face: *face,
                    table_rad: table_deg.to_radians(),
                    axis: axis.unit(),
                    angle_rad: angle_deg.to_radians(),
                    duration_s,
                    mean_cos,
                    mean_sin,
                }
            }
        }
    }
    /// Face at the (start of the) step.
    pub fn face(&self) -> Face {
        match self {
            ModelStep::Static { face, .. }
            | ModelStep::Rate { face, .. }
            | ModelStep::Turn { face, .. } => *face,
        }
    }
}

/// The decoded parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelState {
    /// Sensor errors.
    pub errors: SensorErrors,
    /// Table tilt (τ_x, τ_y), rad.
    pub tilt_rad: [f64; 2],
    /// Zero-heading offset ψ₀, rad.
    pub heading_offset_rad: f64,
    /// Mount (μ_x, μ_y), rad.
    pub mount_rad: [f64; 2],
    /// Latitude, rad.
    pub latitude_rad: f64,
}

/// The calibration model for one procedure at one site.
#[derive(Debug, Clone)]
pub struct Model {
    /// Options.
    pub options: ModelOptions,
    /// Parameters, in vector order.
    pub params: Vec<ParamKind>,
    /// The steps.
    pub steps: Vec<ModelStep>,
    /// Step labels.
    pub labels: Vec<String>,
    /// The site (its latitude is the prior / known value).
    pub site: Site,
    /// The session has no gyro (accelerometer-only): the gyro terms, the
    /// heading offset and the latitude (seen only through the gyro) are
    /// not parameters of the model ([`Model::without_gyro`]).
    pub gyro_absent: bool,
}

/// The rotations about the body axes by `a` rad (right-handed), as
/// nalgebra's axis–angle rotations (for a coordinate axis its formula
/// gives exactly `cos a` and `± sin a` in the plane and 1 on the axis).
fn rot_x(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a).into_inner()
}
fn rot_y(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), a).into_inner()
}
fn rot_z(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a).into_inner()
}

/// The table stage of the attitude chain.
enum Stage3 {
    /// `R_z(−(table + ψ₀))ᵀ` (static positions, turn starts).
    Heading,
    /// Projection on the table axis (mean over whole revolutions).
    Project,
    /// A matrix after the heading rotation (mean over a table turn).
    HeadingThen(Matrix3<f64>),
}

/// The turn profile: fraction of the angle done at fraction `s` of the
/// duration, `p(s) = s − sin(2πs)/(2π)` (rate zero at both ends; the
/// simulator's profile).
pub fn turn_profile(s: f64) -> f64 {
    s - (2.0 * PI * s).sin() / (2.0 * PI)
}

/// Time means of `cos(A p(s))` and `sin(A p(s))` over the turn (composite
/// Simpson, 512 intervals: the integrand is smooth, error < 1e-12).
pub fn turn_profile_means(angle_rad: f64) -> (f64, f64) {
    let n = 512;
    let h = 1.0 / n as f64;
    let (mut c, mut s) = (0.0, 0.0);
    for i in 0..=n {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let a = angle_rad * turn_profile(i as f64 * h);
        c += w * a.cos();
        s += w * a.sin();
    }
    (c * h / 3.0, s * h / 3.0)
}

/// Time mean of `Rot(a, θ(t))` over a turn, from the profile means
/// `C = ⟨cos θ⟩`, `S = ⟨sin θ⟩` (Rodrigues): `C I + S [a×] + (1 − C) a aᵀ`.
pub fn profile_mean_rotation(axis: &Vector3<f64>, mean_cos: f64, mean_sin: f64) -> Matrix3<f64> {
    Matrix3::identity() * mean_cos
        + axis.cross_matrix() * mean_sin
        + axis * axis.transpose() * (1.0 - mean_cos)
}

/// Number of angle parameters of the attitude chain (τ_x, τ_y, ψ₀, μ_x, μ_y)
/// plus latitude.
const N_ATT: usize = 6;

/// A body-frame vector and its derivatives with respect to
/// (τ_x, τ_y, ψ₀, μ_x, μ_y, φ).
struct Propagated {
    v: Vector3<f64>,
    d: [Vector3<f64>; N_ATT],
}

impl Model {
    /// Build the model for `steps` (procedure steps with their measured
    /// durations) at `site`.
    pub fn new(
        options: ModelOptions,
        steps: Vec<ModelStep>,
        labels: Vec<String>,
        site: Site,
    ) -> Model {
        let mut params = Vec::new();
        for i in 0..3 {
            params.push(ParamKind::GyroBias(i));
        }
        for i in 0..3 {
            params.push(ParamKind::GyroScale(i));
        }
        for i in 0..3 {
            params.push(ParamKind::AccelBias(i));
        }
        for i in 0..3 {
            params.push(ParamKind::AccelScale(i));
        }
        params.extend([
            ParamKind::TiltX,
            ParamKind::TiltY,
            ParamKind::HeadingOffset,
            ParamKind::MountX,
            ParamKind::MountY,
        ]);
        if options.kind == ModelKind::Full {
            for i in 0..3 {
                for j in 0..3 {
                    if i != j {
                        params.push(ParamKind::AccelCross(i, j));
                    }
                }
            }
            for i in 0..3 {
                for j in 0..3 {
                    if i != j {
                        params.push(ParamKind::GyroCross(i, j));
                    }
                }
            }
        }
        if options.g_sensitivity {
            for i in 0..3 {
                for j in 0..3 {
                    params.push(ParamKind::GyroGSens(i, j));
                }
            }
        }
        if options.latitude == LatitudeMode::Free {
            params.push(ParamKind::Latitude);
        }
        Model {
            options,
            params,
            steps,
            labels,
            site,
            gyro_absent: false,
        }
    }

    /// The model of an accelerometer-only session: without the gyro terms
    /// (bias, scale, cross-axis, g-sensitivity), the heading offset and
    /// the latitude, which only the gyro sees. They are not fitted and a
    /// calibration file of this model does not carry them.
    pub fn without_gyro(mut self) -> Model {
        self.params.retain(|p| !p.needs_gyro());
        self.gyro_absent = true;
        self
    }

    /// Build the model from a procedure and the measured step averages
    /// (matched by label, in procedure order), with the observation vector.
    ///
    /// # Errors
    /// A procedure step without averages, averages for no step, a turn
    /// without an integrated angle or duration, fewer than two steps.
    pub fn from_averages(
        options: ModelOptions,
        procedure: &Procedure,
        site: Site,
        averages: &[StepAverage],
        defaults: &DefaultSems,
    ) -> Result<(Model, Vec<Observation>)> {
        for a in averages {
            if !procedure.steps.iter().any(|s| s.label() == a.label) {
                return Err(Error::input(
                    Location::field("steps").with_field(a.label.clone()),
                    format!(
                        "the dataset has a step '{}' that procedure '{}' does not define",
                        a.label, procedure.name
                    ),
                ));
            }
        }
        let mut steps = Vec::new();
        let mut labels = Vec::new();
        let mut obs = Vec::new();
        for step in &procedure.steps {
            let Some(avg) = averages.iter().find(|a| a.label == step.label()) else {
                return Err(Error::input(
                    Location::field(step.label().to_string()),
                    format!(
                        "procedure '{}' step '{}' has no data in the dataset",
                        procedure.name,
                        step.label()
                    ),
                ));
            };
            let k = steps.len();
            let ms = ModelStep::from_step(step, avg.duration_s);
            match &ms {
                ModelStep::Turn { duration_s, .. } => {
                    let Some(angle) = avg.integrated_angle_rad else {
                        return Err(Error::input(
                            Location::field(step.label().to_string()),
                            "turn step has no integrated gyro angle",
                        ));
                    };
                    if !(duration_s.is_finite() && *duration_s > 0.0) {
                        return Err(Error::input(
                            Location::field(step.label().to_string()),
                            "turn step has no duration",
                        ));
                    }
                    for i in 0..3 {
                        let (sigma, def) = pick_sigma(
                            avg.integrated_angle_sem_rad.map(|v| v[i]),
                            defaults.angle_rad,
                        );
                        obs.push(Observation {
                            step: k,
                            kind: ObsKind::TurnAngle(i),
                            value: angle[i],
                            sigma,
                            default_sigma: def,
                        });
                    }
                }
                _ => {
                    for i in 0..3 {
                        let (sigma, def) =
                            pick_sigma(avg.omega_sem_rad_s.map(|v| v[i]), defaults.gyro_rad_s);
                        obs.push(Observation {
                            step: k,
                            kind: ObsKind::GyroMean(i),
                            value: avg.omega_rad_s[i],
                            sigma,
                            default_sigma: def,
                        });
                    }
                    for i in 0..3 {
                        let (sigma, def) =
                            pick_sigma(avg.f_sem_m_s2.map(|v| v[i]), defaults.accel_m_s2);
                        obs.push(Observation {
                            step: k,
                            kind: ObsKind::AccelMean(i),
                            value: avg.f_m_s2[i],
                            sigma,
                            default_sigma: def,
                        });
                    }
                }
            }
            steps.push(ms);
            labels.push(step.label().to_string());
        }
        if steps.len() < 2 {
            return Err(Error::input(
                Location::field("steps"),
                format!(
                    "a calibration needs at least two procedure steps; the dataset has {}",
                    steps.len()
                ),
            ));
        }
        if obs.iter().any(|o| !o.value.is_finite()) {
            return Err(Error::input(
                Location::field("steps"),
                "a step average is not finite",
            ));
        }
        Ok((Model::new(options, steps, labels, site), obs))
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// Parameter names, in order.
    pub fn names(&self) -> Vec<String> {
        self.params.iter().map(|p| p.name()).collect()
    }

    /// The prior (starting) parameter vector: zero errors, the site latitude.
    pub fn prior(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.n_params(),
            self.params.iter().map(|p| match p {
                ParamKind::Latitude => self.site.latitude_rad,
                _ => 0.0,
            }),
        )
    }

    /// Decode a parameter vector.
    pub fn decode(&self, theta: &DVector<f64>) -> ModelState {
        let mut st = ModelState {
            errors: SensorErrors {
                gyro: TriadErrors::zero(),
                accel: TriadErrors::zero(),
                gyro_g_sensitivity: Matrix3::zeros(),
            },
            tilt_rad: [0.0; 2],
            heading_offset_rad: 0.0,
            mount_rad: [0.0; 2],
            latitude_rad: self.site.latitude_rad,
        };
        for (p, &v) in self.params.iter().zip(theta.iter()) {
            match *p {
                ParamKind::GyroBias(i) => st.errors.gyro.bias[i] = v,
                ParamKind::GyroScale(i) => st.errors.gyro.m[(i, i)] = v,
                ParamKind::AccelBias(i) => st.errors.accel.bias[i] = v,
                ParamKind::AccelScale(i) => st.errors.accel.m[(i, i)] = v,
                ParamKind::TiltX => st.tilt_rad[0] = v,
                ParamKind::TiltY => st.tilt_rad[1] = v,
                ParamKind::HeadingOffset => st.heading_offset_rad = v,
                ParamKind::MountX => st.mount_rad[0] = v,
                ParamKind::MountY => st.mount_rad[1] = v,
                ParamKind::AccelCross(i, j) => st.errors.accel.m[(i, j)] = v,
                ParamKind::GyroCross(i, j) => st.errors.gyro.m[(i, j)] = v,
                ParamKind::GyroGSens(i, j) => st.errors.gyro_g_sensitivity[(i, j)] = v,
                ParamKind::Latitude => st.latitude_rad = v,
            }
        }
        st
    }

    /// Encode sensor errors and nuisance values into a parameter vector
    /// (terms the model does not fit are dropped).
    pub fn encode(&self, st: &ModelState) -> DVector<f64> {
        DVector::from_iterator(
            self.n_params(),
            self.params.iter().map(|p| match *p {
                ParamKind::GyroBias(i) => st.errors.gyro.bias[i],
                ParamKind::GyroScale(i) => st.errors.gyro.m[(i, i)],
                ParamKind::AccelBias(i) => st.errors.accel.bias[i],
                ParamKind::AccelScale(i) => st.errors.accel.m[(i, i)],
                ParamKind::TiltX => st.tilt_rad[0],
                ParamKind::TiltY => st.tilt_rad[1],
                ParamKind::HeadingOffset => st.heading_offset_rad,
                ParamKind::MountX => st.mount_rad[0],
                ParamKind::MountY => st.mount_rad[1],
                ParamKind::AccelCross(i, j) => st.errors.accel.m[(i, j)],
                ParamKind::GyroCross(i, j) => st.errors.gyro.m[(i, j)],
                ParamKind::GyroGSens(i, j) => st.errors.gyro_g_sensitivity[(i, j)],
                ParamKind::Latitude => st.latitude_rad,
            }),
        )
    }

    /// Propagate an ENU vector through the attitude chain of a step to the
    /// body frame, with derivatives. `stage3` is the table stage (heading
    /// rotation, projection on the table axis for rate segments, or the
    /// mean over a table turn); `add_platform` is added in the platform
    /// frame after it (the table rate).
    fn propagate(
        st: &ModelState,
        face: Face,
        table_rad: f64,
        v_n: &Vector3<f64>,
        dv_n_dlat: &Vector3<f64>,
        stage3: &Stage3,
        add_platform: &Vector3<f64>,
    ) -> Propagated {
        let ex = Vector3::x();
        let ey = Vector3::y();
        let ez = Vector3::z();
        let f1 = rot_x(st.tilt_rad[0]);
        let f2 = rot_y(st.tilt_rad[1]);
        let f3 = rot_z(-(table_rad + st.heading_offset_rad));
        let f4 = rot_x(st.mount_rad[0]);
        let f5 = rot_y(st.mount_rad[1]);
        let pbt = face.r_pb().transpose();
        let pz = ez * ez.transpose();
        let s3 = |u: &Vector3<f64>| match stage3 {
            Stage3::Heading => f3.transpose() * u,
            Stage3::Project => pz * u,
            Stage3::HeadingThen(m) => m * (f3.transpose() * u),
        };
        let tail = |u3: &Vector3<f64>| pbt * f5.transpose() * f4.transpose() * u3;
        let u1 = f1.transpose() * v_n;
        let u2 = f2.transpose() * u1;
        let u3 = s3(&u2) + add_platform;
        let u4 = f4.transpose() * u3;
        let u5 = f5.transpose() * u4;
        let v = pbt * u5;
        let mut d = [Vector3::zeros(); N_ATT];
        // d(Fᵀu)/dθ = −[e×] Fᵀ u for F = exp(θ[e×]).
        let du1 = -ex.cross(&u1);
        d[0] = tail(&s3(&(f2.transpose() * du1)));
        let du2 = -ey.cross(&u2);
        d[1] = tail(&s3(&du2));
        // h = −(table + ψ₀): d/dψ₀ = −d/dh, d(F3ᵀu)/dh = −[e_z×]F3ᵀu.
        match stage3 {
            Stage3::Heading => d[2] = tail(&ez.cross(&(f3.transpose() * u2))),
            Stage3::HeadingThen(m) => d[2] = tail(&(m * ez.cross(&(f3.transpose() * u2)))),
            Stage3::Project => {}
        }
        d[3] = pbt * f5.transpose() * (-ex.cross(&u4));
        d[4] = pbt * (-ey.cross(&u5));
        let w1 = f2.transpose() * f1.transpose() * dv_n_dlat;
        d[5] = tail(&s3(&w1));
        Propagated { v, d }
    }

    /// Predicted outputs of step `k` (gyro then accel for static and rate
    /// steps, the integrated angle for turns) and their derivatives with
    /// respect to the parameter vector (rows: outputs, columns: params).
    pub fn predict_step(&self, theta: &DVector<f64>, k: usize) -> (Vec<f64>, DMatrix<f64>) {
        self.predict_step_opt(theta, k, true)
    }

    /// [`Self::predict_step`], skipping the Jacobian (0 × 0) when `with_jac`
    /// is false.
    fn predict_step_opt(
        &self,
        theta: &DVector<f64>,
        k: usize,
        with_jac: bool,
    ) -> (Vec<f64>, DMatrix<f64>) {
        let st = self.decode(theta);
        let n = self.n_params();
        let lat = st.latitude_rad;
        let w_n = Vector3::new(0.0, lat.cos(), lat.sin()) * EARTH_RATE_RAD_S;
        let dw_n = Vector3::new(0.0, -lat.sin(), lat.cos()) * EARTH_RATE_RAD_S;
        let f_n = Vector3::new(0.0, 0.0, self.site.gravity_m_s2);
        let zero = Vector3::zeros();
        let im_g = Matrix3::identity() + st.errors.gyro.m;
        let im_a = Matrix3::identity() + st.errors.accel.m;
        let gs = st.errors.gyro_g_sensitivity;
        let step = &self.steps[k];
        match step {
            ModelStep::Static { .. } | ModelStep::Rate { .. } => {
                let (face, project, rate, table) = match step {
                    ModelStep::Rate { face, rate_rad_s } => {
                        (*face, Stage3::Project, *rate_rad_s, 0.0)
                    }
                    ModelStep::Static { face, table_rad } => {
                        (*face, Stage3::Heading, 0.0, *table_rad)
                    }
                    ModelStep::Turn {
                        face, table_rad, ..
                    } => (*face, Stage3::Heading, 0.0, *table_rad),
                };
                let w = Self::propagate(
                    &st,
                    face,
                    table,
                    &w_n,
                    &dw_n,
                    &project,
                    &(Vector3::z() * rate),
                );
                let f = Self::propagate(&st, face, table, &f_n, &zero, &project, &zero);
                let wm = st.errors.gyro.bias + im_g * w.v + gs * f.v;
                let fm = st.errors.accel.bias + im_a * f.v;
                let mut jac = DMatrix::zeros(if with_jac { 6 } else { 0 }, n);
                for (c, p) in self.params.iter().enumerate().filter(|_| with_jac) {
                    let (dw, df): (Vector3<f64>, Vector3<f64>) = match *p {
                        ParamKind::GyroBias(i) => (unit(i), zero),
                        ParamKind::GyroScale(i) => (unit(i) * w.v[i], zero),
                        ParamKind::GyroCross(i, j) => (unit(i) * w.v[j], zero),
                        ParamKind::GyroGSens(i, j) => (unit(i) * f.v[j], zero),
                        ParamKind::AccelBias(i) => (zero, unit(i)),
                        ParamKind::AccelScale(i) => (zero, unit(i) * f.v[i]),
                        ParamKind::AccelCross(i, j) => (zero, unit(i) * f.v[j]),
                        ParamKind::TiltX => att(&im_g, &gs, &im_a, &w, &f, 0),
                        ParamKind::TiltY => att(&im_g, &gs, &im_a, &w, &f, 1),
                        ParamKind::HeadingOffset => att(&im_g, &gs, &im_a, &w, &f, 2),
                        ParamKind::MountX => att(&im_g, &gs, &im_a, &w, &f, 3),
                        ParamKind::MountY => att(&im_g, &gs, &im_a, &w, &f, 4),
                        ParamKind::Latitude => att(&im_g, &gs, &im_a, &w, &f, 5),
                    };
                    for i in 0..3 {
                        jac[(i, c)] = dw[i];
                        jac[(3 + i, c)] = df[i];
                    }
                }
                (vec![wm[0], wm[1], wm[2], fm[0], fm[1], fm[2]], jac)
            }
            ModelStep::Turn {
                face,
                table_rad,
                axis,
                angle_rad,
                duration_s,
                mean_cos,
                mean_sin,
            } => {
                let t = *duration_s;
                let up_b = face.r_pb().transpose() * Vector3::z();
                let along = axis.dot(&up_b);
                // Integrated true rate (wi) and specific force (fi) over the
                // turn, with derivatives for the attitude parameters.
                let (wi, dwi, fi, dfi) = if along.abs() > 0.5 {
                    // A turn about the face's (vertical) axis is a table
                    // rotation by Δ about the (tilted) table axis.
                    let delta = angle_rad * along.signum();
                    let mbar =
                        profile_mean_rotation(&Vector3::z(), *mean_cos, mean_sin * along.signum());
                    let stage = Stage3::HeadingThen(mbar.transpose());
                    let add = Vector3::z() * (delta / t);
                    let w = Self::propagate(&st, *face, *table_rad, &w_n, &dw_n, &stage, &add);
                    let f = Self::propagate(&st, *face, *table_rad, &f_n, &zero, &stage, &zero);
                    (w.v * t, w.d.map(|d| d * t), f.v * t, f.d.map(|d| d * t))
                } else {
                    // A turn about a horizontal body axis: R_nb(t) = R₀ Rot(a, θ(t)).
                    let mbar_t = profile_mean_rotation(axis, *mean_cos, *mean_sin).transpose() * t;
                    let w0 = Self::propagate(
                        &st,
                        *face,
                        *table_rad,
                        &w_n,
                        &dw_n,
                        &Stage3::Heading,
                        &zero,
                    );
                    let f0 = Self::propagate(
                        &st,
                        *face,
                        *table_rad,
                        &f_n,
                        &zero,
                        &Stage3::Heading,
                        &zero,
                    );
                    (
                        axis * *angle_rad + mbar_t * w0.v,
                        w0.d.map(|d| mbar_t * d),
                        mbar_t * f0.v,
                        f0.d.map(|d| mbar_t * d),
                    )
                };
                let tatt = |a: usize| im_g * dwi[a] + gs * dfi[a];
                let th = st.errors.gyro.bias * t + im_g * wi + gs * fi;
                let mut jac = DMatrix::zeros(if with_jac { 3 } else { 0 }, n);
                for (c, p) in self.params.iter().enumerate().filter(|_| with_jac) {
                    let dth: Vector3<f64> = match *p {
                        ParamKind::GyroBias(i) => unit(i) * t,
                        ParamKind::GyroScale(i) => unit(i) * wi[i],
                        ParamKind::GyroCross(i, j) => unit(i) * wi[j],
                        ParamKind::GyroGSens(i, j) => unit(i) * fi[j],
                        ParamKind::AccelBias(_)
                        | ParamKind::AccelScale(_)
                        | ParamKind::AccelCross(..) => zero,
                        ParamKind::TiltX => tatt(0),
                        ParamKind::TiltY => tatt(1),
                        ParamKind::HeadingOffset => tatt(2),
                        ParamKind::MountX => tatt(3),
                        ParamKind::MountY => tatt(4),
                        ParamKind::Latitude => tatt(5),
                    };
                    for i in 0..3 {
                        jac[(i, c)] = dth[i];
                    }
                }
                (vec![th[0], th[1], th[2]], jac)
            }
        }
    }

    /// Predicted value of every observation and the Jacobian (rows follow
    /// `obs`), unweighted, SI.
    pub fn predict(
        &self,
        theta: &DVector<f64>,
        obs: &[Observation],
    ) -> (DVector<f64>, DMatrix<f64>) {
        let n = self.n_params();
        let mut pred = DVector::zeros(obs.len());
        let mut jac = DMatrix::zeros(obs.len(), n);
        let mut cache: Vec<Option<(Vec<f64>, DMatrix<f64>)>> = vec![None; self.steps.len()];
        for (r, o) in obs.iter().enumerate() {
            if cache[o.step].is_none() {
                cache[o.step] = Some(self.predict_step(theta, o.step));
            }
            let (vals, j) = cache[o.step].as_ref().expect("filled above");
            let row = match o.kind {
                ObsKind::GyroMean(i) | ObsKind::TurnAngle(i) => i,
                ObsKind::AccelMean(i) => 3 + i,
            };
            pred[r] = vals[row];
            jac.row_mut(r).copy_from(&j.row(row));
        }
        (pred, jac)
    }

    /// Weighted residuals `(predicted − measured)/σ` only.
    pub fn residuals(&self, theta: &DVector<f64>, obs: &[Observation]) -> DVector<f64> {
        let mut cache: Vec<Option<Vec<f64>>> = vec![None; self.steps.len()];
        let mut r = DVector::zeros(obs.len());
        for (i, o) in obs.iter().enumerate() {
            if cache[o.step].is_none() {
                cache[o.step] = Some(self.predict_step_opt(theta, o.step, false).0);
            }
            let vals = cache[o.step].as_ref().expect("filled above");
            let row = match o.kind {
                ObsKind::GyroMean(a) | ObsKind::TurnAngle(a) => a,
                ObsKind::AccelMean(a) => 3 + a,
            };
            r[i] = (vals[row] - o.value) / o.sigma;
        }
        r
    }

    /// Weighted residuals `(predicted − measured)/σ` and the weighted Jacobian.
    pub fn weighted(
        &self,
        theta: &DVector<f64>,
        obs: &[Observation],
    ) -> (DVector<f64>, DMatrix<f64>) {
        let (pred, mut jac) = self.predict(theta, obs);
        let mut r = DVector::zeros(obs.len());
        for (i, o) in obs.iter().enumerate() {
            r[i] = (pred[i] - o.value) / o.sigma;
            let inv = 1.0 / o.sigma;
            jac.row_mut(i).scale_mut(inv);
        }
        (r, jac)
    }

    /// Noise-free step averages for a state: what an IMU with these errors
    /// would output (used by `plan` and by tests). Turns get their
    /// integrated angle; the labels are the model's.
    pub fn synthesize(&self, st: &ModelState) -> Vec<StepAverage> {
        // Evaluate with a full model so that the output reflects all of
        // `st`, whatever terms this model fits.
        let full = Model::new(
            ModelOptions {
                kind: ModelKind::Full,
                g_sensitivity: true,
                latitude: LatitudeMode::Free,
            },
            self.steps.clone(),
            self.labels.clone(),
            self.site,
        );
        let theta_full = full.encode(st);
        (0..self.steps.len())
            .map(|k| {
                let (vals, _) = full.predict_step(&theta_full, k);
                let label = self.labels[k].clone();
                match &self.steps[k] {
                    ModelStep::Turn { duration_s, .. } => {
                        let mut a =
                            StepAverage::from_means(label, Vector3::zeros(), Vector3::zeros());
                        a.integrated_angle_rad = Some(Vector3::new(vals[0], vals[1], vals[2]));
                        a.duration_s = *duration_s;
                        a
                    }
                    _ => StepAverage::from_means(
                        label,
                        Vector3::new(vals[0], vals[1], vals[2]),
                        Vector3::new(vals[3], vals[4], vals[5]),
                    ),
                }
            })
            .collect()
    }
}

fn pick_sigma(sem: Option<f64>, default: f64) -> (f64, bool) {
    match sem {
        Some(s) if s.is_finite() && s > 0.0 => (s, false),
        _ => (default, true),
    }
}

fn unit(i: usize) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[i] = 1.0;
    v
}

fn att(
    im_g: &Matrix3<f64>,
    gs: &Matrix3<f64>,
    im_a: &Matrix3<f64>,
    w: &Propagated,
    f: &Propagated,
    a: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    (im_g * w.d[a] + gs * f.d[a], im_a * f.d[a])
}

/// Earth rate Ω, rad/s (re-exported for the model's users).
pub const OMEGA_RAD_S: f64 = EARTH_RATE_RAD_S;
