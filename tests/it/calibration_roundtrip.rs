//! Every calibration file `calibrate` writes loads back (the real-data
//! issue, item 4): every model × every shipped procedure, with and without
//! the gyro (accelerometer-only), is fitted by the CLI on a short simulated
//! session and the file is then used by `apply` (whose output `inspect`
//! reads), `sweep` (the shipped Kyiv heading sweep) and `report`.
//! What is checked is independent of the numbers: exit status 0, no gyro
//! parameter in an accelerometer-only file, no `null` value, and the
//! accelerometer-only WHU course recording's calibrate → apply → inspect
//! round trip with the corrected faces at the README's local gravity.

use crate::external;
use crate::support::{root, strapcal_quiet};

use assert_cmd::Command;
use serde_json::Value;

/// Run and return stdout; panic with stderr on a non-zero exit.
fn ok(mut c: Command, what: &str) -> String {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{what}: exit {:?}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The `[gyro]` table of a manifest replaced by `absent = true`.
fn without_gyro(manifest: &str) -> String {
    let start = manifest.find("[gyro]").expect("a [gyro] table");
    let end = manifest[start + 1..]
        .find("\n[")
        .map_or(manifest.len(), |k| start + 1 + k + 1);
    format!(
        "{}[gyro]\nabsent = true\n\n{}",
        &manifest[..start],
        &manifest[end..]
    )
}

const PROCEDURES: [&str; 6] = [
    "ferraris",
    "heading-sweep-30",
    "heading-sweep-30-flip",
    "rate-table",
    "six-position",
    "tumble-24",
];

#[test]
fn every_calibration_file_loads_back_in_apply_sweep_and_report() {
    let d = tempfile::tempdir().unwrap();
    let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let mut written = 0;
    for (k, proc_name) in PROCEDURES.iter().enumerate() {
        let sim = d.path().join(proc_name);
        let mut c = strapcal_quiet();
        c.args([
            "simulate",
            "--imu",
            "industrial-mems",
            "--procedure",
            proc_name,
        ])
        .args([
            "--latitude-deg",
            "50.45",
            "--dwell-s",
            "20",
            "--rate-hz",
            "20",
        ])
        .arg("--seed")
        .arg(k.to_string())
        .arg("--out")
        .arg(&sim);
        ok(c, proc_name);
        let accel_only = d.path().join(format!("{proc_name}-accel-only"));
        std::fs::create_dir_all(&accel_only).unwrap();
        let text = std::fs::read_to_string(sim.join("dataset.toml")).unwrap();
        let text = text.replace("\"steps/", &format!("\"{}/", sim.join("steps").display()));
        std::fs::write(accel_only.join("dataset.toml"), without_gyro(&text)).unwrap();
        for (dataset, gyro) in [(&sim, true), (&accel_only, false)] {
            for model in [
                &["--model", "bias-scale"][..],
                &["--model", "full"],
                &["--model", "full", "--g-sensitivity"],
            ] {
                let what = format!("{} {model:?}", dataset.display());
                let cal = d.path().join(format!("cal-{written}.json"));
                let mut c = strapcal_quiet();
                c.arg("calibrate")
                    .arg(dataset)
                    .args(model)
                    .arg("--out")
                    .arg(&cal);
                ok(c, &format!("calibrate {what}"));
                written += 1;
                let json: Value =
                    serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
                let params = json["parameters"].as_array().unwrap();
                for p in params {
                    assert!(p["value"].is_number(), "{what}: {p}");
                    let name = p["name"].as_str().unwrap();
                    assert!(
                        gyro || !(name.starts_with("gyro.")
                            || name == "table.heading_offset"
                            || name == "site.latitude"),
                        "{what}: accelerometer-only file carries {name}"
                    );
                }
                assert_eq!(
                    json.get("absent_triads").is_some(),
                    !gyro,
                    "{what}: absent_triads"
                );
                // apply → inspect.
                let out = d.path().join(format!("applied-{written}"));
                let mut c = strapcal_quiet();
                c.arg("apply")
                    .arg(dataset)
                    .arg("--calibration")
                    .arg(&cal)
                    .arg("--out")
                    .arg(&out);
                ok(c, &format!("apply {what}"));
                let mut c = strapcal_quiet();
                c.arg("inspect").arg(&out);
                ok(c, &format!("inspect of apply {what}"));
                // sweep of another IMU's session, knowingly.
                let mut c = strapcal_quiet();
                c.arg("sweep")
                    .arg(&sweep)
                    .arg("--calibration")
                    .arg(&cal)
                    .args(["--allow-other-imu", "--json"]);
                let doc: Value = serde_json::from_str(&ok(c, &format!("sweep {what}"))).unwrap();
                // An accelerometer-only file says its gyro stays uncorrected.
                let warns = doc["warnings"].to_string();
                assert_eq!(
                    warns.contains("accelerometer-only"),
                    !gyro,
                    "{what}: {warns}"
                );
                // report (HTML, Markdown and JSON; no PDF, so no browser).
                let rep = d.path().join(format!("report-{written}"));
                let mut c = strapcal_quiet();
                c.arg("report")
                    .arg("--sweep")
                    .arg(&sweep)
                    .arg("--calibration")
                    .arg(&cal)
                    .arg("--allow-other-imu")
                    .arg("--out")
                    .arg(&rep);
                ok(c, &format!("report {what}"));
            }
        }
    }
    assert_eq!(written, PROCEDURES.len() * 2 * 3);
}

#[test]
fn whu_accelerometer_only_calibrate_apply_inspect() {
    let Some(gz) = external::external("whu_imu_course/six_position_acc_increments.csv.gz") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    external::whu_six_position_dataset(d.path(), &gz);
    let cal = d.path().join("cal.json");
    // No site latitude and no --latitude-deg: an accelerometer-only fit
    // does not need one.
    let mut c = strapcal_quiet();
    c.arg("calibrate")
        .arg(d.path())
        .arg("--out")
        .arg(&cal)
        .arg("--json");
    let doc: Value = serde_json::from_str(&ok(c, "calibrate")).unwrap();
    let text = std::fs::read_to_string(&cal).unwrap();
    assert!(!text.contains("\"gyro."), "no gyro parameter in the file");
    assert!(!text.contains("heading_offset") && !text.contains("site.latitude"));
    assert_eq!(
        doc["calibration"]["absent_triads"],
        serde_json::json!(["gyro"])
    );
    let out = d.path().join("corrected");
    let mut c = strapcal_quiet();
    c.arg("apply")
        .arg(d.path())
        .arg("--calibration")
        .arg(&cal)
        .arg("--out")
        .arg(&out);
    ok(c, "apply");
    let mut c = strapcal_quiet();
    c.arg("inspect").arg(&out).arg("--json");
    let insp: Value = serde_json::from_str(&ok(c, "inspect")).unwrap();
    // The corrected face axes read the README's local gravity 9.7936 m/s²
    // within the table model's misfit on this hand-placed recording
    // (0.1 m/s²: the y faces are tilted by about 1.3°).
    let steps = insp["dataset"]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 6);
    for (k, axis, sign) in [
        (0, 2, -1.0),
        (1, 2, 1.0),
        (2, 0, 1.0),
        (3, 0, -1.0),
        (4, 1, -1.0),
        (5, 1, 1.0),
    ] {
        let f = steps[k]["average"]["f_m_s2"][axis].as_f64().unwrap() * sign;
        assert!((f - 9.7936).abs() < 0.1, "step {k}: {f}");
    }
}
