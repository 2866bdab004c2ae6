//! The simulator against the model it claims to implement. Expected values
//! are computed here from the calibration model's formulas
//! (`docs/method.md`, "Frames" and "Sensor error
//! model") with the foundation's frame functions, not with the simulator's
//! own code paths.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::Path;
use strapcal::dataset::procedure::{resolve, Procedure, Step};
use strapcal::geo::earth::{earth_rate_enu, normal_gravity_m_s2, EARTH_RATE_RAD_S};
use strapcal::geo::frames::{rotation_from_vector, table_rotation, Axis, Face};
use strapcal::sensor::imu::{ImuInstance, ImuPreset};
use strapcal::simulate::{simulate_session, SimConfig, TableErrors};

/// An instance with the preset's constant errors but only white noise.
fn white_only(preset: &str, seed: u64) -> ImuInstance {
    let mut i = ImuPreset::builtin(preset).unwrap().draw_instance(seed);
    for t in [&mut i.noise.gyro, &mut i.noise.accel] {
        t.bias_instability = 0.0;
        t.random_walk = 0.0;
        t.quantization = 0.0;
    }
    i
}

/// Error-free, noise-free instance.
fn ideal() -> ImuInstance {
    let mut i = white_only("nav-rlg", 0);
    i.errors = strapcal::sensor::errors::SensorErrors::zero();
    i.noise.gyro.white = 0.0;
    i.noise.accel.white = 0.0;
    i
}

fn one_step(step: Step) -> Procedure {
    Procedure {
        name: "test".into(),
        description: String::new(),
        steps: vec![step],
        free: None,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Simulated static means equal the model's expected outputs within
    /// their standard errors (5 σ per channel), whatever the face, table
    /// angle, latitude, table nuisance and sensor errors.
    #[test]
    fn static_means_match_the_model(
        face_i in 0usize..6,
        table_deg in 0.0f64..360.0,
        lat_deg in -80.0f64..80.0,
        seed in 0u64..1_000_000,
        inst in 0u64..1000,
        tilt in prop::array::uniform2(-1e-3f64..1e-3),
        mount in prop::array::uniform3(-1e-3f64..1e-3),
        psi0 in -0.1f64..0.1,
        preset in prop::sample::select(vec!["industrial-mems", "tactical-fog", "consumer-mems"]),
    ) {
        let face = Face::ALL[face_i];
        let imu = white_only(preset, inst);
        let e = imu.errors;
        let proc_ = one_step(Step::Static { label: "s".into(), face, table_deg, dwell_s: Some(20.0) });
        let mut cfg = SimConfig::new(proc_, imu, lat_deg.to_radians(), seed);
        cfg.rate_hz = 50.0;
        cfg.table = TableErrors { tilt_rad: tilt, heading_offset_rad: psi0, mount_rad: mount, heading_error_sigma_rad: 0.0, placement_error_sigma_rad: 0.0 };
        let s = simulate_session(&cfg).unwrap();
        let a = &s.averages[0];
        // R_nb = R_tilt · R_z(−(table + ψ0)) · R_mount · R_pb(face).
        let r = rotation_from_vector(&Vector3::new(tilt[0], tilt[1], 0.0))
            * table_rotation(table_deg.to_radians() + psi0)
            * rotation_from_vector(&Vector3::from(mount))
            * face.r_pb();
        let lat = lat_deg.to_radians();
        let w = r.transpose() * earth_rate_enu(lat);
        let f = r.transpose() * Vector3::new(0.0, 0.0, normal_gravity_m_s2(lat, 0.0));
        let (we, fe) = e.measure(&w, &f);
        let ws = a.omega_sem_rad_s.unwrap();
        let fs = a.f_sem_m_s2.unwrap();
        for i in 0..3 {
            prop_assert!((a.omega_rad_s[i] - we[i]).abs() < 5.0 * ws[i], "gyro {i}: {} vs {} (sem {})", a.omega_rad_s[i], we[i], ws[i]);
            prop_assert!((a.f_m_s2[i] - fe[i]).abs() < 5.0 * fs[i], "accel {i}: {} vs {} (sem {})", a.f_m_s2[i], fe[i], fs[i]);
        }
        // The SEM is the white-noise density over √T (1000 samples: ±15 %).
        let n = cfg.imu.noise.gyro.white / 20f64.sqrt();
        for i in 0..3 {
            prop_assert!((ws[i] / n - 1.0).abs() < 0.15, "sem {} vs {n}", ws[i]);
        }
    }
}

#[test]
fn rate_segment_means() {
    // Level table, error-free IMU: over whole turns the mean rate is the
    // table rate plus the vertical Earth rate Ω sin φ along the up axis, the
    // horizontal Earth rate averages out, and f stays on the up axis.
    let lat = 50.45f64.to_radians();
    for (face, rate) in [("+x", 10.0), ("-y", -100.0), ("+z", 100.0)] {
        let face: Face = face.parse().unwrap();
        let p = one_step(Step::Rate {
            label: "r".into(),
            face,
            rate_deg_s: rate,
            duration_s: Some(72.0),
        });
        let mut cfg = SimConfig::new(p, ideal(), lat, 1);
        cfg.rate_hz = 200.0;
        let a = &simulate_session(&cfg).unwrap().averages[0];
        let sign = if face.up { 1.0 } else { -1.0 };
        let up = face.axis.unit() * sign;
        let expect_w = up * (rate.to_radians() + EARTH_RATE_RAD_S * lat.sin());
        let expect_f = up * normal_gravity_m_s2(lat, 0.0);
        assert!(
            (a.omega_rad_s - expect_w).norm() < 1e-12,
            "{face}: {:?} vs {:?}",
            a.omega_rad_s,
            expect_w
        );
        assert!((a.f_m_s2 - expect_f).norm() < 1e-12);
    }
}

#[test]
fn turns_integrate_to_the_commanded_angle() {
    let lat = 50.45f64.to_radians();
    let d = 20.0;
    // About the vertical (+x up): the vertical component of Earth rate is
    // unchanged by the turn, so ∫ω_x = 2π + Ω sin φ · D exactly.
    let p = resolve("ferraris", Path::new(".")).unwrap();
    let turn_x = p
        .steps
        .iter()
        .find(|s| s.label() == "turn x")
        .unwrap()
        .clone();
    let mut cfg = SimConfig::new(one_step(turn_x.clone()), ideal(), lat, 1);
    cfg.rate_hz = 100.0;
    let a = &simulate_session(&cfg).unwrap().averages[0];
    let got = a.integrated_angle_rad.unwrap();
    assert!(
        (got.x - (2.0 * PI + EARTH_RATE_RAD_S * lat.sin() * d)).abs() < 1e-12,
        "{got:?}"
    );
    // About a horizontal axis (+z up, turn about y = north, a two-axis
    // table): body y stays north, ∫ω_y = 2π + Ω cos φ · D.
    let p = one_step(Step::Turn {
        label: "t".into(),
        face: "+z".parse().unwrap(),
        table_deg: 0.0,
        axis: Axis::Y,
        angle_deg: 360.0,
        duration_s: Some(d),
    });
    let mut cfg = SimConfig::new(p, ideal(), lat, 1);
    cfg.rate_hz = 100.0;
    let a = &simulate_session(&cfg).unwrap().averages[0];
    let got = a.integrated_angle_rad.unwrap();
    assert!(
        (got.y - (2.0 * PI + EARTH_RATE_RAD_S * lat.cos() * d)).abs() < 1e-12,
        "{got:?}"
    );
    // With sensor errors (no noise): the x output integrates to
    // b_x D + (1 + M_xx)·θ_x + M_xy θ_y + M_xz θ_z + (G f)_x D, where the
    // horizontal true angles θ_y, θ_z are at most Ω D.
    let mut imu = white_only("industrial-mems", 3);
    imu.noise.gyro.white = 0.0;
    imu.noise.accel.white = 0.0;
    let e = imu.errors;
    let mut cfg = SimConfig::new(one_step(turn_x), imu, lat, 1);
    cfg.rate_hz = 100.0;
    let a = &simulate_session(&cfg).unwrap().averages[0];
    let got = a.integrated_angle_rad.unwrap().x;
    let theta_x = 2.0 * PI + EARTH_RATE_RAD_S * lat.sin() * d;
    let f = Vector3::new(normal_gravity_m_s2(lat, 0.0), 0.0, 0.0);
    let want =
        e.gyro.bias.x * d + (1.0 + e.gyro.m[(0, 0)]) * theta_x + (e.gyro_g_sensitivity * f).x * d;
    let bound = (e.gyro.m[(0, 1)].abs() + e.gyro.m[(0, 2)].abs()) * EARTH_RATE_RAD_S * d + 1e-12;
    assert!(
        (got - want).abs() <= bound,
        "{got} vs {want} (bound {bound})"
    );
}

#[test]
fn instance_and_session_are_separate() {
    let p = resolve("six-position", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin("industrial-mems")
        .unwrap()
        .draw_instance(9);
    let mut a = SimConfig::new(p, imu, 0.8, 1);
    a.dwell_s = Some(5.0);
    let mut b = a.clone();
    b.seed = 2;
    let (sa, sb) = (simulate_session(&a).unwrap(), simulate_session(&b).unwrap());
    // Same instance: identical constant errors; different sessions: different noise.
    assert_eq!(sa.truth.errors, sb.truth.errors);
    assert_ne!(sa.averages[0].omega_rad_s, sb.averages[0].omega_rad_s);
    // Same seed: identical.
    assert_eq!(sa, simulate_session(&a).unwrap());
    // A different instance seed changes the constant errors.
    let other = ImuPreset::builtin("industrial-mems")
        .unwrap()
        .draw_instance(10);
    assert_ne!(other.errors, a.imu.errors);
}

#[test]
fn heading_errors_come_from_the_session_seed() {
    let p = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let mut a = SimConfig::new(p, ideal(), 0.8, 5);
    a.dwell_s = Some(1.0);
    a.table.heading_error_sigma_rad = 1e-4;
    let s = simulate_session(&a).unwrap();
    let errs: Vec<f64> = s.truth.steps.iter().map(|t| t.heading_error_rad).collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(rms > 0.3e-4 && rms < 3e-4, "{rms}");
    // The recorded start attitude includes it.
    let t = &s.truth.steps[3];
    let r = Matrix3::from_fn(|i, j| t.r_nb_start[i][j]);
    let want = table_rotation(90f64.to_radians() + t.heading_error_rad) * Face::ALL[2].r_pb();
    assert!((r - want).norm() < 1e-12);
}

#[test]
fn bad_configuration_is_an_input_error() {
    let p = resolve("six-position", Path::new(".")).unwrap();
    let mut c = SimConfig::new(p, ideal(), 0.8, 1);
    c.rate_hz = 0.0;
    let e = simulate_session(&c).unwrap_err();
    assert!(e.to_string().contains("option 'rate_hz'"), "{e}");
    assert_eq!(e.exit_code(), 2);
    c.rate_hz = 100.0;
    c.dwell_s = Some(0.001);
    assert!(simulate_session(&c)
        .unwrap_err()
        .to_string()
        .contains("samples"));
}

/// Non-overlapping Allan deviation of the gyro x output at averaging time
/// `tau` from `m` consecutive static steps of length `tau` (the step means
/// are the τ-averages; in-run states run on across steps).
fn gyro_adev_from_steps(imu: &ImuInstance, tau: f64, m: usize) -> f64 {
    let steps = (0..m)
        .map(|k| Step::Static {
            label: format!("s{k}"),
            face: "+z".parse().unwrap(),
            table_deg: 0.0,
            dwell_s: Some(tau),
        })
        .collect();
    let p = Procedure {
        name: "allan".into(),
        description: String::new(),
        steps,
        free: None,
    };
    let mut cfg = SimConfig::new(p, imu.clone(), 0.8, 77);
    cfg.rate_hz = 1.0;
    let s = simulate_session(&cfg).unwrap();
    let means: Vec<f64> = s.averages.iter().map(|a| a.omega_rad_s.x).collect();
    let d2: f64 =
        means.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / (means.len() - 1) as f64;
    (0.5 * d2).sqrt()
}

#[test]
fn bias_instability_shows_as_the_ieee952_floor() {
    // Only bias instability: the Allan deviation inside the Gauss-Markov
    // band is the flicker floor 0.664 B (IEEE Std 952-1997, Annex C). ±30 %:
    // the sum-of-processes ripple (±20 %, imu.rs test) plus the scatter of
    // ~1000 differences (≈ ±5 %).
    let mut imu = white_only("industrial-mems", 2);
    imu.noise.gyro.white = 0.0;
    imu.noise.accel.white = 0.0;
    imu.noise.gyro.bias_instability = 0.75 * strapcal::geo::units::RAD_S_PER_DEG_H;
    let floor = 0.664 * imu.noise.gyro.bias_instability;
    for (tau, m) in [(100.0, 2000), (1000.0, 1000)] {
        let adev = gyro_adev_from_steps(&imu, tau, m);
        println!(
            "bias instability: tau {tau} s: adev/floor = {:.3}",
            adev / floor
        );
        assert!(
            (adev / floor - 1.0).abs() < 0.30,
            "tau {tau}: {adev} vs floor {floor}"
        );
    }
    // Only white noise: σ(τ) = N / √τ (±10 %).
    let mut w = white_only("industrial-mems", 2);
    w.noise.accel.white = 0.0;
    let adev = gyro_adev_from_steps(&w, 100.0, 2000);
    let want = w.noise.gyro.white / 10.0;
    assert!((adev / want - 1.0).abs() < 0.10, "{adev} vs {want}");
}
