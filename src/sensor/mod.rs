//! The sensor: its error model (bias, scale, misalignment, g-sensitivity;
//! [`errors`]), what one step of a session reduces to (per-step averages,
//! [`average`]) and IMU descriptions with their noise terms ([`imu`]).
//!
//! Body frame = accelerometer axes; SI inside (rad/s, m/s², s).

pub mod average;
pub mod drift;
pub mod errors;
pub mod grade;
pub mod imu;
pub mod limits;
pub mod noise;
