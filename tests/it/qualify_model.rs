//! The qualification model against the method (`docs/method.md`)' closed forms
//! ("Noise limits" in `docs/method.md`).

use std::path::Path;
use strapcal::dataset::procedure::resolve;
use strapcal::geo::earth::{normal_gravity_m_s2, EARTH_RATE_RAD_S};
use strapcal::latitude::estimate::Estimator;
use strapcal::qualify::{latitude_sigma, positions, qualify};
use strapcal::sensor::imu::{NoiseModel, TriadNoise};

fn triad(white: f64, bi: f64) -> TriadNoise {
    TriadNoise {
        white,
        bias_instability: bi,
        random_walk: 0.0,
        quantization: 0.0,
    }
}

fn white_only(n_gyro: f64, n_accel: f64) -> NoiseModel {
    NoiseModel {
        gyro: triad(n_gyro, 0.0),
        accel: triad(n_accel, 0.0),
        bias_instability_tau_s: vec![100.0],
    }
}

#[test]
fn single_position_white_noise_matches_the_closed_forms() {
    // Method notes: N/(Ω cos φ √T) for the vertical-gyro (nominal) form and
    // N/(Ω √T) for the direction (normalized) form. The accelerometer
    // analogue follows from eq. (4.3) the same way: VRW/(g cos φ √T) and
    // VRW/(g √T).
    let sweep = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let pos = positions(&sweep, false);
    let lat = 45f64.to_radians();
    let t = 300.0;
    let n = 0.002f64.to_radians() / 60.0; // 0.002 °/√h in rad/√s
    let (_, single) =
        latitude_sigma(&white_only(n, 0.0), &pos, lat, Estimator::Nominal, t, 30.0).unwrap();
    let expected = n / (EARTH_RATE_RAD_S * lat.cos() * t.sqrt());
    assert!(
        (single.total_rad / expected - 1.0).abs() < 1e-3,
        "{} vs {expected}",
        single.total_rad
    );
    let (_, single) = latitude_sigma(
        &white_only(n, 0.0),
        &pos,
        lat,
        Estimator::Normalized,
        t,
        30.0,
    )
    .unwrap();
    let expected = n / (EARTH_RATE_RAD_S * t.sqrt());
    assert!((single.total_rad / expected - 1.0).abs() < 1e-3);
    let vrw = 0.01 / 60.0; // 0.01 m/s/√h
    let g = normal_gravity_m_s2(lat, 0.0);
    let (_, single) = latitude_sigma(
        &white_only(0.0, vrw),
        &pos,
        lat,
        Estimator::Nominal,
        t,
        30.0,
    )
    .unwrap();
    assert!((single.total_rad / (vrw / (g * lat.cos() * t.sqrt())) - 1.0).abs() < 1e-3);
    let (_, single) = latitude_sigma(
        &white_only(0.0, vrw),
        &pos,
        lat,
        Estimator::Normalized,
        t,
        30.0,
    )
    .unwrap();
    assert!((single.total_rad / (vrw / (g * t.sqrt())) - 1.0).abs() < 1e-3);
}

#[test]
fn white_noise_averages_over_the_sweep() {
    // Independent positions: σ of the mean of K positions = σ/√K (nominal
    // form: the vertical gyro is the same axis at every heading).
    let sweep = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let pos = positions(&sweep, false);
    let n = 1e-5;
    let (mean, single) = latitude_sigma(
        &white_only(n, 0.0),
        &pos,
        0.8,
        Estimator::Nominal,
        100.0,
        0.0,
    )
    .unwrap();
    assert!((mean.total_rad * (pos.len() as f64).sqrt() / single.total_rad - 1.0).abs() < 1e-9);
}

#[test]
fn flipping_cancels_a_constant_vertical_bias() {
    // A bias process far slower than the session acts as a constant: on a
    // one-face sweep it does not average down; with the axis turned over
    // it cancels (method (`docs/method.md`): "unless the vertical axis is flipped").
    let sweep = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let slow = NoiseModel {
        gyro: triad(0.0, 1e-6),
        accel: triad(0.0, 0.0),
        bias_instability_tau_s: vec![1e12],
    };
    let lat = 50f64.to_radians();
    let (one_face, single) = latitude_sigma(
        &slow,
        &positions(&sweep, false),
        lat,
        Estimator::Nominal,
        300.0,
        30.0,
    )
    .unwrap();
    assert!((one_face.total_rad / single.total_rad - 1.0).abs() < 1e-6);
    let (flipped, _) = latitude_sigma(
        &slow,
        &positions(&sweep, true),
        lat,
        Estimator::Nominal,
        300.0,
        30.0,
    )
    .unwrap();
    assert!(
        flipped.total_rad < 1e-4 * one_face.total_rad,
        "{} vs {}",
        flipped.total_rad,
        one_face.total_rad
    );
}

#[test]
fn verdicts() {
    // nav-rlg: 1′ at 45° is reachable (method (`docs/method.md`): ~0.5′ in 1 h);
    // industrial MEMS: 1′ is not, whatever the dwell (floors of degrees).
    let sweep = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let nav = strapcal::sensor::imu::ImuPreset::builtin("nav-rlg")
        .unwrap()
        .noise();
    let q = qualify(
        &nav,
        &sweep,
        45f64.to_radians(),
        1f64.to_radians() / 60.0,
        300.0,
        30.0,
    )
    .unwrap();
    assert!(q.variants.iter().any(|v| v.verdict == "meets"));
    let mems = strapcal::sensor::imu::ImuPreset::builtin("industrial-mems")
        .unwrap()
        .noise();
    let q = qualify(
        &mems,
        &sweep,
        45f64.to_radians(),
        1f64.to_radians() / 60.0,
        300.0,
        30.0,
    )
    .unwrap();
    assert!(
        q.variants.iter().all(|v| v.verdict == "cannot-meet"),
        "{:?}",
        q.variants.iter().map(|v| &v.reason).collect::<Vec<_>>()
    );
    assert!(q.variants[0].reason.contains("no dwell"));
}
