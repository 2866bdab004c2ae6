//! `strapcal latitude DATASET` and `--body-frame` (the real-data issue,
//! item 9), and `--units` (item 10).
//!
//! References: WHU's `staticdata.txt` aligned by an independent numpy TRIAD
//! (`tests/reference/whu_static_triad.py`, output `whu_static_triad.txt`);
//! the shipped Kyiv heading sweep's table angles (its manifest and
//! procedure: 0°, 30°, … 330°, face +y up); the conventions' definitions
//! (FLU and FRD share the forward axis: same heading, opposite pitch sign).

mod external;

use assert_cmd::Command;
use serde_json::Value;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::cargo_bin("strapcal")
        .unwrap()
        .current_dir(root())
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    )
}

fn reference(key: &str) -> f64 {
    let text =
        std::fs::read_to_string(root().join("tests/reference/whu_static_triad.txt")).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(key).map(|v| v.trim().parse().unwrap()))
        .unwrap()
}

fn angle_diff(a: f64, b: f64) -> f64 {
    ((a - b + 540.0) % 360.0 - 180.0).abs()
}

#[test]
fn whu_staticdata_heading_of_the_forward_axis_agrees_with_an_independent_triad() {
    if external::external("whu_imu_course/staticdata.txt").is_none() {
        return;
    }
    let (code, out, err) = run(&[
        "latitude",
        "tests/data/readers/whu_static",
        "--body-frame",
        "frd",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&out).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r["body_frame"], "frd");
    let heading = r["heading_deg"].as_f64().unwrap();
    // The acceptance: within 5°. Measured: equal to the script's four
    // decimals (the same means, the same TRIAD).
    assert!(
        angle_diff(heading, reference("heading_deg")) < 5.0,
        "{heading}"
    );
    assert!(
        angle_diff(heading, reference("heading_deg")) < 1e-3,
        "{heading}"
    );
    assert!((r["pitch_deg"].as_f64().unwrap() - reference("pitch_deg")).abs() < 1e-3);
    assert!((r["roll_deg"].as_f64().unwrap() - reference("roll_deg")).abs() < 1e-3);
    // The vibrated 70 s give the latitude only to a few degrees (the
    // external README): surveyed 51.21°.
    let lat = r["latitude_deg"].as_f64().unwrap();
    assert!((lat - 51.2124539701).abs() < 6.0, "{lat}");
    // The dataset's warnings (|ω| beyond the navigation grade in a parked
    // car with its engine running) are in the JSON and on stderr.
    assert!(doc["warnings"].to_string().contains("Earth rate"));
    assert!(err.contains("warning"));
    // --strict: they are errors.
    let (code, _, _) = run(&["latitude", "tests/data/readers/whu_static", "--strict"]);
    assert_eq!(code, 2);
}

#[test]
fn kyiv_heading_sweep_per_step_latitudes_and_headings() {
    let (code, out, err) = run(&["latitude", "data/sim/kyiv-rlg/heading-sweep-30", "--json"]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&out).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12);
    for (k, r) in rows.iter().enumerate() {
        // The platform heading follows the table angle (the simulated
        // heading offset and errors are a fraction of a degree).
        let h = r["heading_deg"].as_f64().unwrap();
        assert!(angle_diff(h, 30.0 * k as f64) < 1.0, "{k}: {h}");
        assert_eq!(r["up_axis"], "+y");
        // Latitude within the paper-rlg's ±15′ sweep of the 50.45° site.
        let lat = r["latitude_deg"].as_f64().unwrap();
        assert!((lat - 50.45).abs() < 0.3, "{k}: {lat}");
        assert!(r["latitude_sigma_arcsec"].as_f64().unwrap() > 0.0);
    }
    // FLU and FRD: the same forward axis, so the same heading; pitch
    // opposite in sign (nose down positive in FLU).
    let get = |frame: &str| -> Vec<Value> {
        let (code, out, err) = run(&[
            "latitude",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--body-frame",
            frame,
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let d: Value = serde_json::from_str(&out).unwrap();
        d["rows"].as_array().unwrap().clone()
    };
    let (flu, frd) = (get("flu"), get("frd"));
    for (a, b) in flu.iter().zip(&frd) {
        let (ha, hb) = (
            a["heading_deg"].as_f64().unwrap(),
            b["heading_deg"].as_f64().unwrap(),
        );
        assert!(angle_diff(ha, hb) < 1e-9, "{ha} {hb}");
        let (pa, pb) = (
            a["pitch_deg"].as_f64().unwrap(),
            b["pitch_deg"].as_f64().unwrap(),
        );
        assert!((pa + pb).abs() < 1e-9, "{pa} {pb}");
        assert!(a["up_axis"].is_null());
    }
}

#[test]
fn latitude_dataset_errors_are_one_located_line() {
    let (code, _, err) = run(&[
        "latitude",
        "data/sim/kyiv-rlg/heading-sweep-30",
        "--body-frame",
        "nwu",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--body-frame") || err.contains("body frame"),
        "{err}"
    );
    // Flags and a dataset together are refused.
    let (code, _, _) = run(&[
        "latitude",
        "data/sim/kyiv-rlg/heading-sweep-30",
        "--gyro",
        "1,2,3",
        "--accel",
        "0,9.8,0",
    ]);
    assert_eq!(code, 2);
}

#[test]
fn units_auto_follow_the_magnitude_and_the_grade() {
    // Navigation-grade RLG: °/h and ppm.
    let (code, out, err) = run(&["inspect", "data/sim/kyiv-rlg/tumble-24"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ωx °/h"), "{out}");
    let (_, out, _) = run(&["inspect", "data/sim/kyiv-rlg/tumble-24", "--units", "mems"]);
    assert!(out.contains("ωx °/s"), "{out}");
    // Industrial MEMS (biases of tens of °/h, scale errors of percent):
    // °/s and % by magnitude; --units nav forces °/h and ppm.
    let (code, out, err) = run(&[
        "calibrate",
        "data/sim/industrial-mems/tumble-24",
        "--latitude-deg",
        "50.45",
        "--model",
        "full",
    ]);
    assert_eq!(code, 0, "{err}");
    let line = |out: &str, name: &str| {
        out.lines()
            .find(|l| l.starts_with(name))
            .unwrap()
            .to_string()
    };
    assert!(line(&out, "gyro.bias.x").ends_with("deg/s"), "{out}");
    // (The gyro scale of a tumble without rotations is not determined at
    // MEMS grade — σ ≈ 4 % against a 1 % limit — so the accelerometer's
    // scale carries the unit check.)
    assert!(
        line(&out, "gyro.scale.x").contains("NOT DETERMINED"),
        "{out}"
    );
    assert!(line(&out, "accel.scale.x").ends_with('%'), "{out}");
    let (_, out, _) = run(&[
        "calibrate",
        "data/sim/industrial-mems/tumble-24",
        "--latitude-deg",
        "50.45",
        "--model",
        "full",
        "--units",
        "nav",
    ]);
    assert!(line(&out, "gyro.bias.x").ends_with("deg/h"), "{out}");
    assert!(line(&out, "accel.scale.x").ends_with("ppm"), "{out}");
    // A declared grade decides: navigation → °/h whatever the vibration.
    let (_, out, _) = run(&[
        "inspect",
        "data/sim/industrial-mems/tumble-24",
        "--grade",
        "navigation",
    ]);
    assert!(out.contains("ωx °/h"), "{out}");
    // JSON stays SI.
    let (_, out, _) = run(&["inspect", "data/sim/industrial-mems/tumble-24", "--json"]);
    assert!(out.contains("omega_rad_s"));
}
