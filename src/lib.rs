//! # strapcal — a workbench for strapdown IMUs
//!
//! Latitude and alignment on a fixed base from averaged gyro and
//! accelerometer outputs (the source paper's method, see
//! `docs/method.md`), rotation-table calibration with
//! honest observability, and Allan-deviation qualification.
//!
//! ## Conventions (stated once, kept everywhere)
//! * **Navigation frame**: local level ENU — x east, y north, z up.
//! * **Body frame**: the accelerometer triad's axes.
//! * **Specific force**: an accelerometer at rest measures `f = −g_vector`;
//!   the up axis reads `+γ` (≈ +9.81 m/s²).
//! * **Earth rate** in ENU: `Ω (0, cos φ, sin φ)`, Ω = 7.292115e-5 rad/s.
//! * **Units**: SI inside the library (rad, rad/s, m/s², s, m). Conversion
//!   happens once, when parsing input ([`geo::units`]) and when printing.
//!   Field and variable names carry their unit (`_rad_s`, `_m_s2`, `_deg_h`).
//! * **Rotations**: `r_ab` maps components in frame b to frame a. The
//!   paper's `C` of eq. (2.1) is `r_bn` ([`geo::frames`]).
//! * **Headings and table angles**: clockwise from true north / the table's
//!   zero mark, seen from above.

pub mod allan;
pub mod calibrate;
pub mod dataset;
pub mod error;
pub mod geo;
pub mod io;
pub mod latitude;
pub mod plot;
pub mod qualify;
pub mod records;
pub mod report;
pub mod sensor;
pub mod simulate;
pub mod solver;

pub use error::{Error, Location, Result};
