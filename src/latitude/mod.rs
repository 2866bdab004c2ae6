//! Latitude and alignment on a fixed base — the source paper's method:
//! the estimators of eq. 1.4 ([`estimate`]), coarse alignment
//! ([`alignment`]) and the requirements table of §4 ([`budget`]); one
//! assessment of a pair of mean outputs with all of these ([`assess`]).
//! The prediction of the accuracy an IMU can reach from its noise over a
//! procedure is `crate::qualify`, a layer up (it needs procedures).
//! ENU navigation frame, body = accelerometer axes, SI
//! inside.

pub mod alignment;
pub mod assess;
pub mod budget;
pub mod estimate;
