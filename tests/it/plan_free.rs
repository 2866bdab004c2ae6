//! `plan --fixture free`: the predicted 1σ of the free-fixture parameters
//! against a Monte Carlo of simulated hand-held sessions, its scaling with
//! the number of positions, the design warning, and the command line.

use crate::support::{json, root, strapcal};

use crate::handheld_support::{cfg, expected, input_of, LAT_DEG};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use strapcal::calibrate::free::fixture::{calibrate_free, FreeOptions};
use strapcal::calibrate::free::plan::{
    golden_spiral, plan_free, plan_free_attitudes, FreePlan, FreePlanOptions,
};
use strapcal::sensor::imu::ImuPreset;

fn opts(g: f64) -> FreePlanOptions {
    FreePlanOptions {
        dwell_s: 10.0,
        motion_s: 3.0,
        rate_hz: 100.0,
        latitude_rad: LAT_DEG.to_radians(),
        gravity_m_s2: g,
    }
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
            let v = cal
                .estimates
                .iter()
                .find(|e| e.name == *name)
                .unwrap()
                .value;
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

/// (1) The prediction against the scatter of 120 fitted hand-held sessions
/// of 30 positions (industrial MEMS, 10 s dwell, 3 s motions, 100 Hz,
/// latitude 50.45°), each session predicted for its own (random) attitudes.
///
/// White noise only (bias instability zeroed in plan and simulation): the
/// Monte Carlo RMS error of every parameter is within 25 % of the
/// prediction (measured 0.79 … 1.12; the RMS of 120 draws scatters by
/// ≈ 6.5 %). With the preset's bias instability the sessions scatter more
/// than the plan's independent 0.664 B floor per position says (measured
/// MC/plan 1.01 … 1.56; the simulator's Gauss–Markov sum varies between
/// positions over the 6.5-minute session by more than its Allan floor), so
/// only a looser band is asserted there. The golden-spiral plan itself
/// predicts 0.7 … 0.85 of the random-attitude σ (1.25 for gyro.cross.zx/zy):
/// an even set is a better design than random attitudes.
#[test]
fn prediction_agrees_with_monte_carlo() {
    let rows = monte_carlo("industrial-mems", 30, 120, true);
    let t = table(&rows);
    eprintln!("white noise only:\n{t}");
    for r in &rows {
        let q = r.mc / r.own;
        assert!(
            (0.75..=1.25).contains(&q),
            "{}: MC/plan {q:.2}\n{t}",
            r.name
        );
    }
    let rows = monte_carlo("industrial-mems", 30, 120, false);
    let t = table(&rows);
    eprintln!("preset noise:\n{t}");
    for r in &rows {
        let q = r.mc / r.own;
        assert!((0.8..=1.8).contains(&q), "{}: MC/plan {q:.2}\n{t}", r.name);
        let s = r.spiral / r.own;
        assert!(
            (0.6..=1.4).contains(&s),
            "{}: spiral/own {s:.2}\n{t}",
            r.name
        );
    }
}

/// (2) σ shrink about as 1/√N: N = 12 against N = 48 (ratio 2 expected for
/// the accelerometer and the gyro bias; the gyro has 11 against 47
/// motions, √(47/11) = 2.07).
#[test]
fn sigmas_shrink_as_one_over_root_n() {
    let imu = ImuPreset::builtin("industrial-mems")
        .unwrap()
        .draw_instance(0);
    let a = plan_free(&golden_spiral(12), &imu.noise, &opts(9.81)).unwrap();
    let b = plan_free(&golden_spiral(48), &imu.noise, &opts(9.81)).unwrap();
    let ratios: Vec<(String, f64)> = a
        .parameters
        .iter()
        .zip(&b.parameters)
        .map(|(p, q)| (p.kind.name(), p.sigma.unwrap() / q.sigma.unwrap()))
        .collect();
    eprintln!("{ratios:.2?}");
    let mut log_gyro = Vec::new();
    for (n, r) in &ratios {
        if n.starts_with("accel.") || n.starts_with("gyro.bias") {
            assert!((1.8..=2.2).contains(r), "{n}: σ12/σ48 = {r:.2}");
        } else {
            // Twelve positions give a less even set of motion axes than 48.
            assert!((1.4..=4.0).contains(r), "{n}: σ12/σ48 = {r:.2}");
            log_gyro.push(r.ln());
        }
    }
    let gm = (log_gyro.iter().sum::<f64>() / log_gyro.len() as f64).exp();
    assert!(
        (1.7..=2.8).contains(&gm),
        "gyro scale/cross geometric mean {gm:.2}"
    );
}

/// (3) Directions in the x–y plane: the design check names ±z, and the
/// z bias, z scale and the two angles of the z axis are not observable.
#[test]
fn planar_directions_warn_naming_the_missing_axis() {
    let u: Vec<Vector3<f64>> = (0..12)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            Vector3::new(a.cos(), a.sin(), 0.0)
        })
        .collect();
    let imu = ImuPreset::builtin("industrial-mems")
        .unwrap()
        .draw_instance(0);
    let p = plan_free(&u, &imu.noise, &opts(9.81)).unwrap();
    assert!(
        p.warnings.iter().any(|w| w.contains("±z")),
        "{:?}",
        p.warnings
    );
    for q in &p.parameters {
        let missing = [
            "accel.bias.z",
            "accel.scale.z",
            "accel.cross.xz",
            "accel.cross.yz",
        ];
        let n = q.kind.name();
        assert_eq!(q.observable, !missing.contains(&n.as_str()), "{n}");
        if q.observable {
            assert!(
                q.sigma.unwrap().is_finite() && q.sigma.unwrap() < 1e-2,
                "{n}"
            );
        }
    }
    assert!(p.accel.rank < 9);
}

/// (4) The command line: fields of the JSON document, and bad flags.
#[test]
fn cli_free_plan_json_and_errors() {
    let out = strapcal()
        .args([
            "plan",
            "--fixture",
            "free",
            "--positions",
            "24",
            "--imu",
            "consumer-mems",
            "--json",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out.stdout);
    assert_eq!(v["format"], "strapcal-plan");
    assert_eq!(v["fixture"], "free");
    assert_eq!(v["positions"], 24);
    assert_eq!(v["motions"], 23);
    assert_eq!(v["dwell_s"], 10.0);
    assert_eq!(v["motion_s"], 3.0);
    assert_eq!(v["accel_rank"], 9);
    assert_eq!(v["gyro_rank"], 9);
    assert!(v["accel_condition"].as_f64().unwrap() >= 1.0);
    assert!(v["gyro_condition"].as_f64().unwrap() >= 1.0);
    assert_eq!(v["warnings"].as_array().unwrap().len(), 0);
    let params = v["parameters"].as_array().unwrap();
    let names: Vec<&str> = params.iter().map(|p| p["name"].as_str().unwrap()).collect();
    let want = strapcal::calibrate::free::fixture::sensor_param_names(true);
    assert_eq!(names, want.iter().map(String::as_str).collect::<Vec<_>>());
    for p in params {
        assert_eq!(p["observable"], true);
        for f in ["unit", "display_unit"] {
            assert!(p[f].is_string());
        }
        let (s, d) = (
            p["expected_sigma"].as_f64().unwrap(),
            p["expected_sigma_display"].as_f64().unwrap(),
        );
        assert!(s > 0.0 && d > 0.0, "{p}");
    }
    // Bad flags: exit 2, naming the flag.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("up.csv");
    std::fs::write(&bad, "x,y,z\n0,0,1\n1,0,oops\n").unwrap();
    let bad_s = bad.to_str().unwrap();
    for (args, needle) in [
        (vec!["--fixture", "free", "--positions", "0"], "--positions"),
        (
            vec!["--procedure", "tumble-24", "--positions", "12"],
            "--positions",
        ),
        (vec!["--fixture", "free"], "--positions"),
        (
            vec!["--fixture", "free", "--positions", "12", "--motion-s", "0"],
            "--motion-s",
        ),
        (
            vec!["--fixture", "free", "--positions", "12", "--dwell-s", "-1"],
            "--dwell-s",
        ),
        (
            vec![
                "--fixture",
                "free",
                "--positions",
                "12",
                "--procedure",
                "tumble-24",
            ],
            "--procedure",
        ),
        (
            vec!["--fixture", "free", "--positions-file", bad_s],
            "up.csv:3:3",
        ),
        (
            vec!["--fixture", "wobbly", "--positions", "12"],
            "--fixture",
        ),
    ] {
        let out = strapcal()
            .arg("plan")
            .args(&args)
            .args(["--imu", "consumer-mems"])
            .current_dir(root())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // A positions file with a header.
    let good = dir.path().join("good.csv");
    let rows: String = golden_spiral(12)
        .iter()
        .map(|u| format!("{},{},{}\n", 2.0 * u.x, 2.0 * u.y, 2.0 * u.z))
        .collect();
    std::fs::write(&good, format!("# up directions\nx,y,z\n{rows}")).unwrap();
    let out = strapcal()
        .args([
            "plan",
            "--fixture",
            "free",
            "--imu",
            "consumer-mems",
            "--json",
            "--positions-file",
        ])
        .arg(&good)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let from_file = json(&out.stdout);
    let out = strapcal()
        .args([
            "plan",
            "--fixture",
            "free",
            "--imu",
            "consumer-mems",
            "--json",
            "--positions",
            "12",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    let spiral = json(&out.stdout);
    // The same directions (scaled by 2, normalised again): the same σ to
    // rounding.
    let (pf, ps) = (
        from_file["parameters"].as_array().unwrap(),
        spiral["parameters"].as_array().unwrap(),
    );
    assert_eq!(pf.len(), ps.len());
    for (a, b) in pf.iter().zip(ps) {
        let (x, y) = (
            a["expected_sigma"].as_f64().unwrap(),
            b["expected_sigma"].as_f64().unwrap(),
        );
        assert!((x - y).abs() <= 1e-6 * y, "{}: {x} vs {y}", a["name"]);
    }
}
