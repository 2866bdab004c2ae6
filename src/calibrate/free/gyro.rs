//! The gyro half of the free-fixture calibration (Tedaldi, Pretto &
//! Menegatti, ICRA 2014, §IV-B; imu_tk): scale and misalignment from the
//! **motions between consecutive static positions** and from declared
//! known-angle turns (Ferraris et al. 1995), the bias from the static means.
//!
//! # Frames and units
//! * Sensor frame (GF): the gyro's own axes; raw rates `ω̃` in rad/s, raw
//!   angle increments in rad.
//! * Calibrated frame (BF): the orthonormal frame of the calibrated
//!   accelerometer ([`super`]): the gyro is calibrated *into* it, so its
//!   misalignment is a full 3 × 3 relative to the accelerometer triad.
//! * Gravity directions `u` are unit vectors along the calibrated specific
//!   force at rest (up, ENU sense), in BF.
//!
//! # Model
//! `ω = A (ω̃ − b)` with `A = I + Δ` a general 3 × 3 matrix (9 parameters,
//! [`PARAM_NAMES`]: `Δ` row-major, so `Δ_xx` is the x scale error and
//! `Δ_xy` the part of the y sensor axis seen by the calibrated x). The
//! sensor-model form of [`crate::sensor::errors`] is `ω̃ = b + (I + M) ω`
//! with `M = A⁻¹ − I`. The bias `b` is fixed before this fit (static means,
//! [`static_bias`]): over a motion of a few seconds it is seen only as
//! `b·T`, far more weakly than at rest.
//!
//! # Integration scheme
//! A motion is the sampled stretch from the last sample of static position
//! k to the first of position k + 1. Between samples i and i + 1 the rate
//! is taken constant at the trapezoidal mean `(ω̃_i + ω̃_{i+1})/2` (for
//! increment outputs, the increment of sample i + 1 itself), so the
//! rotation of the interval is the exact exponential `E_i = exp([φ_i]×)`,
//! `φ_i = A w_i`, `w_i = Δt_i ((ω̃_i + ω̃_{i+1})/2 − b)` (a rotation
//! vector, rad); the motion's rotation is the ordered product
//! `R = E_0 E_1 ⋯ E_{n−1}` (body at the end of the motion to body at its
//! start, `Ċ = C [ω]×`). Its error is the coning error of the
//! piecewise-constant rate: per interval at most `Δt³ |ω × ω̇| / 12`, i.e.
//! for a hand motion of 1 rad/s changing by 5 rad/s² sampled at 100 Hz,
//! 4·10⁻⁷ rad per interval and < 10⁻⁴ rad (0.006°) over a 3 s motion —
//! two orders below the 0.5° the method resolves. Earth rotation during a
//! motion (≤ 7.3·10⁻⁵ rad/s × T) is ignored.
//!
//! # Cost
//! The gravity direction predicted at the end of motion m is
//! `û_m = Rᵀ u_k`; its residual is the tangent-plane difference to the
//! measured `u_{k+1}`: `r_m = [e₁·û_m, e₂·û_m]/σ_m` (rad), `e₁, e₂` an
//! orthonormal pair perpendicular to `u_{k+1}`. `σ_m² = σ_u,k² + σ_u,k+1² +
//! N_g² T_m`: the two directions' standard errors (the accelerometer SEM
//! across the direction over g) and the gyro's angle random walk `N_g`
//! (from the static samples) over the motion's duration. A known-angle
//! turn j through `α_j` about the body axis `a_j` contributes the three
//! components of `A (θ̃_j − b T_j) − α_j a_j` over its integrated-angle SEM
//! (Ferraris' relation: about a fixed body axis the integrated rate
//! vector is the angle times the axis).
//!
//! # Jacobian
//! Perturbing `φ_i` by `δ` changes `E_i` to `E_i exp([J_r(φ_i) δ]×)`, with
//! `J_r` the right Jacobian of SO(3), so `R` becomes `R exp([δθ]×)` with
//! `δθ = Σ_i B_iᵀ J_r(φ_i) δφ_i`, `B_i = E_{i+1} ⋯ E_{n−1}`, and
//! `δû = [û]× δθ`. One backward pass (B from the end of the motion)
//! accumulates `∂θ/∂Δ_rc = Σ_i (B_iᵀ J_r(φ_i)) e_r w_i,c` for all nine
//! parameters. Checked against central differences in the tests.

use crate::error::{Error, Location, Result};
use crate::solver::lm::{minimize, LmOptions, Termination};
use argmin::core::{Error as ArgminError, Jacobian, Operator};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

/// Number of gyro parameters (the entries of `Δ`).
pub const N_PARAMS: usize = 9;

/// Names of `Δ`'s entries, row-major.
pub const PARAM_NAMES: [&str; N_PARAMS] = [
    "gyro.delta.xx",
    "gyro.delta.xy",
    "gyro.delta.xz",
    "gyro.delta.yx",
    "gyro.delta.yy",
    "gyro.delta.yz",
    "gyro.delta.zx",
    "gyro.delta.zy",
    "gyro.delta.zz",
];

/// One motion between two static positions, ready to integrate.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Index of the static position the motion starts from.
    pub from: usize,
    /// Index of the position it ends at.
    pub to: usize,
    /// Per interval, the bias-removed raw rotation vector `w_i` (sensor
    /// frame, rad), see the module docs.
    pub increments_rad: Vec<Vector3<f64>>,
    /// Duration, s.
    pub duration_s: f64,
}

impl Motion {
    /// A motion from raw **rate** samples `rates_rad_s` at times `t_s`
    /// (same length, increasing), the bias `bias_rad_s` removed.
    ///
    /// # Errors
    /// Fewer than two samples, lengths that differ, a non-increasing or
    /// non-finite time, a non-finite rate.
    pub fn from_rates(
        from: usize,
        to: usize,
        t_s: &[f64],
        rates_rad_s: &[Vector3<f64>],
        bias_rad_s: &Vector3<f64>,
    ) -> Result<Motion> {
        let bad = |m: String| Error::input(Location::field(format!("motion {from}→{to}")), m);
        if t_s.len() != rates_rad_s.len() || t_s.len() < 2 {
            return Err(bad(format!(
                "{} time stamps and {} rate samples: expected the same number, at least two",
                t_s.len(),
                rates_rad_s.len()
            )));
        }
        let mut w = Vec::with_capacity(t_s.len() - 1);
        for i in 0..t_s.len() - 1 {
            let dt = t_s[i + 1] - t_s[i];
            if !(dt.is_finite() && dt > 0.0) {
                return Err(bad(format!(
                    "time step {dt} s at sample {i} is not finite and positive"
                )));
            }
            let m = 0.5 * (rates_rad_s[i] + rates_rad_s[i + 1]) - bias_rad_s;
            if !m.iter().all(|v| v.is_finite()) {
                return Err(bad(format!("non-finite rate at sample {i}")));
            }
            w.push(m * dt);
        }
        Ok(Motion {
            from,
            to,
            increments_rad: w,
            duration_s: t_s[t_s.len() - 1] - t_s[0],
        })
    }

    /// A motion from raw angle **increments** (one per sample, each over
    /// its own interval `dt_s`), the bias removed as `b·Δt`. The first
    /// sample (the last of the static position) is not part of the motion:
    /// pass the increments of the samples after it.
    ///
    /// # Errors
    /// No increment, a non-finite value or a non-positive `dt_s`.
    pub fn from_increments(
        from: usize,
        to: usize,
        dt_s: f64,
        increments_rad: &[Vector3<f64>],
        bias_rad_s: &Vector3<f64>,
    ) -> Result<Motion> {
        let bad = |m: String| Error::input(Location::field(format!("motion {from}→{to}")), m);
        if increments_rad.is_empty() || !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(bad("no increment, or a non-positive sample interval".into()));
        }
        let w: Vec<Vector3<f64>> = increments_rad
            .iter()
            .map(|d| d - bias_rad_s * dt_s)
            .collect();
        if w.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(bad("non-finite increment".into()));
        }
        Ok(Motion {
            from,
            to,
            duration_s: dt_s * increments_rad.len() as f64,
            increments_rad: w,
        })
    }
}

/// A declared known-angle turn (Ferraris): its integrated raw gyro output,
/// the declared rotation and its standard error.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownTurn {
    /// Step label.
    pub label: String,
    /// `θ̃ − b T`: the raw integrated rate minus the bias over the turn,
    /// sensor frame, rad.
    pub integrated_rad: Vector3<f64>,
    /// The declared rotation vector `α a` in the calibrated frame, rad.
    pub declared_rad: Vector3<f64>,
    /// Standard error of each component of the integrated angle, rad.
    pub sem_rad: Vector3<f64>,
}

/// Everything the gyro fit sees.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroData {
    /// Calibrated gravity directions at the static positions (unit, BF).
    pub directions: Vec<Vector3<f64>>,
    /// Standard error of each direction, per tangent axis, rad.
    pub direction_sigma_rad: Vec<f64>,
    /// The motions.
    pub motions: Vec<Motion>,
    /// Angle random walk of the gyro, rad/√s (from the static samples).
    pub arw_rad_sqrt_s: f64,
    /// Horizontal Earth rate `Ω cos φ`, rad/s (`Ω` when the latitude is
    /// not known): the gravity direction turns by it relative to the
    /// inertial frame the gyro measures in, about an axis the unknown
    /// heading hides, so it enters each motion's σ as `(Ω cos φ T)²/2`
    /// per tangent component.
    pub earth_horizontal_rad_s: f64,
    /// Known-angle turns.
    pub turns: Vec<KnownTurn>,
}

/// `exp([φ]×)`, the rotation by the angle `|φ|` about `φ` (Rodrigues'
/// formula), through nalgebra's axis–angle constructor
/// ([`Rotation3::new`]).
pub fn exp_so3(phi: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::new(*phi).into_inner()
}

/// The right Jacobian of SO(3), `J_r(φ) = I − (1−cos θ)/θ² [φ]× +
/// (θ − sin θ)/θ³ [φ]×²`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let k = phi.cross_matrix();
    let (a, b) = if t2 < 1e-8 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    Matrix3::identity() - k * a + k * k * b
}

/// `A = I + Δ` from the parameter vector (row-major `Δ`).
pub fn a_matrix(x: &[f64]) -> Matrix3<f64> {
    let mut a = Matrix3::identity();
    for r in 0..3 {
        for c in 0..3 {
            a[(r, c)] += x[3 * r + c];
        }
    }
    a
}

/// The rotation of a motion under `A`: `R = Π exp([A w_i]×)`.
pub fn motion_rotation(a: &Matrix3<f64>, m: &Motion) -> Matrix3<f64> {
    let mut r = Matrix3::identity();
    for w in &m.increments_rad {
        r *= exp_so3(&(a * w));
    }
    r
}

/// `R` and `∂θ/∂Δ_rc` (column `3r + c`, a right perturbation of `R`).
fn motion_rotation_and_derivative(
    a: &Matrix3<f64>,
    m: &Motion,
) -> (Matrix3<f64>, nalgebra::SMatrix<f64, 3, 9>) {
    let mut b = Matrix3::identity();
    let mut g = nalgebra::SMatrix::<f64, 3, 9>::zeros();
    for w in m.increments_rad.iter().rev() {
        let phi = a * w;
        let p: Matrix3<f64> = b.transpose() * right_jacobian(&phi);
        for r in 0..3 {
            let col = p.column(r);
            for c in 0..3 {
                let s = w[c];
                for k in 0..3 {
                    g[(k, 3 * r + c)] += col[k] * s;
                }
            }
        }
        b = exp_so3(&phi) * b;
    }
    (b, g)
}

/// An orthonormal pair perpendicular to the unit vector `u`.
pub fn tangent_basis(u: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let seed = if u.x.abs() < 0.6 {
        Vector3::x()
    } else if u.y.abs() < 0.6 {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let e1 = (seed - u * u.dot(&seed)).normalize();
    let e2 = u.cross(&e1);
    (e1, e2)
}

/// Per motion, its σ of each tangent residual component, rad.
pub fn motion_sigma(data: &GyroData, m: &Motion) -> f64 {
    (data.direction_sigma_rad[m.from].powi(2)
        + data.direction_sigma_rad[m.to].powi(2)
        + data.arw_rad_sqrt_s.powi(2) * m.duration_s
        + 0.5 * (data.earth_horizontal_rad_s * m.duration_s).powi(2))
    .sqrt()
}

/// The gyro least-squares problem (for argmin): 2 residuals per motion,
/// 3 per known turn, each divided by its σ (⊕ a common floor).
#[derive(Debug, Clone)]
pub struct FreeGyroProblem<'a> {
    data: &'a GyroData,
    /// Floor added in quadrature to every motion's σ, rad.
    pub motion_floor_rad: f64,
    /// Floor added in quadrature to every turn component's SEM, rad.
    pub turn_floor_rad: f64,
    /// Which parameters are fitted (the others stay 0).
    pub fitted: [bool; N_PARAMS],
}

impl<'a> FreeGyroProblem<'a> {
    /// All nine parameters fitted, no floors.
    pub fn new(data: &'a GyroData) -> Self {
        FreeGyroProblem {
            data,
            motion_floor_rad: 0.0,
            turn_floor_rad: 0.0,
            fitted: [true; N_PARAMS],
        }
    }

    /// Number of residuals.
    pub fn n_residuals(&self) -> usize {
        2 * self.data.motions.len() + 3 * self.data.turns.len()
    }

    fn full(&self, x: &[f64]) -> [f64; N_PARAMS] {
        let mut out = [0.0; N_PARAMS];
        let mut it = x.iter();
        for (o, &f) in out.iter_mut().zip(&self.fitted) {
            if f {
                *o = *it.next().unwrap_or(&0.0);
            }
        }
        out
    }

    fn sigma_motion(&self, m: &Motion) -> f64 {
        motion_sigma(self.data, m).hypot(self.motion_floor_rad)
    }

    /// Unweighted residuals (rad) at the full parameter vector `x9`:
    /// motions' tangent components, then turns' components.
    pub fn raw_residuals(&self, x9: &[f64; N_PARAMS]) -> Vec<f64> {
        let a = a_matrix(x9);
        let mut out = Vec::with_capacity(self.n_residuals());
        for m in &self.data.motions {
            let r = motion_rotation(&a, m);
            let pred = r.transpose() * self.data.directions[m.from];
            let (e1, e2) = tangent_basis(&self.data.directions[m.to]);
            out.push(e1.dot(&pred));
            out.push(e2.dot(&pred));
        }
        for t in &self.data.turns {
            let d = a * t.integrated_rad - t.declared_rad;
            out.extend(d.iter());
        }
        out
    }

    /// The σ of every residual, rad, in [`Self::raw_residuals`] order.
    pub fn sigmas(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.n_residuals());
        for m in &self.data.motions {
            let s = self.sigma_motion(m);
            out.extend([s, s]);
        }
        for t in &self.data.turns {
            out.extend(t.sem_rad.iter().map(|s| s.hypot(self.turn_floor_rad)));
        }
        out
    }

    /// Weighted residuals at the fitted sub-vector `x`.
    pub fn residuals(&self, x: &[f64]) -> DVector<f64> {
        let r = self.raw_residuals(&self.full(x));
        let s = self.sigmas();
        DVector::from_iterator(r.len(), r.iter().zip(&s).map(|(r, s)| r / s))
    }

    /// The analytic Jacobian of [`Self::raw_residuals`] with respect to all
    /// nine parameters (unweighted).
    pub fn raw_jacobian(&self, x9: &[f64; N_PARAMS]) -> DMatrix<f64> {
        let a = a_matrix(x9);
        let mut j = DMatrix::zeros(self.n_residuals(), N_PARAMS);
        let mut row = 0;
        for m in &self.data.motions {
            let (r, g) = motion_rotation_and_derivative(&a, m);
            let pred = r.transpose() * self.data.directions[m.from];
            let (e1, e2) = tangent_basis(&self.data.directions[m.to]);
            let d = pred.cross_matrix() * g; // ∂û/∂Δ, 3 × 9
            for (k, e) in [e1, e2].iter().enumerate() {
                let v = e.transpose() * d;
                for c in 0..N_PARAMS {
                    j[(row + k, c)] = v[c];
                }
            }
            row += 2;
        }
        for t in &self.data.turns {
            // ∂(A θ)_r/∂Δ_rc = θ_c.
            for r in 0..3 {
                for c in 0..3 {
                    j[(row + r, 3 * r + c)] = t.integrated_rad[c];
                }
            }
            row += 3;
        }
        j
    }

    /// Weighted Jacobian at the fitted sub-vector `x` (fitted columns only).
    pub fn jacobian_matrix(&self, x: &[f64]) -> DMatrix<f64> {
        let full = self.raw_jacobian(&self.full(x));
        let s = self.sigmas();
        let cols: Vec<usize> = (0..N_PARAMS).filter(|&c| self.fitted[c]).collect();
        DMatrix::from_fn(full.nrows(), cols.len(), |r, k| full[(r, cols[k])] / s[r])
    }
}

impl Operator for FreeGyroProblem<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, x: &DVector<f64>) -> std::result::Result<DVector<f64>, ArgminError> {
        Ok(self.residuals(x.as_slice()))
    }
}

impl Jacobian for FreeGyroProblem<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, x: &DVector<f64>) -> std::result::Result<DMatrix<f64>, ArgminError> {
        Ok(self.jacobian_matrix(x.as_slice()))
    }
}

impl FreeGyroProblem<'_> {
    /// The sensitivity `S = ∂Δ̂/∂e = −(JᵀJ)⁻¹ Jᵀ ∂r/∂e` of the fitted
    /// parameters to external inputs `e` (the accelerometer parameters
    /// behind the directions, the gyro bias), given `dr_de`, the weighted
    /// residuals' derivative (N × n_e), at the fitted sub-vector `x`:
    /// the first-order two-stage correction (Murphy & Topel 1985) that
    /// carries the first stage's covariance into the second,
    /// `Σ_Δ += S Σ_e Sᵀ`. `None` when `JᵀJ` is singular.
    pub fn sensitivity(&self, x: &[f64], dr_de: &DMatrix<f64>) -> Option<DMatrix<f64>> {
        let j = self.jacobian_matrix(x);
        let jtj = j.transpose() * &j;
        let inv = jtj.try_inverse()?;
        Some(-(inv * j.transpose() * dr_de))
    }
}

/// The result of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FreeGyroCalibration {
    /// The fitted sub-vector (solver order).
    pub x: Vec<f64>,
    /// `Δ` (row-major), with the parameters not fitted at 0.
    pub delta: [f64; N_PARAMS],
    /// Which were fitted.
    pub fitted: [bool; N_PARAMS],
    /// Covariance of the fitted parameters (fitted order), scaled by
    /// χ²/dof when dof > 0; `None` when rank deficient.
    pub covariance: Option<DMatrix<f64>>,
    /// Rank of the column-normalised weighted Jacobian.
    pub rank: usize,
    /// Its condition number.
    pub condition: Option<f64>,
    /// Weighted χ².
    pub chi2: f64,
    /// Residuals minus fitted parameters.
    pub dof: usize,
    /// Solver iterations.
    pub iterations: u64,
    /// Which test ended the fit.
    pub termination: Termination,
    /// The floor added to every motion's σ (rad) so that χ²/dof ≤ 1.
    pub motion_floor_rad: f64,
    /// The floor added to every turn component's SEM, rad.
    pub turn_floor_rad: f64,
    /// Per motion, the angle between the predicted and measured gravity
    /// direction, rad.
    pub motion_errors_rad: Vec<f64>,
    /// Per turn, `|A θ̃ − α a|`, rad.
    pub turn_errors_rad: Vec<f64>,
}

impl FreeGyroCalibration {
    /// `A = I + Δ`.
    pub fn a(&self) -> Matrix3<f64> {
        a_matrix(&self.delta)
    }
}

/// Per motion, the angle (rad) between `Rᵀ u_from` under `A` and the
/// measured `u_to`: the model-free check of a gyro calibration.
pub fn direction_errors(a: &Matrix3<f64>, data: &GyroData) -> Vec<f64> {
    data.motions
        .iter()
        .map(|m| {
            let pred = motion_rotation(a, m).transpose() * data.directions[m.from];
            let to = data.directions[m.to];
            pred.cross(&to).norm().atan2(pred.dot(&to))
        })
        .collect()
}

/// Which of the nine `Δ` entries the data can determine: all nine with
/// motions or with turns about three independent axes; the caller may
/// restrict further.
fn check_data(data: &GyroData) -> Result<()> {
    let n = data.directions.len();
    if data.direction_sigma_rad.len() != n {
        return Err(Error::input(
            Location::field("direction_sigma_rad"),
            "one σ per direction expected",
        ));
    }
    for m in &data.motions {
        if m.from >= n || m.to >= n {
            return Err(Error::input(
                Location::field(format!("motion {}→{}", m.from, m.to)),
                format!("position index out of range ({n} positions)"),
            ));
        }
    }
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if data.direction_sigma_rad.iter().any(|&s| !ok(s))
        || !(data.arw_rad_sqrt_s.is_finite() && data.arw_rad_sqrt_s >= 0.0)
        || data.turns.iter().any(|t| !t.sem_rad.iter().all(|&s| ok(s)))
    {
        return Err(Error::input(
            Location::field("sigma"),
            "a direction σ, turn SEM or angle random walk that is not finite and positive",
        ));
    }
    Ok(())
}

/// The problem with the floors and fitted set of a finished fit (to
/// evaluate residuals or sensitivities at its solution).
pub fn problem_of<'a>(data: &'a GyroData, fit: &FreeGyroCalibration) -> FreeGyroProblem<'a> {
    FreeGyroProblem {
        data,
        motion_floor_rad: fit.motion_floor_rad,
        turn_floor_rad: fit.turn_floor_rad,
        fitted: fit.fitted,
    }
}

/// Fit the fitted entries of `Δ` by Levenberg–Marquardt from `Δ = 0`, then
/// raise a floor on the motions' (and turns') σ until χ²/dof ≤ 1 and refit
/// (at most [`super::FLOOR_ROUNDS`] rounds) — the same rule as the
/// accelerometer's [`super::Weighting::SemWithFloor`], so that the σ stay
/// honest when the motions carry errors the model lacks (time skew, linear
/// acceleration at the ends, g-sensitivity).
///
/// # Errors
/// Fewer residuals than fitted parameters, inconsistent data
/// ([`Error::Input`]); the solver failing ([`Error::Computation`]).
pub fn fit(data: &GyroData, fitted: [bool; N_PARAMS]) -> Result<FreeGyroCalibration> {
    fit_within(data, fitted, LmOptions::default().max_iters)
}

/// [`fit`] with at most `max_iters` solver iterations per fit
/// (`calibrate --max-iters`).
///
/// # Errors
/// As [`fit`]; reaching the limit is an input error naming `max_iters`.
pub fn fit_within(
    data: &GyroData,
    fitted: [bool; N_PARAMS],
    max_iters: u64,
) -> Result<FreeGyroCalibration> {
    check_data(data)?;
    let mut p = FreeGyroProblem::new(data);
    p.fitted = fitted;
    let k = fitted.iter().filter(|&&f| f).count();
    let n = p.n_residuals();
    if n < k || k == 0 {
        return Err(Error::input(
            Location::field("motions"),
            format!(
                "{} motions and {} known-angle turns give {n} gyro residuals for {k} parameters: \
                 the free fixture needs motions between the static positions (a continuous \
                 recording) or turns about three axes",
                data.motions.len(),
                data.turns.len()
            ),
        ));
    }
    let dof = n - k;
    let mut out = solve(&p, k, max_iters)?;
    for _ in 0..super::FLOOR_ROUNDS {
        if dof == 0 {
            break;
        }
        let raw = p.raw_residuals(&p.full(out.x.as_slice()));
        let (mf, tf) = floors_for(&p, &raw, dof);
        let done = (mf - p.motion_floor_rad).abs() <= 0.01 * mf.max(f64::MIN_POSITIVE)
            && (tf - p.turn_floor_rad).abs() <= 0.01 * tf.max(f64::MIN_POSITIVE);
        if done {
            break;
        }
        p.motion_floor_rad = mf;
        p.turn_floor_rad = tf;
        out = solve(&p, k, max_iters)?;
    }
    let x9 = p.full(out.x.as_slice());
    let jw = p.jacobian_matrix(out.x.as_slice());
    let (rank, condition, covariance) = super::covariance_of(&jw, out.chi2, dof);
    let a = a_matrix(&x9);
    let turn_errors_rad = data
        .turns
        .iter()
        .map(|t| (a * t.integrated_rad - t.declared_rad).norm())
        .collect();
    Ok(FreeGyroCalibration {
        x: out.x.as_slice().to_vec(),
        delta: x9,
        fitted,
        covariance,
        rank,
        condition,
        chi2: out.chi2,
        dof,
        iterations: out.iterations,
        termination: out.termination,
        motion_floor_rad: p.motion_floor_rad,
        turn_floor_rad: p.turn_floor_rad,
        motion_errors_rad: direction_errors(&a, data),
        turn_errors_rad,
    })
}

fn solve(
    p: &FreeGyroProblem<'_>,
    k: usize,
    max_iters: u64,
) -> Result<crate::solver::lm::LmOutcome> {
    let options = LmOptions {
        max_iters,
        ..LmOptions::default()
    };
    let out = minimize(p.clone(), DVector::zeros(k), &options)
        .map_err(|e| super::lm_error(e, "gyro", ""))?;
    if !out.x.iter().all(|v| v.is_finite()) {
        return Err(Error::Computation(
            "the free-fixture gyro fit gave non-finite parameters".into(),
        ));
    }
    Ok(out)
}

/// Floors (motion, turn) that bring χ² down to `dof`: one common factor
/// `λ ≥ 0` on a floor proportional to each group's median σ, found by
/// bisection (χ² decreases monotonically in λ).
fn floors_for(p: &FreeGyroProblem<'_>, raw: &[f64], dof: usize) -> (f64, f64) {
    let nm = 2 * p.data.motions.len();
    let base_m: Vec<f64> = p
        .data
        .motions
        .iter()
        .map(|m| motion_sigma(p.data, m))
        .collect();
    let base_t: Vec<f64> = p
        .data
        .turns
        .iter()
        .flat_map(|t| t.sem_rad.iter().copied())
        .collect();
    let med = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(0.0)
    };
    let (mm, mt) = (med(&base_m), med(&base_t));
    let chi2 = |lam: f64| -> f64 {
        let mut s = 0.0;
        for (i, r) in raw.iter().enumerate() {
            let sig2 = if i < nm {
                base_m[i / 2].powi(2) + (lam * mm).powi(2)
            } else {
                base_t[i - nm].powi(2) + (lam * mt).powi(2)
            };
            s += r * r / sig2;
        }
        s
    };
    let target = dof as f64;
    let c0 = chi2(0.0);
    if !c0.is_finite() || c0 <= target {
        return (0.0, 0.0);
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    while chi2(hi) > target && hi < 1e12 {
        hi *= 4.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if chi2(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (hi * mm, hi * mt)
}

/// The gyro bias from the static means `omega_rad_s` (sensor frame) with
/// their SEMs: the inverse-variance weighted mean per axis, and its
/// standard error — the larger of the propagated SEM and the scatter of
/// the means about it over √N (in-run drift and the unknown Earth-rate
/// projection of each hold show up there). `earth_rad_s`, when given,
/// is subtracted from each position's mean first (the part of the Earth
/// rate the caller can predict, e.g. its vertical component).
///
/// # Errors
/// No position, or non-finite means or non-positive SEMs.
pub fn static_bias(
    omega_rad_s: &[Vector3<f64>],
    sem_rad_s: &[Vector3<f64>],
    earth_rad_s: Option<&[Vector3<f64>]>,
) -> Result<(Vector3<f64>, Vector3<f64>)> {
    if omega_rad_s.is_empty() || sem_rad_s.len() != omega_rad_s.len() {
        return Err(Error::input(
            Location::field("positions"),
            "no static position with gyro means and SEMs",
        ));
    }
    let n = omega_rad_s.len() as f64;
    let mut b = Vector3::zeros();
    let mut s = Vector3::zeros();
    for i in 0..3 {
        let (mut sw, mut swx) = (0.0, 0.0);
        for (k, (w, e)) in omega_rad_s.iter().zip(sem_rad_s).enumerate() {
            let v = w[i] - earth_rad_s.map_or(0.0, |er| er[k][i]);
            let se = e[i];
            if !(v.is_finite() && se.is_finite() && se > 0.0) {
                return Err(Error::input(
                    Location::field(format!("positions[{k}]")),
                    "gyro mean not finite or SEM not positive",
                ));
            }
            sw += 1.0 / (se * se);
            swx += v / (se * se);
        }
        b[i] = swx / sw;
        let sem = (1.0 / sw).sqrt();
        let scatter = if omega_rad_s.len() > 1 {
            let ss: f64 = omega_rad_s
                .iter()
                .enumerate()
                .map(|(k, w)| (w[i] - earth_rad_s.map_or(0.0, |er| er[k][i]) - b[i]).powi(2))
                .sum();
            (ss / (n - 1.0)).sqrt() / n.sqrt()
        } else {
            0.0
        };
        s[i] = sem.max(scatter);
    }
    Ok((b, s))
}

/// `(b, G, per-axis 4 × 4 covariance of (b_i, G_i·))` of
/// [`static_bias_g_sensitivity`].
pub type StaticFit = (Vector3<f64>, Matrix3<f64>, [nalgebra::Matrix4<f64>; 3]);

/// The gyro bias and g-sensitivity from the static means: per gyro axis i
/// the weighted linear least squares `ω̃_k,i = b_i + G_i · f_k` over the
/// positions (`f_k` the calibrated specific force, m/s²), weights the
/// SEMs, the covariance scaled by χ²/dof when it exceeds 1 (in-run drift
/// and the Earth rate's projection at each attitude scatter the means
/// beyond their SEM). Returns `b` (rad/s), `G` (rows, (rad/s)/(m/s²)) and
/// per axis the 4 × 4 covariance of `(b_i, G_i,x, G_i,y, G_i,z)`.
///
/// # Errors
/// Fewer than five positions, non-finite data, a singular design (the
/// attitudes do not span the sphere).
pub fn static_bias_g_sensitivity(
    omega_rad_s: &[Vector3<f64>],
    sem_rad_s: &[Vector3<f64>],
    f_m_s2: &[Vector3<f64>],
    earth_rad_s: Option<&[Vector3<f64>]>,
) -> Result<StaticFit> {
    let n = omega_rad_s.len();
    if n < 5 || sem_rad_s.len() != n || f_m_s2.len() != n {
        return Err(Error::input(
            Location::field("positions"),
            format!("{n} static positions: the gyro g-sensitivity needs at least five"),
        ));
    }
    let mut b = Vector3::zeros();
    let mut g = Matrix3::zeros();
    let mut covs = [nalgebra::Matrix4::zeros(); 3];
    for i in 0..3 {
        let mut ata = nalgebra::Matrix4::<f64>::zeros();
        let mut atb = nalgebra::Vector4::<f64>::zeros();
        let mut rows = Vec::with_capacity(n);
        for k in 0..n {
            let s = sem_rad_s[k][i];
            let y = omega_rad_s[k][i] - earth_rad_s.map_or(0.0, |e| e[k][i]);
            let f = f_m_s2[k];
            if !(s.is_finite() && s > 0.0 && y.is_finite() && f.iter().all(|v| v.is_finite())) {
                return Err(Error::input(
                    Location::field(format!("positions[{k}]")),
                    "gyro mean or specific force not finite, or SEM not positive",
                ));
            }
            let a = nalgebra::Vector4::new(1.0, f.x, f.y, f.z) / s;
            ata += a * a.transpose();
            atb += a * (y / s);
            rows.push((a, y / s));
        }
        let inv = ata.try_inverse().ok_or_else(|| {
            Error::Computation(
                "the static attitudes do not determine the gyro g-sensitivity (singular design)"
                    .into(),
            )
        })?;
        let x = inv * atb;
        let chi2: f64 = rows.iter().map(|(a, y)| (y - a.dot(&x)).powi(2)).sum();
        let scale = if n > 4 {
            (chi2 / (n - 4) as f64).max(1.0)
        } else {
            1.0
        };
        b[i] = x[0];
        for j in 0..3 {
            g[(i, j)] = x[1 + j];
        }
        covs[i] = inv * scale;
    }
    Ok((b, g, covs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion_about(axis: Vector3<f64>, angle: f64, n: usize, from: usize, to: usize) -> Motion {
        // A smooth profile θ(s) = angle (s − sin 2πs/2π) sampled at n + 1 points.
        let dt = 0.01;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * dt).collect();
        let big_t = n as f64 * dt;
        let rates: Vec<Vector3<f64>> = t
            .iter()
            .map(|&ti| {
                let s = ti / big_t;
                axis.normalize() * angle * (1.0 - (std::f64::consts::TAU * s).cos()) / big_t
            })
            .collect();
        Motion::from_rates(from, to, &t, &rates, &Vector3::zeros()).unwrap()
    }

    fn data() -> GyroData {
        let dirs = vec![
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.3, -0.2, 0.9).normalize(),
            Vector3::new(-0.7, 0.5, 0.2).normalize(),
            Vector3::new(0.1, 0.9, -0.3).normalize(),
        ];
        let motions = vec![
            motion_about(Vector3::new(1.0, 0.2, 0.1), 0.8, 200, 0, 1),
            motion_about(Vector3::new(0.1, 1.0, -0.4), 1.4, 300, 1, 2),
            motion_about(Vector3::new(-0.3, 0.2, 1.0), 2.0, 250, 2, 3),
            motion_about(Vector3::new(0.5, -0.5, 0.7), 1.1, 150, 3, 0),
        ];
        GyroData {
            direction_sigma_rad: vec![1e-4; dirs.len()],
            directions: dirs,
            motions,
            arw_rad_sqrt_s: 1e-4,
            earth_horizontal_rad_s: 0.0,
            turns: vec![KnownTurn {
                label: "x_rot".into(),
                integrated_rad: Vector3::new(-6.2, 0.05, -0.02),
                declared_rad: Vector3::new(-std::f64::consts::TAU, 0.0, 0.0),
                sem_rad: Vector3::repeat(1e-3),
            }],
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let d = data();
        let p = FreeGyroProblem::new(&d);
        let x = [
            0.01, -0.003, 0.002, 0.004, -0.02, 0.001, -0.002, 0.003, 0.015,
        ];
        let j = p.raw_jacobian(&x);
        let h = 1e-6;
        for c in 0..N_PARAMS {
            let (mut xp, mut xm) = (x, x);
            xp[c] += h;
            xm[c] -= h;
            let (rp, rm) = (p.raw_residuals(&xp), p.raw_residuals(&xm));
            for r in 0..rp.len() {
                let fd = (rp[r] - rm[r]) / (2.0 * h);
                assert!(
                    (fd - j[(r, c)]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "row {r} col {c}: analytic {} vs differences {fd}",
                    j[(r, c)]
                );
            }
        }
    }

    #[test]
    fn exp_and_right_jacobian_are_consistent() {
        let phi = Vector3::new(0.3, -0.2, 0.5);
        let d = Vector3::new(1e-7, -2e-7, 0.5e-7);
        let lhs = exp_so3(&(phi + d));
        let rhs = exp_so3(&phi) * exp_so3(&(right_jacobian(&phi) * d));
        assert!((lhs - rhs).norm() < 1e-12);
        let r = exp_so3(&phi);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
    }

    #[test]
    fn bias_of_static_means() {
        let w = [Vector3::new(1.0, 2.0, 3.0), Vector3::new(1.2, 2.0, 2.8)];
        let s = [Vector3::repeat(0.1), Vector3::repeat(0.1)];
        let (b, sb) = static_bias(&w, &s, None).unwrap();
        assert!((b - Vector3::new(1.1, 2.0, 2.9)).norm() < 1e-12);
        assert!(sb.iter().all(|v| v.is_finite() && *v > 0.0));
        assert!(static_bias(&[], &[], None).is_err());
    }
}
