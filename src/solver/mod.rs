//! Generic nonlinear least squares: a scaled Levenberg–Marquardt solver.
//!
//! The module knows nothing about IMUs. A *problem* is any type that
//! implements argmin's [`Operator`](argmin::core::Operator) (the residual
//! vector `r(x)`, a `DVector<f64>`) and [`Jacobian`](argmin::core::Jacobian)
//! (`J(x) = ∂r/∂x`, a `DMatrix<f64>` with one row per residual); [`minimize`]
//! finds a local minimum of `Σ rᵢ(x)²` from a starting point and reports
//! why it stopped as a typed [`Termination`], or fails with a typed
//! [`LmError`].
//!
//! This is the only place where argmin is used for least squares: the
//! solver ([`LevenbergMarquardt`]) is written against argmin's `Solver`
//! trait and run by argmin's `Executor`, so argmin's counters (residual and
//! Jacobian evaluations) and iteration limit apply.
//!
//! The algorithm, its scaling, the step computation and the termination
//! tests are described in [`lm`] and in `docs/solver.md`; the solver is
//! certified against NIST's Statistical Reference Datasets for nonlinear
//! regression (`tests/it/nist_strd.rs`).

pub mod lm;

pub use lm::{
    central_difference_jacobian, minimize, LevenbergMarquardt, LmError, LmOptions, LmOutcome,
    LmState, Quantity, Termination,
};
