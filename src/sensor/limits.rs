//! Physical bounds on what an IMU can output, checked once where samples
//! enter the program (sample logs, averages files, Allan logs).
//!
//! SI: rad/s for angular rate, m/s² for specific force. The bounds are far
//! beyond any inertial sensor — the fastest MEMS gyros saturate near
//! 4000 °/s ≈ 70 rad/s and shock-rated accelerometers near 10⁵ m/s² — so a
//! value past them is not a measurement but a corrupt cell, a unit far off
//! or raw counts without their scale. Rejecting it at the edge keeps every
//! sum, square and norm downstream finite: an accepted 1.8·10³⁰⁸ made the
//! calibration's SVD spin forever (the reliability issue's R0) and the
//! Allan deviation infinite (R13).
//!
//! Sample values that pass still meet the magnitude checks of
//! [`crate::latitude::estimate`] and of the dataset (Earth rate and gravity
//! within the declared grade), which name the probable unit slip.

/// Largest angular rate accepted, rad/s (≈ 5.7·10⁵ °/s).
pub const MAX_ANGULAR_RATE_RAD_S: f64 = 1.0e4;

/// Largest specific force accepted, m/s² (≈ 10⁵ g).
pub const MAX_SPECIFIC_FORCE_M_S2: f64 = 1.0e6;

/// The bound of one triad: gyro (`true`) or accelerometer, in SI rate units.
pub fn bound(gyro: bool) -> f64 {
    if gyro {
        MAX_ANGULAR_RATE_RAD_S
    } else {
        MAX_SPECIFIC_FORCE_M_S2
    }
}

/// `Ok` when `value_si` (rad/s or m/s²) is within the triad's bound, else
/// the message of the error: the value, the bound and the likely causes.
pub fn check(gyro: bool, value_si: f64) -> Result<(), String> {
    let b = bound(gyro);
    if value_si.abs() <= b {
        return Ok(());
    }
    let (what, unit) = if gyro {
        ("angular rate", "rad/s")
    } else {
        ("specific force", "m/s²")
    };
    Err(format!(
        "{} {unit} is not a physical {what} (bound ±{b:e} {unit}): a corrupt value, a wrong unit, or raw counts without their scale",
        if value_si.is_finite() {
            crate::io::number_format::exponent(value_si, 4)
        } else {
            "a non-finite value".to_string()
        }
    ))
}

/// The bound of one sample in SI per sample: the rate bound, or for an
/// increment spanning at most `increment_interval_s` the rate bound times
/// that interval.
pub fn sample_bound(gyro: bool, increment_interval_s: Option<f64>) -> f64 {
    bound(gyro) * increment_interval_s.unwrap_or(1.0)
}

/// The message for a sample past [`sample_bound`]: `value_si` is the
/// sample in SI (rad/s or m/s², or rad and m/s for an increment).
pub fn sample_error(gyro: bool, value_si: f64, increment_interval_s: Option<f64>) -> String {
    let rate = value_si / increment_interval_s.unwrap_or(1.0);
    let m = check(gyro, rate)
        .err()
        .unwrap_or_else(|| "value past its physical bound".to_string());
    match increment_interval_s {
        Some(t) => format!("increment over ≤ {t} s: {m}"),
        None => m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_hold_and_name_the_quantity() {
        assert!(check(true, 70.0).is_ok());
        assert!(check(false, -9.81e4).is_ok());
        let e = check(false, 1.797e308).unwrap_err();
        assert!(e.contains("specific force") && e.contains("1e6"), "{e}");
        assert!(check(true, f64::NAN).is_err());
    }
}
