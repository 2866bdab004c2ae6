//! The paper's requirements table (§4), expected values from the paper's
//! printed table (`data/paper/requirements-table.csv`) and the method
//! document's derivation of the rounding.

use strapcal::geo::units::RAD_S_PER_DEG_H;
use strapcal::latitude::budget::{
    allowed_accel_error_g, allowed_vertical_gyro_drift_rad_s, paper_table, requirements,
};

#[test]
fn exact_values_differ_from_paper_by_the_rounding() {
    // Method document: exact constants give ΔΩz 0.32 % and Δg 0.051 % larger
    // than printed. The ratio is (15.041067/15)·(π/3.14) = 1.003246 for the
    // drift and π/3.14 = 1.000507 for the accelerometer; the printed table
    // has 6 significant digits, so allow 2e-5 around those ratios.
    let rows = requirements(60f64.to_radians(), &[]).unwrap();
    assert_eq!(rows.len(), 7);
    for r in rows {
        let d = r.drift_relative_difference.unwrap();
        let a = r.accel_relative_difference.unwrap();
        assert!((d - 0.003246).abs() < 2e-5, "drift {d}");
        assert!((a - 0.000507).abs() < 2e-5, "accel {a}");
        // Rounded to the method (`docs/method.md`)'s stated figures.
        assert_eq!(format!("{:.2}", 100.0 * d), "0.32");
        assert_eq!(format!("{:.3}", 100.0 * a), "0.051");
    }
}

#[test]
fn paper_constants_reproduce_the_table() {
    // With Ω = 15 deg/h and π = 3.14 (method (`docs/method.md`)) eqs. (4.5) and (4.8)
    // reproduce the printed values to 1e-5 relative.
    for (dphi_deg, drift_deg_h, acc_g) in paper_table().unwrap() {
        // The paper's rounded π (deliberately not the constant).
        #[allow(clippy::approx_constant)]
        let paper_pi = 3.14;
        let dphi = dphi_deg * paper_pi / 180.0;
        let lat = 60f64.to_radians(); // cos 60° = 0.5 exactly
        let drift =
            allowed_vertical_gyro_drift_rad_s(dphi, lat, 15.0 * RAD_S_PER_DEG_H) / RAD_S_PER_DEG_H;
        let acc = allowed_accel_error_g(dphi, lat);
        assert!(
            (drift / drift_deg_h - 1.0).abs() < 1e-5,
            "{drift} vs {drift_deg_h}"
        );
        assert!((acc / acc_g - 1.0).abs() < 1e-5, "{acc} vs {acc_g}");
    }
}

#[test]
fn paper_worked_examples() {
    // Paper §4: Δφ = 1°, φ = 60°, Ω = 15.04 deg/h → ΔΩz = 0.13 deg/h;
    // Δφ = 0.1°, g = 9.81 → Δg = 0.0086 m/s².
    let lat = 60f64.to_radians();
    let drift = allowed_vertical_gyro_drift_rad_s(1f64.to_radians(), lat, 15.04 * RAD_S_PER_DEG_H)
        / RAD_S_PER_DEG_H;
    assert!((drift - 0.13).abs() < 0.005);
    let acc = allowed_accel_error_g(0.1f64.to_radians(), lat) * 9.81;
    assert!((acc - 0.0086).abs() < 0.00005);
}
