//! Simulated hand-held sessions for the free-fixture tests
//! (`tests/it/free_fixture_sim.rs`, `tests/it/plan_free.rs`): the config, the
//! session in the form `calibrate::free::fixture` reads, and the truth
//! carried into the fixture's frame.
//!
//! The truth comes from `truth.json`'s sensor errors, carried into the
//! free fixture's frame by a Gram–Schmidt factorisation written here:
//! the accelerometer's `I + M_a = L Q` with `L` upper triangular and `Q` a
//! rotation (the calibrated frame is `Q` times the simulator's body frame),
//! so the expected `M_a` is `L − I`, the expected gyro `M_g` is
//! `(I + M_g) Qᵀ − I` and the g-sensitivity `G Qᵀ`; the biases are the
//! constant biases plus the mean in-run drift the simulator recorded over
//! the positions (a common drift offset is part of this session's bias,
//! no fixture can tell them apart).

use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use strapcal::calibrate::free::fixture::{FreeInput, PositionData, RawMotion};
use strapcal::calibrate::free::FreePosition;
use strapcal::dataset::procedure::resolve;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::handheld::{simulate_handheld, Handheld};
use strapcal::simulate::SimConfig;

/// Site latitude of every simulated session, degrees.
pub const LAT_DEG: f64 = 50.45;

/// A hand-held session of `positions` attitudes of an instance of
/// `preset` (instance seed `seed + 1000`), session seed `seed`.
pub fn cfg(preset: &str, seed: u64, positions: usize) -> SimConfig {
    let p = resolve("free-positions", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin(preset)
        .unwrap()
        .draw_instance(seed + 1000);
    let mut c = SimConfig::new(p, imu, LAT_DEG.to_radians(), seed);
    c.handheld = Some(Handheld::new(positions));
    c
}

/// `P = L Q`, `L` upper triangular, `Q` orthonormal (rows from the last).
pub fn lq(p: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let r = |i: usize| -> Vector3<f64> { p.row(i).transpose() };
    let q3 = r(2).normalize();
    let q2 = (r(1) - q3 * r(1).dot(&q3)).normalize();
    let q1 = (r(0) - q3 * r(0).dot(&q3) - q2 * r(0).dot(&q2)).normalize();
    let q = Matrix3::from_rows(&[q1.transpose(), q2.transpose(), q3.transpose()]);
    (p * q.transpose(), q)
}

/// The session in the form the fixture reads, straight from the simulator
/// (positions at their true sample ranges, motions from the rows).
pub fn input_of(c: &SimConfig) -> (FreeInput, strapcal::simulate::Truth) {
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
pub fn expected(t: &strapcal::simulate::Truth) -> Vec<(String, f64)> {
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
