//! The free fixture on simulated hand-held sessions
//! (`strapcal::simulate::handheld`: random attitudes, smooth motions
//! between them, consumer and industrial MEMS presets): every determined
//! parameter within 3σ of the truth and 68 ± 7 % within 1σ over 200
//! sessions per preset.
//!
//! The truth comes from `truth.json`'s sensor errors, carried into the
//! free fixture's frame by a Gram–Schmidt factorisation written here:
//! the accelerometer's `I + M_a = L Q` with `L` upper triangular and `Q` a
//! rotation (the calibrated frame is `Q` times the simulator's body frame),
//! so the expected `M_a` is `L − I` and the expected gyro `M_g` is
//! `(I + M_g) Qᵀ − I`; the biases are the constant biases plus the mean
//! in-run drift the simulator recorded over the positions (a common drift
//! offset is part of this session's bias, no fixture can tell them apart).

use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use strapcal::calibrate::free::fixture::{
    calibrate_free, FreeInput, FreeOptions, PositionData, RawMotion,
};
use strapcal::calibrate::free::FreePosition;
use strapcal::dataset::procedure::resolve;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::handheld::{simulate_handheld, Handheld};
use strapcal::simulate::SimConfig;

fn cfg(preset: &str, seed: u64, positions: usize) -> SimConfig {
    let p = resolve("free-positions", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin(preset)
        .unwrap()
        .draw_instance(seed + 1000);
    let mut c = SimConfig::new(p, imu, 50.45f64.to_radians(), seed);
    c.handheld = Some(Handheld::new(positions));
    c
}

/// `P = L Q`, `L` upper triangular, `Q` orthonormal (rows from the last).
fn lq(p: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let r = |i: usize| -> Vector3<f64> { p.row(i).transpose() };
    let q3 = r(2).normalize();
    let q2 = (r(1) - q3 * r(1).dot(&q3)).normalize();
    let q1 = (r(0) - q3 * r(0).dot(&q3) - q2 * r(0).dot(&q2)).normalize();
    let q = Matrix3::from_rows(&[q1.transpose(), q2.transpose(), q3.transpose()]);
    (p * q.transpose(), q)
}

/// The session in the form the fixture reads, straight from the simulator
/// (positions at their true sample ranges, motions from the rows).
fn input_of(c: &SimConfig) -> (FreeInput, strapcal::simulate::Truth) {
    let s = simulate_handheld(c).unwrap();
    let truth = s.session.truth.clone();
    let h = truth.handheld.clone().unwrap();
    let positions: Vec<PositionData> = s
        .session
        .averages
        .iter()
        .zip(&h.position)
        .map(|(a, p)| PositionData {
            label: a.label.clone(),
            accel: FreePosition::from_mean(a.f_m_s2, a.f_sem_m_s2.unwrap()).unwrap(),
            f_sem_m_s2: a.f_sem_m_s2.unwrap(),
            omega: Some((a.omega_rad_s, a.omega_sem_rad_s.unwrap())),
            duration_s: a.duration_s,
            sample_range: Some(p.sample_range),
        })
        .collect();
    let motions = h
        .position
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let (a, b) = (
                w[0].sample_range[1] as usize - 1,
                w[1].sample_range[0] as usize,
            );
            let rows = &s.rows[a..=b];
            RawMotion {
                from: k,
                t_s: rows.iter().map(|r| r[0]).collect(),
                gyro: rows
                    .iter()
                    .map(|r| Vector3::new(r[1], r[2], r[3]))
                    .collect(),
                accel: rows
                    .iter()
                    .map(|r| Vector3::new(r[4], r[5], r[6]))
                    .collect(),
                increments: false,
                dt_s: 1.0 / c.rate_hz,
            }
        })
        .collect();
    let g = c.gravity();
    (
        FreeInput {
            positions,
            turns: Vec::new(),
            motions,
            gravity_m_s2: g,
        },
        truth,
    )
}

/// Expected (name, value) in the fixture's frame.
fn expected(t: &strapcal::simulate::Truth) -> Vec<(String, f64)> {
    let e = t.errors.to_errors();
    let (l, q) = lq(&(Matrix3::identity() + e.accel.m));
    let ma = l - Matrix3::identity();
    let mg = (Matrix3::identity() + e.gyro.m) * q.transpose() - Matrix3::identity();
    let gs = e.gyro_g_sensitivity * q.transpose();
    let n = t.steps.len() as f64;
    let mean = |f: &dyn Fn(&strapcal::simulate::StepTruth) -> [f64; 3]| -> Vector3<f64> {
        t.steps
            .iter()
            .fold(Vector3::zeros(), |s, st| s + Vector3::from(f(st)))
            / n
    };
    let bg = e.gyro.bias + mean(&|s| s.gyro_drift_mean_rad_s);
    let ba = e.accel.bias + mean(&|s| s.accel_drift_mean_m_s2);
    let ax = ["x", "y", "z"];
    let mut v = Vec::new();
    for i in 0..3 {
        v.push((format!("gyro.bias.{}", ax[i]), bg[i]));
        v.push((format!("gyro.scale.{}", ax[i]), mg[(i, i)]));
        v.push((format!("accel.bias.{}", ax[i]), ba[i]));
        v.push((format!("accel.scale.{}", ax[i]), ma[(i, i)]));
        for j in 0..3 {
            if i != j {
                v.push((format!("gyro.cross.{}{}", ax[i], ax[j]), mg[(i, j)]));
                if j > i {
                    v.push((format!("accel.cross.{}{}", ax[i], ax[j]), ma[(i, j)]));
                }
            }
            v.push((format!("gyro.g_sensitivity.{}{}", ax[i], ax[j]), gs[(i, j)]));
        }
    }
    v
}

/// z-scores of every determined parameter of one session.
fn z_scores(preset: &str, seed: u64, g_sensitivity: bool) -> Vec<(String, f64)> {
    let n = 20 + (seed as usize * 7) % 21; // 20 … 40 positions
    let c = cfg(preset, seed, n);
    let (input, truth) = input_of(&c);
    let opts = FreeOptions {
        latitude_rad: Some(c.latitude_rad),
        g_sensitivity,
        ..FreeOptions::default()
    };
    let cal = calibrate_free(&input, &opts).unwrap();
    let exp = expected(&truth);
    cal.values
        .iter()
        .enumerate()
        .filter(|(i, _)| cal.determined[*i])
        .map(|(i, (name, v))| {
            let want = exp
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("no truth for {name}"))
                .1;
            let s = cal.covariance[(i, i)].sqrt();
            (name.clone(), (v - want) / s)
        })
        .collect()
}

fn coverage(preset: &str, g_sensitivity: bool) {
    let mut all = Vec::new();
    let want = if g_sensitivity { 30 } else { 21 };
    for seed in 0..200 {
        let z = z_scores(preset, seed, g_sensitivity);
        assert_eq!(
            z.len(),
            want,
            "{preset} seed {seed}: {} determined",
            z.len()
        );
        all.extend(z.into_iter().map(|(n, z)| (seed, n, z)));
    }
    let within1 = all.iter().filter(|(_, _, z)| z.abs() <= 1.0).count() as f64 / all.len() as f64;
    let beyond3: Vec<_> = all.iter().filter(|(_, _, z)| z.abs() > 3.0).collect();
    // Per parameter family, for the message.
    let mut fam = std::collections::BTreeMap::<String, (usize, usize)>::new();
    for (_, n, z) in &all {
        let k = n.rsplit_once('.').unwrap().0.to_string();
        let e = fam.entry(k).or_default();
        e.0 += usize::from(z.abs() <= 1.0);
        e.1 += 1;
    }
    eprintln!(
        "{preset}: {:.1} % within 1σ; {} beyond 3σ of {}; by family {:?}",
        100.0 * within1,
        beyond3.len(),
        all.len(),
        fam.iter()
            .map(|(k, (a, b))| format!("{k} {:.0}%", 100.0 * *a as f64 / *b as f64))
            .collect::<Vec<_>>()
    );
    assert!((0.61..=0.75).contains(&within1), "{preset}: {within1}");
    // 3σ: two-sided 0.27 % of the values (11 of 4200) expected; allow twice
    // that plus 5 for the Poisson spread.
    let allowed = (all.len() as f64 * 0.0027 * 2.0).ceil() as usize + 5;
    assert!(
        beyond3.len() <= allowed,
        "{preset}: {} beyond 3σ: {:?}",
        beyond3.len(),
        &beyond3[..beyond3.len().min(10)]
    );
}

/// Consumer MEMS gyros have a g-sensitivity of 0.1 °/s/g (the preset's
/// 1σ): during a 3 s motion it turns the predicted direction by up to
/// 5 mrad, ten times the noise, so the fit needs `--g-sensitivity` here.
#[test]
fn consumer_mems_sessions_are_covered_honestly() {
    coverage("consumer-mems", true);
}

/// The industrial preset's 1 °/h/g is below its noise: fitted without it.
#[test]
fn industrial_mems_sessions_are_covered_honestly() {
    coverage("industrial-mems", false);
}

#[test]
#[ignore]
fn diag() {
    for seed in 0..5 {
        let c = cfg("consumer-mems", seed, 30);
        let (input, _) = input_of(&c);
        let opts = FreeOptions {
            latitude_rad: Some(c.latitude_rad),
            ..FreeOptions::default()
        };
        let cal = calibrate_free(&input, &opts).unwrap();
        let g = cal.gyro.as_ref().unwrap();
        let d = cal.gyro_data.as_ref().unwrap();
        let ms: Vec<f64> = d
            .motions
            .iter()
            .map(|m| strapcal::calibrate::free::gyro::motion_sigma(d, m))
            .collect();
        eprintln!("seed {seed}: gyro chi2 {:.1} dof {} floor {:.2e} median motion σ {:.2e} arw {:.2e} dirσ {:.2e}; accel chi2 {:.1} dof {} floor {:.2e}", g.chi2, g.dof, g.motion_floor_rad, ms[ms.len()/2], d.arw_rad_sqrt_s, d.direction_sigma_rad[0], cal.accel.chi2, cal.accel.dof, cal.accel.noise_floor_m_s2);
    }
}
