//! Hand-held sessions of the free-positions procedure
//! (`strapcal::simulate::handheld`): the detector finds every position,
//! same seed → same bytes, the static means agree with the true attitudes,
//! and the gyro samples of each motion carry the attitude to the next
//! position; the CLI refuses the table-only flags.
//!
//! Expected values come from `truth.json` (the attitudes the simulator
//! drew) and from kinematics written here (error correction by inversion
//! of the error model, quaternion integration of the gyro), not from the
//! simulator's own motion code.

use assert_cmd::Command;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use std::path::Path;
use strapcal::dataset::procedure::resolve;
use strapcal::dataset::{load, LoadOptions};
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::handheld::{
    draw_attitudes, simulate_handheld, Handheld, HandheldTruth, MIN_MOTION_ANGLE_DEG,
};
use strapcal::simulate::{write_dataset, SimConfig, Truth};

/// Earth rate, rad/s (WGS-84, as the simulator's documentation states).
const EARTH_RATE_RAD_S: f64 = 7.292115e-5;

fn cfg(preset: &str, seed: u64, positions: usize) -> SimConfig {
    let p = resolve("free-positions", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin(preset)
        .unwrap()
        .draw_instance(seed + 100);
    let mut c = SimConfig::new(p, imu, 50.45f64.to_radians(), seed);
    c.handheld = Some(Handheld::new(positions));
    c
}

fn options() -> LoadOptions<'static> {
    LoadOptions {
        strict: false,
        progress: None,
        grade: None,
    }
}

fn read_truth(dir: &Path) -> Truth {
    serde_json::from_slice(&std::fs::read(dir.join("truth.json")).unwrap()).unwrap()
}

fn m3(r: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| r[i][j])
}

fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// The accelerometer output corrected with the true constant errors:
/// `f = (I + M_a)⁻¹ (f̃ − b_a)` (the error model of docs/simulate.md solved
/// for the input).
fn correct_f(t: &Truth, f: &Vector3<f64>) -> Vector3<f64> {
    let e = &t.errors;
    let i_ma = Matrix3::identity() + m3(&e.accel_m);
    i_ma.try_inverse().unwrap() * (f - Vector3::from(e.accel_bias_m_s2))
}

/// The gyro output corrected: `ω = (I + M_g)⁻¹ (ω̃ − b_g − G_g f)`.
fn correct_w(t: &Truth, w: &Vector3<f64>, f: &Vector3<f64>) -> Vector3<f64> {
    let e = &t.errors;
    let i_mg = Matrix3::identity() + m3(&e.gyro_m);
    i_mg.try_inverse().unwrap()
        * (w - Vector3::from(e.gyro_bias_rad_s) - m3(&e.gyro_g_sensitivity_rad_s_per_m_s2) * f)
}

/// The truth of the step labelled `label`.
fn t_step<'a>(t: &'a Truth, label: &str) -> &'a strapcal::simulate::StepTruth {
    t.steps.iter().find(|s| s.label == label).unwrap()
}

fn quat(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// N in 20..40, consumer and industrial MEMS, several seeds: `dataset::load`
/// (what `strapcal inspect` runs) finds exactly N static positions, each
/// inside the true position's sample range and covering at least 95 % of
/// it (the detector's block edges lose at most a block at each end).
#[test]
fn detector_finds_every_position() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("consumer-mems", 1, 20),
        ("consumer-mems", 2, 27),
        ("consumer-mems", 3, 39),
        ("industrial-mems", 4, 23),
        ("industrial-mems", 5, 31),
        ("industrial-mems", 6, 40),
    ];
    for (i, (preset, seed, n)) in cases.into_iter().enumerate() {
        let mut c = cfg(preset, seed, n);
        // One case through gzip and increment output.
        if i == 5 {
            c.gzip = true;
            c.output = strapcal::dataset::manifest::OutputKind::Increment;
        }
        let dir = tmp.path().join(format!("s{i}"));
        write_dataset(&c, &dir, false, &[], &[], &mut |_| {}).unwrap();
        let ds = load(&dir.join("dataset.toml"), &options()).unwrap();
        let truth = read_truth(&dir);
        let hh = truth.handheld.as_ref().unwrap();
        assert_eq!(ds.steps.len(), n, "{preset} seed {seed} N {n}");
        assert_eq!(hh.position.len(), n);
        assert_eq!(hh.motion.len(), n - 1);
        for (s, p) in ds.steps.iter().zip(&hh.position) {
            let [a, b] = s.sample_range.unwrap();
            let [ta, tb] = p.sample_range;
            assert!(
                ta <= a && b <= tb,
                "{preset} {}: {a}..{b} outside {ta}..{tb}",
                p.label
            );
            assert!((b - a) as f64 >= 0.95 * (tb - ta) as f64, "{}", p.label);
            assert_eq!(s.average.label, p.label);
        }
    }
}

/// The same configuration written twice (library) gives byte-identical
/// files, plain and gzip; the CLI run twice in two folders with the same
/// `--out` name too (README.md included).
#[test]
fn same_seed_gives_identical_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    for gzip in [false, true] {
        let mut c = cfg("industrial-mems", 9, 12);
        c.gzip = gzip;
        let (a, b) = (
            tmp.path().join(format!("a{gzip}")),
            tmp.path().join(format!("b{gzip}")),
        );
        write_dataset(&c, &a, false, &[], &[], &mut |_| {}).unwrap();
        write_dataset(&c, &b, false, &[], &[], &mut |_| {}).unwrap();
        for f in [
            "dataset.toml",
            "truth.json",
            "imu-instance.toml",
            if gzip { "log.csv.gz" } else { "log.csv" },
        ] {
            assert_eq!(
                std::fs::read(a.join(f)).unwrap(),
                std::fs::read(b.join(f)).unwrap(),
                "{f}"
            );
        }
    }
    let mut outs = Vec::new();
    for run in ["r1", "r2"] {
        let cwd = tmp.path().join(run);
        std::fs::create_dir(&cwd).unwrap();
        Command::cargo_bin("strapcal")
            .unwrap()
            .current_dir(&cwd)
            .args([
                "--quiet",
                "simulate",
                "--procedure",
                "free-positions",
                "--positions",
                "6",
                "--imu",
                "consumer-mems",
                "--latitude-deg",
                "48.1",
                "--seed",
                "4",
                "--out",
                "out",
                "--gzip",
            ])
            .assert()
            .success();
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(cwd.join("out"))
            .unwrap()
            .map(|e| {
                let p = e.unwrap().path();
                (
                    p.file_name().unwrap().to_string_lossy().into_owned(),
                    std::fs::read(&p).unwrap(),
                )
            })
            .collect();
        files.sort();
        outs.push(files);
    }
    let names: Vec<&str> = outs[0].iter().map(|(n, _)| n.as_str()).collect();
    // N = 6 < 9: the procedure is written with min_positions = 6.
    assert_eq!(
        names,
        [
            "README.md",
            "dataset.toml",
            "imu-instance.toml",
            "log.csv.gz",
            "procedure.toml",
            "truth.json"
        ]
    );
    assert_eq!(outs[0], outs[1]);
}

/// Each detected step's mean specific force, corrected with the true
/// constant errors, points along the true up direction of `truth.json`
/// within 3 mrad and has the length g within 0.3 %. What is left is the
/// in-run drift (not a constant error: the bias-instability Gauss–Markov
/// states start stationary, so a consumer MEMS unit carries ≈ 7e-3 m/s²,
/// 0.7 mrad, of realised accelerometer drift; `truth.json` records its mean
/// per position) and white noise (consumer VRW 0.235 m/s/√h over 10 s:
/// 1.2e-3 m/s² per axis, 0.13 mrad).
///
/// Then, sharper: the mean of the true position's samples (computed here
/// from the in-memory rows) corrected also with the realised drift mean
/// equals g·up to within 5σ of the white noise per axis
/// (σ = N/√dwell from the truth's noise model).
#[test]
fn static_means_match_true_attitudes() {
    let tmp = tempfile::tempdir().unwrap();
    for (preset, seed, n) in [("consumer-mems", 11, 24), ("industrial-mems", 12, 21)] {
        let dir = tmp.path().join(preset);
        write_dataset(&cfg(preset, seed, n), &dir, false, &[], &[], &mut |_| {}).unwrap();
        let ds = load(&dir.join("dataset.toml"), &options()).unwrap();
        let truth = read_truth(&dir);
        let hh = truth.handheld.as_ref().unwrap();
        let g = truth.site.gravity_m_s2;
        let mut worst = 0.0f64;
        for (s, p) in ds.steps.iter().zip(&hh.position) {
            let f = correct_f(&truth, &s.average.f_m_s2);
            let up = Vector3::from(p.up_body);
            // The truth's own consistency: up_body is the third row of R(q_nb).
            let r = quat(&p.q_nb).to_rotation_matrix().into_inner();
            assert!((r.row(2).transpose() - up).norm() < 1e-12);
            let ang = angle_between(&f, &up);
            worst = worst.max(ang);
            assert!(ang < 1e-3, "{preset} {}: {ang:e} rad", p.label);
            assert!(
                (f.norm() / g - 1.0).abs() < 1e-3,
                "{preset} {}: |f| {}",
                p.label,
                f.norm()
            );
        }
        eprintln!("{preset}: worst angle {worst:.3e} rad");
        // Drift removed, from the samples themselves.
        let hs = simulate_handheld(&cfg(preset, seed, n)).unwrap();
        let t = &hs.session.truth;
        let hh = t.handheld.as_ref().unwrap();
        let sigma = t.noise.accel.white / hh.dwell_s.sqrt();
        let mut worst = 0.0f64;
        for (p, st) in hh.position.iter().zip(&t.steps) {
            let rows = &hs.rows[p.sample_range[0] as usize..p.sample_range[1] as usize];
            let mean = rows
                .iter()
                .map(|r| Vector3::new(r[4], r[5], r[6]))
                .sum::<Vector3<f64>>()
                / rows.len() as f64;
            let f = correct_f(t, &(mean - Vector3::from(st.accel_drift_mean_m_s2)));
            let d = (f - Vector3::from(p.up_body) * g).amax() / sigma;
            worst = worst.max(d);
            assert!(d < 5.0, "{preset} {}: {d} σ", p.label);
        }
        eprintln!("{preset}: drift removed, worst {worst:.2} σ");
    }
}

/// The attitude of position k carried through motion k by the corrected
/// gyro samples (Earth rate removed, one quaternion update per sample with
/// the exact exponential of the sample's rotation vector) reaches position
/// k+1: the gravity direction within 0.05° (and the whole attitude too).
/// The gyro is corrected with the true constant errors and the realised
/// in-run drift, taken as the mean of the drift means `truth.json` gives
/// for the two positions around the motion (a consumer unit's realised
/// drift is ≈ 2e-4 rad/s, 0.035° over 3 s, so it must be removed). Left:
/// white noise (consumer ARW 0.3°/√h over 3 s → 0.009°) and the drift's
/// change within the motion.
#[test]
fn motions_carry_the_attitude_to_the_next_position() {
    for (preset, seed, n) in [("consumer-mems", 21, 20), ("industrial-mems", 22, 20)] {
        let c = cfg(preset, seed, n);
        let s = simulate_handheld(&c).unwrap();
        let truth = &s.session.truth;
        let hh: &HandheldTruth = truth.handheld.as_ref().unwrap();
        let dt = 1.0 / truth.rate_hz;
        let phi = truth.site.latitude_deg.to_radians();
        let w_n = Vector3::new(0.0, phi.cos(), phi.sin()) * EARTH_RATE_RAD_S;
        let label_index = |l: &str| hh.position.iter().position(|p| p.label == l).unwrap();
        let (mut worst_up, mut worst_att) = (0.0f64, 0.0f64);
        for m in &hh.motion {
            let from = &hh.position[label_index(&m.from)];
            let to = &hh.position[label_index(&m.to)];
            assert_eq!(m.sample_range[0], from.sample_range[1]);
            assert_eq!(m.sample_range[1], to.sample_range[0]);
            // Truth consistency: the recorded angle is the relative rotation's.
            let rel = quat(&from.q_nb).inverse() * quat(&to.q_nb);
            assert!((rel.angle() - m.angle_rad).abs() < 1e-9);
            assert!(m.angle_rad >= MIN_MOTION_ANGLE_DEG.to_radians());
            let gyro_drift = (Vector3::from(t_step(truth, &m.from).gyro_drift_mean_rad_s)
                + Vector3::from(t_step(truth, &m.to).gyro_drift_mean_rad_s))
                / 2.0;
            let mut q = quat(&from.q_nb);
            for row in &s.rows[m.sample_range[0] as usize..m.sample_range[1] as usize] {
                let f = correct_f(truth, &Vector3::new(row[4], row[5], row[6]));
                let w = correct_w(
                    truth,
                    &(Vector3::new(row[1], row[2], row[3]) - gyro_drift),
                    &f,
                );
                let w_nb = w - q.to_rotation_matrix().into_inner().transpose() * w_n;
                q *= UnitQuaternion::from_scaled_axis(w_nb * dt);
            }
            let r = q.to_rotation_matrix().into_inner();
            let up_pred: Vector3<f64> = r.row(2).transpose();
            let e_up = angle_between(&up_pred, &Vector3::from(to.up_body)).to_degrees();
            let e_att = q.angle_to(&quat(&to.q_nb)).to_degrees();
            worst_up = worst_up.max(e_up);
            worst_att = worst_att.max(e_att);
            assert!(e_up < 0.05, "{preset} {} → {}: {e_up}°", m.from, m.to);
            assert!(e_att < 0.05, "{preset} {} → {}: {e_att}°", m.from, m.to);
        }
        eprintln!("{preset}: worst up {worst_up:.4}°, attitude {worst_att:.4}°");
    }
}

/// The attitudes are uniform rotations: over 3000 draws the body up
/// direction has mean 0 (σ of a mean component √(1/3/3000) = 0.011; 5σ)
/// and each component's mean square 1/3 (σ ≈ 0.0055; 5σ).
#[test]
fn attitudes_are_uniform_rotations() {
    let qs = draw_attitudes(77, 3000);
    let ups: Vec<Vector3<f64>> = qs
        .iter()
        .map(|q| q.to_rotation_matrix().into_inner().row(2).transpose())
        .collect();
    let n = ups.len() as f64;
    let mean: Vector3<f64> = ups.iter().sum::<Vector3<f64>>() / n;
    assert!(mean.amax() < 0.055, "{mean}");
    for c in 0..3 {
        let ms = ups.iter().map(|u| u[c] * u[c]).sum::<f64>() / n;
        assert!((ms - 1.0 / 3.0).abs() < 0.028, "{c}: {ms}");
    }
}

/// Table-only flags with `--positions`, `--motion-s` without it, a table
/// procedure with `--positions` and free-positions without it: exit 2, one
/// line naming the flag, nothing written.
#[test]
fn cli_refuses_table_flags_in_a_handheld_session() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let base = [
        "simulate",
        "--imu",
        "industrial-mems",
        "--latitude-deg",
        "50",
        "--out",
        out.to_str().unwrap(),
    ];
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--up",
                "+x",
            ],
            "--up",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--table-tilt-arcsec",
                "1,1",
            ],
            "--table-tilt-arcsec",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--heading-offset-deg",
                "0",
            ],
            "--heading-offset-deg",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--mount-arcsec",
                "1,2,3",
            ],
            "--mount-arcsec",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--heading-error-arcsec",
                "5",
            ],
            "--heading-error-arcsec",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--placement-error-deg",
                "2",
            ],
            "--placement-error-deg",
        ),
        (
            &["--procedure", "free-positions", "--positions", "0"],
            "--positions",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--motion-s",
                "0",
            ],
            "--motion-s",
        ),
        (
            &[
                "--procedure",
                "free-positions",
                "--positions",
                "10",
                "--dwell-s",
                "0.01",
            ],
            "--dwell-s",
        ),
        (
            &["--procedure", "tumble-24", "--motion-s", "3"],
            "--motion-s",
        ),
        (
            &["--procedure", "tumble-24", "--positions", "10"],
            "--positions",
        ),
        (&["--procedure", "free-positions"], "--positions"),
    ];
    for (args, flag) in cases {
        let o = Command::cargo_bin("strapcal")
            .unwrap()
            .args(base)
            .args(*args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(&format!("'{flag}'")), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

/// `--json` of a hand-held session: mode, positions, dwell, motion
/// duration and one entry per motion with the true angle; `strapcal
/// inspect` of the written folder finds the positions.
#[test]
fn cli_json_and_inspect() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hh");
    let o = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "--quiet",
            "simulate",
            "--procedure",
            "free-positions",
            "--positions",
            "12",
            "--imu",
            "consumer-mems",
            "--latitude-deg",
            "50",
            "--seed",
            "3",
            "--dwell-s",
            "8",
            "--motion-s",
            "2.5",
            "--rate-hz",
            "200",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["mode"], "handheld");
    assert_eq!(j["positions"], 12);
    assert_eq!(j["dwell_s"], 8.0);
    assert_eq!(j["motion_s"], 2.5);
    assert_eq!(j["steps"].as_array().unwrap().len(), 12);
    let motions = j["motions"].as_array().unwrap();
    assert_eq!(motions.len(), 11);
    let truth = read_truth(&out);
    let hh = truth.handheld.unwrap();
    for (m, t) in motions.iter().zip(&hh.motion) {
        assert_eq!(m["samples"], 500);
        assert!((m["angle_deg"].as_f64().unwrap() - t.angle_rad.to_degrees()).abs() < 1e-9);
    }
    assert_eq!(j["samples"], 12 * 1600 + 11 * 500);
    let o = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["--quiet", "inspect", "--json"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        d["dataset"]["detection"]["statics"]
            .as_array()
            .unwrap()
            .len(),
        12,
        "{d}"
    );
}

/// `SimConfig::from_truth` rebuilds a hand-held session: the same
/// attitudes and motions, and the same samples up to the instance file's
/// 12-digit rounding of the constant errors (1e-9 relative).
#[test]
fn from_truth_rebuilds_the_session() {
    let a = simulate_handheld(&cfg("industrial-mems", 31, 6)).unwrap();
    let c = SimConfig::from_truth(&a.session.truth).unwrap();
    assert_eq!(c.handheld, Some(Handheld::new(6)));
    let b = simulate_handheld(&c).unwrap();
    let (ha, hb) = (
        a.session.truth.handheld.as_ref().unwrap(),
        b.session.truth.handheld.as_ref().unwrap(),
    );
    assert_eq!(ha.position, hb.position);
    assert_eq!(a.session.truth.procedure_ref, b.session.truth.procedure_ref);
    assert_eq!(a.rows.len(), b.rows.len());
    for (x, y) in a.rows.iter().zip(&b.rows) {
        for c in 0..7 {
            assert!(
                (x[c] - y[c]).abs() <= 1e-9 * (1.0 + x[c].abs()),
                "{x:?} {y:?}"
            );
        }
    }
}
