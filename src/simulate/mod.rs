//! IMU simulator: one session of a rotation-table procedure on one IMU
//! instance ([`crate::sensor::imu`]), as averages in memory ([`simulate_session`],
//! for Monte Carlo) or as a dataset on disk ([`write_dataset`]: per-step
//! CSVs, `dataset.toml`, `truth.json`). A free-positions procedure runs as
//! a hand-held session ([`handheld`]: random attitudes joined by smooth
//! motions, one continuous log for the static-interval detector).
//!
//! # Frames and model
//! ENU navigation frame, body = accelerometer axes, SI units. The attitude
//! of step k follows the calibration model (`docs/method.md`,
//! "Frames"; [`crate::dataset::procedure`]):
//!
//! ```text
//! R_nb(t) = R_tilt · R_z(α(t)) · R_mount · R_pb(face),   α = −(table + ψ₀ + δψ_k)
//! ```
//!
//! `R_tilt = exp([(τ_E, τ_N, 0)×])` tilts the table axis, `ψ₀` is the table's
//! zero-heading offset (clockwise), `δψ_k` a per-step heading error (drawn
//! from the session seed), `R_mount = exp([m×])` the IMU's mounting on the
//! table top (platform frame). True body rate and specific force:
//! `ω = R_nbᵀ W_n + ω_table`, `f = R_nbᵀ (0, 0, γ)` with `W_n = Ω (0, cos φ,
//! sin φ)`. The IMU outputs (`crate::sensor::errors`)
//! `ω̃ = b_g + (I + M_g) ω + G_g f + n_g`, `f̃ = b_a + (I + M_a) f + n_a`.
//!
//! * **Static** steps: constant attitude.
//! * **Rate** steps: `α(t) = α₀ + ρ t`, ρ the table rate (positive =
//!   counter-clockwise from above = right-handed about the up axis); the
//!   table rate seen in the body is `ρ · (R_mount R_pb)ᵀ e_z` — along the up
//!   body axis up to the mounting error. With a tilted table, f is not fixed
//!   in the body during a rate segment.
//! * **Turn** steps: the angle follows the smooth profile
//!   `θ(t) = A (t/D − sin(2π t/D)/(2π))` (rate `A/D·(1 − cos 2π t/D)`, zero
//!   at both ends), so the commanded rotation integrates to exactly `A`.
//!   A turn about the face's own (vertical) axis is a table rotation (about
//!   the table axis, mounting error included); a turn about a horizontal
//!   body axis rotates the body about that axis (`R_nb(t) = R_nb(0) ·
//!   R(axis, θ(t))`), as on a two-axis table or in hand-held Ferraris turns.
//!   No lever-arm (centripetal) acceleration is modelled: the IMU sits at
//!   the table's centre.
//!
//! Sampling: sample `k` of a step covers `[t_k, t_k + Δt)`; the commanded
//! rotation is integrated exactly over it, the Earth-rate and specific-force
//! terms at the interval's midpoint. Noise per axis: white (`N/√Δt` per
//! rate sample), bias instability as Gauss–Markov processes
//! ([`crate::sensor::imu`]), rate random walk, and quantisation of the increments
//! with the residual carried. In-run states (Gauss–Markov, random walk,
//! quantisation residual) run on continuously from step to step.
//!
//! # Random streams
//! `ChaCha8Rng::seed_from_u64(seed)`: stream 0 drives the noise and in-run
//! drift, stream 1 the per-step heading errors, stream 2 the attitudes of
//! hand-held sessions ([`handheld`]). The instance's constant
//! errors come from a separate instance seed ([`crate::sensor::imu`]). Same inputs
//! and seeds → the same numbers and, with fixed formatting (`{:.9e}`),
//! byte-identical files (sin/cos/exp/ln come from the platform libm, so
//! another libm may rarely differ in a last digit).

use crate::dataset::manifest::{
    ChannelSpec, Layout, Manifest, OutputKind, ProcedureRef, SamplesSpec, SiteSpec, StepSpec,
    FORMAT_VERSION,
};
use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::earth::{earth_rate_enu, normal_gravity_m_s2};
use crate::geo::frames::{rotation_about, rotation_from_vector};
use crate::io::number_format::{exponent, push_exponent, push_fixed};
use crate::sensor::average::StepAverage;
use crate::sensor::errors::SensorErrors;
use crate::sensor::imu::{gm_sigma_for_flicker, ImuInstance, InstanceFile};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::io::Write;
use std::path::{Path, PathBuf};

pub mod handheld;
pub mod lot;
pub mod space;

/// Dwell of a static step when neither the procedure nor the config gives one, s.
pub const DEFAULT_DWELL_S: f64 = 60.0;
/// Duration of a rate segment without one, s.
pub const DEFAULT_RATE_DURATION_S: f64 = 72.0;
/// Duration of a turn without one, s.
pub const DEFAULT_TURN_DURATION_S: f64 = 20.0;
/// Format version of `truth.json`.
pub const TRUTH_FORMAT_VERSION: u32 = 1;

/// The table's nuisance errors (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TableErrors {
    /// Tilt of the table axis: small rotation about east and north, rad.
    pub tilt_rad: [f64; 2],
    /// Zero-heading offset ψ₀ (clockwise), rad.
    pub heading_offset_rad: f64,
    /// IMU mounting misalignment on the table top: small rotation vector in
    /// the platform frame, rad.
    pub mount_rad: [f64; 3],
    /// 1σ of the per-step heading (positioning) error, rad.
    pub heading_error_sigma_rad: f64,
    /// 1σ per axis of a random placement error of each static position, rad:
    /// a small rotation (rotation vector, independent normal components) of
    /// the IMU on the table top, drawn afresh for every static step — an
    /// IMU held or pressed by hand instead of clamped to a precise table.
    /// Zero (and omitted from `truth.json`) for a table session.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub placement_error_sigma_rad: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Everything a session needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The procedure run (already re-oriented if wanted).
    pub procedure: Procedure,
    /// How the procedure was named (shipped name or path), for the manifest.
    pub procedure_ref: ProcedureRef,
    /// The IMU unit.
    pub imu: ImuInstance,
    /// Site latitude, rad.
    pub latitude_rad: f64,
    /// Height, m.
    pub height_m: f64,
    /// Gravity override, m/s² (default: Somigliana normal gravity).
    pub gravity_m_s2: Option<f64>,
    /// Site name (manifest).
    pub site_name: String,
    /// Table nuisance errors.
    pub table: TableErrors,
    /// Session seed (noise, in-run drift, per-step heading errors).
    pub seed: u64,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Override of every static dwell, s.
    pub dwell_s: Option<f64>,
    /// Rate or increment output (files only; averages are always rates).
    pub output: OutputKind,
    /// Write `.csv.gz` instead of `.csv`.
    pub gzip: bool,
    /// A hand-held session of a free-positions procedure ([`handheld`]):
    /// random attitudes with motions between them, one continuous log.
    /// `None`: the procedure's steps on a table.
    pub handheld: Option<handheld::Handheld>,
    /// The unit's identity and conditions written to the manifest
    /// (`serial`, `model`, `lot`, `[conditions]`; empty by default).
    pub identity: crate::dataset::conditions::UnitIdentity,
}

/// Gravity accepted by `--gravity-m-s2`, m/s² (wide enough for any
/// terrestrial site and a test of the normal-gravity model, narrow enough
/// that every product with it stays finite).
pub const GRAVITY_RANGE_M_S2: (f64, f64) = crate::geo::earth::SITE_GRAVITY_RANGE_M_S2;

/// Largest table tilt, mounting error or heading-error σ accepted, rad
/// (10°: far beyond a real table, inside the model's rotations).
pub const MAX_TABLE_ERROR_RAD: f64 = 10.0 * PI / 180.0;

impl SimConfig {
    /// A config with default site, table, rate (100 Hz) and output (rate).
    pub fn new(procedure: Procedure, imu: ImuInstance, latitude_rad: f64, seed: u64) -> Self {
        let procedure_ref = ProcedureRef {
            name: Some(procedure.name.clone()),
            path: None,
            up: None,
        };
        SimConfig {
            procedure,
            procedure_ref,
            imu,
            latitude_rad,
            height_m: 0.0,
            gravity_m_s2: None,
            site_name: "simulated".into(),
            table: TableErrors::default(),
            seed,
            rate_hz: 100.0,
            dwell_s: None,
            output: OutputKind::Rate,
            gzip: false,
            handheld: None,
            identity: Default::default(),
        }
    }

    /// The configuration that produced a truth record (to re-run a session
    /// in memory, e.g. with another seed).
    pub fn from_truth(t: &Truth) -> Result<SimConfig> {
        let imu = ImuInstance::from_file(&t.imu, Path::new("truth.json"))?;
        Ok(SimConfig {
            procedure: t.procedure.clone(),
            procedure_ref: t.procedure_ref.clone(),
            imu,
            latitude_rad: t.site.latitude_deg.to_radians(),
            height_m: t.site.height_m,
            gravity_m_s2: t.site.gravity_override.then_some(t.site.gravity_m_s2),
            site_name: t.site.name.clone(),
            table: t.table,
            seed: t.seed,
            rate_hz: t.rate_hz,
            dwell_s: t.dwell_s,
            output: t.output,
            gzip: t.gzip,
            handheld: t.handheld.as_ref().map(|h| h.config()),
            identity: Default::default(),
        })
    }

    /// Gravity magnitude used, m/s².
    pub fn gravity(&self) -> f64 {
        self.gravity_m_s2
            .unwrap_or_else(|| normal_gravity_m_s2(self.latitude_rad, self.height_m))
    }

    /// The documented ranges of the simulation's inputs (the reliability
    /// issue's R5: 1e300″ of mounting error wrote NaN into every sample).
    fn validate(&self) -> Result<()> {
        let bad = |option: &str, msg: String| Err(Error::input(Location::argument(option), msg));
        if let Some(h) = &self.handheld {
            handheld::validate(self, h)?;
        } else if !self.procedure.declares_faces() {
            return bad(
                "positions",
                format!(
                    "procedure '{}' has free positions without declared attitudes: simulate it as a hand-held session of a number of random positions, or use a procedure with faces (e.g. tumble-24)",
                    self.procedure.name
                ),
            );
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1e5) {
            return bad(
                "rate_hz",
                format!(
                    "{} is not a sample rate: expected 0 < R <= 100000 Hz",
                    self.rate_hz
                ),
            );
        }
        if !(self.latitude_rad.is_finite() && self.latitude_rad.abs() <= PI / 2.0) {
            return bad(
                "latitude_deg",
                "expected a latitude in [-90, 90] degrees".into(),
            );
        }
        let (h_lo, h_hi) = crate::geo::earth::SITE_HEIGHT_RANGE_M;
        if !(self.height_m.is_finite() && (h_lo..=h_hi).contains(&self.height_m)) {
            return bad(
                "height_m",
                format!("expected a site height from {h_lo} to {h_hi} m"),
            );
        }
        if let Some(g) = self.gravity_m_s2 {
            if !(g.is_finite() && (GRAVITY_RANGE_M_S2.0..=GRAVITY_RANGE_M_S2.1).contains(&g)) {
                return bad(
                    "gravity_m_s2",
                    format!(
                        "expected a gravity from {} to {} m/s² (Earth's surface spans 9.76 to 9.84)",
                        GRAVITY_RANGE_M_S2.0, GRAVITY_RANGE_M_S2.1
                    ),
                );
            }
        }
        if let Some(d) = self.dwell_s {
            if !(d.is_finite() && d > 0.0) {
                return bad(
                    "dwell_s",
                    format!("{d} is not a dwell: expected a positive number of seconds"),
                );
            }
        }
        let t = &self.table;
        let nums = [
            t.tilt_rad[0],
            t.tilt_rad[1],
            t.heading_offset_rad,
            t.mount_rad[0],
            t.mount_rad[1],
            t.mount_rad[2],
            t.heading_error_sigma_rad,
            t.placement_error_sigma_rad,
        ];
        if nums.iter().any(|v| !v.is_finite())
            || t.heading_error_sigma_rad < 0.0
            || t.placement_error_sigma_rad < 0.0
        {
            return bad(
                "table",
                "table errors must be finite (and the heading-error sigma >= 0)".into(),
            );
        }
        let arcsec = MAX_TABLE_ERROR_RAD.to_degrees() * 3600.0;
        for (option, v) in [
            (
                "table_tilt_arcsec",
                t.tilt_rad[0].abs().max(t.tilt_rad[1].abs()),
            ),
            (
                "mount_arcsec",
                t.mount_rad.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            ),
            ("heading_error_arcsec", t.heading_error_sigma_rad),
            ("placement_error_deg", t.placement_error_sigma_rad),
        ] {
            if v > MAX_TABLE_ERROR_RAD {
                let given = if option == "placement_error_deg" {
                    format!("{}°", exponent(v.to_degrees(), 4))
                } else {
                    format!("{}″", exponent(v.to_degrees() * 3600.0, 4))
                };
                return bad(
                    option,
                    format!(
                        "{given} is not a table or mounting error: expected at most {arcsec}″ (10°) per angle"
                    ),
                );
            }
        }
        if t.heading_offset_rad.abs() > 2.0 * PI {
            return bad(
                "heading_offset_deg",
                "expected a heading offset within ±360°".into(),
            );
        }
        Ok(())
    }

    /// Number of samples and duration (s) of each step.
    pub fn step_samples(&self) -> Result<Vec<u64>> {
        self.validate()?;
        let mut out = Vec::with_capacity(self.procedure.steps.len());
        for s in &self.procedure.steps {
            let d = match s {
                Step::Static { dwell_s, .. } => {
                    self.dwell_s.or(*dwell_s).unwrap_or(DEFAULT_DWELL_S)
                }
                Step::Rate { duration_s, .. } => duration_s.unwrap_or(DEFAULT_RATE_DURATION_S),
                Step::Turn { duration_s, .. } => duration_s.unwrap_or(DEFAULT_TURN_DURATION_S),
            };
            let n = (d * self.rate_hz).round();
            if !d.is_finite() || d <= 0.0 || !(2.0..=1e10).contains(&n) {
                return Err(Error::input(
                    Location::field(s.label().to_string()),
                    format!(
                        "step duration {d} s at {} Hz gives {n} samples: expected 2 to 1e10",
                        self.rate_hz
                    ),
                ));
            }
            out.push(n as u64);
        }
        Ok(out)
    }
}

/// The site as recorded in the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SiteTruth {
    /// Site name.
    pub name: String,
    /// Latitude, degrees.
    pub latitude_deg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Gravity magnitude used, m/s².
    pub gravity_m_s2: f64,
    /// `true` when gravity was given, `false` for Somigliana normal gravity.
    pub gravity_override: bool,
    /// Earth rate Ω, rad/s.
    pub earth_rate_rad_s: f64,
}

/// Constant errors in SI, matrices as rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorsTruth {
    /// Gyro bias, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Gyro `M_g` rows (scale on the diagonal), dimensionless.
    pub gyro_m: [[f64; 3]; 3],
    /// Gyro g-sensitivity `G_g` rows, (rad/s)/(m/s²).
    pub gyro_g_sensitivity_rad_s_per_m_s2: [[f64; 3]; 3],
    /// Accelerometer bias, m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// Accelerometer `M_a` rows (lower triangular), dimensionless.
    pub accel_m: [[f64; 3]; 3],
}

impl ErrorsTruth {
    /// From [`SensorErrors`].
    pub fn from_errors(e: &SensorErrors) -> Self {
        ErrorsTruth {
            gyro_bias_rad_s: e.gyro.bias.into(),
            gyro_m: rows(&e.gyro.m),
            gyro_g_sensitivity_rad_s_per_m_s2: rows(&e.gyro_g_sensitivity),
            accel_bias_m_s2: e.accel.bias.into(),
            accel_m: rows(&e.accel.m),
        }
    }
    /// Back to [`SensorErrors`].
    pub fn to_errors(&self) -> SensorErrors {
        let m = |r: &[[f64; 3]; 3]| Matrix3::from_fn(|i, j| r[i][j]);
        SensorErrors {
            gyro: crate::sensor::errors::TriadErrors {
                bias: self.gyro_bias_rad_s.into(),
                m: m(&self.gyro_m),
            },
            accel: crate::sensor::errors::TriadErrors {
                bias: self.accel_bias_m_s2.into(),
                m: m(&self.accel_m),
            },
            gyro_g_sensitivity: m(&self.gyro_g_sensitivity_rad_s_per_m_s2),
        }
    }
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// The truth of one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepTruth {
    /// Step label.
    pub label: String,
    /// `static`, `rate` or `turn`.
    pub kind: String,
    /// Face up.
    pub face: String,
    /// Commanded table angle at the start, degrees.
    pub table_deg: f64,
    /// The step's heading error δψ_k, rad.
    pub heading_error_rad: f64,
    /// Actual body→ENU rotation at the start of the step (rows).
    pub r_nb_start: [[f64; 3]; 3],
    /// Session time of the first sample, s.
    pub t_start_s: f64,
    /// Number of samples.
    pub samples: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Mean true body rate over the step (error-free gyro), rad/s.
    pub true_omega_mean_rad_s: [f64; 3],
    /// Mean true specific force (error-free accelerometer), m/s².
    pub true_f_mean_m_s2: [f64; 3],
    /// Mean output the IMU would give without noise or in-run drift, rad/s.
    pub expected_omega_mean_rad_s: [f64; 3],
    /// Likewise for the accelerometer, m/s².
    pub expected_f_mean_m_s2: [f64; 3],
    /// Mean of the realised in-run gyro drift (bias instability + rate
    /// random walk) over the step, rad/s.
    pub gyro_drift_mean_rad_s: [f64; 3],
    /// Mean of the realised accelerometer drift, m/s².
    pub accel_drift_mean_m_s2: [f64; 3],
    /// Turns: true body-frame rotation integrated over the step, rad.
    pub true_angle_rad: Option<[f64; 3]>,
}

/// Every true parameter of a session (`truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// `truth.json` format version (1).
    pub format_version: u32,
    /// strapcal version that wrote it.
    pub strapcal_version: String,
    /// The procedure as run (steps included).
    pub procedure: Procedure,
    /// How the procedure was named.
    pub procedure_ref: ProcedureRef,
    /// The site.
    pub site: SiteTruth,
    /// Session seed.
    pub seed: u64,
    /// The IMU instance in file form (file units).
    pub imu: InstanceFile,
    /// The instance's constant errors, SI.
    pub errors: ErrorsTruth,
    /// The noise model, SI (white: rad/√s, m/s/√s; bias instability B: rad/s,
    /// m/s²; random walk: rad/s/√s, m/s²/√s; quantisation: rad, m/s).
    pub noise: crate::sensor::imu::NoiseModel,
    /// Standard deviation of each bias-instability Gauss–Markov process,
    /// gyro (rad/s) and accelerometer (m/s²).
    pub gauss_markov_sigma: [f64; 2],
    /// Table nuisance errors.
    pub table: TableErrors,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// The dwell that overrode every static step's own, s (`--dwell-s`).
    pub dwell_s: Option<f64>,
    /// `rate` or `increment`.
    pub output: OutputKind,
    /// `true` when the step files are gzip-compressed.
    pub gzip: bool,
    /// Per-step truth (hand-held sessions: one step per static position,
    /// labelled as the detector labels them, `pos 01`, …).
    pub steps: Vec<StepTruth>,
    /// Hand-held sessions only: the attitudes, motions and their sample
    /// ranges ([`handheld::HandheldTruth`]). Absent for table sessions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handheld: Option<handheld::HandheldTruth>,
}

/// A simulated session: per-step averages and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// Per-step averages (rates, SI), in procedure order.
    pub averages: Vec<StepAverage>,
    /// The truth.
    pub truth: Truth,
}

/// The motion of one step: gives the ideal (error-free) body rate increment
/// and specific force over each sample interval.
struct Motion {
    kind: MotionKind,
    a: Matrix3<f64>,
    b: Matrix3<f64>,
    alpha0: f64,
    r0: Matrix3<f64>,
    w_n: Vector3<f64>,
    f_n: Vector3<f64>,
}

enum MotionKind {
    Static {
        w: Vector3<f64>,
        f: Vector3<f64>,
    },
    /// Table rotation: α(t) = α₀ + sign·θ(t).
    Table {
        profile: Profile,
        sign: f64,
    },
    /// Body rotation about a body axis.
    Body {
        profile: Profile,
        axis: Vector3<f64>,
    },
}

#[derive(Clone, Copy)]
enum Profile {
    Constant { rate: f64 },
    Smooth { angle: f64, duration: f64 },
}

impl Profile {
    fn theta(&self, t: f64) -> f64 {
        match *self {
            Profile::Constant { rate } => rate * t,
            Profile::Smooth { angle, duration } => {
                let x = t / duration;
                angle * (x - (2.0 * PI * x).sin() / (2.0 * PI))
            }
        }
    }
}

/// The rotation about the vertical by `alpha` rad, nalgebra's axis–angle
/// rotation (exactly `cos α`, `± sin α` and 1 for a coordinate axis).
fn rz(alpha: f64) -> Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), alpha).into_inner()
}

impl Motion {
    fn r_nb(&self, t: f64) -> Matrix3<f64> {
        match &self.kind {
            MotionKind::Static { .. } => self.r0,
            MotionKind::Table { profile, sign } => {
                self.a * rz(self.alpha0 + sign * profile.theta(t)) * self.b
            }
            MotionKind::Body { profile, axis } => self.r0 * rotation_about(axis, profile.theta(t)),
        }
    }

    /// Ideal body-rate increment (rad) and mean specific force (m/s²) over
    /// `[t, t + dt)`.
    #[inline]
    fn interval(&self, t: f64, dt: f64) -> (Vector3<f64>, Vector3<f64>) {
        match &self.kind {
            MotionKind::Static { w, f } => (w * dt, *f),
            MotionKind::Table { profile, sign } => {
                let r = self.r_nb(t + 0.5 * dt);
                let rt = r.transpose();
                let dth = sign * (profile.theta(t + dt) - profile.theta(t));
                let up_b = self.b.transpose().column(2).into_owned();
                (rt * self.w_n * dt + up_b * dth, rt * self.f_n)
            }
            MotionKind::Body { profile, axis } => {
                let r = self.r_nb(t + 0.5 * dt);
                let rt = r.transpose();
                let dth = profile.theta(t + dt) - profile.theta(t);
                (rt * self.w_n * dt + axis * dth, rt * self.f_n)
            }
        }
    }
}

/// The in-run noise generator of the six channels (gyro x,y,z, accel x,y,z).
///
/// Gauss–Markov process `p` (correlation time τ_p) is advanced every
/// `h_p = max(1, ⌊τ_p / (100 Δt)⌋)` samples with its exact discretisation
/// over `h_p Δt` (`x ← e^{−h Δt/τ} x + σ √(1 − e^{−2h Δt/τ}) w`) and held in
/// between: the hold is at most τ_p/100, so the process keeps its variance
/// and its Allan curve at τ > h_p Δt, while a session costs about six
/// normal draws per sample instead of thirty-six.
struct Noise {
    rng: ChaCha8Rng,
    dt: f64,
    white_sd: [f64; 6],
    gm_a: Vec<f64>,
    gm_b: Vec<[f64; 6]>,
    gm_x: Vec<[f64; 6]>,
    gm_hold: Vec<u64>,
    gm_left: Vec<u64>,
    gm_sum: [f64; 6],
    gm_on: [bool; 6],
    rw_sd: [f64; 6],
    rw_x: [f64; 6],
    rw_on: bool,
    q: [f64; 6],
    q_res: [f64; 6],
    gm_sigma: [f64; 2],
}

impl Noise {
    fn new(imu: &ImuInstance, dt: f64, seed: u64) -> Noise {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(0);
        let n = &imu.noise;
        let taus = &n.bias_instability_tau_s;
        let sg = gm_sigma_for_flicker(n.gyro.bias_instability, taus);
        let sa = gm_sigma_for_flicker(n.accel.bias_instability, taus);
        let sig = [sg, sg, sg, sa, sa, sa];
        let tri = |g: f64, a: f64| [g, g, g, a, a, a];
        let gm_hold: Vec<u64> = taus
            .iter()
            .map(|tc| ((tc / (100.0 * dt)).floor() as u64).max(1))
            .collect();
        let gm_a: Vec<f64> = taus
            .iter()
            .zip(&gm_hold)
            .map(|(tc, &h)| (-(h as f64) * dt / tc).exp())
            .collect();
        let gm_b: Vec<[f64; 6]> = gm_a
            .iter()
            .map(|a| {
                let k = (1.0 - a * a).sqrt();
                std::array::from_fn(|c| sig[c] * k)
            })
            .collect();
        let gm_on: [bool; 6] = std::array::from_fn(|c| sig[c] > 0.0);
        // Stationary start: each process begins at a draw from N(0, σ²).
        let mut gm_x = vec![[0.0; 6]; taus.len()];
        let mut gm_sum = [0.0; 6];
        for x in gm_x.iter_mut() {
            for c in 0..6 {
                if gm_on[c] {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    x[c] = sig[c] * z;
                    gm_sum[c] += x[c];
                }
            }
        }
        let rw_sd = tri(
            n.gyro.random_walk * dt.sqrt(),
            n.accel.random_walk * dt.sqrt(),
        );
        Noise {
            rng,
            dt,
            white_sd: tri(n.gyro.white / dt.sqrt(), n.accel.white / dt.sqrt()),
            gm_a,
            gm_b,
            gm_x,
            gm_left: gm_hold.clone(),
            gm_hold,
            gm_sum,
            gm_on,
            rw_on: rw_sd.iter().any(|v| *v > 0.0),
            rw_sd,
            rw_x: [0.0; 6],
            q: tri(n.gyro.quantization, n.accel.quantization),
            q_res: [0.0; 6],
            gm_sigma: [sg, sa],
        }
    }

    /// One sample: ideal output rates in, output rates and drift out.
    #[inline]
    fn apply(&mut self, ideal: &[f64; 6], out: &mut [f64; 6], drift: &mut [f64; 6]) {
        for c in 0..6 {
            let d = self.rw_x[c] + self.gm_sum[c];
            drift[c] = d;
            let mut v = ideal[c] + d;
            if self.white_sd[c] > 0.0 {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                v += self.white_sd[c] * z;
            }
            if self.q[c] > 0.0 {
                self.q_res[c] += v * self.dt;
                let inc = (self.q_res[c] / self.q[c]).round() * self.q[c];
                self.q_res[c] -= inc;
                v = inc / self.dt;
            }
            out[c] = v;
        }
        // Advance the in-run states.
        let mut changed = false;
        for p in 0..self.gm_x.len() {
            self.gm_left[p] -= 1;
            if self.gm_left[p] == 0 {
                self.gm_left[p] = self.gm_hold[p];
                for c in 0..6 {
                    if self.gm_on[c] {
                        let z: f64 = StandardNormal.sample(&mut self.rng);
                        self.gm_x[p][c] = self.gm_a[p] * self.gm_x[p][c] + self.gm_b[p][c] * z;
                        changed = true;
                    }
                }
            }
        }
        if changed {
            self.gm_sum = [0.0; 6];
            for x in &self.gm_x {
                for (sum, v) in self.gm_sum.iter_mut().zip(x) {
                    *sum += v;
                }
            }
        }
        if self.rw_on {
            for c in 0..6 {
                if self.rw_sd[c] > 0.0 {
                    let z: f64 = StandardNormal.sample(&mut self.rng);
                    self.rw_x[c] += self.rw_sd[c] * z;
                }
            }
        }
    }
}

/// Running per-channel statistics of one step: sums shifted by the first
/// sample (compensated), so no division per sample.
struct Stats {
    n: u64,
    shift: [f64; 6],
    sum: [f64; 6],
    comp: [f64; 6],
    sum2: [f64; 6],
    prev: [f64; 6],
    diff2: [f64; 6],
    drift_sum: [f64; 6],
    true_sum: [f64; 6],
}

impl Stats {
    fn new() -> Self {
        Stats {
            n: 0,
            shift: [0.0; 6],
            sum: [0.0; 6],
            comp: [0.0; 6],
            sum2: [0.0; 6],
            prev: [0.0; 6],
            diff2: [0.0; 6],
            drift_sum: [0.0; 6],
            true_sum: [0.0; 6],
        }
    }
    #[inline]
    fn push(&mut self, x: &[f64; 6], drift: &[f64; 6], truth: &[f64; 6]) {
        if self.n == 0 {
            self.shift = *x;
        }
        self.n += 1;
        for c in 0..6 {
            let d = x[c] - self.shift[c];
            // Kahan-compensated sum of the shifted values.
            let y = d - self.comp[c];
            let t = self.sum[c] + y;
            self.comp[c] = (t - self.sum[c]) - y;
            self.sum[c] = t;
            self.sum2[c] += d * d;
            let e = x[c] - self.prev[c];
            self.diff2[c] += e * e;
            self.prev[c] = x[c];
            self.drift_sum[c] += drift[c];
            self.true_sum[c] += truth[c];
        }
        if self.n == 1 {
            self.diff2 = [0.0; 6];
        }
    }
    fn mean(&self, c: usize) -> f64 {
        self.shift[c] + self.sum[c] / self.n as f64
    }
    /// Sample variance (n − 1).
    fn var(&self, c: usize) -> f64 {
        let n = self.n as f64;
        ((self.sum2[c] - self.sum[c] * self.sum[c] / n) / (n - 1.0)).max(0.0)
    }
    /// Sum of the samples.
    fn total(&self, c: usize) -> f64 {
        self.shift[c] * self.n as f64 + self.sum[c]
    }
}

/// Where samples go besides the statistics.
trait SampleSink {
    fn begin_step(&mut self, index: usize, label: &str) -> Result<()>;
    fn sample(&mut self, t_s: f64, values: &[f64; 6]) -> Result<()>;
    fn end_step(&mut self) -> Result<()>;
}

struct NoSink;
impl SampleSink for NoSink {
    fn begin_step(&mut self, _: usize, _: &str) -> Result<()> {
        Ok(())
    }
    fn sample(&mut self, _: f64, _: &[f64; 6]) -> Result<()> {
        Ok(())
    }
    fn end_step(&mut self) -> Result<()> {
        Ok(())
    }
}

fn build_motion(
    step: &Step,
    cfg: &SimConfig,
    heading_err: f64,
    placement_rad: Vector3<f64>,
    w_n: Vector3<f64>,
    f_n: Vector3<f64>,
    duration: f64,
) -> Motion {
    let t = &cfg.table;
    let a = rotation_from_vector(&Vector3::new(t.tilt_rad[0], t.tilt_rad[1], 0.0));
    let mut b = rotation_from_vector(&Vector3::from(t.mount_rad)) * step.face().r_pb();
    if placement_rad != Vector3::zeros() {
        b = rotation_from_vector(&placement_rad) * b;
    }
    let alpha0 = -(step.table_rad() + t.heading_offset_rad + heading_err);
    let r0 = a * rz(alpha0) * b;
    let kind = match step {
        Step::Static { .. } => MotionKind::Static {
            w: r0.transpose() * w_n,
            f: r0.transpose() * f_n,
        },
        Step::Rate { rate_deg_s, .. } => MotionKind::Table {
            profile: Profile::Constant {
                rate: rate_deg_s.to_radians(),
            },
            sign: 1.0,
        },
        Step::Turn {
            face,
            axis,
            angle_deg,
            ..
        } => {
            let profile = Profile::Smooth {
                angle: angle_deg.to_radians(),
                duration,
            };
            if *axis == face.axis {
                MotionKind::Table {
                    profile,
                    sign: if face.up { 1.0 } else { -1.0 },
                }
            } else {
                MotionKind::Body {
                    profile,
                    axis: axis.unit(),
                }
            }
        }
    };
    Motion {
        kind,
        a,
        b,
        alpha0,
        r0,
        w_n,
        f_n,
    }
}

/// The sensor model applied to one segment: the constant errors and the
/// in-run noise generator.
struct SensorModel<'a> {
    errors: &'a SensorErrors,
    i_mg: Matrix3<f64>,
    i_ma: Matrix3<f64>,
    noise: &'a mut Noise,
}

/// Generate the `n` samples of one motion segment starting at session
/// sample `t_session`: ideal inputs → sensor errors → noise, into `sink`;
/// returns the segment's running statistics.
fn emit<S: SampleSink>(
    motion: &Motion,
    n: u64,
    dt: f64,
    t_session: u64,
    model: SensorModel<'_>,
    sink: &mut S,
) -> Result<Stats> {
    let e = model.errors;
    let (i_mg, i_ma) = (model.i_mg, model.i_ma);
    let noise = model.noise;
    let mut st = Stats::new();
    let mut out = [0.0; 6];
    let mut drift = [0.0; 6];
    let (w_static, f_static) = match &motion.kind {
        MotionKind::Static { w, f } => (Some(*w), Some(*f)),
        _ => (None, None),
    };
    let static_ideal = w_static.zip(f_static).map(|(w, f)| {
        let wm = e.gyro.bias + i_mg * w + e.gyro_g_sensitivity * f;
        let fm = e.accel.bias + i_ma * f;
        (
            [wm.x, wm.y, wm.z, fm.x, fm.y, fm.z],
            [w.x, w.y, w.z, f.x, f.y, f.z],
        )
    });
    for i in 0..n {
        let t = i as f64 * dt;
        let (ideal, truth) = match static_ideal {
            Some(v) => v,
            None => {
                let (dth, f) = motion.interval(t, dt);
                let w = dth / dt;
                let wm = e.gyro.bias + i_mg * w + e.gyro_g_sensitivity * f;
                let fm = e.accel.bias + i_ma * f;
                (
                    [wm.x, wm.y, wm.z, fm.x, fm.y, fm.z],
                    [w.x, w.y, w.z, f.x, f.y, f.z],
                )
            }
        };
        noise.apply(&ideal, &mut out, &mut drift);
        st.push(&out, &drift, &truth);
        sink.sample((t_session + i) as f64 * dt, &out)?;
    }
    Ok(st)
}

fn kind_name(s: &Step) -> &'static str {
    match s {
        Step::Static { .. } => "static",
        Step::Rate { .. } => "rate",
        Step::Turn { .. } => "turn",
    }
}

/// Run the session through `sink`; `progress` is called with the number of
/// samples done after each step.
fn run<S: SampleSink>(
    cfg: &SimConfig,
    sink: &mut S,
    progress: &mut dyn FnMut(u64),
) -> Result<Session> {
    cfg.validate()?;
    let counts = cfg.step_samples()?;
    let dt = 1.0 / cfg.rate_hz;
    let g = cfg.gravity();
    let w_n = earth_rate_enu(cfg.latitude_rad);
    let f_n = Vector3::new(0.0, 0.0, g);
    let e = &cfg.imu.errors;
    let i_mg = Matrix3::identity() + e.gyro.m;
    let i_ma = Matrix3::identity() + e.accel.m;
    let mut noise = Noise::new(&cfg.imu, dt, cfg.seed);
    let mut table_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    table_rng.set_stream(1);
    let mut averages = Vec::with_capacity(counts.len());
    let mut steps = Vec::with_capacity(counts.len());
    let mut t_session = 0u64;
    let mut done = 0u64;
    for (k, (step, &n)) in cfg.procedure.steps.iter().zip(&counts).enumerate() {
        let z: f64 = StandardNormal.sample(&mut table_rng);
        let heading_err = cfg.table.heading_error_sigma_rad * z;
        // Drawn only when asked for, so that table sessions keep their
        // random streams (and shipped data their bytes).
        let placement = if cfg.table.placement_error_sigma_rad > 0.0 && step.is_static() {
            let mut v = [0.0; 3];
            for x in v.iter_mut() {
                let z: f64 = StandardNormal.sample(&mut table_rng);
                *x = cfg.table.placement_error_sigma_rad * z;
            }
            Vector3::from(v)
        } else {
            Vector3::zeros()
        };
        let duration = n as f64 * dt;
        let motion = build_motion(step, cfg, heading_err, placement, w_n, f_n, duration);
        sink.begin_step(k, step.label())?;
        let model = SensorModel {
            errors: e,
            i_mg,
            i_ma,
            noise: &mut noise,
        };
        let st = emit(&motion, n, dt, t_session, model, sink)?;
        sink.end_step()?;
        done += n;
        progress(done);
        // Averages.
        let nf = n as f64;
        let mean = Vector3::new(st.mean(0), st.mean(1), st.mean(2));
        let fmean = Vector3::new(st.mean(3), st.mean(4), st.mean(5));
        let sem = |c: usize| -> f64 {
            if step.is_static() {
                st.var(c).sqrt() / nf.sqrt()
            } else {
                // Motion makes the plain standard deviation meaningless:
                // estimate the white noise from successive differences.
                (st.diff2[c] / (2.0 * (nf - 1.0))).sqrt() / nf.sqrt()
            }
        };
        let mut avg = StepAverage::from_means(step.label(), mean, fmean);
        avg.omega_sem_rad_s = Some(Vector3::new(sem(0), sem(1), sem(2)));
        avg.f_sem_m_s2 = Some(Vector3::new(sem(3), sem(4), sem(5)));
        avg.count = n;
        avg.duration_s = duration;
        let true_mean: [f64; 6] = std::array::from_fn(|c| st.true_sum[c] / nf);
        let true_w = Vector3::new(true_mean[0], true_mean[1], true_mean[2]);
        let true_f = Vector3::new(true_mean[3], true_mean[4], true_mean[5]);
        let exp_w = e.gyro.bias + i_mg * true_w + e.gyro_g_sensitivity * true_f;
        let exp_f = e.accel.bias + i_ma * true_f;
        let mut true_angle = None;
        if matches!(step, Step::Turn { .. }) {
            avg.integrated_angle_rad =
                Some(Vector3::new(st.total(0), st.total(1), st.total(2)) * dt);
            avg.integrated_angle_sem_rad = Some(Vector3::new(sem(0), sem(1), sem(2)) * duration);
            true_angle = Some([
                true_w.x * duration,
                true_w.y * duration,
                true_w.z * duration,
            ]);
        }
        averages.push(avg);
        steps.push(StepTruth {
            label: step.label().to_string(),
            kind: kind_name(step).to_string(),
            face: step.face().to_string(),
            table_deg: step.table_rad().to_degrees(),
            heading_error_rad: heading_err,
            r_nb_start: rows(&motion.r_nb(0.0)),
            t_start_s: t_session as f64 * dt,
            samples: n,
            duration_s: duration,
            true_omega_mean_rad_s: true_w.into(),
            true_f_mean_m_s2: true_f.into(),
            expected_omega_mean_rad_s: exp_w.into(),
            expected_f_mean_m_s2: exp_f.into(),
            gyro_drift_mean_rad_s: std::array::from_fn(|c| st.drift_sum[c] / nf),
            accel_drift_mean_m_s2: std::array::from_fn(|c| st.drift_sum[3 + c] / nf),
            true_angle_rad: true_angle,
        });
        t_session += n;
    }
    let truth = Truth {
        format_version: TRUTH_FORMAT_VERSION,
        strapcal_version: env!("CARGO_PKG_VERSION").to_string(),
        procedure: cfg.procedure.clone(),
        procedure_ref: cfg.procedure_ref.clone(),
        site: SiteTruth {
            name: cfg.site_name.clone(),
            latitude_deg: cfg.latitude_rad.to_degrees(),
            height_m: cfg.height_m,
            gravity_m_s2: g,
            gravity_override: cfg.gravity_m_s2.is_some(),
            earth_rate_rad_s: crate::geo::earth::EARTH_RATE_RAD_S,
        },
        seed: cfg.seed,
        imu: cfg.imu.to_file(),
        errors: ErrorsTruth::from_errors(&cfg.imu.errors),
        noise: cfg.imu.noise.clone(),
        gauss_markov_sigma: noise.gm_sigma,
        table: cfg.table,
        rate_hz: cfg.rate_hz,
        dwell_s: cfg.dwell_s,
        output: cfg.output,
        gzip: cfg.gzip,
        steps,
        handheld: None,
    };
    Ok(Session { averages, truth })
}

/// Simulate a session in memory: per-step averages (means and standard
/// errors from the generated samples, integrated angles for turns) and the
/// truth. No sample is stored; memory is constant in the session length.
///
/// # Errors
/// Bad configuration values (rate, latitude, durations), as input errors
/// naming the field.
///
/// # Examples
/// ```
/// use strapcal::sensor::imu::ImuPreset;
/// use strapcal::dataset::procedure::resolve;
/// use strapcal::simulate::{simulate_session, SimConfig};
/// let proc = resolve("six-position", std::path::Path::new(".")).unwrap();
/// let imu = ImuPreset::builtin("industrial-mems").unwrap().draw_instance(1);
/// let mut cfg = SimConfig::new(proc, imu, 50.45f64.to_radians(), 7);
/// cfg.dwell_s = Some(10.0);
/// let s = simulate_session(&cfg).unwrap();
/// assert_eq!(s.averages.len(), 6);
/// // +x up: the x accelerometer reads about +g.
/// assert!((s.averages[0].f_m_s2.x - 9.81).abs() < 0.05);
/// ```
pub fn simulate_session(cfg: &SimConfig) -> Result<Session> {
    if cfg.handheld.is_some() {
        return handheld::run(cfg, &mut NoSink, &mut |_| {});
    }
    run(cfg, &mut NoSink, &mut |_| {})
}

/// Total number of samples of a session.
pub fn total_samples(cfg: &SimConfig) -> Result<u64> {
    if let Some(h) = &cfg.handheld {
        cfg.validate()?;
        return Ok(handheld::segment_samples(cfg, h)?.iter().sum());
    }
    Ok(cfg.step_samples()?.iter().sum())
}

/// Writes per-step CSVs into a directory, or one continuous log
/// (`single`: its name relative to `dir`, opened at the first step and
/// closed by [`CsvSink::finish`]).
struct CsvSink {
    dir: PathBuf,
    single: Option<String>,
    gzip: bool,
    increment: bool,
    dt: f64,
    files: Vec<(String, String)>,
    writer: Option<Box<dyn Write>>,
    current: Option<PathBuf>,
    line: String,
    bytes: u64,
}

impl CsvSink {
    fn io(&self, e: std::io::Error) -> Error {
        Error::io(self.current.as_deref().unwrap_or(&self.dir), e)
    }
}

impl SampleSink for CsvSink {
    fn begin_step(&mut self, index: usize, label: &str) -> Result<()> {
        if self.single.is_some() && self.writer.is_some() {
            return Ok(());
        }
        let name = match &self.single {
            Some(name) => name.clone(),
            None => format!(
                "steps/step-{:02}.csv{}",
                index + 1,
                if self.gzip { ".gz" } else { "" }
            ),
        };
        let path = self.dir.join(&name);
        let f = std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?;
        let buf = std::io::BufWriter::with_capacity(1 << 16, f);
        let mut w: Box<dyn Write> = if self.gzip {
            // GzBuilder with no name and mtime 0: byte-identical archives.
            Box::new(
                flate2::GzBuilder::new()
                    .mtime(0)
                    .write(buf, flate2::Compression::new(6)),
            )
        } else {
            Box::new(buf)
        };
        w.write_all(b"t,gx,gy,gz,ax,ay,az\n")
            .map_err(|e| Error::io(&path, e))?;
        self.writer = Some(w);
        self.current = Some(path);
        self.files.push((label.to_string(), name));
        Ok(())
    }

    fn sample(&mut self, t_s: f64, v: &[f64; 6]) -> Result<()> {
        self.line.clear();
        let k = if self.increment { self.dt } else { 1.0 };
        push_fixed(&mut self.line, t_s, 6);
        for x in v {
            // `+ 0.0` turns −0 into 0.
            self.line.push(',');
            push_exponent(&mut self.line, x * k + 0.0, 9);
        }
        self.line.push('\n');
        self.bytes += self.line.len() as u64;
        let r = self
            .writer
            .as_mut()
            .map(|w| w.write_all(self.line.as_bytes()));
        match r {
            Some(Err(e)) => Err(self.io(e)),
            _ => Ok(()),
        }
    }

    fn end_step(&mut self) -> Result<()> {
        if self.single.is_some() {
            return Ok(());
        }
        self.finish()
    }
}

impl CsvSink {
    /// A sink writing into `dir` (per-step files, or the one log `single`).
    fn new(dir: &Path, cfg: &SimConfig, single: Option<String>) -> CsvSink {
        CsvSink {
            dir: dir.to_path_buf(),
            single,
            gzip: cfg.gzip,
            increment: cfg.output == OutputKind::Increment,
            dt: 1.0 / cfg.rate_hz,
            files: Vec::new(),
            writer: None,
            current: None,
            line: String::with_capacity(160),
            bytes: 0,
        }
    }

    /// Flush and close the open file.
    fn finish(&mut self) -> Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.flush().map_err(|e| self.io(e))?;
            drop(w);
        }
        Ok(())
    }
}

/// The manifest of a simulated dataset.
pub fn manifest(cfg: &SimConfig, files: &[(String, String)]) -> Manifest {
    let (gunit, aunit) = match cfg.output {
        OutputKind::Rate => ("rad/s", "m/s2"),
        OutputKind::Increment => ("rad", "m/s"),
    };
    let chan = |unit: &str, cols: [&str; 3]| ChannelSpec {
        output: cfg.output,
        unit: unit.to_string(),
        columns: cols.iter().map(|&c| c.into()).collect(),
        counts_scale: None,
        counts_offset: None,
        file: None,
        time_column: None,
        delimiter: None,
        header: None,
        skip_lines: None,
        absent: false,
        saturation: None,
    };
    Manifest {
        format_version: FORMAT_VERSION,
        imu: cfg.imu.name.clone(),
        imu_grade: cfg.imu.grade.map(|g| g.to_string()),
        tolerances: None,
        serial: cfg.identity.serial.clone(),
        model: cfg.identity.model.clone(),
        lot: cfg.identity.lot.clone(),
        conditions: cfg.identity.conditions.clone(),
        site: SiteSpec {
            name: cfg.site_name.clone(),
            latitude: Some(format!("{}", cfg.latitude_rad.to_degrees())),
            height_m: cfg.height_m,
            gravity_m_s2: cfg.gravity_m_s2,
        },
        procedure: cfg.procedure_ref.clone(),
        gyro: chan(gunit, ["gx", "gy", "gz"]),
        accel: chan(aunit, ["ax", "ay", "az"]),
        samples: SamplesSpec {
            rate_hz: Some(cfg.rate_hz),
            time_column: Some("t".into()),
            header: None,
            label_column: None,
            delimiter: None,
            skip_lines: None,
            format: None,
            topic: None,
            time: None,
            record: None,
            byte_order: None,
            skip_bytes: None,
            layout: Layout::PerStep,
            file: None,
            segmentation: None,
        },
        detect: None,
        steps: files
            .iter()
            .map(|(label, file)| StepSpec {
                label: label.clone(),
                file: Some(file.clone()),
                rows: None,
                time_s: None,
                column_label: None,
            })
            .collect(),
    }
}

/// Summary of a written dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Written {
    /// The dataset directory.
    pub out_dir: PathBuf,
    /// Files written, relative to `out_dir`.
    pub files: Vec<String>,
    /// Uncompressed bytes of sample text.
    pub sample_text_bytes: u64,
}

/// Write a session as a dataset: `dataset.toml`, `truth.json`,
/// `imu-instance.toml`, and `steps/step-NN.csv[.gz]` (header
/// `t,gx,gy,gz,ax,ay,az`; t in s; gyro rad/s or rad per sample, accel m/s²
/// or m/s per sample; `{:.9e}`). A hand-held session
/// ([`SimConfig::handheld`]) writes one continuous `log.csv[.gz]` with the
/// same header and formatting instead of `steps/` (manifest `layout =
/// "continuous"`, `segmentation = "auto"`), and `procedure.toml` when the
/// procedure is given by path or its `min_positions` was lowered to N.
///
/// Atomic ([`crate::io::atomic::StagedDir`]): everything goes into a
/// temporary directory next to `out_dir`, which is renamed into place at
/// the end; on failure nothing is left.
/// A non-empty `out_dir` is refused unless `force` (then it is replaced);
/// `inputs` (the IMU or procedure files) must not lie inside it.
/// `extra` files (name relative to `out_dir`, bytes) are written with the
/// dataset, inside the same atomic step (the CLI adds `README.md` and, for a
/// procedure given by path, `procedure.toml`).
pub fn write_dataset(
    cfg: &SimConfig,
    out_dir: &Path,
    force: bool,
    inputs: &[&Path],
    extra: &[(String, Vec<u8>)],
    progress: &mut dyn FnMut(u64),
) -> Result<(Session, Written)> {
    total_samples(cfg)?;
    let staged = crate::io::atomic::StagedDir::new(out_dir, inputs, force)?;
    let tmp = staged.dir().to_path_buf();
    let result = (|| -> Result<(Session, Written)> {
        let (session, m, sink, generated) = if cfg.handheld.is_some() {
            let mut sink = CsvSink::new(&tmp, cfg, Some(handheld::log_name(cfg.gzip)));
            let session = handheld::run(cfg, &mut sink, progress)?;
            sink.finish()?;
            let (m, generated) = handheld::manifest(cfg, &session.truth.procedure)?;
            (session, m, sink, generated)
        } else {
            staged.create_dir("steps")?;
            let mut sink = CsvSink::new(&tmp, cfg, None);
            let session = run(cfg, &mut sink, progress)?;
            let m = manifest(cfg, &sink.files);
            (session, m, sink, Vec::new())
        };
        let mut text = String::from(
            "# Simulated by `strapcal simulate`; the true parameters are in truth.json.\n",
        );
        text.push_str(&m.to_toml_string()?);
        let write = |name: &str, bytes: &[u8]| -> Result<()> {
            let p = tmp.join(name);
            std::fs::write(&p, bytes).map_err(|e| Error::io(&p, e))
        };
        write("dataset.toml", text.as_bytes())?;
        write(
            "truth.json",
            crate::io::json::to_json(&session.truth)?.as_bytes(),
        )?;
        write("imu-instance.toml", cfg.imu.to_toml_string()?.as_bytes())?;
        let mut files = vec![
            "dataset.toml".to_string(),
            "truth.json".into(),
            "imu-instance.toml".into(),
        ];
        for (name, bytes) in extra.iter().chain(&generated) {
            write(name, bytes)?;
            files.push(name.clone());
        }
        files.extend(sink.files.iter().map(|(_, f)| f.clone()));
        Ok((
            session,
            Written {
                out_dir: out_dir.to_path_buf(),
                files,
                sample_text_bytes: sink.bytes,
            },
        ))
    })();
    let out = result?;
    staged.publish()?;
    Ok(out)
}

/// Expected error-free outputs of each step of a procedure at a site
/// (level table, no mounting error, error-free IMU): mean true ω (rad/s),
/// mean f (m/s²) and, for turns, the true integrated body angle (rad).
/// Means of rate and turn steps are over the step's duration, sampled at
/// 100 Hz.
pub fn expected_true_outputs(
    procedure: &Procedure,
    latitude_rad: f64,
    gravity_m_s2: f64,
) -> Result<Vec<StepTruth>> {
    let imu = ImuInstance {
        name: "ideal".into(),
        preset: "ideal".into(),
        instance_seed: None,
        grade: None,
        errors: SensorErrors::zero(),
        noise: crate::sensor::imu::NoiseModel {
            gyro: crate::sensor::imu::TriadNoise {
                white: 0.0,
                bias_instability: 0.0,
                random_walk: 0.0,
                quantization: 0.0,
            },
            accel: crate::sensor::imu::TriadNoise {
                white: 0.0,
                bias_instability: 0.0,
                random_walk: 0.0,
                quantization: 0.0,
            },
            bias_instability_tau_s: vec![1.0],
        },
        sources: vec![],
    };
    let mut cfg = SimConfig::new(procedure.clone(), imu, latitude_rad, 0);
    cfg.gravity_m_s2 = Some(gravity_m_s2);
    // Static steps are constant: a few samples suffice.
    let mut p = procedure.clone();
    for s in p.steps.iter_mut() {
        if let Step::Static { dwell_s, .. } = s {
            *dwell_s = Some(0.02);
        }
    }
    cfg.procedure = p;
    Ok(simulate_session(&cfg)?.truth.steps)
}
