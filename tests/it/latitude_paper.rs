//! The source paper's experiments (§3) and §2 invariance, with expected
//! values from the paper and `docs/method.md` (computed
//! there independently of this code).

use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;
use strapcal::dataset::averages_csv::read_averages_path;
use strapcal::geo::earth::EARTH_RATE_RAD_S;
use strapcal::geo::frames::paper_c;
use strapcal::geo::units::RAD_S_PER_DEG_H;
use strapcal::latitude::estimate::{
    estimate, published_warnings, sensitivity, Estimator, Gravity, LatitudeOptions,
};

/// One arc-second in degrees: the tolerance the issue states.
const ARCSEC_DEG: f64 = 1.0 / 3600.0;

fn kyiv() -> (Vector3<f64>, Vector3<f64>) {
    // Paper §3, Kyiv row (deg/h, m/s²).
    (
        Vector3::new(9.426, 11.663, -1.055) * RAD_S_PER_DEG_H,
        Vector3::new(-0.0437, 9.8117, -0.0070),
    )
}

fn kharkiv() -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(9.556, 11.460, 0.057) * RAD_S_PER_DEG_H,
        Vector3::new(0.0236, 9.8092, 0.0626),
    )
}

fn normalized() -> LatitudeOptions {
    LatitudeOptions {
        estimator: Estimator::Normalized,
        ..LatitudeOptions::paper()
    }
}

#[test]
fn kyiv_nominal_g981() {
    // Method document: Ω = 15.041067 deg/h, g = 9.81 → 50°36'22.6" = 50.606285°.
    let (w, f) = kyiv();
    let e = estimate(&w, &f, &LatitudeOptions::paper()).unwrap();
    assert!((e.latitude_rad.to_degrees() - 50.606285).abs() < ARCSEC_DEG);
    assert!(!e.clamped);
}

#[test]
fn kyiv_normalized() {
    // Method document: measured magnitudes |ω||f| → 50°37'53" = 50.631391°.
    let (w, f) = kyiv();
    let e = estimate(&w, &f, &normalized()).unwrap();
    assert!((e.latitude_rad.to_degrees() - 50.631391).abs() < ARCSEC_DEG);
}

#[test]
fn kyiv_with_paper_rounded_constants() {
    // Method document: Ω = 15.04 deg/h, g = 9.81 → 50°36'40".
    let (w, f) = kyiv();
    let opts = LatitudeOptions {
        earth_rate_rad_s: 15.04 * RAD_S_PER_DEG_H,
        ..LatitudeOptions::paper()
    };
    let e = estimate(&w, &f, &opts).unwrap();
    let expected = 50.0 + 36.0 / 60.0 + 40.0 / 3600.0;
    assert!((e.latitude_rad.to_degrees() - expected).abs() < 1.0 * ARCSEC_DEG);
}

#[test]
fn kharkiv_nominal_and_inconsistency() {
    // Method document: nominal magnitudes give 49°45'55" = 49.765257°.
    let (w, f) = kharkiv();
    let e = estimate(&w, &f, &LatitudeOptions::paper()).unwrap();
    assert!((e.latitude_rad.to_degrees() - 49.765257).abs() < ARCSEC_DEG);
    // Measured magnitudes: 50°18'53" (method (`docs/method.md`)).
    let n = estimate(&w, &f, &normalized()).unwrap();
    let expected = 50.0 + 18.0 / 60.0 + 53.0 / 3600.0;
    assert!((n.latitude_rad.to_degrees() - expected).abs() < 1.0 * ARCSEC_DEG);
    // |ω| of the printed components is 14.9215 deg/h (method (`docs/method.md`)).
    assert!((w.norm() / RAD_S_PER_DEG_H - 14.9215).abs() < 5e-5);
}

#[test]
fn shipped_experiments_file_flags_kharkiv_only() {
    let rows = read_averages_path(Path::new("data/paper/experiments.csv"), None, None).unwrap();
    assert_eq!(rows.len(), 2);
    let kyiv = &rows[0];
    assert_eq!(kyiv.step.label, "Kyiv");
    assert!((kyiv.reference_latitude_rad.unwrap().to_degrees() - 50.45).abs() < 1e-12);
    // Kyiv's printed values follow from its printed inputs within rounding.
    assert!(
        published_warnings(kyiv).is_empty(),
        "{:?}",
        published_warnings(kyiv)
    );
    let w = published_warnings(&rows[1]);
    assert!(
        w.iter()
            .any(|m| m.contains("14.9420") && m.contains("14.9215")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|m| m.contains("inconsistent with the published result")),
        "{w:?}"
    );
}

#[test]
fn normal_gravity_iteration_converges() {
    // Somigliana at 50.6°: about 9.8112 m/s²; the nominal latitude moves by
    // tan φ · Δg/g ≈ 1.22 · 1.2e-4 rad ≈ 30" from the g = 9.81 value.
    let (w, f) = kyiv();
    let e = estimate(&w, &f, &LatitudeOptions::default()).unwrap();
    let g = strapcal::geo::earth::normal_gravity_m_s2(e.latitude_rad, 0.0);
    assert!((e.gravity_m_s2 - g).abs() < 1e-12);
    assert!(e.gravity_iterations < 10);
    let direct = (w.dot(&f) / (EARTH_RATE_RAD_S * g)).asin();
    assert!((direct - e.latitude_rad).abs() < 1e-13);
}

#[test]
fn clamped_argument_is_not_nan() {
    // |ω| 57× too large (deg/s declared as deg/h): argument > 1, clamped.
    let (w, f) = kyiv();
    let e = estimate(&(w * 57.3), &f, &LatitudeOptions::paper()).unwrap();
    assert!(e.clamped);
    assert!(e.latitude_rad.is_finite());
    assert!((e.latitude_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let warn = strapcal::latitude::estimate::magnitude_warnings(
        &(w * 57.29577951308232),
        &f,
        9.81,
        strapcal::latitude::estimate::Grade::Tactical,
    );
    assert!(warn.iter().any(|m| m.contains("57.3")), "{warn:?}");
}

#[test]
fn first_order_model_matches_exact_estimator() {
    // Errors 100× below the signal: relative agreement better than 1 %.
    let (w, f) = kyiv();
    for opts in [
        LatitudeOptions::paper(),
        normalized(),
        LatitudeOptions::default(),
    ] {
        let s = sensitivity(&w, &f, &opts).unwrap();
        let base = estimate(&w, &f, &opts).unwrap().latitude_rad;
        let cases = [
            (
                Vector3::new(0.0, 0.0, 1.0) * 0.15 * RAD_S_PER_DEG_H,
                Vector3::zeros(),
            ),
            (
                Vector3::new(0.0, 1.0, 0.0) * 0.15 * RAD_S_PER_DEG_H,
                Vector3::zeros(),
            ),
            (Vector3::zeros(), Vector3::new(0.098, 0.0, 0.0)),
            (Vector3::zeros(), Vector3::new(0.0, 0.0, 0.098)),
            // All errors together, 200× below the signal, signs chosen so the
            // terms add (with cancelling terms a relative test is meaningless).
            (
                Vector3::new(0.025, 0.05, -0.035) * RAD_S_PER_DEG_H,
                Vector3::new(0.015, 0.025, -0.03),
            ),
        ];
        for (dw, df) in cases {
            let exact = estimate(&(w + dw), &(f + df), &opts).unwrap().latitude_rad - base;
            let lin = s.error_rad(&dw, &df);
            // The largest effect an error of this size can have (along the
            // most sensitive direction). Where the perturbation is nearly
            // perpendicular to that direction the first-order term is
            // suppressed and the second-order term (relative size ~1e-2 of the
            // full effect) dominates, so the test is relative to the full
            // effect there, and relative to the value elsewhere.
            let scale = s.d_lat_d_omega.norm() * dw.norm() + s.d_lat_d_f.norm() * df.norm();
            if lin.abs() > 0.2 * scale {
                assert!(
                    ((lin - exact) / exact).abs() < 0.01,
                    "{:?}: first order {lin:e} vs exact {exact:e}",
                    opts.estimator
                );
            } else {
                assert!(
                    (lin - exact).abs() < 0.01 * scale,
                    "{:?}: first order {lin:e} vs exact {exact:e} (scale {scale:e})",
                    opts.estimator
                );
            }
        }
    }
}

#[test]
fn paper_eq_4_4_on_geographic_axes() {
    // Eq. (4.4): IMU on the geographic axes, only the north and up
    // accelerometers and the vertical gyro matter, with
    // Δφ = (Ω cos φ Δf_y + Ω sin φ Δf_z + g ΔΩz)/(Ω g cos φ) for measured f.
    let phi = 60f64.to_radians();
    let (om, g) = (EARTH_RATE_RAD_S, 9.81);
    let w = Vector3::new(0.0, om * phi.cos(), om * phi.sin());
    let f = Vector3::new(0.0, 0.0, g);
    let s = sensitivity(&w, &f, &LatitudeOptions::paper()).unwrap();
    let den = om * g * phi.cos();
    assert!(s.d_lat_d_omega[0].abs() < 1e-15 && s.d_lat_d_omega[1].abs() < 1e-15);
    assert!((s.d_lat_d_omega[2] - g / den).abs() < 1e-9 * g / den);
    assert!(s.d_lat_d_f[0].abs() < 1e-15);
    assert!((s.d_lat_d_f[1] - om * phi.cos() / den).abs() < 1e-12);
    assert!((s.d_lat_d_f[2] - om * phi.sin() / den).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// Paper §2: for error-free sensors the latitude does not depend on the
    /// base's yaw, pitch and roll (a dot product is rotation invariant).
    #[test]
    fn tilt_and_heading_invariance(
        psi in -PI..PI,
        theta in (-FRAC_PI_2 + 1e-4)..(FRAC_PI_2 - 1e-4),
        gamma in -PI..PI,
        lat_deg in -89.0f64..89.0,
    ) {
        let lat = lat_deg.to_radians();
        let c = paper_c(psi, theta, gamma);
        let g = 9.81;
        // Eqs. (2.2)-(2.5) with f = −g: f_b = C (0,0,g), Ω_b = C (0, Ω cos φ, Ω sin φ).
        let f = c * Vector3::new(0.0, 0.0, g);
        let w = c * Vector3::new(0.0, EARTH_RATE_RAD_S * lat.cos(), EARTH_RATE_RAD_S * lat.sin());
        for opts in [
            LatitudeOptions { gravity: Gravity::Fixed(g), ..LatitudeOptions::paper() },
            LatitudeOptions { estimator: Estimator::Normalized, ..LatitudeOptions::paper() },
        ] {
            let e = estimate(&w, &f, &opts).unwrap();
            prop_assert!((e.latitude_rad - lat).abs() < 1e-9, "{:?}: {} vs {}", opts.estimator, e.latitude_rad, lat);
        }
        // Normal gravity: build f with γ(φ) and the estimator must recover φ too.
        let gn = strapcal::geo::earth::normal_gravity_m_s2(lat, 0.0);
        let fn_ = c * Vector3::new(0.0, 0.0, gn);
        let e = estimate(&w, &fn_, &LatitudeOptions::default()).unwrap();
        prop_assert!((e.latitude_rad - lat).abs() < 1e-9);
    }

    /// Rotation matrices of eq. (2.1) are orthonormal and round-trip.
    #[test]
    fn paper_c_orthonormal_and_invertible(
        psi in -PI..PI, theta in -1.55f64..1.55, gamma in -PI..PI,
    ) {
        let c = paper_c(psi, theta, gamma);
        prop_assert!((c * c.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
        prop_assert!((c.determinant() - 1.0).abs() < 1e-12);
        let ((p, t, g), lock) = strapcal::geo::frames::paper_angles(&c);
        prop_assert!(!lock);
        prop_assert!((strapcal::geo::frames::paper_c(p, t, g) - c).norm() < 1e-9);
    }
}
