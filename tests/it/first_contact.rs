//! First contact with new data (the first-contact issue): terms the data
//! did not determine are held and never applied, the free fixture starts
//! from datasheet values, consumer parts are judged by their datasheets,
//! and latitude commands notice a gyro that does not see the Earth turn.
//!
//! Expected values come from outside the code under test: the simulator's
//! truth and its own averages (the corrected gyro must be raw − bias, the
//! identity a held scale means), imu_tk's initial guesses for its Xsens
//! recording (1/400 m/s² and 1/6258 rad/s per count, offset 32768, from
//! imu_tk's `test_imu_calib.cpp`) and the thresholds; the MPU-6050
//! datasheet (InvenSense PS-MPU-6000A-00 rev. 3.4, table 6.1: initial
//! zero-rate output tolerance ±20 °/s) for the consumer tolerance.

use crate::external::external;
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn strapcal() -> Command {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.arg("--quiet");
    c
}

fn ok(c: &mut Command) -> (String, String) {
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    (String::from_utf8_lossy(&out.stdout).into_owned(), stderr)
}

fn simulate(dir: &Path, args: &[&str]) -> PathBuf {
    let out = dir.join("ds");
    ok(strapcal().arg("simulate").args(args).arg("--out").arg(&out));
    out
}

fn param<'a>(cal: &'a Value, name: &str) -> &'a Value {
    cal["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap_or_else(|| panic!("no parameter {name}"))
}

/// A consumer-MEMS six-position session (60 s faces, no turn): the Earth
/// rate is the only rotation the gyro sees, so its scale and cross terms
/// are undetermined; they are held at 0 with their reason, `apply` leaves
/// them uncorrected (corrected gyro = raw − bias), and a spec on them is
/// NOT DETERMINED.
#[test]
fn consumer_six_position_holds_the_gyro_scale() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = simulate(
        tmp.path(),
        &[
            "--imu",
            "consumer-mems",
            "--procedure",
            "six-position",
            "--latitude-deg",
            "50.45",
            "--dwell-s",
            "60",
            "--seed",
            "3",
        ],
    );
    let cal_path = tmp.path().join("cal.json");
    let (text, _) = ok(strapcal()
        .args(["calibrate", "--model", "full", "--out"])
        .arg(&cal_path)
        .arg(&ds));
    assert!(text.contains("NOT DETERMINED"), "{text}");
    assert!(text.contains("gyro scale needs rotations"), "{text}");
    let cal: Value = serde_json::from_str(&std::fs::read_to_string(&cal_path).unwrap()).unwrap();
    for a in ["x", "y", "z"] {
        let p = param(&cal, &format!("gyro.scale.{a}"));
        assert_eq!(p["determined"], false, "{p}");
        assert_eq!(p["value"], 0.0, "{p}");
        let u = &p["undetermined"];
        // The σ it would have had is far above the 1 % limit (MEMS scale
        // range 3 %, one third of it).
        assert!(u["sigma_if_fitted"].as_f64().unwrap() > 0.01, "{p}");
        assert!((u["sigma_limit"].as_f64().unwrap() - 0.01).abs() < 1e-12);
        assert!(u["reason"].as_str().unwrap().contains("turn"), "{p}");
        // The bias is determined.
        assert!(param(&cal, &format!("gyro.bias.{a}"))
            .get("determined")
            .is_none());
    }
    for c in ["xy", "xz", "yx", "yz", "zx", "zy"] {
        assert_eq!(param(&cal, &format!("gyro.cross.{c}"))["determined"], false);
    }
    // apply: the corrected gyro is the raw mean minus the bias.
    let out = tmp.path().join("corrected");
    let (_, err) = ok(strapcal()
        .arg("apply")
        .arg(&ds)
        .arg("--calibration")
        .arg(&cal_path)
        .arg("--averages-only")
        .arg("--out")
        .arg(&out));
    assert_eq!(
        err.matches("left uncorrected").count(),
        1,
        "said once: {err}"
    );
    let raw = strapcal::dataset::load(&ds, &Default::default()).unwrap();
    let corrected = strapcal::dataset::load(&out, &Default::default()).unwrap();
    let bias: Vec<f64> = ["x", "y", "z"]
        .iter()
        .map(|a| {
            param(&cal, &format!("gyro.bias.{a}"))["value"]
                .as_f64()
                .unwrap()
        })
        .collect();
    for (r, c) in raw.averages().iter().zip(corrected.averages()) {
        for (i, b) in bias.iter().enumerate() {
            let want = r.omega_rad_s[i] - b;
            let got = c.omega_rad_s[i];
            // The averages CSV carries 13 significant digits.
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1e-3),
                "{}: {got} vs {want}",
                r.label
            );
        }
    }
    // A spec on the gyro scale: NOT DETERMINED, never FAIL.
    let file = strapcal::calibrate::file::CalibrationFile::from_path(&cal_path).unwrap();
    let spec = strapcal::report::spec::Spec::from_toml_str(
        "[gyro]\nscale_ppm = 1000\nbias_deg_h = 36000\n",
        Path::new("spec.toml"),
    )
    .unwrap();
    let r = strapcal::report::spec::evaluate(&spec, Some(&file), None, &[]);
    let json = serde_json::to_value(&r).unwrap();
    let lines = json["lines"].as_array().unwrap();
    let scale: Vec<&Value> = lines
        .iter()
        .filter(|l| {
            l["parameter"]
                .as_str()
                .is_some_and(|n| n.starts_with("gyro.scale"))
        })
        .collect();
    assert_eq!(scale.len(), 3, "{json}");
    for l in scale {
        assert_eq!(l["verdict"], "NOT DETERMINED", "{l}");
    }
}

/// Hand-held holds confined to one plane (gravity never near x): the
/// accelerometer's x scale is not determined, and the free fixture says
/// so as an input error naming the axis — never a calibration whose σ is
/// larger than the range.
#[test]
fn free_fixture_on_planar_holds_names_the_missing_axis() {
    use nalgebra::Vector3;
    use strapcal::calibrate::free::fixture::{
        calibrate_free, FreeInput, FreeOptions, PositionData,
    };
    use strapcal::calibrate::free::FreePosition;
    let g = 9.80665;
    let sem = Vector3::repeat(2e-4);
    // 14 attitudes in the y–z plane, gravity at angles 2π k/14 (the
    // accelerometer reads an exact |f| = g: only the design is at fault).
    let positions: Vec<PositionData> = (0..14)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 14.0 + 0.1;
            let f = Vector3::new(0.0, g * a.cos(), g * a.sin());
            PositionData {
                label: format!("p{k}"),
                accel: FreePosition::from_mean(f, sem).unwrap(),
                f_sem_m_s2: sem,
                omega: None,
                duration_s: 5.0,
                sample_range: None,
            }
        })
        .collect();
    let input = FreeInput {
        positions,
        turns: Vec::new(),
        motions: Vec::new(),
        gravity_m_s2: g,
    };
    for holdout in [false, true] {
        let opts = FreeOptions {
            holdout,
            ..FreeOptions::default()
        };
        match calibrate_free(&input, &opts) {
            Err(e @ strapcal::Error::Input { .. }) => {
                let m = e.to_string();
                assert!(m.contains("x axis"), "{m}");
                assert!(m.contains("not determine"), "{m}");
            }
            Err(e) => panic!("holdout {holdout}: not an input error: {e}"),
            Ok(c) => {
                // Held terms are allowed; a determined term with σ above its
                // range is not.
                let t = opts.tolerances;
                for e in &c.estimates {
                    if let (Some(k), Some(s)) = (e.kind(), e.sigma) {
                        assert!(s <= t.sigma_limit(k).unwrap(), "{k:?}: σ {s}");
                    }
                }
            }
        }
    }
}

/// imu_tk's own initial guesses for its Xsens recording (1/400 m/s² and
/// 1/6258 rad/s per count; the true scales are near 1/414 and 1/4770, so
/// the gyro's is 24 % off) reach the same calibration as the datasheet-
/// accurate scales: every parameter of the counts → SI map within 0.1σ,
/// |f| − g RMS ≤ 1.05 mm/s², all 37 motions used.
#[test]
fn xsens_from_imu_tk_initial_guesses() {
    let Some(ext) = external("imutk_xsens") else {
        return;
    };
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers/imutk_xsens");
    let text = std::fs::read_to_string(good.join("dataset.toml")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (s_gyro_good, s_acc_good) = (1.0 / 4770.0, 1.0 / 414.0);
    let (s_gyro, s_acc) = (1.0 / 6258.0, 1.0 / 400.0);
    let guessed: String = text
        .lines()
        .map(|l| {
            if l.starts_with("counts_scale = 2.0964") {
                format!("counts_scale = {s_gyro:e}")
            } else if l.starts_with("counts_scale = 2.4154") {
                format!("counts_scale = {s_acc:e}")
            } else if let Some(rest) =
                l.strip_prefix("file = \"../../../../../shared/external/imutk_xsens/")
            {
                format!("file = \"{}/{rest}", ext.display())
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(guessed.contains(&format!("{s_gyro:e}")) && guessed.contains(&format!("{s_acc:e}")));
    std::fs::write(tmp.path().join("dataset.toml"), guessed).unwrap();
    let run = |m: &Path| -> Value {
        let (out, _) = ok(strapcal()
            .args(["calibrate", "--fixture", "free", "--json"])
            .arg(m));
        serde_json::from_str(&out).unwrap()
    };
    let a = run(&good);
    let b = run(tmp.path());
    assert_eq!(b["positions"].as_array().unwrap().len(), 38);
    assert_eq!(b["motions"].as_array().unwrap().len(), 37);
    let rms = b["accel_fit"]["norm_rms_m_s2"].as_f64().unwrap();
    assert!(rms <= 1.05e-3, "{rms}");
    // The counts → SI map of each triad: x = s (I + M)⁻¹ c − (I + M)⁻¹ b.
    let map = |d: &Value, triad: &str, s: f64| {
        let cal = &d["calibration"];
        let ax = ["x", "y", "z"];
        let mut m = nalgebra::Matrix3::<f64>::identity();
        let mut sig = nalgebra::Matrix3::<f64>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let name = if i == j {
                    format!("{triad}.scale.{}", ax[i])
                } else {
                    format!("{triad}.cross.{}{}", ax[i], ax[j])
                };
                if let Some(p) = cal["parameters"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|p| p["name"] == name.as_str())
                {
                    m[(i, j)] += p["value"].as_f64().unwrap();
                    sig[(i, j)] = p["sigma"].as_f64().unwrap();
                }
            }
        }
        let b = nalgebra::Vector3::from_fn(|i, _| {
            param(cal, &format!("{triad}.bias.{}", ax[i]))["value"]
                .as_f64()
                .unwrap()
        });
        let sb = nalgebra::Vector3::from_fn(|i, _| {
            param(cal, &format!("{triad}.bias.{}", ax[i]))["sigma"]
                .as_f64()
                .unwrap()
        });
        let inv = m.try_inverse().unwrap();
        (inv * s, inv * b, sig, sb)
    };
    for (triad, sg, sb) in [("gyro", s_gyro_good, s_gyro), ("accel", s_acc_good, s_acc)] {
        let (ga, ha, sig, sbias) = map(&a, triad, sg);
        let (gb, hb, _, _) = map(&b, triad, sb);
        for i in 0..3 {
            for j in 0..3 {
                let d = (gb[(i, j)] - ga[(i, j)]).abs() / sg;
                if sig[(i, j)] > 0.0 {
                    assert!(
                        d <= 0.1 * sig[(i, j)],
                        "{triad} ({i},{j}): {d} vs σ {}",
                        sig[(i, j)]
                    );
                } else {
                    // Terms zero by the frame's definition.
                    assert!(d < 1e-9, "{triad} ({i},{j}): {d}");
                }
            }
            let d = (hb[i] - ha[i]).abs();
            assert!(
                d <= 0.1 * sbias[i],
                "{triad} bias {i}: {d} vs σ {}",
                sbias[i]
            );
        }
    }
}

/// A consumer gyro with a few °/s of turn-on bias is within its datasheet
/// (±20 °/s for the MPU-6050): no grade warning.
#[test]
fn consumer_turn_on_bias_of_five_deg_s_is_no_warning() {
    use strapcal::latitude::estimate::{gyro_magnitude_warning, Grade};
    let tol = Grade::Consumer.raw_gyro_tolerance_rad_s();
    for deg_s in [3.3, 4.8, 5.0, 9.0] {
        let w = gyro_magnitude_warning(f64::to_radians(deg_s), tol, Some(Grade::Consumer));
        assert!(w.is_none(), "{deg_s} °/s: {w:?}");
    }
    assert!((tol.to_degrees() - 25.0).abs() < 1e-9);
}

/// rad/s data declared as deg/h make |ω| vanish (×1/206265): without any
/// declared grade, `sweep`, `latitude DATASET` and `report` warn that the
/// gyro does not see the Earth turn, and `--strict` makes it exit 2.
#[test]
fn sweep_with_rad_s_declared_as_deg_h_warns_without_a_grade() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = simulate(
        tmp.path(),
        &[
            "--imu",
            "nav-rlg",
            "--procedure",
            "heading-sweep-30",
            "--latitude-deg",
            "50.45",
            "--dwell-s",
            "30",
        ],
    );
    let m = ds.join("dataset.toml");
    // `simulate` declares its preset's grade; this case is the one without.
    let text = without_grade(&std::fs::read_to_string(&m).unwrap());
    assert!(!text.contains("imu_grade"));
    let slipped = text.replacen("unit = \"rad/s\"", "unit = \"deg/h\"", 1);
    assert_ne!(slipped, text);
    std::fs::write(&m, slipped).unwrap();
    let needle = "does not see the Earth turn";
    let (_, err) = ok(strapcal().arg("sweep").arg(&ds));
    assert!(err.contains(needle), "sweep: {err}");
    assert!(err.contains("rad/s data declared as deg/h"), "{err}");
    let (_, err) = ok(strapcal().arg("latitude").arg(&ds));
    assert!(err.contains(needle), "latitude: {err}");
    let out = tmp.path().join("report");
    let (_, err) = ok(strapcal()
        .args(["report", "--sweep"])
        .arg(&ds)
        .arg("--out")
        .arg(&out));
    assert!(err.contains(needle), "report: {err}");
    let rj = std::fs::read_to_string(out.join("report.json")).unwrap();
    assert!(rj.contains(needle), "report.json lacks the warning");
    for cmd in [&["sweep"][..], &["latitude"][..]] {
        let o = strapcal()
            .args(cmd)
            .arg("--strict")
            .arg(&ds)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{cmd:?} --strict");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "{e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    }
}

/// A hand-held consumer session whose gyro bias is 14 °/s (instance 1000
/// of the consumer preset, within the ±20–25 °/s datasheets allow): the
/// static-hold bound of 10 °/s warns without a grade and is raised to the
/// grade's 25 °/s turn-on tolerance by `--grade consumer` (or the
/// manifest's `imu_grade`).
#[test]
fn a_declared_consumer_grade_raises_the_static_rate_bound() {
    let t = tempfile::tempdir().unwrap();
    let ds = simulate(
        t.path(),
        &[
            "--imu",
            "consumer-mems",
            "--instance-seed",
            "1000",
            "--procedure",
            "free-positions",
            "--positions",
            "12",
            "--latitude-deg",
            "50.45",
        ],
    );
    // As simulated, the manifest declares the preset's grade (issue 19
    // item 6): no warning.
    let m = ds.join("dataset.toml");
    let text = std::fs::read_to_string(&m).unwrap();
    assert!(text.contains("imu_grade = \"consumer\""), "{text}");
    let (as_simulated, e) = ok(strapcal().arg("inspect").arg(&ds));
    assert!(!as_simulated.contains("at rest exceeds"), "{as_simulated}");
    assert!(!e.contains("at rest exceeds"), "{e}");
    // Without a declared grade `inspect` lists the warning in its output.
    std::fs::write(&m, without_grade(&text)).unwrap();
    let (plain, _) = ok(strapcal().arg("inspect").arg(&ds));
    assert!(plain.contains("at rest exceeds 10 °/s"), "{plain}");
    let (graded, e) = ok(strapcal()
        .arg("inspect")
        .arg(&ds)
        .args(["--grade", "consumer"]));
    assert!(!graded.contains("at rest exceeds"), "{graded}");
    assert!(!e.contains("at rest exceeds"), "{e}");
}

/// A manifest's text without its `imu_grade` line.
fn without_grade(text: &str) -> String {
    text.lines()
        .filter(|l| !l.starts_with("imu_grade = "))
        .map(|l| format!("{l}\n"))
        .collect()
}
