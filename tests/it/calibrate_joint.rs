//! `strapcal calibrate` with two sessions of one IMU (the shipped
//! industrial-MEMS tumble-24 and rate-table runs) fitted jointly: every bias
//! and scale factor within 3σ of the simulator's truth (`truth.json`). The
//! bias a fit can see is the constant bias plus the in-run drift averaged
//! over the sessions' steps (the truth records both), so that is the
//! reference for the biases.

use assert_cmd::Command;
use serde_json::Value;

fn read(path: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn tumble_and_rate_table_together_recover_the_truth() {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "calibrate",
            "data/sim/industrial-mems/tumble-24",
            "data/sim/industrial-mems/rate-table",
            "--model",
            "full",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let cal = &doc["calibration"];
    assert_eq!(cal["procedure"], "tumble-24+rate-table");
    let mut steps = Vec::new();
    let mut truth = Value::Null;
    for s in ["tumble-24", "rate-table"] {
        truth = read(&format!("data/sim/industrial-mems/{s}/truth.json"));
        steps.extend(truth["steps"].as_array().unwrap().iter().cloned());
    }
    let e = &truth["errors"];
    let n = steps.len() as f64;
    let drift = |key: &str, i: usize| {
        steps
            .iter()
            .map(|s| s[key][i].as_f64().unwrap())
            .sum::<f64>()
            / n
    };
    let mut checked = 0;
    for p in cal["parameters"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        for (i, a) in ["x", "y", "z"].iter().enumerate() {
            let expected = if name == format!("gyro.bias.{a}") {
                e["gyro_bias_rad_s"][i].as_f64().unwrap() + drift("gyro_drift_mean_rad_s", i)
            } else if name == format!("accel.bias.{a}") {
                e["accel_bias_m_s2"][i].as_f64().unwrap() + drift("accel_drift_mean_m_s2", i)
            } else if name == format!("gyro.scale.{a}") {
                e["gyro_m"][i][i].as_f64().unwrap()
            } else if name == format!("accel.scale.{a}") {
                e["accel_m"][i][i].as_f64().unwrap()
            } else {
                continue;
            };
            assert!(
                p["observable"].as_bool().unwrap(),
                "{name} should be observable"
            );
            let (value, sigma) = (p["value"].as_f64().unwrap(), p["sigma"].as_f64().unwrap());
            let z = (value - expected) / sigma;
            assert!(
                z.abs() < 3.0,
                "{name}: {value} vs truth {expected} ({z:+.2}σ)"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 12);
}

#[test]
fn sessions_of_different_imus_are_refused() {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "calibrate",
            "data/sim/industrial-mems/tumble-24",
            "data/sim/kyiv-rlg/tumble-24",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("IMU"), "{err}");
}
