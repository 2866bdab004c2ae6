//! Latitude and alignment on a fixed base — the source paper's method:
//! the estimators of eq. 1.4 ([`estimate`]), coarse alignment
//! ([`alignment`]), the requirements table of §4 ([`budget`]) and the
//! prediction of the accuracy an IMU can reach from its noise
//! ([`qualify`]); one assessment of a pair of mean outputs with all of
//! these ([`assess`]). ENU navigation frame, body = accelerometer axes, SI
//! inside.

pub mod alignment;
pub mod assess;
pub mod budget;
pub mod estimate;
pub mod qualify;
