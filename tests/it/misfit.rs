//! The misfit check (the real-data issue, item 3): the noise floors a fit
//! needed against the scatter the data themselves support.
//!
//! Expected outcomes come from how the sessions were made, not from the
//! code under test: a simulated tumble of the industrial-MEMS preset with
//! per-position placement errors of 1.5° (1σ per axis, an IMU held by
//! hand) leaves accelerometer residuals of g·0.026 rad ≈ 0.25 m/s², far
//! above its ≈ 1 mg sub-window scatter; the same session without placement
//! errors is described by the `full` model (the simulator's error model);
//! one step's accelerometer column offset by 0.05 m/s² is that step alone;
//! imucal's hand-made Ferraris session leaves its z faces 0.013 m/s² from g
//! (the model-free figure) against about 2 mm/s² of scatter.

use crate::external;
use crate::support::{root, strapcal_quiet};

use serde_json::Value;
use std::path::Path;

fn simulate(out: &Path, placement_deg: f64) {
    let o = strapcal_quiet()
        .args([
            "simulate",
            "--imu",
            "industrial-mems",
            "--procedure",
            "tumble-24",
        ])
        .args([
            "--latitude-deg",
            "50.45",
            "--dwell-s",
            "60",
            "--rate-hz",
            "50",
        ])
        .args(["--seed", "3", "--placement-error-deg"])
        .arg(placement_deg.to_string())
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `calibrate --model full` → (exit code, stdout, stderr).
fn calibrate(dataset: &Path, extra: &[&str]) -> (i32, String, String) {
    let o = strapcal_quiet()
        .arg("calibrate")
        .arg(dataset)
        .args(["--model", "full"])
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    )
}

fn group<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["misfit"]["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["group"] == name)
        .unwrap()
}

#[test]
fn a_hand_held_tumble_is_a_misfit_with_its_causes() {
    let d = tempfile::tempdir().unwrap();
    let s = d.path().join("hand-held");
    simulate(&s, 1.5);
    let (code, out, err) = calibrate(&s, &[]);
    assert_eq!(code, 0, "{err}");
    for words in [
        "misfit",
        "what the sensor's noise and drift explain",
        "σ are inflated",
        "mislabelled face",
        "hand-held or imprecise fixture",
        "unmodelled error term",
        "Worst steps",
    ] {
        assert!(err.contains(words), "stderr lacks '{words}': {err}");
    }
    assert!(
        out.contains("misfit check") && out.contains("MISFIT"),
        "{out}"
    );
    // The noise floors are in the text output too.
    assert!(out.contains("noise floors"), "{out}");
    let (_, json, _) = calibrate(&s, &["--json"]);
    let doc: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["misfit"]["flagged"], true);
    let accel = group(&doc, "accel");
    // Needed ≈ g·1.5° ≈ 0.26 m/s² (RMS over axes, less what the fit
    // absorbs), supported ≈ 7e-4 m/s².
    let ratio = accel["ratio"].as_f64().unwrap();
    assert!(ratio > 30.0, "accel ratio {ratio}");
    assert!(doc["warnings"].to_string().contains("misfit"));
    // --strict: an error, exit 2, one line naming the manifest.
    let (code, _, err) = calibrate(&s, &["--strict"]);
    assert_eq!(code, 2, "{err}");
    let line = err.lines().last().unwrap();
    assert!(
        line.contains("dataset.toml") && line.contains("misfit"),
        "{line}"
    );
}

#[test]
fn a_table_session_the_model_describes_is_not_a_misfit() {
    let d = tempfile::tempdir().unwrap();
    let s = d.path().join("table");
    simulate(&s, 0.0);
    let (code, json, err) = calibrate(&s, &["--json", "--strict"]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["misfit"]["flagged"], false, "{}", doc["misfit"]);
    assert!(doc["misfit"]["outliers"].as_array().unwrap().is_empty());
    for g in ["gyro", "accel"] {
        let r = group(&doc, g)["ratio"].as_f64().unwrap();
        assert!(r < 3.0, "{g}: {r}");
    }
    assert_eq!(doc["misfit"]["source"], "static check");
    // The same check against an Allan analysis of one of its static steps
    // (`--noise`): the Allan deviation at the dwell.
    let allan = d.path().join("allan.json");
    let o = strapcal_quiet()
        .arg("allan")
        .arg(s.join("steps/step-01.csv"))
        .args(["--gyro-unit", "rad/s", "--accel-unit", "m/s2", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&allan, &o.stdout).unwrap();
    let (code, json, err) = calibrate(&s, &["--json", "--noise", allan.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["misfit"]["source"], "allan");
    assert_eq!(doc["misfit"]["flagged"], false, "{}", doc["misfit"]);
}

#[test]
fn one_step_out_of_line_is_named_an_outlier() {
    let d = tempfile::tempdir().unwrap();
    let s = d.path().join("outlier");
    simulate(&s, 0.0);
    // Step 10 ('+y 090'): ax offset by 0.05 m/s² (a knock, a shim).
    let f = s.join("steps/step-10.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    let mut lines = text.lines();
    let mut out = String::from(lines.next().unwrap());
    out.push('\n');
    for l in lines {
        let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
        let ax: f64 = cells[4].parse().unwrap();
        cells[4] = format!("{:.9e}", ax + 0.05);
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(&f, out).unwrap();
    // A tumble without rotations leaves this industrial gyro's scale and
    // misalignment undetermined (σ ≈ 4 % against the 1 % limit), and held
    // gyro terms raise every step's gyro residual, hence the median over
    // the steps the outlier rule divides by (it mixes the groups). This
    // test is about the accelerometer step, so the manifest declares
    // datasheet tolerances wide enough for the gyro terms to be fitted as
    // before (`[tolerances]`, docs/calibration.md).
    let m = s.join("dataset.toml");
    let mut text = std::fs::read_to_string(&m).unwrap();
    text = text.replacen(
        "[site]",
        "[tolerances]\ngyro_scale_percent = 50\ngyro_cross_axis_percent = 50\n\n[site]",
        1,
    );
    std::fs::write(&m, text).unwrap();
    let (code, json, err) = calibrate(&s, &["--json"]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&json).unwrap();
    let outliers = doc["misfit"]["outliers"].as_array().unwrap();
    assert_eq!(outliers.len(), 1, "{}", doc["misfit"]);
    assert_eq!(outliers[0]["step"], "+y 090");
    assert_eq!(doc["misfit"]["worst_steps"][0]["step"], "+y 090");
    assert!(err.contains("outlier") && err.contains("'+y 090'"), "{err}");
}

#[test]
fn imucal_hand_made_ferraris_session_is_flagged() {
    let Some(csv) = external::external("imucal_ferraris/example_ferraris_session.csv") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(
        root().join("tests/procedures/ferraris-imucal.toml"),
        d.path().join("ferraris.toml"),
    )
    .unwrap();
    let mut m = format!(
        "format_version = 1\nimu = \"imucal example\"\n[site]\nlatitude = \"49.6\"\ngravity_m_s2 = 9.81\n[procedure]\npath = \"ferraris.toml\"\n\
         [gyro]\nunit = \"deg/s\"\ncolumns = [\"gyr_x\", \"gyr_y\", \"gyr_z\"]\n\
         [accel]\nunit = \"m/s2\"\ncolumns = [\"acc_x\", \"acc_y\", \"acc_z\"]\n\
         [samples]\nrate_hz = 102.4\nlayout = \"continuous\"\nfile = \"{}\"\nsegmentation = \"explicit\"\n",
        csv.display()
    );
    for (l, a, b) in external::FERRARIS_SECTIONS {
        m.push_str(&format!("[[step]]\nlabel = \"{l}\"\nrows = [{a}, {b}]\n"));
    }
    std::fs::write(d.path().join("dataset.toml"), m).unwrap();
    let (code, json, err) = calibrate(d.path(), &["--json"]);
    assert_eq!(code, 0, "{err}");
    let doc: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["misfit"]["flagged"], true, "{}", doc["misfit"]);
    let r = group(&doc, "accel")["ratio"].as_f64().unwrap();
    // Measured 10.2 (0.0167 m/s² needed, 0.0016 supported).
    assert!(r > 3.0, "accel ratio {r}");
    assert!(err.contains("hand-held"), "{err}");
}
