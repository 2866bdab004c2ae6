//! The IMU's grade — navigation, tactical, industrial, consumer — and
//! what each allows an uncalibrated or calibrated triad at rest: the
//! magnitude tolerances of the datasets' consistency checks and the
//! plausible ranges behind the determined-ness rule (`docs/calibration.md`,
//! the grade table with its sources). Declared by a manifest's
//! `imu_grade`, `--grade`, or an IMU preset's `grade` (which `simulate`
//! writes into its manifests).
//!
//! SI: rad/s, m/s².

use crate::geo::units::RAD_S_PER_DEG_H;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Sensor grade: how far |ω| and |f| of a static dwell may stray from Ω
/// and g before the consistency check warns (bias + scale + noise of the
/// class, see the method (`docs/method.md`)' grade table, with margin).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grade {
    /// Navigation grade (RLG, HG9900 class).
    Navigation,
    /// Tactical grade (FOG/RLG, HG1700 class) — the default.
    Tactical,
    /// Industrial MEMS (STIM300, ADIS16495 class).
    Industrial,
    /// Consumer MEMS (MPU class).
    Consumer,
}

impl fmt::Display for Grade {
    /// The name a manifest or `--grade` writes (`navigation`, `tactical`,
    /// `industrial`, `consumer`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Grade::Navigation => "navigation",
            Grade::Tactical => "tactical",
            Grade::Industrial => "industrial",
            Grade::Consumer => "consumer",
        })
    }
}

impl Grade {
    /// Allowed | |ω| − Ω | of an uncalibrated gyro triad at rest, rad/s:
    /// the turn-on bias a unit of the grade may have before calibration
    /// (the datasets' magnitude check; [`Grade::gyro_tolerance_rad_s`] is
    /// for calibrated means). Navigation 0.1 °/h, tactical 10 °/h,
    /// industrial 360 °/h (0.1 °/s), consumer 25 °/s (the zero-rate output
    /// consumer datasheets allow: ±20 °/s for the MPU-6050, ±25 °/s for the
    /// L3GD20; table with sources in `docs/calibration.md`).
    pub fn raw_gyro_tolerance_rad_s(self) -> f64 {
        RAD_S_PER_DEG_H
            * match self {
                Grade::Navigation => 0.1,
                Grade::Tactical => 10.0,
                Grade::Industrial => 360.0,
                Grade::Consumer => 90000.0,
            }
    }
    /// Allowed | |ω| − Ω |, rad/s.
    pub fn gyro_tolerance_rad_s(self) -> f64 {
        RAD_S_PER_DEG_H
            * match self {
                Grade::Navigation => 0.05,
                Grade::Tactical => 3.0,
                Grade::Industrial => 30.0,
                Grade::Consumer => 3600.0,
            }
    }
    /// Allowed | |f| − g |, m/s².
    pub fn accel_tolerance_m_s2(self) -> f64 {
        match self {
            Grade::Navigation => 0.002,
            Grade::Tactical => 0.02,
            Grade::Industrial => 0.1,
            Grade::Consumer => 0.5,
        }
    }
}

impl FromStr for Grade {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "navigation" | "nav" => Ok(Grade::Navigation),
            "tactical" => Ok(Grade::Tactical),
            "industrial" => Ok(Grade::Industrial),
            "consumer" => Ok(Grade::Consumer),
            o => Err(format!(
                "unknown grade '{o}': expected navigation, tactical, industrial or consumer"
            )),
        }
    }
}
