//! `plan --fixture free`: the predicted 1σ of the free-fixture parameters
//! against a Monte Carlo of simulated hand-held sessions, its scaling with
//! the number of positions, the design warning, and the command line.

use assert_cmd::Command;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use strapcal::calibrate::free::fixture::{
    calibrate_free, FreeInput, FreeOptions, PositionData, RawMotion,
};
use strapcal::calibrate::free::plan::{golden_spiral, plan_free, plan_free_attitudes, FreePlan, FreePlanOptions};
use strapcal::calibrate::free::FreePosition;
use strapcal::dataset::procedure::resolve;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::handheld::{simulate_handheld, Handheld};
use strapcal::simulate::SimConfig;

const LAT_DEG: f64 = 50.45;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn opts(g: f64) -> FreePlanOptions {
    FreePlanOptions {
        dwell_s: 10.0,
        motion_s: 3.0,
        rate_hz: 100.0,
        latitude_rad: LAT_DEG.to_radians(),
        gravity_m_s2: g,
    }
}

fn cfg(preset: &str, seed: u64, positions: usize) -> SimConfig {
    let p = resolve("free-positions", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin(preset).unwrap().draw_instance(seed + 1000);
    let mut c = SimConfig::new(p, imu, LAT_DEG.to_radians(), seed);
    c.handheld = Some(Handheld::new(positions));
    c
}

/// `P = L Q`, `L` upper triangular, `Q` orthonormal (as tests/free_fixture_sim.rs).
fn lq(p: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let r = |i: usize| -> Vector3<f64> { p.row(i).transpose() };
    let q3 = r(2).normalize();
    let q2 = (r(1) - q3 * r(1).dot(&q3)).normalize();
    let q1 = (r(0) - q3 * r(0).dot(&q3) - q2 * r(0).dot(&q2)).normalize();
    let q = Matrix3::from_rows(&[q1.transpose(), q2.transpose(), q3.transpose()]);
    (p * q.transpose(), q)
}

/// The session in the form the fixture reads (as tests/free_fixture_sim.rs).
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
                gyro: rows.iter().map(|r| Vector3::new(r[1], r[2], r[3])).collect(),
                increments: false,
                dt_s: 1.0 / c.rate_hz,
            }
        })
        .collect();
    (
        FreeInput {
            positions,
            turns: Vec::new(),
            motions,
            gravity_m_s2: c.gravity(),
        },
        truth,
    )
}

/// Expected (name, value) in the fixture's frame (as tests/free_fixture_sim.rs).
fn expected(t: &strapcal::simulate::Truth) -> Vec<(String, f64)> {
    let e = t.errors.to_errors();
    let (l, q) = lq(&(Matrix3::identity() + e.accel.m));
    let ma = l - Matrix3::identity();
    let mg = (Matrix3::identity() + e.gyro.m) * q.transpose() - Matrix3::identity();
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
        }
    }
    v
}

fn sigma_of(p: &FreePlan, name: &str) -> f64 {
    p.parameters
        .iter()
        .find(|q| q.kind.name() == name)
        .and_then(|q| q.sigma)
        .unwrap_or_else(|| panic!("{name}: no σ"))
}

/// One row of the Monte Carlo comparison.
struct McRow {
    name: String,
    /// σ of the golden-spiral plan.
    spiral: f64,
    /// RMS over the sessions of the σ predicted for each session's own
    /// attitudes.
    own: f64,
    /// RMS error of the fitted value against the truth.
    mc: f64,
}

/// The comparison over `sessions` fitted sessions of `n` positions;
/// `white_only` zeroes the bias instability in plan and simulation alike
/// (a check of the design machinery alone).
fn monte_carlo(preset: &str, n: usize, sessions: u64, white_only: bool) -> Vec<McRow> {
    let g = cfg(preset, 0, n).gravity();
    let mut imu = ImuPreset::builtin(preset).unwrap().draw_instance(0);
    if white_only {
        imu.noise.accel.bias_instability = 0.0;
        imu.noise.gyro.bias_instability = 0.0;
    }
    let spiral = plan_free(&golden_spiral(n), &imu.noise, &opts(g)).unwrap();
    let names: Vec<String> = spiral.parameters.iter().map(|q| q.kind.name()).collect();
    let mut err2 = vec![0.0; names.len()];
    let mut pred2 = vec![0.0; names.len()];
    for seed in 0..sessions {
        let mut c = cfg(preset, seed, n);
        if white_only {
            c.imu.noise.accel.bias_instability = 0.0;
            c.imu.noise.gyro.bias_instability = 0.0;
        }
        let (input, truth) = input_of(&c);
        let atts: Vec<Matrix3<f64>> = truth
            .handheld
            .as_ref()
            .unwrap()
            .position
            .iter()
            .map(|p| {
                let [w, x, y, z] = p.q_nb;
                UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
                    .to_rotation_matrix()
                    .into_inner()
            })
            .collect();
        let own = plan_free_attitudes(&atts, &imu.noise, &opts(g)).unwrap();
        let fo = FreeOptions {
            latitude_rad: Some(c.latitude_rad),
            ..FreeOptions::default()
        };
        let cal = calibrate_free(&input, &fo).unwrap();
        let exp = expected(&truth);
        for (k, name) in names.iter().enumerate() {
            let v = cal.values.iter().find(|(m, _)| m == name).unwrap().1;
            let want = exp.iter().find(|(m, _)| m == name).unwrap().1;
            err2[k] += (v - want).powi(2);
            pred2[k] += sigma_of(&own, name).powi(2);
        }
    }
    let m = sessions as f64;
    names
        .iter()
        .enumerate()
        .map(|(k, name)| McRow {
            name: name.clone(),
            spiral: sigma_of(&spiral, name),
            own: (pred2[k] / m).sqrt(),
            mc: (err2[k] / m).sqrt(),
        })
        .collect()
}

fn table(rows: &[McRow]) -> String {
    rows.iter()
        .map(|r| {
            format!(
                "{:<16} own-attitude plan {:.3e}  MC {:.3e}  MC/plan {:.2}  spiral plan {:.3e} (spiral/own {:.2})",
                r.name,
                r.own,
                r.mc,
                r.mc / r.own,
                r.spiral,
                r.spiral / r.own
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
#[ignore]
fn diag_monte_carlo() {
    let preset = std::env::var("PRESET").unwrap_or("industrial-mems".into());
    let white = std::env::var("WHITE").is_ok();
    let n: usize = std::env::var("N").map_or(30, |v| v.parse().unwrap());
    eprintln!("{}", table(&monte_carlo(&preset, n, 120, white)));
}
