//! The sweep's latitude-error curve and its first harmonic against the
//! method (`docs/method.md`) ("Latitude error per position and over a sweep").

use crate::calibrate_support::*;
use strapcal::calibrate::sweep::{sweep as run_sweep, After, AfterKind};
use strapcal::geo::units::RAD_S_PER_DEG_H;
use strapcal::latitude::estimate::Estimator;

fn noiseless() -> Sems {
    Sems {
        gyro: 1e-12,
        accel: 1e-9,
        angle: 1e-9,
    }
}

#[test]
fn amplitude_is_horizontal_accel_bias_over_gravity() {
    // Method notes: b_a = (−0.0437, 0.02, 0.001) m/s² (+z up: x, y
    // horizontal) gives a ±16.8′ sinusoid; the mean is tan φ · b_aU/γ.
    let p = procedure("sweep", sweep("+z"));
    let mut truth = mems_truth(false);
    truth.errors = strapcal::sensor::errors::SensorErrors::zero();
    truth.errors.accel.bias = nalgebra::Vector3::new(-0.0437, 0.02, 0.001);
    truth.tilt_rad = [0.0; 2];
    truth.mount_rad = [0.0; 2];
    truth.heading_offset_rad = 0.0;
    let site = kyiv();
    let avgs = synth(&p, site, &truth, noiseless(), 1);
    let r = run_sweep(&p, &site, &avgs, Estimator::Nominal, After::None).unwrap();
    let h = r.harmonic_before.unwrap();
    assert!(
        (h.amplitude_arcmin - 16.8).abs() < 0.1,
        "{}",
        h.amplitude_arcmin
    );
    let mean = (0.001 / site.gravity_m_s2 * site.latitude_rad.tan()).to_degrees() * 60.0;
    // First-order formula; the second-order term (b_h/γ)² tan φ / 2 is
    // ≈ 0.05′ here, hence the tolerance.
    assert!(
        (h.mean_arcmin - mean).abs() < 0.05,
        "{} vs {mean}",
        h.mean_arcmin
    );
    // Implied horizontal bias |(−0.0437, 0.02)| = 0.04806 m/s² = 4.90 mg.
    assert!((h.implied.horizontal_accel_bias_mg - 0.048059 / 9.80665e-3).abs() < 0.05);
}

#[test]
fn mean_follows_the_vertical_gyro_and_scale_terms() {
    // δφ̄ = [b_gU/Ω + sin φ (b_aU/γ + s_gU + s_aU)]/cos φ (method (`docs/method.md`)).
    let p = procedure("sweep", sweep("+y"));
    let mut truth = mems_truth(false);
    truth.errors = strapcal::sensor::errors::SensorErrors::zero();
    truth.errors.gyro.bias[1] = 0.01 * RAD_S_PER_DEG_H;
    truth.errors.gyro.m[(1, 1)] = 2e-5;
    truth.errors.accel.m[(1, 1)] = 5e-5;
    truth.errors.accel.bias[1] = 2e-4;
    truth.tilt_rad = [0.0; 2];
    truth.mount_rad = [0.0; 2];
    let site = kyiv();
    let avgs = synth(&p, site, &truth, noiseless(), 1);
    let r = run_sweep(&p, &site, &avgs, Estimator::Nominal, After::None).unwrap();
    let phi = site.latitude_rad;
    let om = strapcal::geo::earth::EARTH_RATE_RAD_S;
    let expect = (0.01 * RAD_S_PER_DEG_H / om
        + phi.sin() * (2e-4 / site.gravity_m_s2 + 2e-5 + 5e-5))
        / phi.cos();
    let expect_arcmin = expect.to_degrees() * 60.0;
    let h = r.harmonic_before.unwrap();
    assert!(
        (h.mean_arcmin - expect_arcmin).abs() < 0.01 * expect_arcmin.abs(),
        "{} vs {expect_arcmin}",
        h.mean_arcmin
    );
    assert!(h.amplitude_arcmin < 0.01);
}

#[test]
fn correcting_with_the_true_errors_removes_the_error() {
    let p = procedure("sweep", sweep("+y"));
    let truth = mems_truth(true);
    let site = kyiv();
    let avgs = synth(&p, site, &truth, noiseless(), 1);
    let r = run_sweep(
        &p,
        &site,
        &avgs,
        Estimator::Nominal,
        After::Errors(&truth.errors, None, AfterKind::InSample),
    )
    .unwrap();
    assert!(r.rms_before_arcmin > 5.0, "{}", r.rms_before_arcmin);
    assert!(
        r.rms_after_arcmin.unwrap() < 1e-3,
        "{:?}",
        r.rms_after_arcmin
    );
    assert_eq!(r.positions.len(), 12);
    assert_eq!(r.after, AfterKind::InSample);
}
