//! Levenberg–Marquardt with Moré's scaling and a QR-solved step.
//!
//! # Algorithm
//! Minimise `f(x) = ½‖r(x)‖²` (reported as χ² = Σ rᵢ² = 2f). At the current
//! point the Gauss–Newton model `½‖r + J δ‖²` is minimised subject to a
//! damping term, i.e. the Levenberg–Marquardt step solves
//!
//! ```text
//! (JᵀJ + λ DᵀD) δ = −Jᵀr
//! ```
//!
//! (Moré 1978, "The Levenberg–Marquardt algorithm: implementation and
//! theory", Lecture Notes in Mathematics 630, pp. 105–116; Nocedal &
//! Wright 2006, *Numerical Optimization*, 2nd ed., §10.3).
//!
//! # Scaling
//! `D = diag(D_j)` with `D_j` the Euclidean norm of column j of the
//! Jacobian, **updated as the maximum over all Jacobians seen so far**
//! (Moré 1978, §6; MINPACK's `lmder` with `mode = 1`); a column that is
//! zero at the start gets `D_j = 1` until it becomes non-zero. In the scaled
//! coordinates `z = D δ` the columns of `J D⁻¹` have norm ≤ 1 (= 1 where
//! the maximum is current), so λ, the step tolerance and the gradient test
//! do not depend on the parameters' units.
//!
//! # Step
//! The scaled step is the least-squares solution of the augmented system
//!
//! ```text
//! [ J D⁻¹ ]       [ −r ]
//! [ √λ I  ]  z ≈  [  0 ]
//! ```
//!
//! computed from a Householder QR factorisation of the (m+n)×n augmented
//! matrix (`z = R⁻¹ Q₁ᵀ b`), then `δ = D⁻¹ z`. Unlike a Cholesky
//! factorisation of `JᵀJ + λDᵀD`, this never squares the condition number
//! of `J` (Moré 1978, §3; Nocedal & Wright 2006, §10.3, eq. 10.34). The
//! augmented matrix is factorised afresh for every trial λ (the problems
//! here are small; Moré's Givens update of one QR of `J` would save work,
//! not accuracy). All inputs are checked finite before the factorisation,
//! and Householder QR has no iteration that could fail to terminate.
//!
//! # Damping update
//! The gain ratio ρ = (actual decrease of f) / (decrease predicted by the
//! model), with the predicted decrease computed without cancellation as
//! `½‖J D⁻¹ z‖² + λ‖z‖²` (Moré 1978, eq. 4.4). A step is accepted when
//! ρ > 10⁻⁴; then λ ← λ·max(⅓, 1 − (2ρ − 1)³) and ν ← 2, otherwise
//! λ ← λ·ν and ν ← 2ν (Nielsen 1999, "Damping parameter in Marquardt's
//! method", IMM-REP-1999-05, DTU). λ starts at 10⁻³ (Nielsen's τ for unit
//! columns) and is kept ≥ 10⁻³² so that it never underflows.
//!
//! # Termination (the defaults are those of the calibration fit, `crate::calibrate::problem`)
//! * [`Termination::SmallStep`]: an accepted step with
//!   `‖z‖∞ ≤ step_tol·(1 + ‖D x‖∞)` (default 10⁻⁹, scaled coordinates);
//!   or a *rejected* step that small while λ ≤ 1, i.e. the Gauss–Newton
//!   model itself places the minimum within the tolerance and the cost
//!   could not decrease only because of rounding. A step that is small only
//!   because λ has grown past 1 is not convergence.
//! * [`Termination::SmallCostDecrease`]: an accepted step whose actual and
//!   predicted decreases of f are both ≤ `cost_tol·f` (default 10⁻¹⁴;
//!   MINPACK's `ftol` test).
//! * [`Termination::SmallGradient`]: `‖D⁻¹ Jᵀ r‖∞ ≤ grad_tol·(1 + f)`
//!   (default 10⁻¹³), tested at the start and after every accepted step.
//!
//! Everything else is an [`LmError`]: the iteration limit (every iteration
//! is exactly one trial step, one residual evaluation), no progress
//! possible (λ grew past 10²⁰ without an acceptable step — e.g. every
//! trial point has non-finite residuals, or the Jacobian does not describe
//! the residuals), non-finite starting point, residuals or Jacobian at the
//! start, a non-finite Jacobian at an accepted point, or an error returned
//! by the problem itself. Trial points whose residuals are not finite are
//! rejected like any step that does not decrease the cost.

use argmin::core::{
    Error as ArgminError, Executor, IterState, Jacobian, Operator, Problem, Solver, State,
    TerminationReason, TerminationStatus, KV,
};
use nalgebra::{DMatrix, DVector};
use std::fmt;

/// Initial damping (Nielsen's τ, the columns of `J D⁻¹` having unit norm).
const LAMBDA_START: f64 = 1e-3;
/// Floor of the damping: far below any effect on unit-norm columns.
const LAMBDA_MIN: f64 = 1e-32;
/// Above this damping no step can make progress: the solver gives up.
pub const LAMBDA_MAX: f64 = 1e20;
/// A rejected small step counts as convergence when λ ≤ this, or when the
/// residuals are orthogonal to the Jacobian's columns ([`ORTHOGONAL`]): λ
/// may still be large at the minimum after a start with rejected steps
/// (Nielsen's update lowers it by at most 3× per accepted step), and then
/// the minimum is recognised by MINPACK's `gtol` measure, which a wrong
/// Jacobian or a point away from the minimum does not pass.
const LAMBDA_ROUNDING: f64 = 1.0;
/// Largest cosine between the residual vector and a Jacobian column at
/// which a point counts as a minimum (MINPACK's `gtol`, Moré et al. 1980).
const ORTHOGONAL: f64 = 1e-5;
/// Minimum gain ratio for accepting a step.
const RHO_ACCEPT: f64 = 1e-4;

/// Tolerances and limits of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmOptions {
    /// Maximum number of iterations (trial steps).
    pub max_iters: u64,
    /// Step tolerance in scaled coordinates: `‖D δ‖∞ ≤ step_tol·(1 + ‖D x‖∞)`.
    pub step_tol: f64,
    /// Relative tolerance on the decrease of the cost (actual and predicted).
    pub cost_tol: f64,
    /// Gradient tolerance: `‖D⁻¹ Jᵀ r‖∞ ≤ grad_tol·(1 + ½‖r‖²)`.
    pub grad_tol: f64,
}

impl Default for LmOptions {
    /// The calibration fit's values: 200 iterations, step 10⁻⁹ (scaled),
    /// cost decrease 10⁻¹⁴ (relative), gradient 10⁻¹³·(1 + cost).
    fn default() -> Self {
        LmOptions {
            max_iters: 200,
            step_tol: 1e-9,
            cost_tol: 1e-14,
            grad_tol: 1e-13,
        }
    }
}

/// Why the solver converged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// The scaled step fell below `step_tol`.
    SmallStep,
    /// The relative decrease of the cost fell below `cost_tol`.
    SmallCostDecrease,
    /// The scaled gradient fell below `grad_tol·(1 + cost)`.
    SmallGradient,
}

impl fmt::Display for Termination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Termination::SmallStep => "converged: step below tolerance",
            Termination::SmallCostDecrease => "converged: cost decrease below tolerance",
            Termination::SmallGradient => "converged: gradient below tolerance",
        })
    }
}

/// A converged solution.
#[derive(Debug, Clone)]
pub struct LmOutcome {
    /// The parameters at the minimum.
    pub x: DVector<f64>,
    /// χ² = Σ rᵢ² at `x`.
    pub chi2: f64,
    /// Iterations (trial steps) taken.
    pub iterations: u64,
    /// Residual evaluations (the start, and one per iteration).
    pub residual_evaluations: u64,
    /// Jacobian evaluations (the start, and one per accepted step).
    pub jacobian_evaluations: u64,
    /// Which convergence test ended the iteration.
    pub termination: Termination,
}

/// Which quantity was not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// The parameter vector itself.
    Parameters,
    /// The residual vector.
    Residuals,
    /// The Jacobian matrix.
    Jacobian,
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Quantity::Parameters => "parameters",
            Quantity::Residuals => "residuals",
            Quantity::Jacobian => "Jacobian",
        })
    }
}

fn at_iteration(iteration: u64) -> String {
    if iteration == 0 {
        "at the starting point".into()
    } else {
        format!("at iteration {iteration}")
    }
}

fn nonfinite_note(nonfinite_trials: u64) -> String {
    if nonfinite_trials > 0 {
        format!(" ({nonfinite_trials} of the rejected trial points had non-finite residuals)")
    } else {
        String::new()
    }
}

/// Why the solver failed. The variants that end an iteration carry the
/// last accepted point `x` and its χ², for diagnosis.
#[derive(Debug, Clone, thiserror::Error)]
pub enum LmError {
    /// Inconsistent problem or options (empty vectors, wrong Jacobian
    /// shape, negative tolerances).
    #[error("invalid least-squares problem: {0}")]
    Invalid(String),
    /// Non-finite parameters, residuals or Jacobian.
    #[error("{quantity} not finite {}", at_iteration(*.iteration))]
    NonFinite {
        /// What was not finite.
        quantity: Quantity,
        /// 0 for the starting point, else the iteration.
        iteration: u64,
        /// Where.
        x: DVector<f64>,
    },
    /// The iteration limit was reached before any convergence test passed.
    #[error("no convergence within the iteration limit of {iterations} (χ² = {chi2:e})")]
    IterationLimit {
        /// Iterations taken.
        iterations: u64,
        /// χ² at `x`.
        chi2: f64,
        /// The last accepted point.
        x: DVector<f64>,
    },
    /// The damping grew past [`LAMBDA_MAX`] without an acceptable step.
    #[error(
        "no progress possible after {iterations} iterations: damping λ = {lambda:e} without \
         a step that reduces χ² = {chi2:e}{}",
        nonfinite_note(*.nonfinite_trials)
    )]
    NoProgress {
        /// Iterations taken.
        iterations: u64,
        /// χ² at `x`.
        chi2: f64,
        /// The damping reached.
        lambda: f64,
        /// How many of the trial points rejected since the last accepted
        /// step had non-finite residuals (or could not be computed).
        nonfinite_trials: u64,
        /// The last accepted point.
        x: DVector<f64>,
    },
    /// The problem's residual or Jacobian function returned an error.
    #[error("the problem could not be evaluated: {0}")]
    Problem(String),
}

/// The solver's own reason for stopping.
#[derive(Debug, Clone)]
enum Stop {
    Converged(Termination),
    NoProgress { lambda: f64, nonfinite_trials: u64 },
    NonFinite { quantity: Quantity, iteration: u64 },
    Invalid(String),
}

/// argmin state used by [`LevenbergMarquardt`]; the cost is `½‖r‖²`.
pub type LmState = IterState<DVector<f64>, (), (), (), (), f64>;

/// The Levenberg–Marquardt solver, as an argmin [`Solver`]; see the module
/// documentation. Use [`minimize`] unless you need argmin's `Executor`
/// (observers, checkpoints) yourself.
#[derive(Debug, Clone)]
pub struct LevenbergMarquardt {
    options: LmOptions,
    lambda: f64,
    nu: f64,
    scale: DVector<f64>,
    residuals: DVector<f64>,
    jacobian: DMatrix<f64>,
    nonfinite_trials: u64,
    stop: Option<Stop>,
}

impl LevenbergMarquardt {
    /// A solver with these tolerances (`max_iters` is applied by the
    /// `Executor`'s state, see [`minimize`]).
    pub fn new(options: LmOptions) -> Self {
        LevenbergMarquardt {
            options,
            lambda: LAMBDA_START,
            nu: 2.0,
            scale: DVector::zeros(0),
            residuals: DVector::zeros(0),
            jacobian: DMatrix::zeros(0, 0),
            nonfinite_trials: 0,
            stop: None,
        }
    }

    /// `J D⁻¹`.
    fn scaled_jacobian(&self) -> DMatrix<f64> {
        let mut jd = self.jacobian.clone();
        for (k, mut c) in jd.column_iter_mut().enumerate() {
            c /= self.scale[k];
        }
        jd
    }

    /// Raise `D` to the column norms of the current Jacobian (Moré's rule).
    fn update_scale(&mut self) {
        let n = self.jacobian.ncols();
        if self.scale.len() != n {
            self.scale = DVector::from_element(n, 0.0);
        }
        for k in 0..n {
            let c = column_norm(&self.jacobian, k);
            if c.is_finite() && c > self.scale[k] {
                self.scale[k] = c;
            }
            if self.scale[k] == 0.0 {
                self.scale[k] = 1.0;
            }
        }
    }

    /// Gradient test at the current point, cost `f`.
    /// MINPACK's `gtol` test: max over columns of
    /// `|J_jᵀ r| / (‖J_j‖ ‖r‖)` at most [`ORTHOGONAL`] (true for r = 0).
    fn orthogonal_residuals(&self, jd: &DMatrix<f64>) -> bool {
        let rn = self.residuals.norm();
        if rn == 0.0 {
            return true;
        }
        jd.column_iter().all(|c| {
            let cn = c.norm();
            cn == 0.0 || (c.dot(&self.residuals)).abs() <= ORTHOGONAL * cn * rn
        })
    }

    fn small_gradient(&self, f: f64) -> bool {
        let g = self.scaled_jacobian().tr_mul(&self.residuals);
        g.amax() <= self.options.grad_tol * (1.0 + f)
    }

    /// Check the problem's output at the starting point.
    fn start(&mut self, x: &DVector<f64>, r: DVector<f64>, j: DMatrix<f64>) -> Option<Stop> {
        if r.is_empty() {
            return Some(Stop::Invalid("the problem has no residuals".into()));
        }
        if !all_finite(r.as_slice()) {
            return Some(Stop::NonFinite {
                quantity: Quantity::Residuals,
                iteration: 0,
            });
        }
        if j.shape() != (r.len(), x.len()) {
            return Some(Stop::Invalid(format!(
                "the Jacobian is {}×{}, expected {}×{} (residuals × parameters)",
                j.nrows(),
                j.ncols(),
                r.len(),
                x.len()
            )));
        }
        if !all_finite(j.as_slice()) {
            return Some(Stop::NonFinite {
                quantity: Quantity::Jacobian,
                iteration: 0,
            });
        }
        self.residuals = r;
        self.jacobian = j;
        self.scale = DVector::zeros(0);
        self.update_scale();
        let f = 0.5 * self.residuals.norm_squared();
        self.small_gradient(f)
            .then_some(Stop::Converged(Termination::SmallGradient))
    }
}

/// Euclidean norm of column `k`, without overflow for large entries.
fn column_norm(m: &DMatrix<f64>, k: usize) -> f64 {
    let c = m.column(k);
    let big = c.amax();
    if big == 0.0 || !big.is_finite() {
        return big;
    }
    big * c.iter().map(|v| (v / big) * (v / big)).sum::<f64>().sqrt()
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The scaled LM step: least-squares solution of `[J D⁻¹; √λ I] z ≈ [−r; 0]`
/// by Householder QR. `None` when an input or the result is not finite.
fn augmented_step(jd: &DMatrix<f64>, r: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
    let (m, n) = jd.shape();
    let usable = lambda.is_finite() && lambda > 0.0;
    if !usable || !all_finite(jd.as_slice()) || !all_finite(r.as_slice()) {
        return None;
    }
    let mut a = DMatrix::zeros(m + n, n);
    a.view_mut((0, 0), (m, n)).copy_from(jd);
    let sl = lambda.sqrt();
    for i in 0..n {
        a[(m + i, i)] = sl;
    }
    let mut b = DVector::zeros(m + n);
    b.rows_mut(0, m).copy_from(&(-r));
    let qr = a.qr();
    qr.q_tr_mul(&mut b);
    let rr = qr.r();
    let z = rr.solve_upper_triangular(&b.rows(0, n).into_owned())?;
    all_finite(z.as_slice()).then_some(z)
}

impl<O> Solver<O, LmState> for LevenbergMarquardt
where
    O: Operator<Param = DVector<f64>, Output = DVector<f64>>
        + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
{
    const NAME: &'static str = "Levenberg-Marquardt (scaled, QR)";

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), ArgminError> {
        let x = state
            .take_param()
            .ok_or_else(|| ArgminError::msg("Levenberg-Marquardt needs a starting point"))?;
        self.lambda = LAMBDA_START;
        self.nu = 2.0;
        self.nonfinite_trials = 0;
        self.stop = None;
        if x.is_empty() {
            self.stop = Some(Stop::Invalid("there are no parameters".into()));
            return Ok((state.param(x).cost(f64::NAN), None));
        }
        if !all_finite(x.as_slice()) {
            self.stop = Some(Stop::NonFinite {
                quantity: Quantity::Parameters,
                iteration: 0,
            });
            return Ok((state.param(x).cost(f64::NAN), None));
        }
        let r = problem.apply(&x)?;
        let f = 0.5 * r.norm_squared();
        let j = if all_finite(r.as_slice()) && !r.is_empty() {
            problem.jacobian(&x)?
        } else {
            DMatrix::zeros(0, 0)
        };
        self.stop = self.start(&x, r, j);
        Ok((state.param(x).cost(f), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), ArgminError> {
        let x = state
            .take_param()
            .ok_or_else(|| ArgminError::msg("Levenberg-Marquardt: parameters missing"))?;
        let f = state.get_cost();
        let iteration = state.get_iter() + 1;
        let opts = &self.options;
        let jd = self.scaled_jacobian();
        let lambda = self.lambda;
        let scaled_x_norm = x.component_mul(&self.scale).amax();
        let mut nonfinite_trial = true;
        let mut small_rejected = false;
        let mut flat_rejected = false;

        if let Some(z) = augmented_step(&jd, &self.residuals, lambda) {
            let small = z.amax() <= opts.step_tol * (1.0 + scaled_x_norm);
            let trial = &x + z.component_div(&self.scale);
            if all_finite(trial.as_slice()) {
                let rt = problem.apply(&trial)?;
                if rt.len() != self.residuals.len() {
                    self.stop = Some(Stop::Invalid(format!(
                        "the number of residuals changed from {} to {}",
                        self.residuals.len(),
                        rt.len()
                    )));
                    return Ok((state.param(x).cost(f), None));
                }
                let ft = 0.5 * rt.norm_squared();
                if ft.is_finite() {
                    nonfinite_trial = false;
                    small_rejected = small;
                    let predicted = 0.5 * (&jd * &z).norm_squared() + lambda * z.norm_squared();
                    let actual = f - ft;
                    flat_rejected = self.orthogonal_residuals(&jd);
                    let rho = if predicted > 0.0 {
                        actual / predicted
                    } else {
                        -1.0
                    };
                    if rho > RHO_ACCEPT {
                        let jt = problem.jacobian(&trial)?;
                        if jt.shape() != self.jacobian.shape() {
                            self.stop = Some(Stop::Invalid(format!(
                                "the Jacobian changed shape from {:?} to {:?}",
                                self.jacobian.shape(),
                                jt.shape()
                            )));
                            return Ok((state.param(x).cost(f), None));
                        }
                        if !all_finite(jt.as_slice()) {
                            self.stop = Some(Stop::NonFinite {
                                quantity: Quantity::Jacobian,
                                iteration,
                            });
                            return Ok((state.param(trial).cost(ft), None));
                        }
                        let small_scaled = z.amax()
                            <= opts.step_tol * (1.0 + trial.component_mul(&self.scale).amax());
                        let small_decrease =
                            actual <= opts.cost_tol * f && predicted <= opts.cost_tol * f;
                        self.lambda = (lambda
                            * (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3)))
                        .max(LAMBDA_MIN);
                        self.nu = 2.0;
                        self.nonfinite_trials = 0;
                        self.residuals = rt;
                        self.jacobian = jt;
                        self.update_scale();
                        self.stop = if small_scaled {
                            Some(Stop::Converged(Termination::SmallStep))
                        } else if small_decrease {
                            Some(Stop::Converged(Termination::SmallCostDecrease))
                        } else if self.small_gradient(ft) {
                            Some(Stop::Converged(Termination::SmallGradient))
                        } else {
                            None
                        };
                        return Ok((state.param(trial).cost(ft), None));
                    }
                }
            }
        }

        // Rejected (or no finite step could be computed).
        if small_rejected && (lambda <= LAMBDA_ROUNDING || flat_rejected) {
            // The model puts the minimum within the step tolerance; the cost
            // did not decrease because of rounding.
            self.stop = Some(Stop::Converged(Termination::SmallStep));
            return Ok((state.param(x).cost(f), None));
        }
        if nonfinite_trial {
            self.nonfinite_trials += 1;
        }
        self.lambda = lambda * self.nu;
        self.nu *= 2.0;
        // Also stops on an overflow of λ to ∞ (and on NaN, which cannot arise).
        if self.lambda.is_nan() || self.lambda > LAMBDA_MAX {
            self.stop = Some(Stop::NoProgress {
                lambda: self.lambda,
                nonfinite_trials: self.nonfinite_trials,
            });
        }
        Ok((state.param(x).cost(f), None))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        match &self.stop {
            None => TerminationStatus::NotTerminated,
            Some(Stop::Converged(_)) => {
                TerminationStatus::Terminated(TerminationReason::SolverConverged)
            }
            Some(other) => {
                TerminationStatus::Terminated(TerminationReason::SolverExit(format!("{other:?}")))
            }
        }
    }
}

fn check_options(o: &LmOptions) -> Result<(), LmError> {
    for (name, v) in [
        ("step_tol", o.step_tol),
        ("cost_tol", o.cost_tol),
        ("grad_tol", o.grad_tol),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(LmError::Invalid(format!(
                "the tolerance {name} must be finite and ≥ 0, not {v}"
            )));
        }
    }
    Ok(())
}

/// Minimise `Σ rᵢ(x)²` from `x0` with [`LevenbergMarquardt`], run by
/// argmin's `Executor`.
///
/// # Errors
/// Every ending other than a passed convergence test, see [`LmError`].
pub fn minimize<P>(problem: P, x0: DVector<f64>, options: &LmOptions) -> Result<LmOutcome, LmError>
where
    P: Operator<Param = DVector<f64>, Output = DVector<f64>>
        + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
{
    check_options(options)?;
    let res = Executor::new(problem, LevenbergMarquardt::new(options.clone()))
        .configure(|s| s.param(x0).max_iters(options.max_iters))
        .run()
        .map_err(|e| LmError::Problem(e.to_string()))?;
    let state = &res.state;
    let iterations = state.get_iter();
    let counts = state.get_func_counts();
    let x = state
        .get_param()
        .cloned()
        .unwrap_or_else(|| DVector::zeros(0));
    let chi2 = 2.0 * state.get_cost();
    match res.solver.stop.clone() {
        Some(Stop::Converged(termination)) => Ok(LmOutcome {
            x,
            chi2,
            iterations,
            residual_evaluations: counts.get("operator_count").copied().unwrap_or(0),
            jacobian_evaluations: counts.get("jacobian_count").copied().unwrap_or(0),
            termination,
        }),
        Some(Stop::NoProgress {
            lambda,
            nonfinite_trials,
        }) => Err(LmError::NoProgress {
            iterations,
            chi2,
            lambda,
            nonfinite_trials,
            x,
        }),
        Some(Stop::NonFinite {
            quantity,
            iteration,
        }) => Err(LmError::NonFinite {
            quantity,
            iteration,
            x,
        }),
        Some(Stop::Invalid(why)) => Err(LmError::Invalid(why)),
        None => match state.get_termination_reason() {
            Some(TerminationReason::MaxItersReached) => Err(LmError::IterationLimit {
                iterations,
                chi2,
                x,
            }),
            other => Err(LmError::Problem(format!(
                "the executor stopped the solver unexpectedly ({other:?})"
            ))),
        },
    }
}

/// Central-difference Jacobian of `problem` at `x`, for checking analytic
/// Jacobians: step `h_j = ε^(1/3)·|x_j|` (`ε^(1/3)` when `x_j = 0`), rounded
/// so that `x_j ± h_j` is exact; truncation error O(h²).
///
/// # Errors
/// [`LmError::Problem`] when the problem fails to evaluate,
/// [`LmError::Invalid`] when the residual count varies.
pub fn central_difference_jacobian<P>(
    problem: &P,
    x: &DVector<f64>,
) -> Result<DMatrix<f64>, LmError>
where
    P: Operator<Param = DVector<f64>, Output = DVector<f64>>,
{
    let eval = |p: &DVector<f64>| {
        problem
            .apply(p)
            .map_err(|e| LmError::Problem(e.to_string()))
    };
    let m = eval(x)?.len();
    let h0 = f64::EPSILON.cbrt();
    let mut j = DMatrix::zeros(m, x.len());
    for k in 0..x.len() {
        let h = if x[k] == 0.0 { h0 } else { h0 * x[k].abs() };
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[k] += h;
        xm[k] -= h;
        let (rp, rm) = (eval(&xp)?, eval(&xm)?);
        if rp.len() != m || rm.len() != m {
            return Err(LmError::Invalid(
                "the number of residuals varies with the parameters".into(),
            ));
        }
        let width = xp[k] - xm[k];
        j.column_mut(k).copy_from(&((rp - rm) / width));
    }
    Ok(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's function as least squares: r = (10(x₂ − x₁²), 1 − x₁).
    struct Rosenbrock;
    impl Operator for Rosenbrock {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, x: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
            Ok(DVector::from_vec(vec![
                10.0 * (x[1] - x[0] * x[0]),
                1.0 - x[0],
            ]))
        }
    }
    impl Jacobian for Rosenbrock {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
            Ok(DMatrix::from_row_slice(
                2,
                2,
                &[-20.0 * x[0], 10.0, -1.0, 0.0],
            ))
        }
    }

    /// y = a·exp(−b t) on noisy data: a non-zero-residual problem.
    struct ExpDecay {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl ExpDecay {
        fn new() -> Self {
            let t: Vec<f64> = (0..20).map(|i| 0.25 * f64::from(i)).collect();
            let y = t
                .iter()
                .enumerate()
                .map(|(i, &t)| 3.0 * (-0.7 * t).exp() + 0.01 * ((i * 7919 % 13) as f64 - 6.0))
                .collect();
            ExpDecay { t, y }
        }
    }
    impl Operator for ExpDecay {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, p: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
            Ok(DVector::from_iterator(
                self.t.len(),
                self.t
                    .iter()
                    .zip(&self.y)
                    .map(|(&t, &y)| p[0] * (-p[1] * t).exp() - y),
            ))
        }
    }
    impl Jacobian for ExpDecay {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, p: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
            let mut j = DMatrix::zeros(self.t.len(), 2);
            for (i, &t) in self.t.iter().enumerate() {
                let e = (-p[1] * t).exp();
                j[(i, 0)] = e;
                j[(i, 1)] = -p[0] * t * e;
            }
            Ok(j)
        }
    }

    /// r(x) = x − 3, finite only at the starting point `x0`.
    struct NanAway {
        x0: f64,
    }
    impl Operator for NanAway {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, x: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
            let v = if x[0] == self.x0 {
                x[0] - 3.0
            } else {
                f64::NAN
            };
            Ok(DVector::from_element(1, v))
        }
    }
    impl Jacobian for NanAway {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, _x: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
            Ok(DMatrix::from_element(1, 1, 1.0))
        }
    }

    /// r(x) = x − 3 with a Jacobian of the wrong sign: every step the model
    /// recommends increases the cost.
    struct WrongSign;
    impl Operator for WrongSign {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, x: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
            Ok(DVector::from_element(1, x[0] - 3.0))
        }
    }
    impl Jacobian for WrongSign {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, _x: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
            Ok(DMatrix::from_element(1, 1, -1.0))
        }
    }

    /// Residuals (x, x) with a chosen Jacobian value: for non-finite starts.
    struct Fixed {
        residual: f64,
        jacobian: f64,
    }
    impl Operator for Fixed {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, x: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
            Ok(DVector::from_vec(vec![x[0] + self.residual, x[0]]))
        }
    }
    impl Jacobian for Fixed {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, _x: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
            Ok(DMatrix::from_column_slice(2, 1, &[self.jacobian, 1.0]))
        }
    }

    fn v(x: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(x)
    }

    #[test]
    fn rosenbrock_converges_to_the_minimum() {
        let out = minimize(Rosenbrock, v(&[-1.2, 1.0]), &LmOptions::default()).unwrap();
        assert!((out.x[0] - 1.0).abs() < 1e-10 && (out.x[1] - 1.0).abs() < 1e-10);
        assert!(out.chi2 < 1e-20);
        assert!(out.iterations > 1);
        assert_eq!(out.residual_evaluations, out.iterations + 1);
        assert!(out.jacobian_evaluations <= out.residual_evaluations);
    }

    #[test]
    fn exponential_fit_satisfies_the_normal_equations() {
        let p = ExpDecay::new();
        let (t, y) = (p.t.clone(), p.y.clone());
        let out = minimize(p, v(&[1.0, 0.1]), &LmOptions::default()).unwrap();
        let p = ExpDecay { t, y };
        let r = p.apply(&out.x).unwrap();
        let j = p.jacobian(&out.x).unwrap();
        let g = j.tr_mul(&r);
        // The cost-decrease test (10⁻¹⁴ relative) stops once the cosine
        // between r and each column of J is ~√10⁻¹⁴ = 10⁻⁷.
        for k in 0..2 {
            assert!(g[k].abs() < 1e-6 * j.column(k).norm() * r.norm(), "{g}");
        }
        assert!((out.chi2 - r.norm_squared()).abs() <= 1e-15 * out.chi2);
        assert!((out.x[0] - 3.0).abs() < 0.05 && (out.x[1] - 0.7).abs() < 0.05);
    }

    #[test]
    fn iteration_limit_is_an_error() {
        let opts = LmOptions {
            max_iters: 1,
            ..LmOptions::default()
        };
        match minimize(Rosenbrock, v(&[-1.2, 1.0]), &opts) {
            Err(LmError::IterationLimit { iterations, x, .. }) => {
                assert_eq!(iterations, 1);
                assert_eq!(x.len(), 2);
            }
            other => panic!("expected the iteration limit, got {other:?}"),
        }
    }

    #[test]
    fn nan_at_every_trial_point_is_no_progress() {
        let err = minimize(NanAway { x0: 0.5 }, v(&[0.5]), &LmOptions::default()).unwrap_err();
        match &err {
            LmError::NoProgress {
                nonfinite_trials,
                lambda,
                x,
                chi2,
                iterations,
            } => {
                // Once λ is huge the step underflows and the trial point is
                // the start itself (finite): most, not all, trials are NaN.
                assert!(*nonfinite_trials >= 5, "{nonfinite_trials}");
                assert!(*lambda > LAMBDA_MAX);
                assert_eq!(x[0], 0.5);
                assert!((chi2 - 6.25).abs() < 1e-12);
                assert!(*iterations < 20, "{iterations}");
            }
            other => panic!("expected no progress, got {other:?}"),
        }
        assert!(err.to_string().contains("non-finite residuals"), "{err}");
    }

    #[test]
    fn a_cost_that_cannot_decrease_is_no_progress_not_convergence() {
        let err = minimize(WrongSign, v(&[0.0]), &LmOptions::default()).unwrap_err();
        match err {
            LmError::NoProgress {
                nonfinite_trials,
                x,
                ..
            } => {
                assert_eq!(nonfinite_trials, 0);
                assert_eq!(x[0], 0.0);
            }
            other => panic!("expected no progress, got {other:?}"),
        }
    }

    #[test]
    fn non_finite_start_is_an_error() {
        let good = || Fixed {
            residual: 1.0,
            jacobian: 1.0,
        };
        let cases: [(Fixed, f64, Quantity); 3] = [
            (good(), f64::NAN, Quantity::Parameters),
            (
                Fixed {
                    residual: f64::INFINITY,
                    jacobian: 1.0,
                },
                1.0,
                Quantity::Residuals,
            ),
            (
                Fixed {
                    residual: 1.0,
                    jacobian: f64::NAN,
                },
                1.0,
                Quantity::Jacobian,
            ),
        ];
        for (problem, x0, want) in cases {
            match minimize(problem, v(&[x0]), &LmOptions::default()) {
                Err(e @ LmError::NonFinite { .. }) => {
                    let LmError::NonFinite {
                        quantity,
                        iteration,
                        ..
                    } = &e
                    else {
                        unreachable!()
                    };
                    assert_eq!(*quantity, want);
                    assert_eq!(*iteration, 0);
                    assert!(e.to_string().contains("starting point"), "{e}");
                }
                other => panic!("expected non-finite {want}, got {other:?}"),
            }
        }
    }

    #[test]
    fn invalid_inputs_are_errors() {
        assert!(matches!(
            minimize(Rosenbrock, v(&[]), &LmOptions::default()),
            Err(LmError::Invalid(_))
        ));
        // Rosenbrock's Jacobian is 2×2: a 3-parameter start mismatches it.
        assert!(matches!(
            minimize(Rosenbrock, v(&[1.0, 2.0, 3.0]), &LmOptions::default()),
            Err(LmError::Invalid(_))
        ));
        let bad = LmOptions {
            step_tol: -1.0,
            ..LmOptions::default()
        };
        assert!(matches!(
            minimize(Rosenbrock, v(&[1.0, 2.0]), &bad),
            Err(LmError::Invalid(_))
        ));
    }

    #[test]
    fn already_at_the_minimum_converges_by_gradient() {
        let out = minimize(Rosenbrock, v(&[1.0, 1.0]), &LmOptions::default()).unwrap();
        assert_eq!(out.termination, Termination::SmallGradient);
        assert_eq!(out.iterations, 0);
        assert_eq!(out.x, v(&[1.0, 1.0]));
    }

    #[test]
    fn analytic_jacobians_match_central_differences() {
        let p = ExpDecay::new();
        for x in [v(&[1.0, 0.1]), v(&[3.0, 0.7]), v(&[-2.0, 1.5])] {
            let fd = central_difference_jacobian(&p, &x).unwrap();
            let j = p.jacobian(&x).unwrap();
            for k in 0..2 {
                let err = (j.column(k) - fd.column(k)).amax() / j.column(k).amax();
                assert!(err < 1e-8, "column {k}: {err}");
            }
        }
        for x in [v(&[-1.2, 1.0]), v(&[0.3, -2.0])] {
            let fd = central_difference_jacobian(&Rosenbrock, &x).unwrap();
            let j = Rosenbrock.jacobian(&x).unwrap();
            assert!((j - fd).amax() < 1e-7);
        }
    }

    #[test]
    fn augmented_qr_step_equals_the_normal_equations_step() {
        let jd = DMatrix::from_row_slice(3, 2, &[1.0, 0.5, 0.0, 1.0, 2.0, -1.0]);
        let r = v(&[0.3, -0.2, 1.0]);
        for lambda in [1e-6, 1e-2, 1.0, 1e3] {
            let z = augmented_step(&jd, &r, lambda).unwrap();
            let mut a = jd.tr_mul(&jd);
            for i in 0..2 {
                a[(i, i)] += lambda;
            }
            let zn = a.cholesky().unwrap().solve(&(-jd.tr_mul(&r)));
            assert!((&z - &zn).amax() < 1e-12, "λ = {lambda}: {z} vs {zn}");
        }
        assert!(augmented_step(&jd, &v(&[f64::NAN, 0.0, 0.0]), 1.0).is_none());
        assert!(augmented_step(&jd, &r, f64::INFINITY).is_none());
    }

    #[test]
    fn problem_errors_are_reported() {
        struct Failing;
        impl Operator for Failing {
            type Param = DVector<f64>;
            type Output = DVector<f64>;
            fn apply(&self, _x: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
                Err(ArgminError::msg("evaluation refused"))
            }
        }
        impl Jacobian for Failing {
            type Param = DVector<f64>;
            type Jacobian = DMatrix<f64>;
            fn jacobian(&self, _x: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
                Err(ArgminError::msg("unreachable"))
            }
        }
        let err = minimize(Failing, v(&[1.0]), &LmOptions::default()).unwrap_err();
        assert!(matches!(err, LmError::Problem(_)));
        assert!(err.to_string().contains("evaluation refused"), "{err}");
    }
}
