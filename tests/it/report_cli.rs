//! `strapcal report` on the shipped Kyiv pair (simulated heading sweep +
//! tumble of the paper-like RLG IMU): the report's sweep and calibration
//! parts are exactly `sweep --json` / `calibrate --json` (the reference is
//! the other command's output, not the report's own code), the headline
//! numbers shown in the HTML are the JSON's, the output is byte-identical
//! under `SOURCE_DATE_EPOCH`, the HTML is self-contained, and the folder is
//! published safely.

use crate::support::root;
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn sweep_ds() -> PathBuf {
    root().join("data/sim/kyiv-rlg/heading-sweep-30")
}
fn tumble_ds() -> PathBuf {
    root().join("data/sim/kyiv-rlg/tumble-24")
}
fn shipped_cal() -> PathBuf {
    root().join("data/calibrations/kyiv-rlg-tumble-24-full.json")
}

fn strapcal(cwd: &Path) -> Command {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.current_dir(cwd).env("SOURCE_DATE_EPOCH", "1781568000");
    c
}

/// The Kyiv report (calibration fitted on the tumble) into `cwd/out`.
fn kyiv_report(cwd: &Path, out: &str) -> PathBuf {
    strapcal(cwd)
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--model", "full"])
        .arg("--calibrate-on")
        .arg(tumble_ds())
        .arg("--out")
        .arg(out)
        .assert()
        .success();
    cwd.join(out)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn stdout_json(c: &mut Command) -> Value {
    let out = c.assert().success().get_output().stdout.clone();
    serde_json::from_slice(&out).unwrap()
}

#[test]
fn sweep_part_equals_sweep_json_with_fitted_calibration() {
    let d = tempfile::tempdir().unwrap();
    let dir = kyiv_report(d.path(), "r");
    let report = json(&dir.join("report.json"));
    // The calibration the report fitted is the shipped one, byte for byte
    // (the shipped file was made by `calibrate tumble-24 --model full`).
    assert_eq!(
        std::fs::read(dir.join("calibration.json")).unwrap(),
        std::fs::read(shipped_cal()).unwrap()
    );
    // Reference: `strapcal sweep --json` with the report's calibration
    // file, run inside the report folder so the file name is the same.
    let reference = stdout_json(strapcal(&dir).arg("sweep").arg(sweep_ds()).args([
        "--calibration",
        "calibration.json",
        "--json",
    ]));
    assert_eq!(report["sweep"], reference);
    // And the calibration part is `strapcal calibrate --json`.
    let cal = stdout_json(
        strapcal(d.path())
            .arg("calibrate")
            .arg(tumble_ds())
            .args(["--model", "full", "--json"]),
    );
    assert_eq!(report["calibration"]["calibrate"], cal);
}

#[test]
fn sweep_part_equals_sweep_json_with_calibration_file() {
    let d = tempfile::tempdir().unwrap();
    let cal = shipped_cal();
    strapcal(&root())
        .arg("report")
        .arg("--sweep")
        .arg("data/sim/kyiv-rlg/heading-sweep-30")
        .arg("--calibration")
        .arg("data/calibrations/kyiv-rlg-tumble-24-full.json")
        .arg("--out")
        .arg(d.path().join("r"))
        .assert()
        .success();
    let report = json(&d.path().join("r/report.json"));
    let reference = stdout_json(strapcal(&root()).args([
        "sweep",
        "data/sim/kyiv-rlg/heading-sweep-30",
        "--calibration",
        "data/calibrations/kyiv-rlg-tumble-24-full.json",
        "--json",
    ]));
    assert_eq!(report["sweep"], reference);
    assert_eq!(report["calibration"]["source"], "file");
    assert_eq!(
        report["provenance"]["calibration_file"]["fingerprint"],
        Value::String(strapcal::report::bytes_fingerprint(
            &std::fs::read(cal).unwrap()
        ))
    );
    // The README's numbers (out-of-sample, 10.052′ → 1.549′).
    assert_eq!(report["summary"]["after"], "out-of-sample");
    let before = report["summary"]["rms_before_arcmin"].as_f64().unwrap();
    let after = report["summary"]["rms_after_arcmin"].as_f64().unwrap();
    assert!((before - 10.052).abs() < 5e-4, "{before}");
    assert!((after - 1.549).abs() < 5e-4, "{after}");
}

/// The headline numbers as the documents print them (3 decimals, mg 4).
fn headlines(report: &Value) -> Vec<String> {
    let s = &report["summary"];
    let f = |k: &str, d: usize| format!("{:.*}", d, s[k].as_f64().unwrap());
    vec![
        f("rms_before_arcmin", 3),
        f("rms_after_arcmin", 3),
        f("noise_sigma_rms_arcmin", 3),
        f("harmonic_amplitude_before_arcmin", 3),
        f("implied_horizontal_accel_bias_mg", 4),
        f("harmonic_amplitude_after_arcmin", 3),
    ]
}

#[test]
fn headline_numbers_in_html_and_markdown_equal_json() {
    let d = tempfile::tempdir().unwrap();
    let dir = kyiv_report(d.path(), "r");
    let report = json(&dir.join("report.json"));
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for n in headlines(&report) {
        assert!(
            html.contains(&format!("<td>{n}")),
            "{n} not in the HTML summary"
        );
        assert!(md.contains(&n), "{n} not in the Markdown");
    }
    for doc in [&html, &md] {
        assert!(!doc.contains("NaN") && !doc.contains("inf′") && !doc.contains(" inf "));
    }
    assert!(!std::fs::read_to_string(dir.join("report.json"))
        .unwrap()
        .contains("NaN"));
    // Every per-position error appears in the table.
    for p in report["sweep"]["positions"].as_array().unwrap() {
        let e = format!("{:.3}", p["error_arcmin"].as_f64().unwrap());
        assert!(html.contains(&format!(">{e}<")), "{e}");
    }
    // The figures are linked from the Markdown and written beside it.
    for f in ["fig3.svg", "correlation.svg", "residuals.svg"] {
        assert!(md.contains(&format!("]({f})")), "{f}");
        assert!(std::fs::read_to_string(dir.join(f))
            .unwrap()
            .starts_with("<svg"));
    }
}

#[test]
fn same_source_date_epoch_gives_byte_identical_reports() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let ra = kyiv_report(a.path(), "r");
    let rb = kyiv_report(b.path(), "r");
    for f in [
        "report.html",
        "report.md",
        "report.json",
        "fig3.svg",
        "correlation.svg",
        "residuals.svg",
        "calibration.json",
    ] {
        assert_eq!(
            std::fs::read(ra.join(f)).unwrap(),
            std::fs::read(rb.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let report = json(&ra.join("report.json"));
    assert_eq!(report["provenance"]["created_utc"], "2026-06-16T00:00:00Z");
}

#[test]
fn html_is_self_contained() {
    let d = tempfile::tempdir().unwrap();
    let dir = kyiv_report(d.path(), "r");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let lower = html.to_ascii_lowercase();
    assert!(!lower.contains("http://") && !lower.contains("https://"));
    assert!(!lower.contains("<script"));
    assert!(!lower.contains("src=") && !lower.contains("href="));
    assert!(!lower.contains("@import") && !lower.contains("url("));
    // Print rules: page size/margins, one section per page, unsplit rows.
    for rule in [
        "@page",
        "@media print",
        "break-before: page",
        "break-inside: avoid",
        "table-layout: fixed",
    ] {
        assert!(html.contains(rule), "{rule}");
    }
    // Fig. 3 (in the summary and in its section), correlation, residuals.
    assert_eq!(html.matches("<svg").count(), 4);
}

#[test]
fn existing_folder_needs_force_and_inputs_are_never_replaced() {
    let d = tempfile::tempdir().unwrap();
    let dir = kyiv_report(d.path(), "r");
    let first = std::fs::read(dir.join("report.json")).unwrap();
    // A non-empty folder is refused (bad input, exit 2) and left alone.
    let out = strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--out", "r"])
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let err = String::from_utf8(out).unwrap();
    assert!(err.contains("--out") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(dir.join("report.json")).unwrap(), first);
    // With --force it is replaced: now a report without calibration.
    strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--out", "r", "--force"])
        .assert()
        .success();
    let report = json(&dir.join("report.json"));
    assert!(report["calibration"].is_null());
    assert!(!dir.join("calibration.json").exists());
    // No staging folder is left behind.
    let names: Vec<String> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["r".to_string()]);
    // A folder holding an input is never replaced, even with --force.
    let copy = d.path().join("cal");
    std::fs::create_dir(&copy).unwrap();
    std::fs::copy(shipped_cal(), copy.join("c.json")).unwrap();
    strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--calibration", "cal/c.json", "--out", "cal", "--force"])
        .assert()
        .code(2);
    assert!(copy.join("c.json").exists());
}

#[test]
fn calibration_only_session_says_there_is_no_sweep() {
    let d = tempfile::tempdir().unwrap();
    strapcal(d.path())
        .arg("report")
        .args(["--model", "full"])
        .arg("--calibrate-on")
        .arg(tumble_ds())
        .args(["--out", "r"])
        .assert()
        .success();
    let report = json(&d.path().join("r/report.json"));
    assert!(report["sweep"].is_null());
    assert_eq!(report["summary"]["has_sweep"], false);
    let html = std::fs::read_to_string(d.path().join("r/report.html")).unwrap();
    assert!(html.contains("There is no heading sweep in this session"));
    assert!(!d.path().join("r/fig3.svg").exists());
}

#[test]
fn specification_gives_pass_fail_with_margins() {
    let d = tempfile::tempdir().unwrap();
    let spec = root().join("docs/report-example/spec-example.toml");
    strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .arg("--calibration")
        .arg(shipped_cal())
        .arg("--spec")
        .arg(&spec)
        .args(["--out", "r"])
        .assert()
        .success();
    let report = json(&d.path().join("r/report.json"));
    let sp = &report["specification"];
    let lines = sp["lines"].as_array().unwrap();
    // 3 + 3 + 6 per triad, one per noise limit (no --allan: not
    // determined), and the latitude line.
    assert_eq!(lines.len(), 2 * 12 + 4 + 1);
    for l in lines {
        if let (Some(v), Some(m)) = (l["abs_value"].as_f64(), l["margin"].as_f64()) {
            let limit = l["limit"].as_f64().unwrap();
            assert!((limit - v - m).abs() < 1e-12);
            assert_eq!(l["verdict"], if m >= 0.0 { "PASS" } else { "FAIL" });
        } else {
            assert_eq!(l["verdict"], "NOT DETERMINED");
        }
    }
    // The latitude line: 1.549′ RMS after against 2′.
    let lat = lines.last().unwrap();
    assert_eq!(lat["verdict"], "PASS");
    assert_eq!(report["summary"]["specification_verdict"], sp["verdict"]);
    // A bad specification is bad input with its location.
    std::fs::write(d.path().join("bad.toml"), "[gyro]\nbias = 1\n").unwrap();
    let out = strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--spec", "bad.toml", "--out", "r2"])
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    assert!(String::from_utf8(out).unwrap().contains("bad.toml:2"));
    assert!(!d.path().join("r2").exists());
}

#[test]
fn user_strings_are_escaped() {
    // An IMU name with markup, in a copy of the sweep dataset.
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("ds");
    copy_dir(&sweep_ds(), &ds);
    let m = std::fs::read_to_string(ds.join("dataset.toml")).unwrap();
    let line = m
        .lines()
        .find(|l| l.starts_with("imu"))
        .unwrap()
        .to_string();
    std::fs::write(
        ds.join("dataset.toml"),
        m.replace(&line, "imu = \"<script>x</script> & |pipe|\""),
    )
    .unwrap();
    strapcal(d.path())
        .args(["report", "--sweep", "ds", "--out", "r"])
        .assert()
        .success();
    let html = std::fs::read_to_string(d.path().join("r/report.html")).unwrap();
    assert!(!html.contains("<script>"));
    assert!(html.contains("&lt;script&gt;x&lt;/script&gt; &amp; |pipe|"));
    let md = std::fs::read_to_string(d.path().join("r/report.md")).unwrap();
    assert!(md.contains("&lt;script&gt;") && md.contains("\\|pipe\\|"));
}

/// Sections 6 and 7: the noise part is exactly `strapcal allan --json` of
/// the same log (analysed by the report, or read back from that JSON), the
/// qualification part exactly `strapcal qualify --json` with the same
/// noise model, procedure, site latitude and dwell; the summary quotes the
/// qualification verdict; the figures are embedded and beside report.md.
#[test]
fn noise_and_qualification_sections_equal_allan_and_qualify_json() {
    let d = tempfile::tempdir().unwrap();
    let step = sweep_ds().join("steps/step-01.csv.gz");
    let instance = root().join("data/sim/kyiv-rlg/paper-rlg-unit11.toml");
    let allan = stdout_json(strapcal(d.path()).arg("allan").arg(&step).arg("--json"));
    std::fs::write(
        d.path().join("allan.json"),
        serde_json::to_string(&allan).unwrap(),
    )
    .unwrap();
    strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .arg("--calibration")
        .arg(shipped_cal())
        .arg("--allan")
        .arg(&step)
        .arg("allan.json")
        .args(["--target-arcmin", "1", "--dwell-s", "2400", "--imu"])
        .arg(&instance)
        .args(["--out", "r"])
        .assert()
        .success();
    let report = json(&d.path().join("r/report.json"));
    let noise = report["noise"].as_array().unwrap();
    assert_eq!(noise.len(), 2);
    assert_eq!(noise[0]["kind"], "log");
    assert_eq!(noise[1]["kind"], "allan-json");
    assert_eq!(first_difference(&noise[0]["allan"], &allan, ""), None);
    assert_eq!(first_difference(&noise[1]["allan"], &allan, ""), None);
    let lat = report["provenance"]["site_latitude_deg"].as_f64().unwrap();
    let q = stdout_json(
        strapcal(d.path())
            .args(["qualify", "--imu"])
            .arg(&instance)
            .args(["--procedure", "heading-sweep-30", "--target-arcmin", "1"])
            .args([
                "--dwell-s",
                "2400",
                "--latitude-deg",
                &format!("{lat:?}"),
                "--json",
            ]),
    );
    let section = &report["qualification"]["qualify"];
    assert_eq!(section, &q);
    let nominal = q["qualification"]["variants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["estimator"] == "nominal" && v["flipped"] == false)
        .unwrap();
    assert_eq!(
        report["summary"]["qualification_verdict"],
        nominal["verdict"]
    );
    assert_eq!(report["summary"]["qualification_reason"], nominal["reason"]);
    let html = std::fs::read_to_string(d.path().join("r/report.html")).unwrap();
    for id in [
        "id=\"noise\"",
        "id=\"qualification\"",
        "6. Noise",
        "7. Qualification",
    ] {
        assert!(html.contains(id), "{id} missing from report.html");
    }
    for f in ["allan-1.svg", "allan-2.svg", "qualification.svg"] {
        assert!(d.path().join("r").join(f).is_file(), "{f} not written");
    }
    assert!(report["not_included"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| !s.as_str().unwrap().contains("Noise")));
}

/// The JSON path and values of the first difference between two documents.
fn first_difference(a: &Value, b: &Value, path: &str) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for k in x.keys().chain(y.keys()) {
                let (u, v) = (
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                );
                if let Some(d) = first_difference(u, v, &format!("{path}.{k}")) {
                    return Some(d);
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, &format!("{path}[{i}]"))),
        _ => (a != b).then(|| format!("{path}: {a} vs {b}")),
    }
}

/// A qualification without a noise model is bad input naming the flag,
/// and nothing is written.
#[test]
fn qualification_without_noise_model_names_the_flag() {
    let d = tempfile::tempdir().unwrap();
    let out = strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(sweep_ds())
        .args(["--target-arcmin", "1", "--out", "r"])
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let err = String::from_utf8(out).unwrap();
    assert!(err.contains("--target-arcmin"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!d.path().join("r").exists());
}
