//! Geometry and geodesy: the Earth model (WGS-84 rate, normal gravity),
//! the frames and rotations (ENU navigation frame, body = accelerometer
//! axes, the paper's `C(ψ, θ, γ)` of eq. 2.1, table faces) and the unit
//! conversions done once at the edges (rates, specific force, angles,
//! angle and velocity increments).
//!
//! The bottom layer: depends on nothing else in the crate but [`crate::error`].

pub mod earth;
pub mod frames;
pub mod latitude;
pub mod units;
