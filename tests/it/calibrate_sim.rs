//! Acceptance on the simulator (in-memory sessions, `simulate_session`):
//! industrial MEMS on tumble-24 + rate-table. Expected values are the
//! simulator's truth (`Session::truth`), not this crate's calibration code.

use std::path::Path;
use strapcal::calibrate::model::{ModelKind, ModelOptions, ModelState};
use strapcal::calibrate::{calibrate, CalibrationOptions, CalibrationResult};
use strapcal::dataset::procedure::{resolve, Procedure};
use strapcal::geo::earth::Site;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::{simulate_session, Session, SimConfig};

/// The shipped tumble-24 and rate-table procedures as one session.
fn combined() -> Procedure {
    let mut p = resolve("tumble-24", Path::new(".")).unwrap();
    let r = resolve("rate-table", Path::new(".")).unwrap();
    p.name = "tumble-24+rate-table".into();
    p.steps.extend(r.steps);
    p
}

fn opts(kind: ModelKind, g_sensitivity: bool) -> CalibrationOptions {
    CalibrationOptions {
        model: ModelOptions {
            kind,
            g_sensitivity,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The truth as the model's parameter vector. Biases are the constant bias
/// plus the session's mean in-run drift (bias instability), duration-weighted
/// over the static and rate steps: the bias the session's data carry. The
/// simulator's mount is a rotation vector whose component about the table
/// axis is the same as a heading offset; only its x, y enter.
fn truth_vector(s: &Session, cal: &CalibrationResult, drift: bool) -> Vec<f64> {
    let mut e = s.truth.errors.to_errors();
    if drift {
        let (mut wg, mut wa, mut t) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros(), 0.0);
        for st in s.truth.steps.iter().filter(|st| st.kind != "turn") {
            wg += nalgebra::Vector3::from(st.gyro_drift_mean_rad_s) * st.duration_s;
            wa += nalgebra::Vector3::from(st.accel_drift_mean_m_s2) * st.duration_s;
            t += st.duration_s;
        }
        e.gyro.bias += wg / t;
        e.accel.bias += wa / t;
    }
    let st = ModelState {
        errors: e,
        tilt_rad: s.truth.table.tilt_rad,
        heading_offset_rad: s.truth.table.heading_offset_rad,
        mount_rad: [s.truth.table.mount_rad[0], s.truth.table.mount_rad[1]],
        latitude_rad: s.truth.site.latitude_deg.to_radians(),
    };
    cal.model.encode(&st).iter().copied().collect()
}

fn session(seed: u64, dwell_s: f64, rate_hz: f64, drift: bool) -> (Procedure, Site, Session) {
    let p = combined();
    let mut imu = ImuPreset::builtin("industrial-mems")
        .unwrap()
        .draw_instance(1);
    if !drift {
        imu.noise.gyro.bias_instability = 0.0;
        imu.noise.accel.bias_instability = 0.0;
    }
    let lat = 50.45f64.to_radians();
    let mut cfg = SimConfig::new(p.clone(), imu, lat, seed);
    cfg.dwell_s = Some(dwell_s);
    cfg.rate_hz = rate_hz;
    let site = Site {
        latitude_rad: lat,
        height_m: 0.0,
        gravity_m_s2: cfg.gravity(),
    };
    (p, site, simulate_session(&cfg).unwrap())
}

#[test]
fn industrial_mems_bias_and_scale_within_three_sigma() {
    // The preset has 1 mrad cross-axis terms and 1 deg/h/g g-sensitivity:
    // the `full` model with g-sensitivity is the one that describes it.
    let (p, site, s) = session(7, 60.0, 100.0, true);
    let cal = calibrate(&p, site, &s.averages, &opts(ModelKind::Full, true)).unwrap();
    let t = truth_vector(&s, &cal, true);
    for (j, e) in cal.parameters.iter().enumerate() {
        if e.name.contains("bias") || e.name.contains("scale") {
            let sigma = e.sigma.expect("biases and scales are observable here");
            assert!(
                (e.value - t[j]).abs() <= 3.0 * sigma,
                "{}: {:e} vs truth {:e} (σ {sigma:e})",
                e.name,
                e.value,
                t[j]
            );
        }
    }
}

#[test]
fn full_model_recovers_the_simulated_cross_axis_terms() {
    // White noise only: with the simulator's in-run drift (correlated from
    // step to step, which a white floor does not describe) single terms can
    // land just beyond 3σ (seed 8: accel.cross.yz at 3.1σ).
    let (p, site, s) = session(8, 60.0, 100.0, false);
    let cal = calibrate(&p, site, &s.averages, &opts(ModelKind::Full, true)).unwrap();
    let t = truth_vector(&s, &cal, false);
    let mut n = 0;
    for (j, e) in cal
        .parameters
        .iter()
        .enumerate()
        .filter(|(_, e)| e.name.contains(".cross."))
    {
        let sigma = e.sigma.unwrap();
        assert!(
            (e.value - t[j]).abs() <= 3.0 * sigma,
            "{}: {:e} vs truth {:e} (σ {sigma:e})",
            e.name,
            e.value,
            t[j]
        );
        n += 1;
    }
    assert_eq!(n, 12);
}

#[test]
fn sigmas_are_honest_over_200_simulated_sessions() {
    // Simulator sessions (white noise only: the in-run bias drift is
    // correlated from step to step, which per-step SEMs cannot describe;
    // 5 s dwells at 10 Hz to stay fast). Fraction of the 12 bias and scale
    // parameters within 1σ of the truth over 200 seeds: 68 % ± 7 %.
    let (mut inside, mut total) = (0usize, 0usize);
    for seed in 0..200 {
        let (p, site, s) = session(10_000 + seed, 5.0, 10.0, false);
        let cal = calibrate(&p, site, &s.averages, &opts(ModelKind::Full, true)).unwrap();
        let t = truth_vector(&s, &cal, false);
        for (j, e) in cal.parameters.iter().enumerate() {
            if e.name.contains("bias") || e.name.contains("scale") {
                total += 1;
                if (e.value - t[j]).abs() <= e.sigma.unwrap() {
                    inside += 1;
                }
            }
        }
    }
    let frac = inside as f64 / total as f64;
    eprintln!("fraction within 1σ: {frac:.3} of {total}");
    assert!((frac - 0.68).abs() <= 0.07, "fraction within 1σ: {frac}");
}
