//! `plan --fixture free`: the expected 1σ of every parameter a free-fixture
//! calibration ([`super::fixture::calibrate_free`]) fits, before any data,
//! for a set of static attitudes, a dwell and a motion duration and an IMU's
//! noise model — the covariance of the two fits of Tedaldi, Pretto &
//! Menegatti, "A robust and easy to implement method for IMU calibration
//! without external equipments", ICRA 2014 (§III-A, §IV-A accelerometer;
//! §IV-B gyro), evaluated at zero sensor errors.
//!
//! # Frames and units
//! * Body frame = the calibrated accelerometer frame of [`super`] (x along
//!   the accelerometer x axis, y in its x–y plane); at zero errors it is the
//!   sensor frame. Up directions `u_k` are unit vectors along the specific
//!   force at rest (ENU up seen from the body), body frame.
//! * Attitudes `R_k` map body to ENU (`R_kᵀ e_U = u_k`). SI inside: m/s²,
//!   rad/s, rad, s; scale and cross-axis terms dimensionless.
//!
//! # The positions
//! [`golden_spiral`] gives `N` up directions nearly uniform on the sphere:
//! `z_k = 1 − (2k + 1)/N`, azimuth `k · 137.5077…°` (the golden angle).
//! A file ([`read_directions_path`]) gives them as rows `x,y,z` (header
//! `x,y,z` optional; any length, normalised). [`attitudes`] completes each
//! `u_k` deterministically to an attitude: the shortest rotation taking
//! `u_k` to `e_U` (about `u_k × e_U`; a half turn about x for `u_k = −e_U`),
//! followed by a heading `ψ_k = k ·` golden angle about `e_U`, so that
//! consecutive motions turn about varied axes, as a hand does.
//!
//! # Method
//! 1. **Expected SEM of a static mean** per axis over the dwell `T` (IEEE
//!    Std 952 terms, as the table plan): `σ² = N²/T + (0.664 B)² + K² T/3`
//!    ([`crate::sensor::noise::mean_sem`]), for the accelerometer
//!    (`σ_f`) and the gyro (`σ_ω`).
//! 2. **Accelerometer** (Tedaldi eq. 10): positions `f̃_k = g u_k` with
//!    `σ_|f|,k = σ_f`; the weighted Jacobian
//!    [`super::FreeAccelProblem::jacobian_matrix`] at zero parameters;
//!    covariance `(JᵀJ)⁻¹` (no χ²/dof scaling: a prediction). Fewer than
//!    [`super::MIN_POSITIONS`] positions fit bias and scale only
//!    ([`super::fitted_for`]); the three angles are then not observable.
//! 3. **Gyro** (Tedaldi §IV-B): for each pair of consecutive attitudes a
//!    noise-free [`super::gyro::Motion`]: the start–stop profile
//!    `θ(t) = A p(t/T_m)`, `p(s) = s − sin(2πs)/2π`
//!    ([`crate::calibrate::model::turn_profile`]) about the body axis of the
//!    relative rotation `R_kᵀ R_{k+1} = R(a, A)`, rates sampled at
//!    `rate_hz` over `T_m`; [`super::gyro::GyroData`] with the directions
//!    `u_k`, direction σ `σ_f/g`, the angle random walk `N_g` and the
//!    horizontal Earth rate `Ω cos φ`; covariance `(JᵀJ)⁻¹` of the weighted
//!    gyro Jacobian at `Δ = 0`, plus the two-stage terms the fit carries
//!    (Murphy & Topel 1985): `S_a Σ_a S_aᵀ + S_b Σ_b S_bᵀ`, the sensitivity
//!    of `Δ̂` to the accelerometer parameters (through the directions) and to
//!    the gyro bias (through every motion's `b T`), by central differences.
//! 4. **Gyro bias**: the mean of the static means, per axis
//!    `σ_b,i² = σ_ω²/N + (Ω cos φ)² Σ_k (1 − u_k,i²)/(2N²) + (Ω sin φ ū_i)²`:
//!    the propagated SEM, the horizontal Earth rate seen at an unknown
//!    heading (uniform in the plane ⊥ `u_k`: variance `(1 − u_k,i²)/2` of
//!    each unit component), and the vertical Earth rate's share of the
//!    mean, `ū = (1/N) Σ u_k` (zero for a balanced set; deterministic, but
//!    part of the bias error all the same, since `calibrate --fixture free`
//!    does not remove it for MEMS grades).
//! 5. **Sensor-model names** (`sensor_param_kinds(true)` order of the
//!    calibration file): at zero errors `M_a = (TK)⁻¹ − I ≈ −(TK − I)`, so
//!    `accel.scale.i ↔ −s_i`, `accel.cross.xy ↔ α_yz`,
//!    `accel.cross.xz ↔ −α_zy`, `accel.cross.yz ↔ α_zx`; `M_g = A⁻¹ − I ≈
//!    −Δ`, so `gyro.scale.i ↔ −Δ_ii`, `gyro.cross.rc ↔ −Δ_rc`. The σ are
//!    those of the fitted parameters (signs do not matter).
//!
//! Rank and condition of each design come from the SVD of the
//! column-normalised weighted Jacobian (as the fit's own covariance). A
//! rank-deficient design still gives the σ of every parameter orthogonal to
//! its null space (pseudo-inverse); the others are not observable.
//!
//! # Not included
//! The fit's noise floors (raised when χ²/dof > 1) and its χ²/dof scaling;
//! correlated (bias-instability) noise across positions beyond the
//! independent 0.664 B floor per position; g-sensitivity, time skew, linear
//! acceleration and lever arm during motions; the coning error of the
//! sampled motions; known-angle turns (none in a hand-held session).

use super::gyro::{self, GyroData, Motion};
use super::{design_check, DesignCheck, FreeAccelParams, FreeAccelProblem, FreePosition};
use crate::calibrate::model::{turn_profile, ParamKind};
use crate::calibrate::observability::{bounded_svd, RANK_TOL};
use crate::error::{Error, Location, Result};
use crate::geo::earth::EARTH_RATE_RAD_S;
use crate::io::text::{self, Delimiter, Selection};
use crate::sensor::imu::NoiseModel;
use crate::sensor::noise::mean_sem;
use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector3};
use std::path::Path;

/// The golden angle `π (3 − √5)`, rad.
pub const GOLDEN_ANGLE_RAD: f64 = 2.399_963_229_728_653;

/// Most positions a plan accepts.
pub const MAX_PLAN_POSITIONS: usize = 10_000;

/// Sample rate of the planned motions when none is given, Hz (the
/// simulator's default; presets carry none).
pub const DEFAULT_PLAN_RATE_HZ: f64 = 100.0;

/// Options of [`plan_free`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreePlanOptions {
    /// Dwell of every static position, s.
    pub dwell_s: f64,
    /// Duration of every motion, s.
    pub motion_s: f64,
    /// Sample rate of the motions, Hz.
    pub rate_hz: f64,
    /// Site latitude, rad.
    pub latitude_rad: f64,
    /// Local gravity, m/s².
    pub gravity_m_s2: f64,
}

/// One planned parameter, in the calibration file's names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedParameter {
    /// The sensor parameter ([`ParamKind::name`] gives the file's name).
    pub kind: ParamKind,
    /// Expected 1σ, SI ([`ParamKind::si_unit`]); `None` when not observable.
    pub sigma: Option<f64>,
    /// Whether the design determines it.
    pub observable: bool,
}

/// Rank and condition of one design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignRank {
    /// Rank of the column-normalised weighted Jacobian.
    pub rank: usize,
    /// Number of fitted parameters (columns).
    pub n_params: usize,
    /// Ratio of its largest to smallest singular value (`None` when rank
    /// deficient or not computable).
    pub condition: Option<f64>,
}

/// The prediction of [`plan_free`].
#[derive(Debug, Clone, PartialEq)]
pub struct FreePlan {
    /// The up directions used (unit, body frame), in order.
    pub directions: Vec<Vector3<f64>>,
    /// Expected SEM of a static accelerometer mean per axis, m/s².
    pub accel_sem_m_s2: f64,
    /// Expected SEM of a static gyro mean per axis, rad/s.
    pub gyro_sem_rad_s: f64,
    /// Number of motions (consecutive pairs).
    pub motions: usize,
    /// Per motion, its rotation angle, rad.
    pub motion_angles_rad: Vec<f64>,
    /// The parameters, `sensor_param_kinds(true)` order.
    pub parameters: Vec<PlannedParameter>,
    /// The accelerometer design (9 columns, or 6 below
    /// [`super::MIN_POSITIONS`] positions).
    pub accel: DesignRank,
    /// The gyro design (9 columns; `None` without a motion).
    pub gyro: Option<DesignRank>,
    /// The coverage of the sphere.
    pub design: Option<DesignCheck>,
    /// Warnings: the design check's, too few positions, rank deficiency.
    pub warnings: Vec<String>,
}

/// `n` up directions on a golden-angle (Fibonacci) spiral, nearly uniform
/// on the sphere: `z_k = 1 − (2k + 1)/n`, azimuth `k ·` [`GOLDEN_ANGLE_RAD`].
pub fn golden_spiral(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|k| {
            let z = 1.0 - (2 * k + 1) as f64 / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = GOLDEN_ANGLE_RAD * k as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// Headings tried for each position by [`attitudes`], every 360°/n.
pub const HEADING_CANDIDATES: usize = 24;

/// Attitudes `R_k` (body → ENU) with `R_kᵀ e_U = u_k`: the shortest
/// rotation taking `u_k` to up (a half turn about x for `u_k = −e_U`), then
/// a heading about up. The first heading is 0; each next is the one of
/// [`HEADING_CANDIDATES`] equally spaced headings that maximises
/// `det(Σ_m A_m² a_m a_mᵀ + ε I)` over the motions so far (`a_m`, `A_m` the
/// body axis and angle of motion m, `ε = 0.1 rad²`; the first candidate
/// wins ties), so that the motions turn about all three body axes as evenly
/// as the directions allow — the gyro's scale and misalignment need that.
/// `directions` must be unit vectors.
pub fn attitudes(directions: &[Vector3<f64>]) -> Vec<Matrix3<f64>> {
    let up = Vector3::z();
    let mut dyad = Matrix3::identity() * 0.1;
    let mut out: Vec<Matrix3<f64>> = Vec::with_capacity(directions.len());
    for u in directions {
        let tilt = Rotation3::rotation_between(u, &up).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let with =
            |psi: f64| (Rotation3::from_axis_angle(&Vector3::z_axis(), psi) * tilt).into_inner();
        let Some(prev) = out.last().copied() else {
            out.push(with(0.0));
            continue;
        };
        let mut best: Option<(f64, Matrix3<f64>, Matrix3<f64>)> = None;
        for c in 0..HEADING_CANDIDATES {
            let r = with(std::f64::consts::TAU * c as f64 / HEADING_CANDIDATES as f64);
            let (a, ang) = relative_rotation(&prev, &r);
            let d = dyad + a * a.transpose() * ang * ang;
            let score = d.determinant();
            if best.as_ref().is_none_or(|b| score > b.0 * (1.0 + 1e-12)) {
                best = Some((score, r, d));
            }
        }
        let (_, r, d) = best.expect("at least one candidate");
        dyad = d;
        out.push(r);
    }
    out
}

/// The relative rotation `R0ᵀ R1 = R(axis, angle)`, axis in the body frame,
/// angle in `[0, π]`.
fn relative_rotation(r0: &Matrix3<f64>, r1: &Matrix3<f64>) -> (Vector3<f64>, f64) {
    let rel = Rotation3::from_matrix_unchecked(r0.transpose() * r1);
    match rel.axis_angle() {
        Some((axis, angle)) => (axis.into_inner(), angle),
        None => (Vector3::z(), 0.0),
    }
}

/// Noise-free rates of the start–stop motion through `angle` about `axis`
/// over `duration_s`, sampled at `rate_hz` (both ends included).
fn profile_rates(
    axis: &Vector3<f64>,
    angle: f64,
    duration_s: f64,
    rate_hz: f64,
) -> (Vec<f64>, Vec<Vector3<f64>>) {
    let n = ((duration_s * rate_hz).round() as usize).max(2);
    let dt = duration_s / n as f64;
    let t: Vec<f64> = (0..=n).map(|i| i as f64 * dt).collect();
    // θ'(t) = (A/T) p'(t/T), p'(s) = 1 − cos 2πs.
    let rates = t
        .iter()
        .map(|&ti| {
            let s = ti / duration_s;
            axis * (angle / duration_s) * (1.0 - (std::f64::consts::TAU * s).cos())
        })
        .collect();
    debug_assert!((turn_profile(1.0) - 1.0).abs() < 1e-12);
    (t, rates)
}

/// Rank, condition and (pseudo-inverse) covariance `(JᵀJ)⁺` of the
/// column-normalised `j`, and per column whether it is orthogonal to the
/// null space (estimable). The covariance is `None` when the SVD fails.
/// A covariance and, per column, whether it is estimable.
type CovEst = (DMatrix<f64>, Vec<bool>);

fn covariance(j: &DMatrix<f64>) -> (DesignRank, Option<CovEst>) {
    let n = j.ncols();
    let raw: Vec<f64> = (0..n).map(|c| j.column(c).norm()).collect();
    let biggest = raw
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    // A column below RANK_TOL of the largest (rounding of a zero, e.g.
    // cos 90°) is a zero column, not one to normalise up.
    let mut js = j.clone();
    let norms: Vec<f64> = raw
        .iter()
        .enumerate()
        .map(|(c, &v)| {
            if v.is_finite() && v > RANK_TOL * biggest && v > 0.0 {
                v
            } else {
                js.column_mut(c).fill(0.0);
                1.0
            }
        })
        .collect();
    for (c, &v) in norms.iter().enumerate() {
        js.column_mut(c).scale_mut(1.0 / v);
    }
    let none = DesignRank {
        rank: 0,
        n_params: n,
        condition: None,
    };
    if js.nrows() == 0 || n == 0 {
        return (none, None);
    }
    let Some(svd) = bounded_svd(&js, true) else {
        return (none, None);
    };
    let sv = &svd.singular_values;
    let max = sv.max();
    let keep: Vec<usize> = (0..sv.len())
        .filter(|&k| max > 0.0 && sv[k] > RANK_TOL * max)
        .collect();
    let rank = keep.len();
    let condition = if rank == n {
        let min = sv.min();
        (min > 0.0).then(|| max / min).filter(|c| c.is_finite())
    } else {
        None
    };
    let info = DesignRank {
        rank,
        n_params: n,
        condition,
    };
    let Some(vt) = svd.v_t.as_ref() else {
        return (info, None);
    };
    let mut cov = DMatrix::zeros(n, n);
    for a in 0..n {
        for b in 0..n {
            let s: f64 = keep
                .iter()
                .map(|&k| vt[(k, a)] * vt[(k, b)] / (sv[k] * sv[k]))
                .sum();
            cov[(a, b)] = s / (norms[a] * norms[b]);
        }
    }
    // Column c is estimable when e_c lies in the row space.
    let estimable = (0..n)
        .map(|c| keep.iter().map(|&k| vt[(k, c)].powi(2)).sum::<f64>() > 1.0 - 1e-6)
        .collect();
    if !cov.iter().all(|v| v.is_finite()) {
        return (info, None);
    }
    (info, Some((cov, estimable)))
}

/// Check the options and directions of a plan.
fn check(directions: &[Vector3<f64>], opts: &FreePlanOptions) -> Result<()> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if directions.is_empty() || directions.len() > MAX_PLAN_POSITIONS {
        return Err(Error::input(
            Location::argument("positions"),
            format!(
                "{} positions: expected 1 to {MAX_PLAN_POSITIONS}",
                directions.len()
            ),
        ));
    }
    for (name, v) in [
        ("dwell_s", opts.dwell_s),
        ("motion_s", opts.motion_s),
        ("rate_hz", opts.rate_hz),
        ("gravity_m_s2", opts.gravity_m_s2),
    ] {
        if !pos(v) {
            return Err(Error::input(
                Location::argument(name),
                format!("{v} is not a positive number"),
            ));
        }
    }
    if opts.motion_s * opts.rate_hz < 2.0 || opts.motion_s * opts.rate_hz > 1e7 {
        return Err(Error::input(
            Location::argument("motion_s"),
            format!(
                "{} s at {} Hz: expected 2 to 1e7 samples per motion",
                opts.motion_s, opts.rate_hz
            ),
        ));
    }
    crate::geo::latitude::Latitude::from_rad(opts.latitude_rad)
        .and_then(crate::geo::latitude::Latitude::estimable)
        .map_err(|m| Error::input(Location::argument("latitude_deg"), m))?;
    for (k, u) in directions.iter().enumerate() {
        let off = (u.norm() - 1.0).abs();
        if off.is_nan() || off >= 1e-9 {
            return Err(Error::input(
                Location::field(format!("positions[{k}]")),
                "not a unit vector",
            ));
        }
    }
    Ok(())
}

/// The σ and constants of the planned gyro data.
#[derive(Clone, Copy)]
struct GyroWeights {
    /// Direction σ per tangent axis, rad.
    dir_sigma: f64,
    /// Angle random walk, rad/√s.
    arw: f64,
    /// Horizontal Earth rate, rad/s.
    earth_h: f64,
    /// Gravity, m/s².
    g: f64,
}

/// The gyro data of the planned session for accelerometer parameters `ap`
/// (the directions as the fit would calibrate them) and gyro bias `b`
/// (removed from the noise-free rates, as the fit removes its estimate).
fn gyro_data(
    directions: &[Vector3<f64>],
    rates: &[(Vec<f64>, Vec<Vector3<f64>>)],
    ap: &FreeAccelParams,
    b: &Vector3<f64>,
    w: &GyroWeights,
) -> Result<GyroData> {
    let GyroWeights {
        dir_sigma,
        arw,
        earth_h,
        g,
    } = *w;
    let motions = rates
        .iter()
        .enumerate()
        .map(|(k, (t, w))| Motion::from_rates(k, k + 1, t, w, b))
        .collect::<Result<Vec<_>>>()?;
    Ok(GyroData {
        directions: directions
            .iter()
            .map(|u| ap.calibrate(&(u * g)).normalize())
            .collect(),
        direction_sigma_rad: vec![dir_sigma; directions.len()],
        motions,
        arw_rad_sqrt_s: arw,
        earth_horizontal_rad_s: earth_h,
        turns: Vec::new(),
    })
}

/// Predict the 1σ of every free-fixture parameter for the up `directions`
/// (unit, body frame, in holding order) and `noise` (see the module docs).
///
/// # Errors
/// No or too many directions, a direction not of unit length, a
/// non-positive dwell, motion duration, rate or gravity ([`Error::Input`],
/// naming the option); a failure to build the motions.
///
/// # Examples
/// ```
/// use strapcal::calibrate::free::plan::{golden_spiral, plan_free, FreePlanOptions};
/// use strapcal::sensor::imu::ImuPreset;
/// let imu = ImuPreset::builtin("industrial-mems").unwrap().draw_instance(0);
/// let opts = FreePlanOptions {
///     dwell_s: 10.0,
///     motion_s: 3.0,
///     rate_hz: 100.0,
///     latitude_rad: 45f64.to_radians(),
///     gravity_m_s2: 9.806,
/// };
/// let p = plan_free(&golden_spiral(24), &imu.noise, &opts).unwrap();
/// assert_eq!(p.parameters.len(), 21);
/// assert!(p.parameters.iter().all(|q| q.observable));
/// assert_eq!(p.accel.rank, 9);
/// ```
pub fn plan_free(
    directions: &[Vector3<f64>],
    noise: &NoiseModel,
    opts: &FreePlanOptions,
) -> Result<FreePlan> {
    check(directions, opts)?;
    plan_with(directions, &attitudes(directions), noise, opts)
}

/// [`plan_free`] for given attitudes `R_k` (body → ENU, rotation
/// matrices, in holding order): the up directions are `R_kᵀ e_U` and the
/// motions the relative rotations `R_kᵀ R_{k+1}`.
///
/// # Errors
/// Those of [`plan_free`].
pub fn plan_free_attitudes(
    atts: &[Matrix3<f64>],
    noise: &NoiseModel,
    opts: &FreePlanOptions,
) -> Result<FreePlan> {
    let directions: Vec<Vector3<f64>> = atts
        .iter()
        .map(|r| (r.transpose() * Vector3::z()).normalize())
        .collect();
    check(&directions, opts)?;
    plan_with(&directions, atts, noise, opts)
}

/// The plan for `directions` held at attitudes `atts` (`R_kᵀ e_U = u_k`),
/// in the steps of the module docs: the accelerometer (step 2,
/// [`plan_accel`]), the gyro bias (step 4, [`gyro_bias_sigma`]), the gyro
/// scale and misalignment from the motions (step 3, [`plan_gyro`]) and the
/// file's names (step 5, [`planned_parameters`]).
fn plan_with(
    directions: &[Vector3<f64>],
    atts: &[Matrix3<f64>],
    noise: &NoiseModel,
    opts: &FreePlanOptions,
) -> Result<FreePlan> {
    let g = opts.gravity_m_s2;
    let sem_f = mean_sem(&noise.accel, opts.dwell_s).max(1e-12);
    let sem_w = mean_sem(&noise.gyro, opts.dwell_s).max(1e-15);
    let mut warnings = Vec::new();
    let accel = plan_accel(directions, g, sem_f, &mut warnings);
    let lat = opts.latitude_rad;
    let (earth_h, earth_v) = (EARTH_RATE_RAD_S * lat.cos(), EARTH_RATE_RAD_S * lat.sin());
    let sigma_b = gyro_bias_sigma(directions, sem_w, earth_h, earth_v);
    let gw = GyroWeights {
        dir_sigma: sem_f / g,
        arw: noise.gyro.white,
        earth_h,
        g,
    };
    let gyro = plan_gyro(directions, atts, opts, &gw, &accel, &sigma_b, &mut warnings)?;
    let parameters = planned_parameters(&accel, &sigma_b, gyro.sigma.as_ref());
    Ok(FreePlan {
        directions: directions.to_vec(),
        accel_sem_m_s2: sem_f,
        gyro_sem_rad_s: sem_w,
        motions: gyro.motions,
        motion_angles_rad: gyro.motion_angles_rad,
        parameters,
        accel: accel.rank,
        gyro: gyro.rank,
        design: accel.design,
        warnings,
    })
}

/// The accelerometer part of a plan: the design check, the rank and the
/// covariance of the fitted parameters.
struct AccelPlan {
    design: Option<DesignCheck>,
    rank: DesignRank,
    cov: Option<CovEst>,
    /// The fitted parameters' indices (`PARAM_NAMES` order), one per
    /// covariance column.
    cols: Vec<usize>,
}

impl AccelPlan {
    /// σ of accelerometer parameter `p` (`PARAM_NAMES` order), when
    /// estimable.
    fn sigma(&self, p: usize) -> Option<f64> {
        let (cov, est) = self.cov.as_ref()?;
        let c = self.cols.iter().position(|&q| q == p)?;
        est[c].then(|| cov[(c, c)].max(0.0).sqrt())
    }
}

/// Step 2: the accelerometer's covariance from |f| at the `directions`
/// (static means of SEM `sem_f`, m/s²).
fn plan_accel(
    directions: &[Vector3<f64>],
    g: f64,
    sem_f: f64,
    warnings: &mut Vec<String>,
) -> AccelPlan {
    let n = directions.len();
    let positions: Vec<FreePosition> = directions
        .iter()
        .map(|u| FreePosition {
            f_m_s2: u * g,
            sem_norm_m_s2: sem_f,
        })
        .collect();
    let design = design_check(&positions);
    if let Some(w) = design.as_ref().and_then(|d| d.warning.clone()) {
        warnings.push(w);
    }
    let fitted = super::fitted_for(n);
    if !fitted.iter().all(|&f| f) {
        warnings.push(format!(
            "{n} positions: the free fixture fits the accelerometer bias and scale only (the three \
             misalignment angles need at least {} positions spanning the sphere)",
            super::MIN_POSITIONS
        ));
    }
    let mut problem = FreeAccelProblem::new(&positions, g);
    problem.fitted = fitted;
    let k = fitted.iter().filter(|&&f| f).count();
    let ja = problem.jacobian_matrix(&vec![0.0; k]);
    let (rank, cov) = covariance(&ja);
    if rank.rank < k {
        warnings.push(format!(
            "the accelerometer design has rank {} < {k}: these positions do not determine every \
             accelerometer parameter",
            rank.rank
        ));
    }
    let cols: Vec<usize> = (0..super::N_PARAMS).filter(|&c| fitted[c]).collect();
    AccelPlan {
        design,
        rank,
        cov,
        cols,
    }
}

/// Step 4: the gyro bias's σ per axis, rad/s, from the static means (SEM
/// `sem_w`) with the Earth rate (horizontal `earth_h`, vertical `earth_v`)
/// the positions leave in them.
fn gyro_bias_sigma(
    directions: &[Vector3<f64>],
    sem_w: f64,
    earth_h: f64,
    earth_v: f64,
) -> Vector3<f64> {
    let nf = directions.len() as f64;
    let mean_u = directions.iter().fold(Vector3::zeros(), |s, u| s + u) / nf;
    Vector3::from_fn(|i, _| {
        let horiz: f64 = directions.iter().map(|u| (1.0 - u[i] * u[i]) / 2.0).sum();
        (sem_w * sem_w / nf + earth_h * earth_h * horiz / (nf * nf) + (earth_v * mean_u[i]).powi(2))
            .sqrt()
    })
}

/// The gyro part of a plan: the motions, the design's rank and the σ of
/// the nine scale and misalignment terms (with which are estimable).
struct GyroPlan {
    motions: usize,
    motion_angles_rad: Vec<f64>,
    rank: Option<DesignRank>,
    sigma: Option<(Vec<Option<f64>>, Vec<bool>)>,
}

/// Step 3: the gyro scale and misalignment from the motions between
/// consecutive attitudes, with the two-stage terms of the accelerometer
/// and gyro-bias uncertainty ([`two_stage_covariance`]).
fn plan_gyro(
    directions: &[Vector3<f64>],
    atts: &[Matrix3<f64>],
    opts: &FreePlanOptions,
    gw: &GyroWeights,
    accel: &AccelPlan,
    sigma_b: &Vector3<f64>,
    warnings: &mut Vec<String>,
) -> Result<GyroPlan> {
    let mut motion_angles_rad = Vec::new();
    let rates: Vec<(Vec<f64>, Vec<Vector3<f64>>)> = atts
        .windows(2)
        .map(|w| {
            let (axis, angle) = relative_rotation(&w[0], &w[1]);
            motion_angles_rad.push(angle);
            profile_rates(&axis, angle, opts.motion_s, opts.rate_hz)
        })
        .collect();
    let zero_a = FreeAccelParams::from_slice(&[0.0; super::N_PARAMS]);
    let data = gyro_data(directions, &rates, &zero_a, &Vector3::zeros(), gw)?;
    let mut rank = None;
    let mut sigma: Option<(Vec<Option<f64>>, Vec<bool>)> = None;
    if data.motions.is_empty() {
        warnings.push(
            "a single position: no motion, so the gyro scale and misalignment are not observable"
                .into(),
        );
    } else {
        let p = gyro::FreeGyroProblem::new(&data);
        let x0 = [0.0; gyro::N_PARAMS];
        let jg = p.jacobian_matrix(&x0);
        let (info, cov) = covariance(&jg);
        rank = Some(info);
        if info.rank < gyro::N_PARAMS {
            warnings.push(format!(
                "the gyro design has rank {} < 9: the motions do not rotate about all three axes \
                 (or are too few: two residuals per motion)",
                info.rank
            ));
        }
        if let Some((mut cov, est)) = cov {
            if est.iter().all(|&e| e) {
                let stages = TwoStage {
                    directions,
                    rates: &rates,
                    gw,
                    accel,
                    sigma_b,
                };
                stages.add_to(&p, &mut cov)?;
            }
            sigma = Some((
                (0..gyro::N_PARAMS)
                    .map(|c| est[c].then(|| cov[(c, c)].max(0.0).sqrt()))
                    .collect(),
                est,
            ));
        }
    }
    Ok(GyroPlan {
        motions: rates.len(),
        motion_angles_rad,
        rank,
        sigma,
    })
}

/// What the two-stage terms of the gyro covariance are computed from.
struct TwoStage<'a> {
    directions: &'a [Vector3<f64>],
    rates: &'a [(Vec<f64>, Vec<Vector3<f64>>)],
    gw: &'a GyroWeights,
    accel: &'a AccelPlan,
    sigma_b: &'a Vector3<f64>,
}

impl TwoStage<'_> {
    /// Two-stage terms (Murphy & Topel 1985), as the fit carries them:
    /// `cov += S_a Σ_a S_aᵀ + S_b Σ_b S_bᵀ`, the sensitivities `S` of the
    /// gyro terms to the accelerometer parameters and the gyro bias by
    /// central differences of the residuals.
    fn add_to(&self, p: &gyro::FreeGyroProblem<'_>, cov: &mut DMatrix<f64>) -> Result<()> {
        let (directions, rates, gw) = (self.directions, self.rates, self.gw);
        let acc_cols = &self.accel.cols;
        let x0 = [0.0; gyro::N_PARAMS];
        let zero_a = FreeAccelParams::from_slice(&[0.0; super::N_PARAMS]);
        let nr = p.n_residuals();
        let h = 1e-7;
        let resid = |d: &GyroData| gyro::FreeGyroProblem::new(d).residuals(&x0);
        let mut dr_da = DMatrix::zeros(nr, acc_cols.len());
        for (c, &pi) in acc_cols.iter().enumerate() {
            let mut col = nalgebra::DVector::zeros(nr);
            for sgn in [1.0, -1.0] {
                let mut x = [0.0; super::N_PARAMS];
                x[pi] = sgn * h;
                let d = gyro_data(
                    directions,
                    rates,
                    &FreeAccelParams::from_slice(&x),
                    &Vector3::zeros(),
                    gw,
                )?;
                col += resid(&d) * (sgn / (2.0 * h));
            }
            dr_da.set_column(c, &col);
        }
        let mut dr_db = DMatrix::zeros(nr, 3);
        for i in 0..3 {
            let mut col = nalgebra::DVector::zeros(nr);
            for sgn in [1.0, -1.0] {
                let mut b = Vector3::zeros();
                b[i] = sgn * h;
                let d = gyro_data(directions, rates, &zero_a, &b, gw)?;
                col += resid(&d) * (sgn / (2.0 * h));
            }
            dr_db.set_column(i, &col);
        }
        if let (Some(sa), Some(sb)) = (p.sensitivity(&x0, &dr_da), p.sensitivity(&x0, &dr_db)) {
            if let Some((ca, est_a)) = self.accel.cov.as_ref() {
                // Only the accelerometer parameters the design
                // determines (the others have no σ to carry).
                let mut ca = ca.clone();
                for (c, &e) in est_a.iter().enumerate() {
                    if !e {
                        ca.row_mut(c).fill(0.0);
                        ca.column_mut(c).fill(0.0);
                    }
                }
                *cov += &sa * ca * sa.transpose();
            }
            let cb = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                3,
                self.sigma_b.iter().map(|v| v * v),
            ));
            *cov += &sb * cb * sb.transpose();
        }
        Ok(())
    }
}

/// Step 5: the expected σ under the calibration file's parameter names.
fn planned_parameters(
    accel: &AccelPlan,
    sigma_b: &Vector3<f64>,
    gyro_sigma: Option<&(Vec<Option<f64>>, Vec<bool>)>,
) -> Vec<PlannedParameter> {
    super::fixture::sensor_param_kinds(true)
        .into_iter()
        .map(|kind| {
            let sigma = match kind {
                ParamKind::GyroBias(i) => Some(sigma_b[i]),
                ParamKind::GyroScale(i) => gyro_sigma.and_then(|(s, _)| s[4 * i]),
                ParamKind::GyroCross(r, c) => gyro_sigma.and_then(|(s, _)| s[3 * r + c]),
                ParamKind::AccelBias(i) => accel.sigma(6 + i),
                ParamKind::AccelScale(i) => accel.sigma(3 + i),
                ParamKind::AccelCross(0, 1) => accel.sigma(0),
                ParamKind::AccelCross(0, 2) => accel.sigma(1),
                ParamKind::AccelCross(1, 2) => accel.sigma(2),
                _ => None,
            };
            let sigma = sigma.filter(|s| s.is_finite());
            PlannedParameter {
                kind,
                sigma,
                observable: sigma.is_some(),
            }
        })
        .collect()
}

/// Up directions from a file: one `x,y,z` row per position (body frame,
/// any length, normalised here), an optional header naming the columns
/// `x`, `y`, `z`; comments and delimiters by the rules of
/// [`crate::io::text`].
///
/// # Errors
/// An unreadable file, a bad number (the reader's `file:line:column`), a
/// row that is zero, or no row.
pub fn read_directions_path(path: &Path) -> Result<Vec<Vector3<f64>>> {
    let first = text::preview(path, 1)?;
    let Some((line_no, line)) = first.first() else {
        return Err(Error::input(
            Location::file(path),
            "no up direction: expected rows x,y,z",
        ));
    };
    let delimiter = Delimiter::detect(line);
    let cells = text::split_cells(&String::from_utf8_lossy(line), delimiter)
        .map_err(|(c, m)| Error::input(Location::file(path).at(*line_no, c), m))?;
    let numeric = cells
        .iter()
        .all(|c| crate::io::number::parse_finite(c.as_bytes()).is_some());
    let sel = if numeric {
        if cells.len() != 3 {
            return Err(Error::input(
                Location::file(path).line(*line_no),
                format!("{} fields: expected three, x,y,z", cells.len()),
            ));
        }
        Selection::headerless(path, delimiter, 3, vec![0, 1, 2])
    } else {
        let header = text::read_header(path, delimiter)?;
        let mut cols = Vec::new();
        for want in ["x", "y", "z"] {
            let c = header
                .names
                .iter()
                .position(|n| n.eq_ignore_ascii_case(want))
                .ok_or_else(|| {
                    Error::input(
                        Location::file(path).line(header.line),
                        format!("no column '{want}': expected a header x,y,z (or no header)"),
                    )
                })?;
            cols.push(c);
        }
        Selection::new(path, delimiter, header, cols)
    };
    let mut out = Vec::new();
    text::for_each_block(
        &sel,
        |_| {},
        |b| {
            for r in 0..b.rows() {
                let v = b.row(r);
                let u = Vector3::new(v[0], v[1], v[2]);
                let norm = u.norm();
                if !(norm.is_finite() && norm > 1e-9) {
                    return Err(Error::input(
                        Location::file(path).at(b.line_of(r), 1),
                        "a zero up direction: expected a non-zero vector x,y,z",
                    ));
                }
                if out.len() >= MAX_PLAN_POSITIONS {
                    return Err(Error::input(
                        Location::file(path).line(b.line_of(r)),
                        format!("more than {MAX_PLAN_POSITIONS} positions"),
                    ));
                }
                out.push(Unit::new_normalize(u).into_inner());
            }
            Ok(())
        },
    )?;
    if out.is_empty() {
        return Err(Error::input(
            Location::file(path),
            "no up direction: expected rows x,y,z",
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitudes_put_each_direction_up() {
        let u = golden_spiral(17);
        let mut u2 = u.clone();
        u2.push(-Vector3::z());
        u2.push(Vector3::z());
        for (r, d) in attitudes(&u2).iter().zip(&u2) {
            assert!((r.transpose() * Vector3::z() - d).norm() < 1e-12);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn planned_motions_carry_each_direction_to_the_next() {
        // The noise-free motions, integrated as the fit integrates them,
        // take u_k to u_{k+1} (to the coning/trapezoid error).
        let u = golden_spiral(12);
        let atts = attitudes(&u);
        for (k, w) in atts.windows(2).enumerate() {
            let (axis, angle) = relative_rotation(&w[0], &w[1]);
            let (t, r) = profile_rates(&axis, angle, 3.0, 100.0);
            let m = Motion::from_rates(k, k + 1, &t, &r, &Vector3::zeros()).unwrap();
            let rot = gyro::motion_rotation(&Matrix3::identity(), &m);
            let pred = rot.transpose() * u[k];
            assert!(
                (pred - u[k + 1]).norm() < 1e-3,
                "{k}: {}",
                (pred - u[k + 1]).norm()
            );
        }
    }
}
