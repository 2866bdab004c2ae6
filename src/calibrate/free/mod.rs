//! Accelerometer calibration without a precise table: the free-fixture
//! ("multi-position, unknown attitude") model of Tedaldi, Pretto &
//! Menegatti, "A robust and easy to implement method for IMU calibration
//! without external equipments", ICRA 2014 (imu_tk), §III-A and §IV-A.
//!
//! The gyro half (integrating the gyro over the motions between positions,
//! §IV-B) is [`gyro`]; [`fixture`] runs both on a dataset for
//! `calibrate --fixture free`.
//!
//! # Frames and units
//! * *Sensor frame* (AF): the accelerometer's own, generally non-orthogonal,
//!   axes; the measured mean specific force `f̃` of a position is in it, in
//!   m/s² (SI, as everywhere inside the library).
//! * *Calibrated frame* (BF): orthonormal, defined from the sensor axes by
//!   the triangular misalignment below. In the paper's reading (the
//!   readings are coordinates along skewed basis vectors) x_B is the first
//!   basis vector and y_B lies in the plane of the first two; in terms of
//!   the accelerometers' *sensitive* axes (the rows of `(T K)⁻¹`, which is
//!   upper triangular) z_B lies along the z accelerometer's sensitive axis
//!   and y_B in the plane of the y and z sensitive axes. The attitude of BF
//!   relative to the Earth at each position is unknown and never
//!   estimated: only `|f|` is used.
//! * Angles in rad (small-angle entries of `T`), scale factors
//!   dimensionless, biases in m/s².
//!
//! # Model (paper eq. 8–10, with imu_tk's sign convention)
//! ```text
//! f_cal = T K (f̃ − b)
//!
//!     ⎡ 1  −α_yz   α_zy ⎤         ⎡ 1+s_x              ⎤
//! T = ⎢ 0    1    −α_zx ⎥     K = ⎢       1+s_y        ⎥
//!     ⎣ 0    0      1   ⎦         ⎣             1+s_z  ⎦
//! ```
//! Parameter vector (this order everywhere, [`PARAM_NAMES`]):
//! `[α_yz, α_zy, α_zx, s_x, s_y, s_z, b_x, b_y, b_z]`.
//!
//! # Why three angles, and why this makes the model identifiable
//! A general linear accelerometer error is `f_cal = M (f̃ − b)` with `M`
//! any 3×3 matrix (9 entries). At a static position the true specific
//! force is `R_k g_up` with an unknown rotation `R_k`, so the data fix
//! only `|M (f̃ − b)| = g`; that is unchanged by `M → Q M` for any rotation
//! `Q`, so 3 of the 9 entries of `M` are not observable. The QR
//! decomposition `M = Q U` (`U` upper triangular with positive diagonal)
//! is unique, so choosing `M` upper triangular removes exactly those 3
//! degrees of freedom: `U = T K` with `T` unit upper triangular (the three
//! angles α_yz, α_zy, α_zx) and `K` the positive diagonal. Geometrically
//! (skewed basis vectors, as the paper), `T`'s first column `(1, 0, 0)`
//! says the first sensor basis vector *is* the calibrated x axis, its
//! second column puts the second in the calibrated x–y plane (one angle,
//! α_yz, off 90°), and its third gives the third two angles (α_zy about y,
//! α_zx about x). Fixing the frame this way is the paper's eq. 8: three
//! rotations are absorbed by the unknown attitudes, leaving 3 + 3 + 3 = 9
//! identifiable parameters, provided the positions span the sphere (see
//! [`DesignCheck`]).
//!
//! # Cost (paper eq. 10)
//! `χ² = Σ_k ((|f_cal,k| − g)/σ_k)²`, `σ_k` the standard error of `|f̃_k|`
//! propagated from the per-axis SEMs of the position's mean, `σ_k² = Σ_i
//! (f̃_k,i/|f̃_k|)² sem_k,i²` (the paper weights all positions equally; the
//! SEM weighting is this crate's default, so that a short, noisy hold
//! counts less; [`Weighting::Uniform`] gives the paper's cost).
//! Fitted by [`crate::solver::lm`] with the analytic Jacobian of
//! [`FreeAccelProblem::jacobian_matrix`], started at `b = 0`, `s = 0`,
//! `T = I`.
//!
//! # Uncertainty
//! Covariance `(JᵀJ)⁻¹ · χ²/dof` from the weighted Jacobian at the solution
//! (`dof = N − 9`): the scaling by the reduced χ² makes the σ honest when
//! the SEMs understate the scatter about the model (e.g. position-dependent
//! errors the model lacks). Rank and condition number come from the SVD of
//! the column-normalised Jacobian.

use crate::calibrate::observability::{bounded_svd, RANK_TOL};
use crate::dataset::Dataset;
use crate::error::{Error, Location, Result};
use crate::io::number_format::fixed;
use crate::solver::lm::{minimize, LmError, LmOptions, Termination};
use argmin::core::{Error as ArgminError, Jacobian, Operator};
use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, Vector3};

pub mod fixture;
pub mod gyro;
pub mod plan;

/// The vertical Earth rate `Ω sin φ` (rad/s) to remove from the static
/// gyro means ([`fixture::FreeOptions::earth_vertical_rad_s`]): only for
/// gyros that see it (navigation and tactical grade, whose bias is below
/// the Earth rate) and only when the latitude is known; `None` otherwise
/// (a MEMS gyro's bias absorbs it, and an unknown latitude cannot be
/// assumed).
pub fn earth_vertical_rad_s(
    grade: Option<crate::latitude::estimate::Grade>,
    latitude_rad: Option<f64>,
) -> Option<f64> {
    use crate::latitude::estimate::Grade;
    match (grade, latitude_rad) {
        (Some(Grade::Navigation | Grade::Tactical), Some(lat)) => {
            Some(crate::geo::earth::EARTH_RATE_RAD_S * lat.sin())
        }
        _ => None,
    }
}

/// Number of parameters of the accelerometer model.
pub const N_PARAMS: usize = 9;

/// Names of the parameters, in the order of the parameter vector.
pub const PARAM_NAMES: [&str; N_PARAMS] = [
    "accel.misalignment.yz",
    "accel.misalignment.zy",
    "accel.misalignment.zx",
    "accel.scale.x",
    "accel.scale.y",
    "accel.scale.z",
    "accel.bias.x",
    "accel.bias.y",
    "accel.bias.z",
];

/// Smallest eigenvalue of the mean direction dyad `(1/N) Σ u_k u_kᵀ` (its
/// eigenvalues sum to 1; 1/3 each for directions covering the sphere
/// evenly) below which [`DesignCheck::warning`] is raised: 0.05 is a mean
/// squared component of 0.05 along the weakest direction, as when every
/// measured gravity direction lies within about 13° (asin √0.05) of one
/// plane. Then the scale and bias along the plane's normal are determined
/// only through small projections, and their σ grow accordingly.
pub const DESIGN_MIN_EIGENVALUE: f64 = 0.05;

/// Fewest positions for a fit: one more than the parameters, so that the
/// reduced χ² (and hence the σ) is defined.
pub const MIN_POSITIONS: usize = N_PARAMS + 1;

/// One static position: the mean specific force in the sensor frame and
/// the standard error of its norm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreePosition {
    /// Mean measured specific force `f̃`, sensor frame, m/s².
    pub f_m_s2: Vector3<f64>,
    /// Standard error of `|f̃|`, m/s² (positive).
    pub sem_norm_m_s2: f64,
}

impl FreePosition {
    /// A position from its mean and per-axis SEMs, `σ² = Σ (f̃_i/|f̃|)² sem_i²`.
    ///
    /// # Errors
    /// Non-finite or zero `f`, or SEMs that are not finite and positive in
    /// the norm.
    pub fn from_mean(f_m_s2: Vector3<f64>, sem_m_s2: Vector3<f64>) -> Result<Self> {
        let n = f_m_s2.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(Error::input(
                Location::field("f_m_s2"),
                format!("specific force {f_m_s2:?} is not a finite non-zero vector"),
            ));
        }
        let u = f_m_s2 / n;
        let s2: f64 = (0..3).map(|i| (u[i] * sem_m_s2[i]).powi(2)).sum();
        let sem = s2.sqrt();
        if !(sem.is_finite() && sem > 0.0) {
            return Err(Error::input(
                Location::field("f_sem_m_s2"),
                format!("SEM {sem_m_s2:?} gives no positive finite SEM of |f|"),
            ));
        }
        Ok(FreePosition {
            f_m_s2,
            sem_norm_m_s2: sem,
        })
    }
}

/// The static positions of a dataset (every step of kind `static`, in
/// order), with their SEMs.
///
/// # Errors
/// A static step without accelerometer SEMs (an averages dataset that
/// gives none), or with a non-finite mean.
pub fn positions_from_dataset(ds: &Dataset) -> Result<Vec<FreePosition>> {
    let mut out = Vec::new();
    for s in ds.steps.iter().filter(|s| s.kind == "static") {
        let a = &s.average;
        let sem = a.f_sem_m_s2.ok_or_else(|| {
            Error::input(
                Location::field(format!("step '{}'", a.label)),
                "no accelerometer SEM: the free-fixture fit weights each position by it",
            )
        })?;
        out.push(
            FreePosition::from_mean(a.f_m_s2, sem)
                .map_err(|e| relabel(e, &format!("step '{}'", a.label)))?,
        );
    }
    Ok(out)
}

fn relabel(e: Error, field: &str) -> Error {
    match e {
        Error::Input { message, .. } => Error::input(Location::field(field), message),
        other => other,
    }
}

/// The nine parameters of [`FreeAccelParams::calibrate`]'s model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeAccelParams {
    /// `[α_yz, α_zy, α_zx]`, rad (entries of `T`, see the module docs).
    pub misalignment_rad: [f64; 3],
    /// Scale errors `s` (`K = diag(1 + s)`), dimensionless.
    pub scale: Vector3<f64>,
    /// Bias `b`, sensor frame, m/s².
    pub bias_m_s2: Vector3<f64>,
}

impl Default for FreeAccelParams {
    /// The start of the fit: `T = I`, `s = 0`, `b = 0`.
    fn default() -> Self {
        FreeAccelParams {
            misalignment_rad: [0.0; 3],
            scale: Vector3::zeros(),
            bias_m_s2: Vector3::zeros(),
        }
    }
}

impl FreeAccelParams {
    /// From the parameter vector (order of [`PARAM_NAMES`]).
    pub fn from_slice(x: &[f64; N_PARAMS]) -> Self {
        FreeAccelParams {
            misalignment_rad: [x[0], x[1], x[2]],
            scale: Vector3::new(x[3], x[4], x[5]),
            bias_m_s2: Vector3::new(x[6], x[7], x[8]),
        }
    }

    /// The parameter vector (order of [`PARAM_NAMES`]).
    pub fn to_array(&self) -> [f64; N_PARAMS] {
        let [a, b, c] = self.misalignment_rad;
        [
            a,
            b,
            c,
            self.scale.x,
            self.scale.y,
            self.scale.z,
            self.bias_m_s2.x,
            self.bias_m_s2.y,
            self.bias_m_s2.z,
        ]
    }

    /// The misalignment `T` (paper eq. 8, imu_tk's signs).
    pub fn t(&self) -> Matrix3<f64> {
        let [yz, zy, zx] = self.misalignment_rad;
        Matrix3::new(1.0, -yz, zy, 0.0, 1.0, -zx, 0.0, 0.0, 1.0)
    }

    /// The scale matrix `K = diag(1 + s)`.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.scale.add_scalar(1.0))
    }

    /// Calibrated specific force `f_cal = T K (f̃ − b)`, m/s² (paper eq. 9).
    pub fn calibrate(&self, f_m_s2: &Vector3<f64>) -> Vector3<f64> {
        self.t() * self.k() * (f_m_s2 - self.bias_m_s2)
    }
}

/// How the positions are weighted in the cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weighting {
    /// By the SEM of each position's `|f̃|` (the default; see the module
    /// docs).
    #[default]
    Sem,
    /// All positions alike (σ_k = 1 m/s²), as the paper's eq. 10 and
    /// imu_tk: minimises the RMS of `|f_cal| − g` itself. Preferable when
    /// the misfit is dominated by model errors rather than by noise
    /// (χ²/dof ≫ 1 under [`Weighting::Sem`]), since the SEMs then only
    /// say which holds were long, not which fit the model better.
    Uniform,
    /// By `√(sem_k² + floor²)`, one floor common to all positions, raised
    /// until χ²/dof = 1 (zero when the SEMs already explain the misfit):
    /// the SEMs still rank short holds below long ones, but a misfit that
    /// is not noise no longer lets the longest holds dominate. The floor
    /// is found by bisection at fixed residuals, then the fit is repeated
    /// (at most [`FLOOR_ROUNDS`] times, until the floor changes by < 1 %).
    SemWithFloor,
}

impl Weighting {
    /// `sem`, `uniform` or `sem-with-floor`.
    pub fn name(self) -> &'static str {
        match self {
            Weighting::Sem => "sem",
            Weighting::Uniform => "uniform",
            Weighting::SemWithFloor => "sem-with-floor",
        }
    }
}

/// Rounds of refitting for [`Weighting::SemWithFloor`].
pub const FLOOR_ROUNDS: usize = 8;

/// The weighted least-squares problem, for argmin: residuals
/// `(|T K (f̃_k − b)| − g)/σ_k` and their analytic Jacobian.
#[derive(Debug, Clone)]
pub struct FreeAccelProblem<'a> {
    positions: &'a [FreePosition],
    gravity_m_s2: f64,
    weighting: Weighting,
    /// Which parameters are fitted; the others stay at 0 and the vectors
    /// the problem takes and its Jacobian's columns are the fitted ones.
    pub fitted: [bool; N_PARAMS],
}

impl<'a> FreeAccelProblem<'a> {
    /// The problem for these positions and local gravity (m/s²), weighted
    /// by the SEMs.
    pub fn new(positions: &'a [FreePosition], gravity_m_s2: f64) -> Self {
        Self::with_weighting(positions, gravity_m_s2, Weighting::Sem)
    }

    /// The problem with a chosen [`Weighting`].
    pub fn with_weighting(
        positions: &'a [FreePosition],
        gravity_m_s2: f64,
        weighting: Weighting,
    ) -> Self {
        FreeAccelProblem {
            positions,
            gravity_m_s2,
            weighting,
            fitted: [true; N_PARAMS],
        }
    }

    fn sigma(&self, q: &FreePosition) -> f64 {
        match self.weighting {
            Weighting::Sem | Weighting::SemWithFloor => q.sem_norm_m_s2,
            Weighting::Uniform => 1.0,
        }
    }

    /// The full parameter vector from the fitted entries `x`.
    pub fn full(&self, x: &[f64]) -> [f64; N_PARAMS] {
        let mut out = [0.0; N_PARAMS];
        let mut it = x.iter();
        for (o, &f) in out.iter_mut().zip(&self.fitted) {
            if f {
                *o = *it.next().unwrap_or(&0.0);
            }
        }
        out
    }

    /// Weighted residuals at the fitted entries `x` (all [`N_PARAMS`] by
    /// default).
    pub fn residuals(&self, x: &[f64]) -> DVector<f64> {
        let p = params_of(&self.full(x));
        DVector::from_iterator(
            self.positions.len(),
            self.positions
                .iter()
                .map(|q| (p.calibrate(&q.f_m_s2).norm() - self.gravity_m_s2) / self.sigma(q)),
        )
    }

    /// Analytic Jacobian of [`Self::residuals`] (N × 9).
    ///
    /// # Formula
    /// With `v = f̃ − b`, `w = K v`, `h = T w`, `û = h/|h|`:
    /// `∂|h|/∂b = −ûᵀ T K`, `∂|h|/∂s_i = (ûᵀ T)_i v_i`,
    /// `∂|h|/∂α_yz = −û_x w_y`, `∂|h|/∂α_zy = û_x w_z`,
    /// `∂|h|/∂α_zx = −û_y w_z`; each row divided by `σ_k`. A position whose
    /// calibrated force is zero (no direction) gets a zero row.
    pub fn jacobian_matrix(&self, x: &[f64]) -> DMatrix<f64> {
        let j = self.full_jacobian(x);
        let cols: Vec<usize> = (0..N_PARAMS).filter(|&c| self.fitted[c]).collect();
        DMatrix::from_fn(j.nrows(), cols.len(), |r, k| j[(r, cols[k])])
    }

    /// [`Self::jacobian_matrix`] with all nine columns.
    fn full_jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let p = params_of(&self.full(x));
        let (t, k) = (p.t(), p.k());
        let mut j = DMatrix::zeros(self.positions.len(), N_PARAMS);
        for (r, q) in self.positions.iter().enumerate() {
            let v = q.f_m_s2 - p.bias_m_s2;
            let w = k * v;
            let h = t * w;
            let n = h.norm();
            if !(n.is_finite() && n > 0.0) {
                continue;
            }
            let u = h / n;
            let ut = t.transpose() * u; // (ûᵀ T)ᵀ
            let utk = k * ut; // (ûᵀ T K)ᵀ, K diagonal
            let row = [
                -u.x * w.y,
                u.x * w.z,
                -u.y * w.z,
                ut.x * v.x,
                ut.y * v.y,
                ut.z * v.z,
                -utk.x,
                -utk.y,
                -utk.z,
            ];
            for (c, d) in row.iter().enumerate() {
                j[(r, c)] = d / self.sigma(q);
            }
        }
        j
    }
}

fn params_of(x: &[f64]) -> FreeAccelParams {
    let mut a = [0.0; N_PARAMS];
    for (d, s) in a.iter_mut().zip(x) {
        *d = *s;
    }
    FreeAccelParams::from_slice(&a)
}

impl Operator for FreeAccelProblem<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, x: &DVector<f64>) -> std::result::Result<DVector<f64>, ArgminError> {
        Ok(self.residuals(x.as_slice()))
    }
}

impl Jacobian for FreeAccelProblem<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, x: &DVector<f64>) -> std::result::Result<DMatrix<f64>, ArgminError> {
        Ok(self.jacobian_matrix(x.as_slice()))
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeParameter {
    /// Name ([`PARAM_NAMES`]).
    pub name: &'static str,
    /// Value, SI (rad, dimensionless, m/s²).
    pub value: f64,
    /// 1σ, SI, scaled by √(χ²/dof); `None` when the Jacobian is rank
    /// deficient (the parameter is then not determined by these positions).
    pub sigma: Option<f64>,
}

/// How well the measured directions cover the sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignCheck {
    /// Eigenvalues of `(1/N) Σ u_k u_kᵀ`, ascending (sum 1).
    pub eigenvalues: [f64; 3],
    /// Unit eigenvector of the smallest eigenvalue, sensor frame: the
    /// direction gravity was seen along least.
    pub weakest_direction: Vector3<f64>,
    /// Set when the smallest eigenvalue is below [`DESIGN_MIN_EIGENVALUE`].
    pub warning: Option<String>,
}

/// The direction check of [`DesignCheck`] for these positions (`None` when
/// there are none).
pub fn design_check(positions: &[FreePosition]) -> Option<DesignCheck> {
    if positions.is_empty() {
        return None;
    }
    let mut m = Matrix3::zeros();
    for q in positions {
        let u = q.f_m_s2.normalize();
        m += u * u.transpose();
    }
    m /= positions.len() as f64;
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eig = SymmetricEigen::new(m);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let eigenvalues = idx.map(|i| eig.eigenvalues[i]);
    let mut d: Vector3<f64> = eig.eigenvectors.column(idx[0]).into_owned();
    // Sign: largest component positive, so the name is stable.
    let big = d.iamax();
    if d[big] < 0.0 {
        d = -d;
    }
    let axis = ["x", "y", "z"][big];
    let warning = (eigenvalues[0] < DESIGN_MIN_EIGENVALUE).then(|| {
        format!(
            "the {} positions do not span the sphere: gravity was hardly seen along \
             ({}, {}, {}) (near ±{axis} of the sensor; smallest eigenvalue of the \
             direction dyad {} < {DESIGN_MIN_EIGENVALUE}); add attitudes with ±{axis} up",
            positions.len(),
            fixed(d.x, 3),
            fixed(d.y, 3),
            fixed(d.z, 3),
            fixed(eigenvalues[0], 4)
        )
    });
    Some(DesignCheck {
        eigenvalues,
        weakest_direction: d,
        warning,
    })
}

/// The result of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FreeAccelCalibration {
    /// The fitted parameters.
    pub params: FreeAccelParams,
    /// The same, each with its σ, in the order of [`PARAM_NAMES`].
    pub estimates: Vec<FreeParameter>,
    /// Covariance of the fitted parameters (SI, the fitted entries in
    /// [`PARAM_NAMES`] order), scaled by χ²/dof when dof > 0; `None` when
    /// rank deficient.
    pub covariance: Option<DMatrix<f64>>,
    /// Which parameters were fitted (the others are held at 0).
    pub fitted: [bool; N_PARAMS],
    /// `true` when dof = 0: the fit is exact and the σ come from the SEMs
    /// alone, unscaled (no misfit can be seen).
    pub sigma_from_sems_only: bool,
    /// Gravity the norms were fitted to, m/s².
    pub gravity_m_s2: f64,
    /// Numerical rank of the column-normalised weighted Jacobian (9 when
    /// every parameter is determined).
    pub rank: usize,
    /// Its condition number (largest / smallest singular value); `None`
    /// when the smallest is zero.
    pub condition: Option<f64>,
    /// Per position, `|f_cal| − g`, m/s² (unweighted), input order.
    pub residuals_m_s2: Vec<f64>,
    /// RMS of [`Self::residuals_m_s2`], m/s².
    pub rms_m_s2: f64,
    /// Weighted χ² at the solution.
    pub chi2: f64,
    /// Degrees of freedom, `N − 9`.
    pub dof: usize,
    /// Solver iterations.
    pub iterations: u64,
    /// Which convergence test ended the fit.
    pub termination: Termination,
    /// How the positions were weighted.
    pub weighting: Weighting,
    /// The factor the σ were widened by for the floor's few degrees of
    /// freedom (Student-t, see `Weighting::SemWithFloor` and docs/calibration.md; 1 without a
    /// floor).
    pub sigma_widening: f64,
    /// The floor added in quadrature to every SEM, m/s²
    /// ([`Weighting::SemWithFloor`]; 0 otherwise).
    pub noise_floor_m_s2: f64,
    /// The coverage of the sphere.
    pub design: DesignCheck,
    /// Warnings (the design check's, rank deficiency).
    pub warnings: Vec<String>,
}

/// Per position `|f_cal| − g` (m/s²) for `params`, and their RMS.
pub fn norm_residuals(
    params: &FreeAccelParams,
    positions: &[FreePosition],
    gravity_m_s2: f64,
) -> (Vec<f64>, f64) {
    let r: Vec<f64> = positions
        .iter()
        .map(|q| params.calibrate(&q.f_m_s2).norm() - gravity_m_s2)
        .collect();
    let rms = if r.is_empty() {
        0.0
    } else {
        (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt()
    };
    (r, rms)
}

fn check_inputs(positions: &[FreePosition], gravity_m_s2: f64, min: usize) -> Result<()> {
    if !(gravity_m_s2.is_finite() && gravity_m_s2 > 0.0) {
        return Err(Error::input(
            Location::argument("gravity_m_s2"),
            format!("gravity {gravity_m_s2} m/s² is not finite and positive"),
        ));
    }
    if positions.len() < min {
        return Err(Error::input(
            Location::field("positions"),
            format!(
                "{} static positions: the free-fixture accelerometer fit needs at least \
                 {min} ({} for all nine parameters with one degree of freedom)",
                positions.len(),
                MIN_POSITIONS
            ),
        ));
    }
    for (i, q) in positions.iter().enumerate() {
        let n = q.f_m_s2.norm();
        if !(n.is_finite() && n > 0.0 && q.sem_norm_m_s2.is_finite() && q.sem_norm_m_s2 > 0.0) {
            return Err(Error::input(
                Location::field(format!("positions[{i}]")),
                "mean not a finite non-zero vector, or SEM of |f| not finite and positive",
            ));
        }
    }
    Ok(())
}

/// Fit the nine accelerometer parameters to the norms of `positions`
/// (Tedaldi et al. 2014, eq. 10), starting at `b = 0`, `s = 0`, `T = I`.
///
/// # Errors
/// Fewer than [`MIN_POSITIONS`] positions, a non-finite or zero mean, a
/// non-positive SEM or gravity ([`Error::Input`]); the solver not
/// converging ([`Error::Computation`]).
pub fn fit(positions: &[FreePosition], gravity_m_s2: f64) -> Result<FreeAccelCalibration> {
    fit_weighted(positions, gravity_m_s2, Weighting::Sem)
}

/// [`fit`] with a chosen [`Weighting`].
///
/// # Errors
/// Those of [`fit`].
pub fn fit_weighted(
    positions: &[FreePosition],
    gravity_m_s2: f64,
    weighting: Weighting,
) -> Result<FreeAccelCalibration> {
    fit_subset(positions, gravity_m_s2, weighting, [true; N_PARAMS])
}

/// Which parameters [`fit_subset`] fits with `n` positions: all nine from
/// [`MIN_POSITIONS`] on; below that (a six-face Ferraris session) the bias
/// and scale only, the three angles held at 0 — `n` norms cannot determine
/// nine parameters, and on faces near the sensor axes the angles enter the
/// norms only at second order.
pub fn fitted_for(n: usize) -> [bool; N_PARAMS] {
    if n >= MIN_POSITIONS {
        [true; N_PARAMS]
    } else {
        [false, false, false, true, true, true, true, true, true]
    }
}

/// [`fit_weighted`] fitting only the parameters marked in `fitted` (the
/// others held at 0). With as many positions as fitted parameters
/// (dof = 0) the fit is exact and the σ rest on the SEMs alone
/// ([`FreeAccelCalibration::sigma_from_sems_only`]).
///
/// # Errors
/// Those of [`fit`], with "fewer positions than fitted parameters" in
/// place of [`MIN_POSITIONS`] when not all nine are fitted.
pub fn fit_subset(
    positions: &[FreePosition],
    gravity_m_s2: f64,
    weighting: Weighting,
    fitted: [bool; N_PARAMS],
) -> Result<FreeAccelCalibration> {
    fit_subset_within(
        positions,
        gravity_m_s2,
        weighting,
        fitted,
        LmOptions::default().max_iters,
    )
}

/// [`fit_subset`] with at most `max_iters` solver iterations per fit
/// (`calibrate --max-iters`).
///
/// # Errors
/// As [`fit_subset`]; reaching the limit is an input error naming
/// `max_iters`.
pub fn fit_subset_within(
    positions: &[FreePosition],
    gravity_m_s2: f64,
    weighting: Weighting,
    fitted: [bool; N_PARAMS],
    max_iters: u64,
) -> Result<FreeAccelCalibration> {
    let k = fitted.iter().filter(|&&f| f).count();
    let min = if k == N_PARAMS {
        MIN_POSITIONS
    } else {
        k.max(1)
    };
    check_inputs(positions, gravity_m_s2, min)?;
    if weighting == Weighting::SemWithFloor {
        return fit_with_floor(positions, gravity_m_s2, fitted, max_iters);
    }
    let design = design_check(positions)
        .ok_or_else(|| Error::Computation("direction check not computable".into()))?;
    let mut problem = FreeAccelProblem::with_weighting(positions, gravity_m_s2, weighting);
    problem.fitted = fitted;
    let x0 = DVector::zeros(k);
    let options = LmOptions {
        max_iters,
        ..LmOptions::default()
    };
    let out = minimize(problem.clone(), x0, &options)
        .map_err(|e| lm_error(e, "accelerometer", design.warning.as_deref().unwrap_or("")))?;
    let xa = problem.full(out.x.as_slice());
    if !xa.iter().all(|v| v.is_finite()) {
        return Err(Error::Computation(
            "the free-fixture accelerometer fit gave non-finite parameters".into(),
        ));
    }
    let params = FreeAccelParams::from_slice(&xa);
    let dof = positions.len() - k;
    let jw = problem.jacobian_matrix(out.x.as_slice());
    let (rank, condition, covariance) = covariance_of(&jw, out.chi2, dof);
    let mut warnings: Vec<String> = design.warning.iter().cloned().collect();
    if rank < k {
        warnings.push(format!(
            "the weighted Jacobian has rank {rank} < {k}: these positions do not \
             determine every parameter (no σ reported)"
        ));
    }
    let cols: Vec<usize> = (0..N_PARAMS).filter(|&c| fitted[c]).collect();
    let estimates = xa
        .iter()
        .enumerate()
        .map(|(i, &value)| FreeParameter {
            name: PARAM_NAMES[i],
            value,
            sigma: cols
                .iter()
                .position(|&c| c == i)
                .and_then(|p| covariance.as_ref().map(|c| c[(p, p)].max(0.0).sqrt())),
        })
        .collect();
    let (residuals_m_s2, rms_m_s2) = norm_residuals(&params, positions, gravity_m_s2);
    Ok(FreeAccelCalibration {
        params,
        estimates,
        covariance,
        fitted,
        sigma_from_sems_only: dof == 0,
        gravity_m_s2,
        rank,
        condition,
        residuals_m_s2,
        rms_m_s2,
        chi2: out.chi2,
        dof,
        iterations: out.iterations,
        termination: out.termination,
        weighting,
        noise_floor_m_s2: 0.0,
        sigma_widening: 1.0,
        design,
        warnings,
    })
}

/// A solver failure of a free-fixture fit (`what`: accelerometer, gyro):
/// the iteration limit names `max_iters` (`--max-iters`) and, when given,
/// what the design lacks; anything else stays a computation error.
pub(crate) fn lm_error(e: LmError, what: &str, design: &str) -> Error {
    match &e {
        LmError::Invalid(_) | LmError::Problem(_) => Error::Computation(e.to_string()),
        LmError::IterationLimit { iterations, .. } => Error::input(
            Location::argument("max_iters"),
            format!(
                "the free-fixture {what} fit did not converge within {iterations} iterations: raise the limit{}",
                if design.is_empty() {
                    String::new()
                } else {
                    format!(", or {design}")
                }
            ),
        ),
        _ => Error::Computation(format!("the free-fixture {what} fit did not converge: {e}")),
    }
}

/// [`Weighting::SemWithFloor`]: alternate the SEM-weighted fit and the
/// floor that makes χ²/dof = 1 at its residuals.
fn fit_with_floor(
    positions: &[FreePosition],
    gravity_m_s2: f64,
    fitted: [bool; N_PARAMS],
    max_iters: u64,
) -> Result<FreeAccelCalibration> {
    let mut floor = 0.0_f64;
    let mut c = fit_subset_within(positions, gravity_m_s2, Weighting::Sem, fitted, max_iters)?;
    for _ in 0..FLOOR_ROUNDS {
        let next = floor_for(positions, &c.residuals_m_s2, c.dof);
        let done = (next - floor).abs() <= 0.01 * next.max(f64::MIN_POSITIVE);
        floor = next;
        if floor == 0.0 {
            break;
        }
        let widened: Vec<FreePosition> = positions
            .iter()
            .map(|q| FreePosition {
                f_m_s2: q.f_m_s2,
                sem_norm_m_s2: q.sem_norm_m_s2.hypot(floor),
            })
            .collect();
        c = fit_subset_within(&widened, gravity_m_s2, Weighting::Sem, fitted, max_iters)?;
        if done {
            break;
        }
    }
    c.weighting = Weighting::SemWithFloor;
    c.noise_floor_m_s2 = floor;
    // The σ at few residual degrees of freedom: the floor is an estimate
    // from `dof` residuals, not a known variance. The part of each
    // position's variance that is floor, `w = φ²/(φ² + sem²)` (mean over
    // the positions), is widened to the 68.27 % Student-t quantile for
    // those dof: `σ² → σ² (1 + w (t² − 1))`, so that a ±σ interval covers
    // about 68 % when the floor dominates and the σ are unchanged when the
    // SEMs do (docs/calibration.md, "σ at few degrees of freedom").
    if floor > 0.0 && c.dof > 0 {
        let t = student_t_68(c.dof);
        let w = positions
            .iter()
            .map(|q| floor * floor / (floor * floor + q.sem_norm_m_s2.powi(2)))
            .sum::<f64>()
            / positions.len() as f64;
        let widen = 1.0 + w * (t * t - 1.0);
        c.sigma_widening = widen.sqrt();
        if let Some(cov) = c.covariance.as_mut() {
            *cov *= widen;
        }
        for e in &mut c.estimates {
            e.sigma = e.sigma.map(|s| s * widen.sqrt());
        }
    }
    Ok(c)
}

/// The 68.27 % (±1σ) two-sided quantile of Student's t with `dof`
/// degrees of freedom, `t` with `P(|T| ≤ t) = erf(1/√2)`: exact for 1 and
/// 2 dof (`tan(π p')`, `p' √(2/(1 − p'²))`), otherwise the Cornish–Fisher
/// expansion about the normal quantile z = 1 (Abramowitz & Stegun 26.7.5,
/// four terms; error below 2·10⁻⁴ at 3 dof). 1 for dof = 0 (no estimate).
pub fn student_t_68(dof: usize) -> f64 {
    const P: f64 = 0.682_689_492_137_085_9; // erf(1/√2)
    match dof {
        0 => 1.0,
        1 => (std::f64::consts::FRAC_PI_2 * P).tan(),
        2 => P * (2.0 / (1.0 - P * P)).sqrt(),
        n => {
            let (z, v) = (1.0_f64, n as f64);
            let g1 = (z.powi(3) + z) / 4.0;
            let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
            let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
            let g4 = (79.0 * z.powi(9) + 776.0 * z.powi(7) + 1482.0 * z.powi(5)
                - 1920.0 * z.powi(3)
                - 945.0 * z)
                / 92160.0;
            z + g1 / v + g2 / (v * v) + g3 / v.powi(3) + g4 / v.powi(4)
        }
    }
}

/// The floor `φ ≥ 0` with `Σ r_k²/(sem_k² + φ²) = dof` (0 when already
/// ≤ dof); the sum decreases monotonically in φ, so bisection on
/// `[0, max |r|·√N]` finds it.
fn floor_for(positions: &[FreePosition], r: &[f64], dof: usize) -> f64 {
    let chi2 = |phi: f64| -> f64 {
        positions
            .iter()
            .zip(r)
            .map(|(q, r)| r * r / (q.sem_norm_m_s2.powi(2) + phi * phi))
            .sum()
    };
    let target = dof as f64;
    let at_zero = chi2(0.0);
    if at_zero.is_nan() || at_zero <= target {
        return 0.0;
    }
    let mut lo = 0.0;
    let mut hi = r.iter().fold(0.0_f64, |m, v| m.max(v.abs())) * (r.len() as f64).sqrt();
    if !(hi.is_finite() && hi > 0.0) {
        return 0.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if chi2(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Rank and condition of the column-normalised `jw`, and the covariance
/// `(JᵀJ)⁻¹ χ²/dof` when the rank is full (unscaled when dof = 0).
fn covariance_of(
    jw: &DMatrix<f64>,
    chi2: f64,
    dof: usize,
) -> (usize, Option<f64>, Option<DMatrix<f64>>) {
    let n = jw.ncols();
    let norms: Vec<f64> = (0..n)
        .map(|c| {
            let v = jw.column(c).norm();
            if v > 0.0 && v.is_finite() {
                v
            } else {
                1.0
            }
        })
        .collect();
    let mut js = jw.clone();
    for (c, &v) in norms.iter().enumerate() {
        js.column_mut(c).scale_mut(1.0 / v);
    }
    let Some(svd) = bounded_svd(&js, true) else {
        return (0, None, None);
    };
    let sv = &svd.singular_values;
    let max = sv.max();
    let min = sv.min();
    let rank = if max > 0.0 {
        sv.iter().filter(|&&v| v > RANK_TOL * max).count()
    } else {
        0
    };
    let condition = (min > 0.0).then(|| max / min).filter(|c| c.is_finite());
    if rank < n {
        return (rank, condition, None);
    }
    let Some(vt) = svd.v_t.as_ref() else {
        return (rank, condition, None);
    };
    // (JsᵀJs)⁻¹ = V Σ⁻² Vᵀ; then undo the column scaling.
    let mut cov = DMatrix::zeros(n, n);
    for a in 0..n {
        for b in 0..n {
            let s: f64 = (0..n)
                .map(|k| vt[(k, a)] * vt[(k, b)] / (sv[k] * sv[k]))
                .sum();
            cov[(a, b)] = s / (norms[a] * norms[b]);
        }
    }
    if dof > 0 {
        cov *= chi2 / dof as f64;
    }
    let ok = cov.iter().all(|v| v.is_finite());
    (rank, condition, ok.then_some(cov))
}

/// The result of [`holdout`].
#[derive(Debug, Clone, PartialEq)]
pub struct Holdout {
    /// The fit on the even-indexed positions (0, 2, 4, …).
    pub fit: FreeAccelCalibration,
    /// `|f_cal| − g` on the odd-indexed positions, m/s².
    pub test_residuals_m_s2: Vec<f64>,
    /// Their RMS, m/s².
    pub test_rms_m_s2: f64,
}

/// Fit on the even-indexed positions, evaluate `|f_cal| − g` on the
/// odd-indexed ones: an out-of-sample check of the nine parameters.
///
/// # Errors
/// Those of [`fit`] (it needs [`MIN_POSITIONS`] even-indexed positions,
/// i.e. at least `2·MIN_POSITIONS − 1` in all), or no odd position.
pub fn holdout(positions: &[FreePosition], gravity_m_s2: f64) -> Result<Holdout> {
    holdout_weighted(positions, gravity_m_s2, Weighting::Sem)
}

/// The holdout split of a free-fixture session (`calibrate --holdout`):
/// the fit uses the even-indexed positions and the motions that start at
/// them ([`Split::Training`]), the check the odd-indexed ones
/// ([`Split::HeldOut`]); without a holdout, everything ([`Split::All`]).
/// The one place the parity rule is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Every position and motion.
    All,
    /// The even-indexed positions and motions (0, 2, 4, …).
    Training,
    /// The odd-indexed positions and motions (1, 3, 5, …).
    HeldOut,
}

impl Split {
    /// Whether the `i`-th position (or motion, by recording order) belongs
    /// to this subset.
    pub fn contains(self, i: usize) -> bool {
        match self {
            Split::All => true,
            Split::Training => i % 2 == 0,
            Split::HeldOut => i % 2 == 1,
        }
    }

    /// The subset's elements of `v`, in order.
    pub fn pick<T: Clone>(self, v: &[T]) -> Vec<T> {
        v.iter()
            .enumerate()
            .filter(|(i, _)| self.contains(*i))
            .map(|(_, x)| x.clone())
            .collect()
    }

    /// The index within its subset of the `i`-th element of the whole
    /// ([`Split::pick`] order): `i` for [`Split::All`], `i / 2` for a half.
    pub fn rank(self, i: usize) -> usize {
        match self {
            Split::All => i,
            Split::Training | Split::HeldOut => i / 2,
        }
    }
}

/// [`holdout`] with a chosen [`Weighting`].
///
/// # Errors
/// Those of [`holdout`].
pub fn holdout_weighted(
    positions: &[FreePosition],
    gravity_m_s2: f64,
    weighting: Weighting,
) -> Result<Holdout> {
    let train = Split::Training.pick(positions);
    let test = Split::HeldOut.pick(positions);
    let fit = fit_weighted(&train, gravity_m_s2, weighting)?;
    if test.is_empty() {
        return Err(Error::input(
            Location::field("positions"),
            "no odd-indexed position to evaluate the holdout on",
        ));
    }
    check_inputs_test(&test)?;
    let (test_residuals_m_s2, test_rms_m_s2) = norm_residuals(&fit.params, &test, gravity_m_s2);
    Ok(Holdout {
        fit,
        test_residuals_m_s2,
        test_rms_m_s2,
    })
}

fn check_inputs_test(test: &[FreePosition]) -> Result<()> {
    for (i, q) in test.iter().enumerate() {
        if !q.f_m_s2.iter().all(|v| v.is_finite()) {
            return Err(Error::input(
                Location::field(format!("positions[{}]", 2 * i + 1)),
                "mean not finite",
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize) -> Vec<FreePosition> {
        // Directions on a golden-angle spiral (nearly uniform on the sphere).
        (0..n)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let phi = 2.399_963_229_728_653 * k as f64;
                FreePosition {
                    f_m_s2: 9.8 * Vector3::new(r * phi.cos(), r * phi.sin(), z),
                    sem_norm_m_s2: 1e-3,
                }
            })
            .collect()
    }

    #[test]
    fn student_t_quantiles_match_scipy() {
        // scipy.stats.t.ppf(0.5 + erf(1/√2)/2, dof), scipy 1.x.
        for (dof, want) in [
            (1, 1.837337201471583),
            (2, 1.3212773729262555),
            (3, 1.196881354403156),
            (4, 1.141626629090954),
            (5, 1.1105065783609567),
            (10, 1.0525624152573363),
            (30, 1.016946754114985),
        ] {
            let got = student_t_68(dof);
            assert!((got - want).abs() < 2e-4, "{dof}: {got} vs {want}");
        }
        assert_eq!(student_t_68(0), 1.0);
    }

    #[test]
    fn ideal_sensor_fits_to_zero() {
        let p = ring(20);
        let c = fit(&p, 9.8).unwrap();
        assert!(c.rms_m_s2 < 1e-12, "{}", c.rms_m_s2);
        assert_eq!(c.rank, N_PARAMS);
        assert!(c.warnings.is_empty(), "{:?}", c.warnings);
        assert!(c.params.to_array().iter().all(|v| v.abs() < 1e-10));
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let p = ring(20);
        assert!(fit(&p[..5], 9.8).is_err());
        assert!(fit(&p, f64::NAN).is_err());
        assert!(fit(&p, -1.0).is_err());
        let mut q = p.clone();
        q[3].f_m_s2.x = f64::NAN;
        assert!(fit(&q, 9.8).is_err());
        let mut q = p.clone();
        q[3].sem_norm_m_s2 = 0.0;
        assert!(fit(&q, 9.8).is_err());
        assert!(FreePosition::from_mean(Vector3::zeros(), Vector3::repeat(1e-3)).is_err());
        assert!(FreePosition::from_mean(Vector3::x(), Vector3::zeros()).is_err());
        assert!(holdout(&p[..12], 9.8).is_err());
    }

    #[test]
    fn planar_design_is_warned_with_its_missing_direction() {
        // Directions in the x–y plane only: z is never seen.
        let p: Vec<FreePosition> = (0..12)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 12.0;
                FreePosition {
                    f_m_s2: 9.8 * Vector3::new(a.cos(), a.sin(), 0.0),
                    sem_norm_m_s2: 1e-3,
                }
            })
            .collect();
        let d = design_check(&p).unwrap();
        let w = d.warning.expect("warning");
        assert!(w.contains("±z"), "{w}");
        assert!((d.weakest_direction.z - 1.0).abs() < 1e-9);
        // The fit itself does not panic and reports no NaN.
        if let Ok(c) = fit(&p, 9.8) {
            assert!(c.rank < N_PARAMS);
            assert!(c.estimates.iter().all(|e| e.value.is_finite()));
        }
    }
}
