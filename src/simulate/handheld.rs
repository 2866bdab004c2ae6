//! Hand-held sessions of a free-positions procedure
//! ([`crate::dataset::procedure::FreePositions`]): the IMU held at rest in
//! `N` random attitudes, turned smoothly from each to the next, recorded as
//! one continuous log whose static positions the detector
//! ([`crate::dataset::detect`]) finds (`layout = "continuous"`,
//! `segmentation = "auto"`).
//!
//! # Frames and units
//! ENU navigation frame (x east, y north, z up), body = accelerometer axes;
//! `R_nb` maps body to ENU, the quaternion `q_nb = [w, x, y, z]` (Hamilton,
//! `w ≥ 0`) is the same rotation. SI inside: rad, rad/s, m/s², s.
//!
//! # Session
//! * **Attitudes.** Position `k`'s `q_nb,k` is a uniform random rotation
//!   (Haar measure on SO(3)): four standard normals normalised to the unit
//!   sphere S³ (Muller 1959; Shoemake 1992, "Uniform random rotations"),
//!   drawn from the session seed's stream 2. A draw within
//!   [`MIN_MOTION_ANGLE_DEG`] of the previous attitude is drawn again, so
//!   every motion is large enough to be seen (a uniform draw lands that
//!   close with probability `(θ − sin θ)/π ≈ 3·10⁻⁴`).
//! * **Static positions.** Constant attitude for the dwell: true body rate
//!   `ω = R_nbᵀ W_n` (Earth rate `W_n = Ω (0, cos φ, sin φ)`), specific
//!   force `f = R_nbᵀ (0, 0, γ)`.
//! * **Motions.** From `R_nb,k` to `R_nb,k+1` about the fixed body axis `u`
//!   of the relative rotation `R_nb,kᵀ R_nb,k+1 = R(u, A)`, `A ∈ [0, π]`,
//!   with the start–stop profile of the table turns
//!   ([`crate::calibrate::model::turn_profile`]):
//!   `R_nb(t) = R_nb,k · R(u, θ(t))`, `θ(t) = A p(t/T)`,
//!   `p(s) = s − sin(2πs)/(2π)` (rate `(A/T)(1 − cos 2πt/T)`, zero at both
//!   ends). True body rate `ω = u θ'(t) + R_nb(t)ᵀ W_n`. The rotation is
//!   about the IMU's own centre: no linear acceleration, no lever arm, so
//!   the specific force is gravity rotated into the body,
//!   `f = R_nb(t)ᵀ (0, 0, γ)`.
//! * **Sampling** as the table simulator ([`super`]): sample `i` covers
//!   `[t_i, t_i + Δt)`; the profile's increment `u (θ(t_i+Δt) − θ(t_i))` is
//!   exact, the Earth-rate term and `f` are taken at the interval's
//!   midpoint; rate output is the increment over `Δt` (the mean rate over
//!   the interval), increment output the increment itself.
//! * **Sensor errors and noise**: the same model and generator as table
//!   sessions (bias, scale, cross-axis, g-sensitivity, white noise, bias
//!   instability, random walk, quantisation; stream 0 of the session seed),
//!   running on continuously through positions and motions.
//!
//! * **Durations**: every hold `dwell_s` and every motion `motion_s`, or,
//!   with [`Handheld::dwell_range_s`] / [`Handheld::motion_range_s`], each
//!   drawn uniformly from its range (stream [`DURATION_STREAM`]).
//!
//! The detector needs no initial rest: its noise floor is a quantile of
//! the block noise over the whole log, which is mostly static.

use super::{
    emit, rows, Motion, MotionKind, Noise, Profile, SampleSink, SensorModel, Session, SimConfig,
    SiteTruth, StepTruth, Truth, TRUTH_FORMAT_VERSION,
};
use crate::dataset::manifest::{Layout, Manifest, ProcedureRef, Segmentation};
use crate::dataset::procedure::{free_position_label, Procedure};
use crate::error::{Error, Location, Result};
use crate::geo::earth::earth_rate_enu;
use crate::geo::frames::Face;
use crate::sensor::average::StepAverage;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Dwell of each position of a hand-held session without `dwell_s`, s.
pub const DEFAULT_HANDHELD_DWELL_S: f64 = 10.0;
/// Duration of each motion without one, s.
pub const DEFAULT_MOTION_S: f64 = 3.0;
/// Smallest rotation between consecutive attitudes, degrees (closer draws
/// are drawn again).
pub const MIN_MOTION_ANGLE_DEG: f64 = 10.0;
/// Random stream of the attitudes (stream 0: noise, 1: table heading errors).
pub const ATTITUDE_STREAM: u64 = 2;
/// Random stream of the hold and motion durations drawn from their ranges
/// ([`Handheld::dwell_range_s`], [`Handheld::motion_range_s`]).
pub const DURATION_STREAM: u64 = 3;
/// Most positions of one session.
pub const MAX_POSITIONS: usize = 100_000;
/// Longest motion accepted, s.
pub const MAX_MOTION_S: f64 = 3600.0;

/// The hand-held mode of a [`SimConfig`]: `positions` random attitudes,
/// each held for the config's dwell (default [`DEFAULT_HANDHELD_DWELL_S`]),
/// joined by motions of `motion_s` seconds; or, with ranges, each hold and
/// each motion of its own duration drawn uniformly from the range (a
/// person's holds and moves are not all alike).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Handheld {
    /// Number of static positions N.
    pub positions: usize,
    /// Duration of each motion, s (without `motion_range_s`).
    pub motion_s: f64,
    /// Each position's dwell drawn uniformly from `[min, max]` s (stream
    /// [`DURATION_STREAM`] of the session seed); `None`: the config's
    /// dwell for every position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dwell_range_s: Option<[f64; 2]>,
    /// Each motion's duration drawn uniformly from `[min, max]` s (same
    /// stream, in time order with the dwells); `None`: `motion_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_range_s: Option<[f64; 2]>,
}

impl Handheld {
    /// `positions` positions with the default motion duration.
    pub fn new(positions: usize) -> Handheld {
        Handheld {
            positions,
            motion_s: DEFAULT_MOTION_S,
            dwell_range_s: None,
            motion_range_s: None,
        }
    }
}

/// One static position of a hand-held session (`truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PositionTruth {
    /// Label, as the detector labels the positions (`pos 01`, …).
    pub label: String,
    /// Body→ENU attitude as a unit quaternion `[w, x, y, z]`, `w ≥ 0`.
    pub q_nb: [f64; 4],
    /// The true up direction in the body frame (unit vector, `R_nbᵀ e_U`).
    pub up_body: [f64; 3],
    /// Sample range `[start, end)` in the log (0-based data rows).
    pub sample_range: [u64; 2],
}

/// One motion of a hand-held session (`truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionTruth {
    /// The position it starts from.
    pub from: String,
    /// The position it ends in.
    pub to: String,
    /// Sample range `[start, end)` in the log.
    pub sample_range: [u64; 2],
    /// Session time of its first sample, s.
    pub t_start_s: f64,
    /// Duration T, s.
    pub duration_s: f64,
    /// Rotation angle A of the relative rotation, rad (`0 ≤ A ≤ π`).
    pub angle_rad: f64,
    /// Its unit axis u, body frame (fixed in the body during the motion).
    pub axis_body: [f64; 3],
    /// `Σ ω Δt` of the true (error-free) body rate over the motion, rad:
    /// `A u` plus the Earth rate's share.
    pub true_integrated_rad: [f64; 3],
}

/// The hand-held part of `truth.json` ([`Truth::handheld`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandheldTruth {
    /// Number of positions N.
    pub positions: usize,
    /// Dwell of every position, s.
    pub dwell_s: f64,
    /// Duration of every motion, s.
    pub motion_s: f64,
    /// The range each position's dwell was drawn from, s (absent: every
    /// position held `dwell_s`; each one's own in `position[].sample_range`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dwell_range_s: Option<[f64; 2]>,
    /// The range each motion's duration was drawn from, s (absent: every
    /// motion `motion_s`; each one's own in `motion[].duration_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_range_s: Option<[f64; 2]>,
    /// Smallest rotation between consecutive attitudes, rad.
    pub min_motion_angle_rad: f64,
    /// Random stream of the attitudes (of the session seed).
    pub attitude_stream: u64,
    /// Per position, in time order.
    pub position: Vec<PositionTruth>,
    /// Per motion (N − 1), in time order.
    pub motion: Vec<MotionTruth>,
}

impl HandheldTruth {
    /// The mode that produced it.
    pub fn config(&self) -> Handheld {
        Handheld {
            positions: self.positions,
            motion_s: self.motion_s,
            dwell_range_s: self.dwell_range_s,
            motion_range_s: self.motion_range_s,
        }
    }
}

/// A hand-held session in memory ([`simulate_handheld`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HandheldSession {
    /// Every sample `[t, ωx, ωy, ωz, fx, fy, fz]`: session time of the start
    /// of the sample interval (s) and the IMU's outputs as rates (rad/s,
    /// m/s²; for increment output multiply by Δt), errors and noise
    /// included.
    pub rows: Vec<[f64; 7]>,
    /// Per-position averages and the truth (as `truth.json`).
    pub session: Session,
}

/// The hand-held checks of [`SimConfig::validate`]: a free-positions
/// procedure, no table errors, N and the motion duration in range.
pub(super) fn validate(cfg: &SimConfig, h: &Handheld) -> Result<()> {
    let bad = |option: &str, msg: String| Err(Error::input(Location::argument(option), msg));
    if cfg.procedure.declares_faces() {
        return bad(
            "positions",
            format!(
                "procedure '{}' declares its steps: a hand-held session (a number of random positions) runs a free-positions procedure",
                cfg.procedure.name
            ),
        );
    }
    if !(1..=MAX_POSITIONS).contains(&h.positions) {
        return bad(
            "positions",
            format!("{} positions: expected 1 to {MAX_POSITIONS}", h.positions),
        );
    }
    if !(h.motion_s.is_finite() && h.motion_s > 0.0 && h.motion_s <= MAX_MOTION_S) {
        return bad(
            "motion_s",
            format!(
                "{} is not a motion duration: expected 0 < T <= {MAX_MOTION_S} s",
                h.motion_s
            ),
        );
    }
    for (option, range, max) in [
        ("dwell_s", h.dwell_range_s, 1e10),
        ("motion_s", h.motion_range_s, MAX_MOTION_S),
    ] {
        if let Some([lo, hi]) = range {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= max) {
                return bad(
                    option,
                    format!(
                        "{lo}:{hi} is not a duration range: expected 0 < MIN <= MAX <= {max} s"
                    ),
                );
            }
        }
    }
    if cfg.procedure_ref.up.is_some() {
        return bad(
            "up",
            "a hand-held session has random attitudes: there is no face to re-orient".into(),
        );
    }
    let t = &cfg.table;
    for (option, set) in [
        ("table_tilt_arcsec", t.tilt_rad != [0.0; 2]),
        ("heading_offset_deg", t.heading_offset_rad != 0.0),
        ("mount_arcsec", t.mount_rad != [0.0; 3]),
        ("heading_error_arcsec", t.heading_error_sigma_rad != 0.0),
        ("placement_error_deg", t.placement_error_sigma_rad != 0.0),
    ] {
        if set {
            return bad(
                option,
                "a table error makes no sense in a hand-held session (its attitudes are random, there is no table)".into(),
            );
        }
    }
    Ok(())
}

/// Samples of each segment in time order: position 1, motion 1–2,
/// position 2, …, position N (`2N − 1` entries). With a duration range
/// ([`Handheld::dwell_range_s`], [`Handheld::motion_range_s`]) each
/// segment's duration is drawn uniformly from it, in time order, from
/// stream [`DURATION_STREAM`] of the session seed (no draw without a
/// range, so sessions without ranges are unchanged).
///
/// # Errors
/// A dwell or motion shorter than two samples or longer than 1e10.
pub fn segment_samples(cfg: &SimConfig, h: &Handheld) -> Result<Vec<u64>> {
    let count = |option: &str, d: f64| -> Result<u64> {
        let n = (d * cfg.rate_hz).round();
        if !(2.0..=1e10).contains(&n) {
            return Err(Error::input(
                Location::argument(option),
                format!(
                    "{d} s at {} Hz gives {n} samples: expected 2 to 1e10",
                    cfg.rate_hz
                ),
            ));
        }
        Ok(n as u64)
    };
    let dwell = count("dwell_s", dwell_s(cfg))?;
    let motion = count("motion_s", h.motion_s)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(DURATION_STREAM);
    let mut draw = |option: &str, [lo, hi]: [f64; 2]| -> Result<u64> {
        let u: f64 = rand::Rng::gen(&mut rng);
        count(option, lo + (hi - lo) * u)
    };
    (0..2 * h.positions - 1)
        .map(|i| match (i % 2 == 0, h.dwell_range_s, h.motion_range_s) {
            (true, Some(r), _) => draw("dwell_s", r),
            (true, None, _) => Ok(dwell),
            (false, _, Some(r)) => draw("motion_s", r),
            (false, _, None) => Ok(motion),
        })
        .collect()
}

fn dwell_s(cfg: &SimConfig) -> f64 {
    cfg.dwell_s.unwrap_or(DEFAULT_HANDHELD_DWELL_S)
}

/// `n` attitudes `q_nb` from `seed` (stream [`ATTITUDE_STREAM`]): uniform
/// random rotations, consecutive ones at least [`MIN_MOTION_ANGLE_DEG`]
/// apart (see the module documentation).
pub fn draw_attitudes(seed: u64, n: usize) -> Vec<UnitQuaternion<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(ATTITUDE_STREAM);
    let min = MIN_MOTION_ANGLE_DEG.to_radians();
    let mut out: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
    while out.len() < n {
        let z: [f64; 4] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-6 {
            continue;
        }
        let s = if z[0] < 0.0 { -1.0 } else { 1.0 } / norm;
        let q =
            UnitQuaternion::new_unchecked(Quaternion::new(z[0] * s, z[1] * s, z[2] * s, z[3] * s));
        if let Some(prev) = out.last() {
            if relative_rotation(prev, &q).1 < min {
                continue;
            }
        }
        out.push(q);
    }
    out
}

/// The relative rotation from `q0` to `q1` as a body-frame unit axis and an
/// angle in `[0, π]`: `R(q0) · R(axis, angle) = R(q1)`.
pub fn relative_rotation(
    q0: &UnitQuaternion<f64>,
    q1: &UnitQuaternion<f64>,
) -> (Vector3<f64>, f64) {
    let r = q0.inverse() * q1;
    let (w, v) = if r.w < 0.0 {
        (-r.w, -r.imag())
    } else {
        (r.w, r.imag())
    };
    let s = v.norm();
    if s == 0.0 {
        return (Vector3::z(), 0.0);
    }
    (v / s, 2.0 * s.atan2(w))
}

/// Name of the log file.
pub fn log_name(gzip: bool) -> String {
    if gzip { "log.csv.gz" } else { "log.csv" }.to_string()
}

/// The procedure as the dataset declares it: `min_positions` lowered to N
/// when N is below it (so that a session of few positions loads).
fn effective_procedure(cfg: &SimConfig, h: &Handheld) -> Procedure {
    let mut p = cfg.procedure.clone();
    if let Some(f) = p.free.as_mut() {
        f.min_positions = f.min_positions.min(h.positions);
    }
    p
}

/// How the manifest names the procedure: by its shipped name when it is
/// unchanged, else as `procedure.toml` written into the dataset.
fn procedure_ref(cfg: &SimConfig, effective: &Procedure) -> ProcedureRef {
    if cfg.procedure_ref.path.is_some() || *effective != cfg.procedure {
        ProcedureRef {
            name: None,
            path: Some("procedure.toml".into()),
            up: None,
        }
    } else {
        cfg.procedure_ref.clone()
    }
}

/// The manifest of a hand-held dataset (one continuous log, automatic
/// segmentation) and the files it needs besides the log (`procedure.toml`
/// when the procedure is not named).
pub(super) fn manifest(
    cfg: &SimConfig,
    procedure: &Procedure,
) -> Result<(Manifest, Vec<NamedFile>)> {
    let mut m = super::manifest(cfg, &[]);
    m.samples.layout = Layout::Continuous;
    m.samples.file = Some(log_name(cfg.gzip));
    m.samples.segmentation = Some(Segmentation::Auto);
    m.procedure = procedure_ref(cfg, procedure);
    let mut extra = Vec::new();
    if m.procedure.path.is_some() {
        let body = toml::to_string_pretty(procedure)
            .map_err(|e| Error::Computation(format!("cannot write procedure.toml: {e}")))?;
        let text = format!(
            "# The procedure of this simulated hand-held session (strapcal simulate).\n{body}"
        );
        extra.push(("procedure.toml".to_string(), text.into_bytes()));
    }
    Ok((m, extra))
}

/// A file of a dataset: name relative to its folder, bytes.
pub(super) type NamedFile = (String, Vec<u8>);

/// Collects the samples of [`simulate_handheld`].
struct RowSink {
    rows: Vec<[f64; 7]>,
}

impl SampleSink for RowSink {
    fn begin_step(&mut self, _: usize, _: &str) -> Result<()> {
        Ok(())
    }
    fn sample(&mut self, t_s: f64, v: &[f64; 6]) -> Result<()> {
        self.rows.push([t_s, v[0], v[1], v[2], v[3], v[4], v[5]]);
        Ok(())
    }
    fn end_step(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Simulate a hand-held session in memory: every sample, the per-position
/// averages and the truth. `cfg.handheld` must be set and `cfg.procedure`
/// be a free-positions procedure.
///
/// # Errors
/// Bad configuration values, as input errors naming the option
/// (`positions`, `motion_s`, `dwell_s`, `rate_hz`, a table error, …).
///
/// # Examples
/// ```
/// use strapcal::dataset::procedure::resolve;
/// use strapcal::sensor::imu::ImuPreset;
/// use strapcal::simulate::{handheld::{simulate_handheld, Handheld}, SimConfig};
/// let proc = resolve("free-positions", std::path::Path::new(".")).unwrap();
/// let imu = ImuPreset::builtin("industrial-mems").unwrap().draw_instance(1);
/// let mut cfg = SimConfig::new(proc, imu, 50.45f64.to_radians(), 7);
/// cfg.handheld = Some(Handheld::new(3));
/// cfg.rate_hz = 20.0;
/// let s = simulate_handheld(&cfg).unwrap();
/// // 3 × 10 s at rest and 2 × 3 s of motion at 20 Hz.
/// assert_eq!(s.rows.len(), 3 * 200 + 2 * 60);
/// let hh = s.session.truth.handheld.unwrap();
/// assert_eq!((hh.position.len(), hh.motion.len()), (3, 2));
/// ```
pub fn simulate_handheld(cfg: &SimConfig) -> Result<HandheldSession> {
    let mut sink = RowSink { rows: Vec::new() };
    let session = run(cfg, &mut sink, &mut |_| {})?;
    Ok(HandheldSession {
        rows: sink.rows,
        session,
    })
}

/// The sensor model of a hand-held session and the navigation-frame
/// quantities every segment uses (ENU; rad/s, m/s²).
struct HandheldEmitter<'a> {
    /// Sample interval, s.
    dt: f64,
    /// Earth rate and specific force at rest, ENU.
    w_n: Vector3<f64>,
    f_n: Vector3<f64>,
    errors: &'a crate::sensor::errors::SensorErrors,
    /// I + M of the gyro and the accelerometer.
    i_mg: Matrix3<f64>,
    i_ma: Matrix3<f64>,
    noise: Noise,
}

impl HandheldEmitter<'_> {
    fn model(&mut self) -> SensorModel<'_> {
        SensorModel {
            errors: self.errors,
            i_mg: self.i_mg,
            i_ma: self.i_ma,
            noise: &mut self.noise,
        }
    }

    /// Hold `k` at attitude `q` for `n` samples from sample `t_session`:
    /// its average (with SEMs) and its truth.
    fn hold<S: SampleSink>(
        &mut self,
        (k, q): (usize, &UnitQuaternion<f64>),
        n: u64,
        t_session: u64,
        sink: &mut S,
    ) -> Result<(StepAverage, StepTruth, PositionTruth)> {
        let (dt, w_n, f_n) = (self.dt, self.w_n, self.f_n);
        let (e, i_mg, i_ma) = (self.errors, self.i_mg, self.i_ma);
        let label = free_position_label(k);
        let r = q.to_rotation_matrix().into_inner();
        let motion = Motion {
            kind: MotionKind::Static {
                w: r.transpose() * w_n,
                f: r.transpose() * f_n,
            },
            a: Matrix3::identity(),
            b: Matrix3::identity(),
            alpha0: 0.0,
            r0: r,
            w_n,
            f_n,
        };
        let st = emit(&motion, n, dt, t_session, self.model(), sink)?;
        let nf = n as f64;
        let duration = nf * dt;
        let sem = |c: usize| st.var(c).sqrt() / nf.sqrt();
        let mean = Vector3::new(st.mean(0), st.mean(1), st.mean(2));
        let fmean = Vector3::new(st.mean(3), st.mean(4), st.mean(5));
        let mut avg = StepAverage::from_means(&label, mean, fmean);
        avg.omega_sem_rad_s = Some(Vector3::new(sem(0), sem(1), sem(2)));
        avg.f_sem_m_s2 = Some(Vector3::new(sem(3), sem(4), sem(5)));
        avg.count = n;
        avg.duration_s = duration;
        let true_mean: [f64; 6] = std::array::from_fn(|c| st.true_sum[c] / nf);
        let true_w = Vector3::new(true_mean[0], true_mean[1], true_mean[2]);
        let true_f = Vector3::new(true_mean[3], true_mean[4], true_mean[5]);
        let exp_w = e.gyro.bias + i_mg * true_w + e.gyro_g_sensitivity * true_f;
        let exp_f = e.accel.bias + i_ma * true_f;
        let up_b: Vector3<f64> = r.row(2).transpose();
        let step = StepTruth {
            label: label.clone(),
            kind: "static".into(),
            face: Face::closest_to(&up_b).to_string(),
            table_deg: 0.0,
            heading_error_rad: 0.0,
            r_nb_start: rows(&r),
            t_start_s: t_session as f64 * dt,
            samples: n,
            duration_s: duration,
            true_omega_mean_rad_s: true_w.into(),
            true_f_mean_m_s2: true_f.into(),
            expected_omega_mean_rad_s: exp_w.into(),
            expected_f_mean_m_s2: exp_f.into(),
            gyro_drift_mean_rad_s: std::array::from_fn(|c| st.drift_sum[c] / nf),
            accel_drift_mean_m_s2: std::array::from_fn(|c| st.drift_sum[3 + c] / nf),
            true_angle_rad: None,
        };
        let position = PositionTruth {
            label,
            q_nb: [q.w, q.i, q.j, q.k],
            up_body: up_b.into(),
            sample_range: [t_session, t_session + n],
        };
        Ok((avg, step, position))
    }

    /// The motion from hold `k` (attitude `q`) to the next (`next`), `n`
    /// samples from sample `t_session`: a smooth rotation about one body
    /// axis, and its truth.
    fn motion<S: SampleSink>(
        &mut self,
        (k, q, next): (usize, &UnitQuaternion<f64>, &UnitQuaternion<f64>),
        n: u64,
        t_session: u64,
        sink: &mut S,
    ) -> Result<MotionTruth> {
        let (dt, w_n, f_n) = (self.dt, self.w_n, self.f_n);
        let r = q.to_rotation_matrix().into_inner();
        let duration = n as f64 * dt;
        let (axis, angle) = relative_rotation(q, next);
        let motion = Motion {
            kind: MotionKind::Body {
                profile: Profile::Smooth { angle, duration },
                axis,
            },
            a: Matrix3::identity(),
            b: Matrix3::identity(),
            alpha0: 0.0,
            r0: r,
            w_n,
            f_n,
        };
        let st = emit(&motion, n, dt, t_session, self.model(), sink)?;
        Ok(MotionTruth {
            from: free_position_label(k),
            to: free_position_label(k + 1),
            sample_range: [t_session, t_session + n],
            t_start_s: t_session as f64 * dt,
            duration_s: duration,
            angle_rad: angle,
            axis_body: axis.into(),
            true_integrated_rad: std::array::from_fn(|c| st.true_sum[c] * dt),
        })
    }
}

/// Run a hand-held session through `sink` (one step: the whole log);
/// `progress` is called with the samples done after each segment.
///
/// Steps: the segments' lengths ([`segment_samples`]), the attitudes
/// ([`draw_attitudes`]), then alternately a hold
/// ([`HandheldEmitter::hold`]) and a motion to the next
/// ([`HandheldEmitter::motion`]), then the truth.
pub(super) fn run<S: SampleSink>(
    cfg: &SimConfig,
    sink: &mut S,
    progress: &mut dyn FnMut(u64),
) -> Result<Session> {
    cfg.validate()?;
    let h = cfg.handheld.ok_or_else(|| {
        Error::input(
            Location::argument("positions"),
            "not a hand-held session: no number of positions",
        )
    })?;
    let counts = segment_samples(cfg, &h)?;
    let procedure = effective_procedure(cfg, &h);
    let dt = 1.0 / cfg.rate_hz;
    let g = cfg.gravity();
    let e = &cfg.imu.errors;
    let mut emitter = HandheldEmitter {
        dt,
        w_n: earth_rate_enu(cfg.latitude_rad),
        f_n: Vector3::new(0.0, 0.0, g),
        errors: e,
        i_mg: Matrix3::identity() + e.gyro.m,
        i_ma: Matrix3::identity() + e.accel.m,
        noise: Noise::new(&cfg.imu, dt, cfg.seed),
    };
    let attitudes = draw_attitudes(cfg.seed, h.positions);
    let mut averages = Vec::with_capacity(h.positions);
    let mut steps = Vec::with_capacity(h.positions);
    let mut positions = Vec::with_capacity(h.positions);
    let mut motions = Vec::with_capacity(h.positions.saturating_sub(1));
    let mut t_session = 0u64;
    sink.begin_step(0, "log")?;
    for (k, q) in attitudes.iter().enumerate() {
        let n = counts[2 * k];
        let (avg, step, position) = emitter.hold((k, q), n, t_session, sink)?;
        averages.push(avg);
        steps.push(step);
        positions.push(position);
        t_session += n;
        progress(t_session);
        let Some(next) = attitudes.get(k + 1) else {
            break;
        };
        let n = counts[2 * k + 1];
        motions.push(emitter.motion((k, q, next), n, t_session, sink)?);
        t_session += n;
        progress(t_session);
    }
    sink.end_step()?;
    let truth = Truth {
        format_version: TRUTH_FORMAT_VERSION,
        strapcal_version: env!("CARGO_PKG_VERSION").to_string(),
        procedure_ref: procedure_ref(cfg, &procedure),
        procedure,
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
        errors: super::ErrorsTruth::from_errors(&cfg.imu.errors),
        noise: cfg.imu.noise.clone(),
        gauss_markov_sigma: emitter.noise.gm_sigma,
        table: cfg.table,
        rate_hz: cfg.rate_hz,
        dwell_s: cfg.dwell_s,
        output: cfg.output,
        gzip: cfg.gzip,
        steps,
        handheld: Some(HandheldTruth {
            positions: h.positions,
            dwell_s: dwell_s(cfg),
            motion_s: h.motion_s,
            dwell_range_s: h.dwell_range_s,
            motion_range_s: h.motion_range_s,
            min_motion_angle_rad: MIN_MOTION_ANGLE_DEG.to_radians(),
            attitude_stream: ATTITUDE_STREAM,
            position: positions,
            motion: motions,
        }),
    };
    Ok(Session { averages, truth })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The relative rotation composes back to the second attitude.
    #[test]
    fn relative_rotation_composes() {
        let qs = draw_attitudes(5, 50);
        for w in qs.windows(2) {
            let (axis, angle) = relative_rotation(&w[0], &w[1]);
            assert!((MIN_MOTION_ANGLE_DEG.to_radians()..=std::f64::consts::PI).contains(&angle));
            let r = w[0].to_rotation_matrix().into_inner()
                * crate::geo::frames::rotation_about(&axis, angle);
            let d = (r - w[1].to_rotation_matrix().into_inner()).abs().max();
            assert!(d < 1e-12, "{d}");
        }
    }
}
