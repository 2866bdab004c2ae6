//! The sweep's honest after-curve: the calibration's covariance propagated
//! to the corrected latitudes, and the implied errors of the first
//! harmonic from the full first-order model. Expected values come from the
//! simulator's truth (the site latitude and the instance's errors it
//! simulated) or from central differences of the corrected latitude — not
//! from the code under test.

use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use strapcal::calibrate::correct::corrected;
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::model::{ModelKind, ModelOptions};
use strapcal::calibrate::sweep::{
    drift_since_calibration, latitude_options, sweep, sweep_with_drift, After, AfterKind,
    AfterSigma, ImpliedBasis,
};
use strapcal::calibrate::uncertainty::{latitude_jacobian, sensor_kinds, SensorCovariance};
use strapcal::calibrate::{calibrate, CalibrationOptions};
use strapcal::dataset::procedure::resolve;
use strapcal::geo::earth::Site;
use strapcal::latitude::estimate::{estimate, Estimator};
use strapcal::sensor::average::StepAverage;
use strapcal::sensor::errors::SensorErrors;
use strapcal::sensor::imu::{ImuInstance, ImuPreset};
use strapcal::simulate::{simulate_session, SimConfig, TableErrors};

const KYIV_DEG: f64 = 50.45;

fn set(e: &mut SensorErrors, p: strapcal::calibrate::model::ParamKind, v: f64) {
    use strapcal::calibrate::model::ParamKind::*;
    match p {
        GyroBias(i) => e.gyro.bias[i] = v,
        GyroScale(i) => e.gyro.m[(i, i)] = v,
        AccelBias(i) => e.accel.bias[i] = v,
        AccelScale(i) => e.accel.m[(i, i)] = v,
        AccelCross(i, j) => e.accel.m[(i, j)] = v,
        GyroCross(i, j) => e.gyro.m[(i, j)] = v,
        GyroGSens(i, j) => e.gyro_g_sensitivity[(i, j)] = v,
        _ => {}
    }
}

fn get(e: &SensorErrors, p: strapcal::calibrate::model::ParamKind) -> f64 {
    strapcal::calibrate::uncertainty::parameter_values(e, &[p])[0]
}

#[test]
fn latitude_jacobian_matches_central_differences() {
    // Analytic ∂φ/∂θ of the corrected latitude against central differences
    // of the whole chain (correct → estimate). Steps: gyro 1e-9 rad/s,
    // accel 1e-6 m/s², dimensionless 1e-7, g-sensitivity 1e-9 (rad/s)/(m/s²)
    // — each changes φ by ~1e-5…1e-7 rad, far above the ~1e-16 rad rounding
    // of φ (≈1 rad), and the truncation error (∝ step² × 3rd derivative of
    // a smooth asin of products) is below 1e-12 relative.
    let mut e = SensorErrors::zero();
    e.gyro.bias = Vector3::new(2e-7, -1e-7, 5e-8);
    e.gyro.m = Matrix3::new(3e-5, 2e-5, -1e-5, 1e-5, -2e-5, 4e-5, -3e-5, 1e-5, 5e-5);
    e.accel.bias = Vector3::new(-0.03, 0.002, -0.025);
    e.accel.m = Matrix3::new(3e-4, -2e-4, 1e-4, 2e-4, -1e-4, 3e-4, -1e-4, 2e-4, 4e-4);
    e.gyro_g_sensitivity = Matrix3::from_diagonal_element(1e-8);
    let lat = KYIV_DEG.to_radians();
    let om = strapcal::geo::earth::EARTH_RATE_RAD_S;
    // A tilted attitude with every axis excited.
    let (a, b) = (0.4f64, 0.7f64);
    let r = nalgebra::Rotation3::from_euler_angles(a, b, 1.1);
    let w_n = Vector3::new(0.0, om * lat.cos(), om * lat.sin());
    let f_n = Vector3::new(0.0, 0.0, 9.81);
    let (w_m, f_m) = e.measure(&(r.transpose() * w_n), &(r.transpose() * f_n));
    let avg = StepAverage::from_means("p", w_m, f_m);
    let site = Site {
        latitude_rad: lat,
        height_m: 0.0,
        gravity_m_s2: 9.81,
    };
    for est in [Estimator::Nominal, Estimator::Normalized] {
        let opts = latitude_options(&site, est);
        let params = sensor_kinds();
        let jac = latitude_jacobian(&avg, &e, &params, &opts).unwrap();
        for (k, &p) in params.iter().enumerate() {
            let name = p.name();
            let h = if name.starts_with("gyro.bias") || name.starts_with("gyro.g_sens") {
                1e-9
            } else if name.starts_with("accel.bias") {
                1e-6
            } else {
                1e-7
            };
            let phi = |d: f64| {
                let mut x = e;
                set(&mut x, p, get(&e, p) + d);
                let c = corrected(&avg, &x).unwrap();
                estimate(&c.omega_rad_s, &c.f_m_s2, &opts)
                    .unwrap()
                    .latitude_rad
            };
            let fd = (phi(h) - phi(-h)) / (2.0 * h);
            let tol = 1e-6 * fd.abs().max(jac[k].abs()) + 1e-9 / h * 1e-7;
            assert!(
                (fd - jac[k]).abs() <= tol,
                "{est:?} {name}: analytic {} vs central difference {fd}",
                jac[k]
            );
        }
    }
}

/// A paper-rlg instance with white noise only (no in-run drift, which no
/// calibration covariance describes).
fn white_instance(seed: u64) -> ImuInstance {
    let mut imu = ImuPreset::builtin("paper-rlg").unwrap().draw_instance(seed);
    imu.noise.gyro.bias_instability = 0.0;
    imu.noise.accel.bias_instability = 0.0;
    imu.noise.gyro.random_walk = 0.0;
    imu.noise.accel.random_walk = 0.0;
    imu
}

struct Pair {
    site: Site,
    sweep_proc: strapcal::dataset::procedure::Procedure,
    sweep_avgs: Vec<StepAverage>,
    errors: SensorErrors,
    covariance: SensorCovariance,
}

/// A tumble-24 session and a heading-sweep-30 session of the same unit
/// (different seeds), the `full` calibration of the tumble with its
/// covariance as written to the calibration file.
fn pair(imu: &ImuInstance, seed: u64, tumble_dwell_s: f64, sweep_dwell_s: f64) -> Pair {
    let lat = KYIV_DEG.to_radians();
    let table = TableErrors {
        tilt_rad: [1e-4, -5e-5],
        heading_offset_rad: 2e-3,
        mount_rad: [1.5e-4, -1e-4, 3e-4],
        heading_error_sigma_rad: 0.0,
        placement_error_sigma_rad: 0.0,
    };
    let mk = |name: &str, seed: u64, dwell: f64| {
        let mut c = SimConfig::new(
            resolve(name, Path::new(".")).unwrap(),
            imu.clone(),
            lat,
            seed,
        );
        c.table = table;
        c.dwell_s = Some(dwell);
        c.rate_hz = 10.0;
        c
    };
    let ct = mk("tumble-24", 2 * seed + 1, tumble_dwell_s);
    let cs = mk("heading-sweep-30", 2 * seed + 2, sweep_dwell_s);
    let tumble = simulate_session(&ct).unwrap();
    let sw = simulate_session(&cs).unwrap();
    let site = Site {
        latitude_rad: lat,
        height_m: 0.0,
        gravity_m_s2: ct.gravity(),
    };
    let o = CalibrationOptions {
        model: ModelOptions {
            kind: ModelKind::Full,
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&ct.procedure, site, &tumble.averages, &o).unwrap();
    let file = CalibrationFile::from_result(&cal, "sim", "tumble-24", "t");
    let covariance = SensorCovariance::from_file(&file).unwrap().unwrap();
    Pair {
        site,
        sweep_proc: cs.procedure.clone(),
        sweep_avgs: sw.averages,
        errors: file.sensor_errors(),
        covariance,
    }
}

#[test]
fn after_mean_sigma_with_the_calibration_part_is_honest_over_200_pairs() {
    // 200 pairs (a new paper-rlg unit each, white noise only, 10 Hz;
    // tumble dwells 4 s, sweep dwells 16 s so that the calibration's
    // uncertainty on the mean is comparable to the sweep's own noise).
    // Reference: the simulator's site latitude — the after curve's mean
    // error is (φ̂ − φ_true). z = mean error / σ. RMS of z with σ including
    // the calibration part: 1.0 ± 0.15. With the noise part only it must
    // be clearly above 1.15 (the test discriminates).
    let n = 200;
    let (mut z2_total, mut z2_noise) = (0.0, 0.0);
    let (mut cal_part, mut noise_part) = (0.0, 0.0);
    for k in 0..n {
        let imu = white_instance(1000 + k);
        let p = pair(&imu, 5000 + k, 4.0, 16.0);
        let r = sweep(
            &p.sweep_proc,
            &p.site,
            &p.sweep_avgs,
            Estimator::Nominal,
            After::Errors(&p.errors, Some(&p.covariance), AfterKind::OutOfSample),
        )
        .unwrap();
        assert_eq!(r.after_sigma, AfterSigma::NoiseAndCalibration);
        let h = r.harmonic_after.unwrap();
        let parts = h.sigma_parts.clone().unwrap();
        z2_total += (h.mean_arcmin / h.mean_sigma_arcmin).powi(2);
        z2_noise += (h.mean_arcmin / parts.mean_noise_arcmin).powi(2);
        cal_part += parts.mean_calibration_arcmin / n as f64;
        noise_part += parts.mean_noise_arcmin / n as f64;
    }
    let rms_total = (z2_total / n as f64).sqrt();
    let rms_noise = (z2_noise / n as f64).sqrt();
    eprintln!(
        "RMS |err|/σ over {n} pairs: with the calibration part {rms_total:.3}, noise only {rms_noise:.3}; mean σ parts: noise {noise_part:.3}′, calibration {cal_part:.3}′"
    );
    assert!(
        (rms_total - 1.0).abs() <= 0.15,
        "RMS of |err|/σ_total = {rms_total}"
    );
    assert!(
        rms_noise > 1.15,
        "noise-only RMS {rms_noise} does not discriminate"
    );
}

#[test]
fn after_mean_sigma_with_the_bias_drift_is_honest_over_100_pairs() {
    // Issue 19 item 5: 100 pairs of a tactical-fog unit with the preset's
    // full noise (bias instability 0.15 °/h and 0.05 mg over Gauss–Markov
    // processes of 3 s … 30000 s, drawn independently for each session by
    // the simulator), tumble and sweep dwells 60 s, 10 Hz. Reference: the
    // simulator's site latitude. Without the drift term the RMS of
    // z = mean error / σ is 1.70 here (the issue measured 1.79 on its
    // pairs); with the drift from the unit's noise model
    // ([`drift_since_calibration`]) it must be 1.0 ± 0.2 (0.96 measured),
    // and without it clearly too large (> 1.4: the test discriminates).
    let n = 100;
    let (mut z2_drift, mut z2_without) = (0.0, 0.0);
    for k in 0..n {
        let imu = ImuPreset::builtin("tactical-fog")
            .unwrap()
            .draw_instance(3000 + k);
        let p = pair(&imu, 7000 + k, 60.0, 60.0);
        let drift = drift_since_calibration(&imu.noise, &p.sweep_proc, &p.sweep_avgs).unwrap();
        let run = |d: Option<&strapcal::sensor::drift::BiasDrift>| {
            let r = sweep_with_drift(
                &p.sweep_proc,
                &p.site,
                &p.sweep_avgs,
                Estimator::Nominal,
                After::Errors(&p.errors, Some(&p.covariance), AfterKind::OutOfSample),
                d,
            )
            .unwrap();
            assert_eq!(r.bias_drift.is_some(), d.is_some());
            let h = r.harmonic_after.unwrap();
            (h.mean_arcmin / h.mean_sigma_arcmin).powi(2)
        };
        z2_drift += run(Some(&drift));
        z2_without += run(None);
    }
    let rms_drift = (z2_drift / n as f64).sqrt();
    let rms_without = (z2_without / n as f64).sqrt();
    eprintln!("RMS z over {n} pairs: with the drift {rms_drift:.3}, without {rms_without:.3}");
    assert!(
        (rms_drift - 1.0).abs() <= 0.2,
        "with the drift: RMS z {rms_drift}"
    );
    assert!(rms_without > 1.4, "without the drift: RMS z {rms_without}");
}

#[test]
fn implied_horizontal_bias_uses_the_full_first_order_model() {
    // The case: true horizontal accelerometer bias 2.65 mg, and
    // cross-axis terms M_a[x][y], M_a[z][y] (the up axis y feeds the
    // horizontal outputs: 5.5e-4 · g = 0.54 mg along the bias) that the
    // bias-only reading A γ adds to it (≈ 3.2 mg). Truth: the simulated
    // instance's constant bias (white noise only: no drift). Long sweep
    // dwells (sweep 9600 s, tumble 4800 s) so that the RLG's white noise
    // leaves σ below 0.1 mg: the vertical gyro's cross-axis terms, seen by
    // the tumble only through the Earth rate, also add to the harmonic.
    let mut imu = white_instance(7);
    let mg = 9.80665e-3;
    let (bx, bz) = (-2.0 * mg, -(2.65f64.powi(2) - 4.0).sqrt() * mg);
    let bh = bx.hypot(bz);
    imu.errors.accel.bias = Vector3::new(bx, 0.1 * mg, bz);
    imu.errors.accel.m[(0, 1)] = 5.5e-4 * bx / bh;
    imu.errors.accel.m[(2, 1)] = 5.5e-4 * bz / bh;
    let p = pair(&imu, 77, 4800.0, 9600.0);
    let r = sweep(
        &p.sweep_proc,
        &p.site,
        &p.sweep_avgs,
        Estimator::Nominal,
        After::Errors(&p.errors, Some(&p.covariance), AfterKind::OutOfSample),
    )
    .unwrap();
    let i = r.harmonic_before.unwrap().implied;
    eprintln!(
        "implied |b_a,h| {:.4} ± {:.4} mg (first-order model), bias-only {:.4} mg, truth 2.65 mg",
        i.horizontal_accel_bias_mg,
        i.horizontal_accel_bias_sigma_mg,
        i.bias_only_horizontal_accel_bias_mg
    );
    assert_eq!(i.basis, ImpliedBasis::FirstOrderModel);
    let s = i.horizontal_accel_bias_sigma_mg;
    assert!(s > 0.0 && s < 0.12, "σ {s} mg");
    assert!(
        (i.horizontal_accel_bias_mg - 2.65).abs() <= 3.0 * s,
        "{} ± {s} mg vs 2.65 mg",
        i.horizontal_accel_bias_mg
    );
    // The bias-only approximation is what the issue reported (≈ 3.2 mg),
    // far outside that σ.
    assert!((i.bias_only_horizontal_accel_bias_mg - 3.2).abs() < 0.2);
    assert!(i.bias_only_horizontal_accel_bias_mg - 2.65 > 3.0 * s);

    // Without a calibration the same harmonic is read bias-only, and says so.
    let r0 = sweep(
        &p.sweep_proc,
        &p.site,
        &p.sweep_avgs,
        Estimator::Nominal,
        After::None,
    )
    .unwrap();
    let i0 = r0.harmonic_before.unwrap().implied;
    assert_eq!(i0.basis, ImpliedBasis::BiasOnlyApproximation);
    assert_eq!(r0.after_sigma, AfterSigma::None);
}

#[test]
fn calibration_without_covariance_gives_noise_only_after_sigma() {
    // Backward compatibility: a file written before the covariance block.
    let imu = white_instance(3);
    let p = pair(&imu, 3, 10.0, 10.0);
    let r = sweep(
        &p.sweep_proc,
        &p.site,
        &p.sweep_avgs,
        Estimator::Nominal,
        After::Errors(&p.errors, None, AfterKind::OutOfSample),
    )
    .unwrap();
    assert_eq!(r.after_sigma, AfterSigma::NoiseOnlyNoCovariance);
    assert!(r.calibration_sigma_rms_arcmin.is_none());
    let h = r.harmonic_after.unwrap();
    assert!(h.sigma_parts.is_none());
    for q in &r.positions {
        assert!(q.sigma_after_calibration_arcmin.is_none());
        assert_eq!(q.sigma_after_arcmin, q.sigma_after_noise_arcmin);
    }
    // Propagated: every position's total σ is the quadrature sum of its parts.
    let rc = sweep(
        &p.sweep_proc,
        &p.site,
        &p.sweep_avgs,
        Estimator::Nominal,
        After::Errors(&p.errors, Some(&p.covariance), AfterKind::OutOfSample),
    )
    .unwrap();
    for q in &rc.positions {
        let (t, n, c) = (
            q.sigma_after_arcmin.unwrap(),
            q.sigma_after_noise_arcmin.unwrap(),
            q.sigma_after_calibration_arcmin.unwrap(),
        );
        assert!((t - n.hypot(c)).abs() <= 1e-12 * t && c > 0.0);
    }
}

#[test]
fn calibration_file_loads_with_and_without_the_covariance_block() {
    let text = std::fs::read_to_string("data/calibrations/kyiv-rlg-tumble-24-full.json").unwrap();
    let f = CalibrationFile::from_json_str(&text, Path::new("cal.json")).unwrap();
    let c = f
        .covariance
        .as_ref()
        .expect("the shipped file carries its covariance");
    // Every sensor parameter of the model, square, σ-scaled like the σ.
    let sensor = f
        .parameters
        .iter()
        .filter(|p| !p.name.starts_with("table.") && !p.name.starts_with("mount."))
        .count();
    assert_eq!(c.names.len(), sensor);
    for (k, n) in c.names.iter().enumerate() {
        let p = f.parameters.iter().find(|p| p.name == *n).unwrap();
        if let Some(s) = p.sigma {
            assert!((c.matrix[k][k].sqrt() - s).abs() <= 1e-9 * s, "{n}");
        }
    }
    // An older file (no block) still loads; the sweep then has no calibration part.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("covariance");
    let old = CalibrationFile::from_json_str(&v.to_string(), Path::new("old.json")).unwrap();
    assert!(old.covariance.is_none());
    assert!(SensorCovariance::from_file(&old).unwrap().is_none());
    // A malformed block is refused with its field.
    v["covariance"] = serde_json::json!({"names": ["gyro.bias.x"], "matrix": [[1.0, 2.0]]});
    let e = CalibrationFile::from_json_str(&v.to_string(), Path::new("bad.json")).unwrap_err();
    assert!(e.to_string().contains("covariance.matrix"), "{e}");
}
