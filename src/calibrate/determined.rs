//! When a fitted sensor parameter counts as **determined**, and the
//! plausible ranges of each kind of sensor term per grade.
//!
//! Rank says whether a procedure can separate a parameter at all
//! ([`super::observability`]); it does not say whether this session's data
//! pin it down. A six-position consumer-MEMS session with no turn "sees"
//! the gyro scale only through the Earth rate (≈ 0.004 °/s against a
//! 1 °/s bias): the rank is full, the σ is 2000 %. Applying such a value
//! flips the gyro's sign. The rule here:
//!
//! > a sensor parameter is determined when it is observable (rank) **and**
//! > its σ is at most [`DETERMINED_FRACTION`] of the plausible range of that
//! > kind of term at the declared grade.
//!
//! With the fraction 1/3 the ±3σ interval of a determined term lies within
//! the range a part of that grade can have before calibration: the data
//! say more about the term than the datasheet already did. An undetermined
//! term is held at its prior (zero error), the fit is repeated without it,
//! and the σ it would have had is reported with the reason; nothing applies
//! it.
//!
//! Units: SI throughout (rad/s, m/s², dimensionless scale and cross-axis
//! terms, (rad/s)/(m/s²) for g-sensitivity). The ranges and their sources
//! are tabulated in `docs/calibration.md` ("Determined means determined").

use super::model::ParamKind;
use crate::geo::units::{RAD_PER_DEG, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::io::number_format::exponent;
use crate::latitude::estimate::Grade;
use serde::{Deserialize, Serialize};

/// A term is determined when σ ≤ this fraction of its plausible range.
pub const DETERMINED_FRACTION: f64 = 1.0 / 3.0;

/// Plausible ranges (largest magnitude of an uncalibrated part of a grade,
/// from datasheets) of each kind of sensor term, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// Gyro turn-on bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// Gyro scale-factor error, dimensionless.
    pub gyro_scale: f64,
    /// Gyro cross-axis term (misalignment or cross-axis sensitivity), rad.
    pub gyro_cross_rad: f64,
    /// Gyro g-sensitivity, (rad/s)/(m/s²).
    pub gyro_g_sensitivity_rad_s_per_m_s2: f64,
    /// Accelerometer bias (zero-g offset), m/s².
    pub accel_bias_m_s2: f64,
    /// Accelerometer scale-factor error, dimensionless.
    pub accel_scale: f64,
    /// Accelerometer cross-axis term, rad.
    pub accel_cross_rad: f64,
}

const MG: f64 = STANDARD_GRAVITY_M_S2 * 1e-3;
const PER_G: f64 = 1.0 / STANDARD_GRAVITY_M_S2;

impl Tolerances {
    /// The table of `docs/calibration.md` for a grade; without a declared
    /// grade the widest (consumer MEMS) ranges, so that only terms a
    /// session leaves undetermined at any grade are held.
    pub fn for_grade(grade: Option<Grade>) -> Self {
        match grade {
            // HG9900/RLG class: bias 0.1 °/h, scale 100 ppm, axes 0.2 mrad;
            // servo accelerometers 1 mg, 100 ppm.
            Some(Grade::Navigation) => Tolerances {
                gyro_bias_rad_s: 0.1 * RAD_S_PER_DEG_H,
                gyro_scale: 1e-4,
                gyro_cross_rad: 2e-4,
                gyro_g_sensitivity_rad_s_per_m_s2: 0.01 * RAD_S_PER_DEG_H * PER_G,
                accel_bias_m_s2: 1.0 * MG,
                accel_scale: 1e-4,
                accel_cross_rad: 2e-4,
            },
            // HG1700/FOG class: bias 10 °/h, scale 1000 ppm, axes 1 mrad,
            // g-sensitivity 1 °/h/g; accelerometers 10 mg, 1000 ppm.
            Some(Grade::Tactical) => Tolerances {
                gyro_bias_rad_s: 10.0 * RAD_S_PER_DEG_H,
                gyro_scale: 1e-3,
                gyro_cross_rad: 1e-3,
                gyro_g_sensitivity_rad_s_per_m_s2: 1.0 * RAD_S_PER_DEG_H * PER_G,
                accel_bias_m_s2: 10.0 * MG,
                accel_scale: 1e-3,
                accel_cross_rad: 1e-3,
            },
            // STIM300/ADIS16495 class: bias 0.5 °/s, scale 3 %, axes 10 mrad,
            // 0.01 °/s/g; accelerometers 50 mg, 3 %.
            Some(Grade::Industrial) => Tolerances {
                gyro_bias_rad_s: 0.5 * RAD_PER_DEG,
                gyro_scale: 0.03,
                gyro_cross_rad: 0.01,
                gyro_g_sensitivity_rad_s_per_m_s2: 0.01 * RAD_PER_DEG * PER_G,
                accel_bias_m_s2: 50.0 * MG,
                accel_scale: 0.03,
                accel_cross_rad: 0.01,
            },
            // MPU-6050/BMI160 class: zero-rate output ±20–25 °/s, scale
            // ±3 %, cross-axis ±2 %, 0.1 °/s/g; zero-g ±80–150 mg, ±3 %.
            Some(Grade::Consumer) | None => Tolerances {
                gyro_bias_rad_s: 25.0 * RAD_PER_DEG,
                gyro_scale: 0.03,
                gyro_cross_rad: 0.03,
                gyro_g_sensitivity_rad_s_per_m_s2: 0.1 * RAD_PER_DEG * PER_G,
                accel_bias_m_s2: 150.0 * MG,
                accel_scale: 0.03,
                accel_cross_rad: 0.03,
            },
        }
    }

    /// The grade's table with a manifest's `[tolerances]` (datasheet values,
    /// display units) in place of the grade's where declared.
    pub fn with_spec(
        grade: Option<Grade>,
        spec: Option<&crate::dataset::manifest::TolerancesSpec>,
    ) -> Self {
        let mut t = Tolerances::for_grade(grade);
        let Some(s) = spec else {
            return t;
        };
        let set = |v: &mut f64, x: Option<f64>, k: f64| {
            if let Some(x) = x {
                *v = x * k;
            }
        };
        set(&mut t.gyro_bias_rad_s, s.gyro_bias_deg_s, RAD_PER_DEG);
        set(&mut t.gyro_scale, s.gyro_scale_percent, 1e-2);
        set(&mut t.gyro_cross_rad, s.gyro_cross_axis_percent, 1e-2);
        set(
            &mut t.gyro_g_sensitivity_rad_s_per_m_s2,
            s.gyro_g_sensitivity_deg_s_per_g,
            RAD_PER_DEG * PER_G,
        );
        set(&mut t.accel_bias_m_s2, s.accel_bias_mg, MG);
        set(&mut t.accel_scale, s.accel_scale_percent, 1e-2);
        set(&mut t.accel_cross_rad, s.accel_cross_axis_percent, 1e-2);
        t
    }

    /// The plausible range of a sensor parameter, SI; `None` for the
    /// table's nuisance angles and the latitude (held by
    /// [`super::PRACTICAL_ANGLE_SIGMA_RAD`] instead).
    pub fn range(&self, kind: ParamKind) -> Option<f64> {
        Some(match kind {
            ParamKind::GyroBias(_) => self.gyro_bias_rad_s,
            ParamKind::GyroScale(_) => self.gyro_scale,
            ParamKind::GyroCross(..) => self.gyro_cross_rad,
            ParamKind::GyroGSens(..) => self.gyro_g_sensitivity_rad_s_per_m_s2,
            ParamKind::AccelBias(_) => self.accel_bias_m_s2,
            ParamKind::AccelScale(_) => self.accel_scale,
            ParamKind::AccelCross(..) => self.accel_cross_rad,
            _ => return None,
        })
    }

    /// Largest σ, SI, at which a parameter of `kind` is determined.
    pub fn sigma_limit(&self, kind: ParamKind) -> Option<f64> {
        self.range(kind).map(|r| r * DETERMINED_FRACTION)
    }

    /// The verdict on a fitted parameter of `kind` whose σ is `sigma`
    /// (SI): `None` when determined, else why not.
    pub fn judge(&self, kind: ParamKind, sigma: f64) -> Option<Undetermined> {
        let limit = self.sigma_limit(kind)?;
        if sigma.is_finite() && sigma <= limit {
            return None;
        }
        let (unit, k) = kind.display();
        let shown = |v: f64| {
            if v.is_finite() {
                format!("{} {unit}", exponent(v * k, 3))
            } else {
                "unbounded".to_string()
            }
        };
        Some(Undetermined {
            sigma_if_fitted: sigma.is_finite().then_some(sigma),
            sigma_limit: limit,
            reason: format!(
                "σ would be {}, above {} (1/3 of the plausible range {} of this kind of term): \
                 held at 0 and not applied; {}",
                shown(sigma),
                shown(limit),
                shown(limit / DETERMINED_FRACTION),
                needs(kind)
            ),
        })
    }
}

impl Default for Tolerances {
    /// [`Tolerances::for_grade`]`(None)`.
    fn default() -> Self {
        Tolerances::for_grade(None)
    }
}

/// Why a parameter was not determined.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Undetermined {
    /// The σ it would have had if fitted, SI (`None`: unbounded).
    pub sigma_if_fitted: Option<f64>,
    /// The largest σ at which it would have counted as determined, SI.
    pub sigma_limit: f64,
    /// In words, with what the procedure would need.
    pub reason: String,
}

/// What a procedure needs to determine a parameter of `kind`.
pub fn needs(kind: ParamKind) -> &'static str {
    match kind {
        ParamKind::GyroScale(_) => {
            "gyro scale needs rotations of known rate or angle: a turn on the table or a rate table \
             (or, on the free fixture, motions between the holds)"
        }
        ParamKind::GyroCross(..) => {
            "gyro misalignment needs rotations about each of the three axes: turns or rates about \
             every axis"
        }
        ParamKind::GyroBias(_) => {
            "the gyro bias needs longer or more static holds (its σ falls as 1/√T) or a quieter gyro"
        }
        ParamKind::GyroGSens(..) => {
            "g-sensitivity needs static holds with gravity along each axis, both ways"
        }
        ParamKind::AccelScale(_) => {
            "accelerometer scale needs holds with gravity along that axis, up and down"
        }
        ParamKind::AccelCross(..) => {
            "accelerometer misalignment needs holds with gravity between the axes (tilted faces \
             or attitudes spread over the sphere)"
        }
        ParamKind::AccelBias(_) => {
            "accelerometer bias needs holds with that axis up and down (or longer holds)"
        }
        _ => "a procedure that excites it",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mems_gyro_scale_limit_is_one_percent() {
        // The example: a gyro scale with σ above 1 % of unity is not
        // determined at MEMS grade (3 % range, consumer datasheets).
        let t = Tolerances::for_grade(Some(Grade::Consumer));
        let lim = t.sigma_limit(ParamKind::GyroScale(0)).unwrap();
        assert!((lim - 0.01).abs() < 1e-15);
        assert!(t.judge(ParamKind::GyroScale(0), 0.009).is_none());
        let u = t.judge(ParamKind::GyroScale(0), 24.1456).unwrap();
        assert!(u.reason.contains("needs rotations"), "{}", u.reason);
        assert!(t.judge(ParamKind::GyroScale(0), f64::INFINITY).is_some());
        assert!(t.judge(ParamKind::HeadingOffset, 1.0).is_none());
    }

    #[test]
    fn ranges_widen_with_grade() {
        let kinds = [
            ParamKind::GyroBias(0),
            ParamKind::GyroScale(0),
            ParamKind::GyroCross(0, 1),
            ParamKind::GyroGSens(0, 1),
            ParamKind::AccelBias(0),
            ParamKind::AccelScale(0),
            ParamKind::AccelCross(0, 1),
        ];
        let grades = [
            Grade::Navigation,
            Grade::Tactical,
            Grade::Industrial,
            Grade::Consumer,
        ];
        for k in kinds {
            for w in grades.windows(2) {
                let a = Tolerances::for_grade(Some(w[0])).range(k).unwrap();
                let b = Tolerances::for_grade(Some(w[1])).range(k).unwrap();
                assert!(a <= b, "{k:?}: {a} > {b}");
            }
        }
    }
}
