//! What a procedure can and cannot determine: numerical rank of the
//! weighted Jacobian, the parameters held at their prior and the
//! combinations they form with the fitted ones, the covariance (scaled by
//! the residual noise), σ and correlations.
//!
//! The *structure* (rank, held parameters) is computed at the prior (zero
//! errors, nominal attitudes), as in the observability table of the method
//! (`docs/method.md`): it is a property of the procedure, not of one noisy
//! session. Columns of
//! the weighted Jacobian are scaled to unit norm; the rank counts singular
//! values above `RANK_TOL` × the largest. Parameters are taken greedily in
//! the order of [`super::model::ParamKind::keep_priority`] (biases first), each kept when it
//! raises the rank; the rest are held at their prior. For each held
//! parameter the combination it forms is found by least squares of its
//! column on the kept columns.

use super::model::{Model, Observation};
use crate::io::number_format::exponent;
use nalgebra::{DMatrix, DVector, Dyn};
use serde::Serialize;

/// Relative singular-value threshold of the numerical rank (scaled columns).
/// Structural deficiencies give ≲ 1e-12; genuinely observable but weak
/// parameters (e.g. the mount tilt on a one-face RLG sweep) stay above 1e-6.
pub const RANK_TOL: f64 = 1e-8;

/// A held parameter and the fitted parameters it cannot be told from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Combination {
    /// The parameter held at its prior.
    pub held: String,
    /// Fitted parameters that absorb it: `(name, coefficient)` — a change
    /// δ of the held parameter looks exactly like a change `coefficient·δ`
    /// of that parameter (SI units of each).
    pub partners: Vec<(String, f64)>,
    /// In words.
    pub description: String,
}

/// The structure of a procedure's observability.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    /// Numerical rank of the weighted Jacobian (all parameters).
    pub rank: usize,
    /// Indices of the fitted parameters.
    pub free: Vec<usize>,
    /// Indices of the held parameters.
    pub held: Vec<usize>,
    /// Indices of fitted parameters that absorb a held one (individually
    /// undetermined).
    pub absorbing: Vec<usize>,
    /// The combinations, one per held parameter.
    pub combinations: Vec<Combination>,
}

fn scaled(j: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let mut s = j.clone();
    let mut norms = Vec::with_capacity(j.ncols());
    for c in 0..j.ncols() {
        let n = j.column(c).norm();
        norms.push(n);
        if n > 0.0 {
            s.column_mut(c).scale_mut(1.0 / n);
        }
    }
    (s, norms)
}

fn subset(j: &DMatrix<f64>, cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(j.nrows(), cols.len(), |r, c| j[(r, cols[c])])
}

/// Sweeps allowed to nalgebra's SVD before it gives up. Golub–Kahan
/// converges in a few sweeps per singular value on finite input; the cap
/// makes a pathological matrix an error instead of a hang (the reliability
/// issue's R0: one sample of 1.8e308 spun forever in the unbounded SVD).
const SVD_MAX_ITERATIONS: usize = 10_000;

/// The SVD of `m`, or `None` when `m` holds a non-finite entry or the
/// iteration does not converge within [`SVD_MAX_ITERATIONS`]. The
/// tolerance is nalgebra's own default for `svd` (5 ε), so results are
/// bit-identical to the unbounded call.
pub(crate) fn bounded_svd(m: &DMatrix<f64>, vectors: bool) -> Option<nalgebra::SVD<f64, Dyn, Dyn>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = m
        .clone()
        .try_svd(vectors, vectors, 5.0 * f64::EPSILON, SVD_MAX_ITERATIONS)?;
    svd.singular_values
        .iter()
        .all(|v| v.is_finite())
        .then_some(svd)
}

/// Numerical rank of a matrix with unit-norm columns (0 when its SVD
/// cannot be computed: a non-finite entry).
pub fn rank(j: &DMatrix<f64>) -> usize {
    if j.ncols() == 0 {
        return 0;
    }
    let Some(svd) = bounded_svd(j, false) else {
        return 0;
    };
    let sv = svd.singular_values;
    let max = sv.max();
    if max <= 0.0 {
        return 0;
    }
    sv.iter().filter(|&&v| v > RANK_TOL * max).count()
}

fn describe(model: &Model, h: usize, partners: &[(usize, f64)]) -> String {
    let name = model.params[h].name();
    if partners.is_empty() {
        return format!("{name}: no effect on any output of this procedure (not excited)");
    }
    let list: Vec<String> = partners
        .iter()
        .map(|(k, c)| format!("{} (×{})", model.params[*k].name(), exponent(*c, 4)))
        .collect();
    format!(
        "{name}: indistinguishable from {} — only the combination is determined",
        list.join(" + ")
    )
}

/// Structural observability of `model` for observations shaped like `obs`,
/// at parameter vector `at` (normally the prior).
pub fn structure(model: &Model, obs: &[Observation], at: &DVector<f64>) -> Structure {
    let (_, jw) = model.weighted(at, obs);
    let (js, norms) = scaled(&jw);
    let n = model.n_params();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&j| (model.params[j].keep_priority(), j));
    let mut free: Vec<usize> = Vec::new();
    let mut held = Vec::new();
    for &j in &order {
        if norms[j] == 0.0 {
            held.push(j);
            continue;
        }
        let mut trial = free.clone();
        trial.push(j);
        if rank(&subset(&js, &trial)) == trial.len() {
            free = trial;
        } else {
            held.push(j);
        }
    }
    free.sort_unstable();
    held.sort_unstable();
    let total_rank = rank(&js);
    let a = subset(&js, &free);
    let svd = bounded_svd(&a, true);
    let mut combinations = Vec::new();
    let mut absorbing: Vec<usize> = Vec::new();
    for &h in &held {
        let mut partners = Vec::new();
        if norms[h] > 0.0 {
            let b = js.column(h).into_owned();
            if let Some(Ok(c)) = svd.as_ref().map(|s| s.solve(&b, 1e-12)) {
                for (k, &fj) in free.iter().enumerate() {
                    if c[k].abs() > 1e-3 {
                        // col_h = Σ c_k (s_h/s_k) col_k (unscaled).
                        partners.push((fj, c[k] * norms[h] / norms[fj]));
                        if !absorbing.contains(&fj) {
                            absorbing.push(fj);
                        }
                    }
                }
            }
        }
        combinations.push(Combination {
            held: model.params[h].name(),
            description: describe(model, h, &partners),
            partners: partners
                .iter()
                .map(|(k, c)| (model.params[*k].name(), *c))
                .collect(),
        });
    }
    absorbing.sort_unstable();
    Structure {
        rank: total_rank,
        free,
        held,
        absorbing,
        combinations,
    }
}

/// Covariance of the fitted parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Covariance {
    /// Indices (into the model's parameters) of the rows/columns.
    pub index: Vec<usize>,
    /// Covariance, SI, already multiplied by `scale²`.
    pub matrix: DMatrix<f64>,
    /// The factor applied to the formal σ: `√(χ²/dof)` when there are
    /// degrees of freedom and the SEMs come from data, 1 otherwise.
    pub scale: f64,
    /// Condition number of the column-scaled weighted Jacobian of the
    /// fitted parameters.
    pub condition: f64,
}

impl Covariance {
    /// σ of model parameter `j`, if fitted.
    pub fn sigma(&self, j: usize) -> Option<f64> {
        let k = self.index.iter().position(|&i| i == j)?;
        let v = self.matrix[(k, k)];
        (v.is_finite() && v >= 0.0).then(|| v.sqrt())
    }
    /// Correlation matrix of the fitted parameters.
    pub fn correlation(&self) -> DMatrix<f64> {
        let n = self.index.len();
        DMatrix::from_fn(n, n, |a, b| {
            let d = (self.matrix[(a, a)] * self.matrix[(b, b)]).sqrt();
            if d > 0.0 {
                self.matrix[(a, b)] / d
            } else {
                0.0
            }
        })
    }
}

/// Covariance of the `free` parameters at `theta`: `(JᵀJ)⁻¹ · scale²` with
/// J the weighted Jacobian. `scale = √(χ²/dof)` when `rescale` and dof > 0.
pub fn covariance(
    model: &Model,
    obs: &[Observation],
    theta: &DVector<f64>,
    free: &[usize],
    chi2: Option<f64>,
) -> Option<Covariance> {
    let (_, jw) = model.weighted(theta, obs);
    let a = subset(&jw, free);
    let (as_, norms) = scaled(&a);
    let sv = bounded_svd(&as_, false)?.singular_values;
    let (mx, mn) = (sv.max(), sv.min());
    let condition = if mn > 0.0 { mx / mn } else { f64::INFINITY };
    let nt = as_.transpose() * &as_;
    let inv = nt.cholesky()?.inverse();
    let cov = DMatrix::from_fn(free.len(), free.len(), |r, c| {
        let d = norms[r] * norms[c];
        if d > 0.0 {
            inv[(r, c)] / d
        } else {
            0.0
        }
    });
    let dof = obs.len() as i64 - free.len() as i64;
    let scale = match chi2 {
        Some(c) if dof > 0 && c.is_finite() => (c / dof as f64).sqrt(),
        _ => 1.0,
    };
    Some(Covariance {
        index: free.to_vec(),
        matrix: cov * (scale * scale),
        scale,
        condition,
    })
}
