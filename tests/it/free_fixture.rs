//! `calibrate --fixture free` end to end on real recordings nobody here
//! produced (`../shared/external`): imu_tk's Xsens session (Tedaldi,
//! Pretto & Menegatti 2014; imu_tk's own figures on it: 38 static
//! positions, in-sample RMS of |f_cal| − g 1.12 mm/s², gravity-direction
//! RMS 0.517°) and imucal's two Ferraris sessions (six faces, three
//! −360° hand turns); plus the `--fixture auto` choice on simulated
//! sessions. Skips with a notice when the folder is absent (fails under
//! `STRAPCAL_REQUIRE_EXTERNAL=1`).

use crate::external;

use crate::external::external;
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/readers")
        .join(name)
}

fn calibrate_json(args: &[&str]) -> Value {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .arg("calibrate")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn xsens_free_fixture_meets_imu_tk() {
    if external("imutk_xsens").is_none() {
        return;
    }
    let m = fixture("imutk_xsens");
    let m = m.to_str().unwrap();
    let d = calibrate_json(&[m, "--fixture", "free"]);
    assert_eq!(d["fixture"], "free");
    assert_eq!(d["calibration"]["fixture"], "free");
    assert_eq!(d["positions"].as_array().unwrap().len(), 38);
    assert_eq!(d["motions"].as_array().unwrap().len(), 37);
    // imu_tk in-sample: 1.12 mm/s²; acceptance ≤ 1.1 (measured 1.022).
    let acc = f(&d["accel_fit"]["norm_rms_m_s2"]);
    eprintln!("Xsens: |f| − g RMS {:.4} mm/s²", acc * 1e3);
    assert!(acc <= 1.1e-3, "{acc}");
    // imu_tk in-sample: 0.517°; acceptance ≤ 0.5 (measured 0.414).
    let dir = f(&d["gyro_fit"]["direction_rms_deg"]);
    eprintln!("Xsens: gravity direction RMS {dir:.4}°");
    assert!(dir <= 0.5, "{dir}");
    // Every parameter determined, with σ.
    for p in d["calibration"]["parameters"].as_array().unwrap() {
        assert_eq!(p["observable"], true, "{p}");
        assert!(f(&p["sigma"]) > 0.0);
    }
    // Holdout: fit on the 19 even positions (and the motions from them),
    // evaluate the 19 odd ones: acceptance ≤ 1.5 mm/s² (measured 1.066);
    // the 18 held-out motions are reported (measured 0.60°).
    let h = calibrate_json(&[m, "--fixture", "free", "--holdout"]);
    let ho = &h["holdout"];
    assert_eq!(ho["train_positions"], 19);
    assert_eq!(ho["test_positions"], 19);
    let test = f(&ho["test_norm_rms_m_s2"]);
    let test_dir = f(&ho["test_motion_rms_deg"]);
    eprintln!(
        "Xsens holdout: |f| − g RMS {:.4} mm/s², held-out motions {test_dir:.4}°",
        test * 1e3
    );
    assert!(test <= 1.5e-3, "{test}");
    assert!(test_dir.is_finite() && test_dir < 2.0, "{test_dir}");
    let held = h["motions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["held_out"] == true)
        .count();
    assert_eq!(held, 18);
}

#[test]
fn xsens_free_calibration_file_loads_back_and_applies() {
    if external("imutk_xsens").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("xsens.json");
    Command::cargo_bin("strapcal")
        .unwrap()
        .args(["calibrate", fixture("imutk_xsens").to_str().unwrap()])
        .args(["--fixture", "free", "--quiet", "--out"])
        .arg(&cal)
        .assert()
        .success();
    let file = strapcal::calibrate::file::CalibrationFile::from_path(&cal).unwrap();
    assert_eq!(file.fixture(), strapcal::calibrate::file::Fixture::Free);
    assert_eq!(file.site.latitude_deg, None);
    // The sensor errors reproduce the fit: the corrected position means'
    // |f| are those of the JSON.
    let e = file.sensor_errors();
    let ds = strapcal::dataset::load(&fixture("imutk_xsens"), &Default::default()).unwrap();
    let mut worst = 0.0f64;
    for s in ds.steps.iter().filter(|s| s.kind == "static") {
        let (_, fc) = e
            .correct(&s.average.omega_rad_s, &s.average.f_m_s2)
            .unwrap();
        worst = worst.max((fc.norm() - 9.81744).abs());
    }
    eprintln!("Xsens: worst corrected |f| − g {:.4} mm/s²", worst * 1e3);
    assert!(worst < 4e-3, "{worst}");
    // `apply` writes the corrected recording in its own layout.
    Command::cargo_bin("strapcal")
        .unwrap()
        .args(["apply", fixture("imutk_xsens").to_str().unwrap(), "--quiet"])
        .arg("--calibration")
        .arg(&cal)
        .arg("--out")
        .arg(dir.path().join("corrected"))
        .assert()
        .success();
    assert!(dir.path().join("corrected/dataset.toml").exists());
}

/// |f| at the six faces and the three turns' angles of a free-fixture
/// Ferraris calibration.
fn ferraris_checks(d: &Value, name: &str) {
    let pos = d["positions"].as_array().unwrap();
    assert_eq!(pos.len(), 6, "{name}");
    for p in pos {
        let r = f(&p["norm_residual_m_s2"]);
        assert!(r.abs() <= 2e-3, "{name} {}: {r}", p["label"]);
    }
    let turns = d["turns"].as_array().unwrap();
    assert_eq!(turns.len(), 3, "{name}");
    for t in turns {
        let a = f(&t["angle_deg"]);
        eprintln!("{name} {}: {a:.3}°", t["label"]);
        assert!((a + 360.0).abs() <= 0.5, "{name} {}: {a}", t["label"]);
    }
    // Six faces cannot determine the accelerometer's three angles.
    let params = d["calibration"]["parameters"].as_array().unwrap();
    for n in ["accel.cross.xy", "accel.cross.xz", "accel.cross.yz"] {
        let p = params.iter().find(|p| p["name"] == n).unwrap();
        assert_eq!(p["observable"], false, "{name} {n}");
    }
}

#[test]
fn imucal_ferraris_sessions_with_the_free_fixture() {
    let Some(csv) = external("imucal_ferraris/example_ferraris_session.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let ds = external::ferraris_example_dataset(dir.path(), &csv);
    let d = calibrate_json(&[ds.to_str().unwrap(), "--fixture", "free"]);
    ferraris_checks(&d, "example");
    // The continuous log records the five handling motions between faces.
    assert_eq!(d["motions"].as_array().unwrap().len(), 5);
    let d = calibrate_json(&[
        fixture("imucal_annotated_cw").to_str().unwrap(),
        "--fixture",
        "free",
    ]);
    ferraris_checks(&d, "annotated");
    // Its file keeps only the labelled sections: the stretches between
    // faces are not motions, and the gate says so.
    assert_eq!(d["motions"].as_array().unwrap().len(), 0);
    let w = d["warnings"].as_array().unwrap();
    assert!(
        w.iter()
            .any(|w| w.as_str().unwrap().contains("are not used as motions")),
        "{w:?}"
    );
}

fn simulate(dir: &Path, args: &[&str]) -> PathBuf {
    Command::cargo_bin("strapcal")
        .unwrap()
        .arg("simulate")
        .args(args)
        .args(["--latitude-deg", "50.45", "--quiet", "--out"])
        .arg(dir)
        .assert()
        .success();
    dir.to_path_buf()
}

#[test]
fn auto_picks_free_for_hand_held_sessions_and_table_on_a_table() {
    let dir = tempfile::tempdir().unwrap();
    // A hand-held tumble: the table fit's misfit check flags it.
    let hand = simulate(
        &dir.path().join("hand"),
        &[
            "--procedure",
            "tumble-24",
            "--imu",
            "industrial-mems",
            "--seed",
            "3",
            "--placement-error-deg",
            "1.5",
            "--dwell-s",
            "20",
        ],
    );
    let h = hand.to_str().unwrap();
    let table = calibrate_json(&[h, "--model", "full"]);
    assert_eq!(table["misfit"]["flagged"], true);
    let auto = calibrate_json(&[h, "--model", "full", "--fixture", "auto"]);
    assert_eq!(auto["fixture"], "free");
    assert_eq!(auto["fixture_choice"]["chosen"], "free");
    assert!(f(&auto["fixture_choice"]["table_misfit_ratio"]) > 3.0);
    // The same IMU on the table: auto keeps the table.
    let tab = simulate(
        &dir.path().join("table"),
        &[
            "--procedure",
            "tumble-24",
            "--imu",
            "industrial-mems",
            "--seed",
            "3",
            "--dwell-s",
            "20",
        ],
    );
    let t = calibrate_json(&[
        tab.to_str().unwrap(),
        "--model",
        "full",
        "--fixture",
        "auto",
    ]);
    assert_eq!(t["fixture_choice"]["chosen"], "table");
    assert!(t.get("fixture").is_none());
    // A free-positions session goes straight to free.
    let free = simulate(
        &dir.path().join("free"),
        &[
            "--procedure",
            "free-positions",
            "--positions",
            "24",
            "--imu",
            "consumer-mems",
            "--seed",
            "5",
        ],
    );
    let a = calibrate_json(&[
        free.to_str().unwrap(),
        "--fixture",
        "auto",
        "--g-sensitivity",
    ]);
    assert_eq!(a["fixture_choice"]["chosen"], "free");
    assert_eq!(a["positions"].as_array().unwrap().len(), 24);
    assert_eq!(a["motions"].as_array().unwrap().len(), 23);
}

#[test]
fn auto_keeps_the_table_on_the_shipped_sessions() {
    for ds in [
        "data/sim/kyiv-rlg/tumble-24",
        "data/sim/industrial-mems/tumble-24",
    ] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(ds);
        let d = calibrate_json(&[p.to_str().unwrap(), "--model", "full", "--fixture", "auto"]);
        assert_eq!(d["fixture_choice"]["chosen"], "table", "{ds}");
    }
}

#[test]
fn free_fixture_flags_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let tab = simulate(
        &dir.path().join("t"),
        &[
            "--procedure",
            "six-position",
            "--imu",
            "industrial-mems",
            "--dwell-s",
            "5",
        ],
    );
    // --holdout is a free-fixture check.
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["calibrate", tab.to_str().unwrap(), "--holdout"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--holdout"));
    // A free-positions dataset under the table fixture names --fixture.
    let free = simulate(
        &dir.path().join("f"),
        &[
            "--procedure",
            "free-positions",
            "--positions",
            "12",
            "--imu",
            "industrial-mems",
        ],
    );
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["calibrate", free.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--fixture free"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// imucal's own calibration of the annotated session
/// (`upstream_snapshot_example_cal.json`, raw counts → SI: `K_a`, `b_a`,
/// `K_g`, `b_g`) against strapcal's free fixture on the same file, read
/// with the nominal 1/208 (m/s²)/count and −1/16.7 (°/s)/count of the
/// manifest: the diagonal scale `K/nominal − 1` and the bias over the
/// nominal scale. Measured differences: accelerometer scale ≤ 0.028 %,
/// bias ≤ 2.5 mm/s²; gyro scale ≤ 0.027 %, bias ≤ 0.0002 °/s.
#[test]
fn annotated_session_agrees_with_imucal() {
    let Some(up) = external("imucal_ferraris/upstream_snapshot_example_cal.json") else {
        return;
    };
    let u: Value = serde_json::from_slice(&std::fs::read(up).unwrap()).unwrap();
    let d = calibrate_json(&[
        fixture("imucal_annotated_cw").to_str().unwrap(),
        "--fixture",
        "free",
    ]);
    let p = |n: &str| {
        f(&d["calibration"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == n)
            .unwrap()["value"])
    };
    let ax = ["x", "y", "z"];
    for i in 0..3 {
        let ka = f(&u["K_a"][i][i]) / 208.0 - 1.0;
        let ba = f(&u["b_a"][i]) / 208.0;
        let kg = f(&u["K_g"][i][i]) / 16.7 - 1.0;
        let bg = -f(&u["b_g"][i]) / 16.7;
        let (sa, sba) = (
            p(&format!("accel.scale.{}", ax[i])),
            p(&format!("accel.bias.{}", ax[i])),
        );
        let (sg, sbg) = (
            p(&format!("gyro.scale.{}", ax[i])),
            p(&format!("gyro.bias.{}", ax[i])).to_degrees(),
        );
        eprintln!(
            "{}: accel scale imucal {:+.4} % strapcal {:+.4} %, bias {:+.4} / {:+.4} m/s²; gyro scale {:+.4} % / {:+.4} %, bias {:+.4} / {:+.4} °/s",
            ax[i], ka * 100.0, sa * 100.0, ba, sba, kg * 100.0, sg * 100.0, bg, sbg
        );
        assert!((ka - sa).abs() < 5e-4, "accel scale {}", ax[i]);
        assert!((ba - sba).abs() < 5e-3, "accel bias {}", ax[i]);
        assert!((kg - sg).abs() < 5e-4, "gyro scale {}", ax[i]);
        assert!((bg - sbg).abs() < 2e-3, "gyro bias {}", ax[i]);
    }
}

/// The held-out motions get the fit's g-sensitivity correction too: on a
/// consumer session (0.1 °/s/g, about 0.3° of error over a 3 s motion when
/// uncorrected) they read like the fitted ones, not several times worse.
#[test]
fn holdout_motions_get_the_g_sensitivity_correction() {
    let dir = tempfile::tempdir().unwrap();
    let free = simulate(
        &dir.path().join("f"),
        &[
            "--procedure",
            "free-positions",
            "--positions",
            "30",
            "--imu",
            "consumer-mems",
            "--seed",
            "8",
        ],
    );
    let d = calibrate_json(&[
        free.to_str().unwrap(),
        "--fixture",
        "free",
        "--g-sensitivity",
        "--holdout",
    ]);
    let ho = &d["holdout"];
    let (train, test) = (
        f(&ho["train_motion_rms_deg"]),
        f(&ho["test_motion_rms_deg"]),
    );
    eprintln!("consumer holdout: motions in-sample {train:.4}°, held out {test:.4}°");
    assert!(test < 3.0 * train.max(0.01), "{train} {test}");
}
