//! Kalibr's `imu.yaml` from an Allan analysis.
//!
//! # Conversion (Kalibr wiki, "IMU Noise Model"; method (`docs/method.md`), "Allan deviation")
//! Kalibr's continuous-time noise densities are the Allan coefficients in
//! SI units:
//!
//! | key | value | unit |
//! |---|---|---|
//! | `gyroscope_noise_density` | ARW N (σ of the −½ line at τ = 1 s) | rad/s/√Hz |
//! | `gyroscope_random_walk` | RRW K (σ of the +½ line at τ = 3 s) | rad/s²/√Hz |
//! | `accelerometer_noise_density` | VRW N | m/s²/√Hz |
//! | `accelerometer_random_walk` | acceleration RW K | m/s³/√Hz |
//! | `update_rate` | 1/τ₀ | Hz |
//!
//! Kalibr takes one value per triad: the largest over the triad's analysed
//! axes (the conservative choice). Where no axis of a triad shows a term,
//! its value is the upper bound [`super::identify::upper_bound`] (the
//! term's line cannot lie above the curve's upper confidence limit at any
//! τ), written with a comment saying so — never a fitted value the curve
//! does not support. Kalibr's documentation advises inflating these
//! numbers for real-world use; that is left to the user.

use super::analysis::Analysis;
use super::identify::{upper_bound, TermKind};
use super::Sensor;
use crate::error::{Error, Location, Result};
use crate::io::number_format::exponent;

/// One Kalibr value: the number and how it was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct KalibrValue {
    /// SI value.
    pub value: f64,
    /// `identified on gx, gy` or `upper bound: not identified on any axis`.
    pub provenance: String,
}

/// The Kalibr value of `kind` for `sensor`'s triad.
pub fn triad_value(a: &Analysis, sensor: Sensor, kind: TermKind) -> Option<KalibrValue> {
    let axes: Vec<_> = a
        .axes
        .iter()
        .filter(|x| x.sensor == sensor && !x.constant && !x.curve.points.is_empty())
        .collect();
    if axes.is_empty() {
        return None;
    }
    let ident: Vec<(&str, f64)> = axes
        .iter()
        .filter_map(|x| {
            x.terms
                .get(kind)
                .identified()
                .map(|i| (x.axis.as_str(), i.value))
        })
        .collect();
    if let Some(max) = ident.iter().map(|x| x.1).max_by(f64::total_cmp) {
        let names: Vec<&str> = ident.iter().map(|x| x.0).collect();
        let missing: Vec<&str> = axes
            .iter()
            .map(|x| x.axis.as_str())
            .filter(|n| !names.contains(n))
            .collect();
        let mut provenance = format!("largest identified value, on {}", names.join(", "));
        if !missing.is_empty() {
            provenance.push_str(&format!(" (not identified on {})", missing.join(", ")));
        }
        return Some(KalibrValue {
            value: max,
            provenance,
        });
    }
    let ub = axes
        .iter()
        .filter_map(|x| upper_bound(kind, &x.curve))
        .max_by(f64::total_cmp)?;
    Some(KalibrValue {
        value: ub,
        provenance: format!(
            "UPPER BOUND: {} not identified on any {} axis",
            kind.name(sensor),
            match sensor {
                Sensor::Gyro => "gyro",
                Sensor::Accel => "accelerometer",
            }
        ),
    })
}

/// The `imu.yaml` text.
///
/// # Errors
/// When the analysis lacks gyro or accelerometer axes (Kalibr needs both).
pub fn imu_yaml(a: &Analysis, rostopic: &str) -> Result<String> {
    let get = |s: Sensor, k: TermKind| {
        triad_value(a, s, k).ok_or_else(|| {
            Error::input(
                Location::argument("kalibr"),
                format!(
                    "Kalibr's imu.yaml needs both triads, but no non-constant {} axis was analysed",
                    match s {
                        Sensor::Gyro => "gyro",
                        Sensor::Accel => "accelerometer",
                    }
                ),
            )
        })
    };
    let gn = get(Sensor::Gyro, TermKind::WhiteNoise)?;
    let gk = get(Sensor::Gyro, TermKind::RandomWalk)?;
    let an = get(Sensor::Accel, TermKind::WhiteNoise)?;
    let ak = get(Sensor::Accel, TermKind::RandomWalk)?;
    let mut s = String::new();
    s.push_str(&format!(
        "# Kalibr IMU noise model, from strapcal allan on {}\n",
        a.path.display()
    ));
    s.push_str(&format!(
        "# {} samples at tau0 = {} s; values are Allan coefficients in SI (see docs/allan.md)\n",
        a.samples, a.tau0_s
    ));
    let line = |key: &str, v: &KalibrValue, unit: &str| {
        format!(
            "{key}: {}  # {unit}; {}\n",
            exponent(v.value, 6),
            v.provenance
        )
    };
    s.push_str(&line("accelerometer_noise_density", &an, "m/s^2/sqrt(Hz)"));
    s.push_str(&line("accelerometer_random_walk", &ak, "m/s^3/sqrt(Hz)"));
    s.push_str(&line("gyroscope_noise_density", &gn, "rad/s/sqrt(Hz)"));
    s.push_str(&line("gyroscope_random_walk", &gk, "rad/s^2/sqrt(Hz)"));
    s.push_str(&format!("rostopic: {rostopic}\n"));
    s.push_str(&format!("update_rate: {}  # Hz\n", 1.0 / a.tau0_s));
    Ok(s)
}
