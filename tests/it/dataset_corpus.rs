//! The bad-input corpus (`tests/corpus/`, written by `make.py`): every case
//! must fail with one `Error::Input` naming the file, line, column and
//! field, and saying what was expected. A few run through the binary too:
//! exit code 2, one line on stderr, nothing on stdout.

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use strapcal::dataset::{load, LoadOptions};
use strapcal::Error;

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(name)
}

/// Expected location: file name, line, column, field; and a message part.
struct Want {
    file: &'static str,
    line: Option<u64>,
    column: Option<u64>,
    field: Option<&'static str>,
    says: &'static str,
}

fn check(case: &str, want: Want) {
    let err = load(
        &corpus(case),
        &LoadOptions {
            strict: false,
            ..Default::default()
        },
    )
    .expect_err(case);
    let Error::Input { location, message } = &err else {
        panic!("{case}: expected Error::Input, got {err}");
    };
    let file = location.file.as_ref().expect("file");
    assert!(file.ends_with(want.file), "{case}: file {}", file.display());
    assert_eq!(location.line, want.line, "{case}: {err}");
    assert_eq!(location.column, want.column, "{case}: {err}");
    assert_eq!(location.field.as_deref(), want.field, "{case}: {err}");
    assert!(message.contains(want.says), "{case}: {message}");
    assert!(
        message.contains("expected"),
        "{case}: says what was expected: {message}"
    );
    assert!(!err.to_string().contains('\n'), "{case}: one line");
}

#[test]
fn malformed_row() {
    check(
        "malformed-row",
        Want {
            file: "a.csv",
            line: Some(5),
            column: Some(3),
            field: Some("gy"),
            says: "'abc' is not a number",
        },
    );
}

#[test]
fn ragged_row() {
    check(
        "ragged-row",
        Want {
            file: "a.csv",
            line: Some(6),
            column: Some(6),
            field: Some("ay"),
            says: "row has 5 field(s)",
        },
    );
}

#[test]
fn missing_column() {
    check(
        "missing-column",
        Want {
            file: "a.csv",
            line: Some(1),
            column: None,
            field: Some("gz"),
            says: "missing column 'gz'",
        },
    );
}

#[test]
fn duplicated_column() {
    check(
        "duplicated-column",
        Want {
            file: "a.csv",
            line: Some(1),
            column: Some(6),
            field: Some("ax"),
            says: "duplicated column",
        },
    );
}

#[test]
fn non_monotonic_time() {
    check(
        "non-monotonic-time",
        Want {
            file: "b.csv",
            line: Some(8),
            column: Some(1),
            field: Some("t"),
            says: "is not after the previous",
        },
    );
}

#[test]
fn time_jump_is_a_gap() {
    check(
        "time-jump",
        Want {
            file: "b.csv",
            line: Some(10),
            column: Some(1),
            field: Some("t"),
            says: "gap of 1.01",
        },
    );
}

#[test]
fn nan_value() {
    check(
        "nan-value",
        Want {
            file: "a.csv",
            line: Some(4),
            column: Some(5),
            field: Some("ax"),
            says: "'NaN' is not finite",
        },
    );
}

#[test]
fn inf_value() {
    check(
        "inf-value",
        Want {
            file: "a.csv",
            line: Some(11),
            column: Some(7),
            field: Some("az"),
            says: "'inf' is not finite",
        },
    );
}

#[test]
fn saturated_value() {
    check(
        "saturated",
        Want {
            file: "a.csv",
            line: Some(14),
            column: Some(7),
            field: Some("az"),
            says: "saturation limit",
        },
    );
}

#[test]
fn empty_step() {
    check(
        "empty-step",
        Want {
            file: "b.csv",
            line: Some(2),
            column: None,
            field: None,
            says: "step 'b' has no samples",
        },
    );
}

#[test]
fn manifest_unknown_key() {
    check(
        "unknown-key",
        Want {
            file: "dataset.toml",
            line: Some(24),
            column: Some(1),
            field: Some("samples.colour"),
            says: "unknown field `colour`",
        },
    );
}

#[test]
fn manifest_wrong_type() {
    check(
        "wrong-type",
        Want {
            file: "dataset.toml",
            line: Some(21),
            column: Some(11),
            field: Some("samples.rate_hz"),
            says: "invalid type",
        },
    );
}

#[test]
fn unknown_unit() {
    check(
        "unknown-unit",
        Want {
            file: "dataset.toml",
            line: Some(12),
            column: Some(7),
            field: Some("gyro.unit"),
            says: "unknown angular-rate unit 'furlong/s'",
        },
    );
}

#[test]
fn log_shorter_than_the_procedure() {
    check(
        "short-log",
        Want {
            file: "dataset.toml",
            line: Some(32),
            column: Some(8),
            field: Some("step.label"),
            says: "shorter than the procedure",
        },
    );
}

#[test]
fn corrupt_gzip() {
    check(
        "corrupt-gzip",
        Want {
            file: "log.csv.gz",
            line: None,
            column: None,
            field: None,
            says: "cannot decompress",
        },
    );
}

#[test]
fn step_not_in_the_procedure() {
    check(
        "unknown-step",
        Want {
            file: "dataset.toml",
            line: Some(34),
            column: Some(8),
            field: Some("step.label"),
            says: "step 'c' is not in procedure",
        },
    );
}

#[test]
fn step_missing_from_the_manifest() {
    check(
        "missing-step",
        Want {
            file: "dataset.toml",
            line: None,
            column: None,
            field: Some("step"),
            says: "no [[step]] for it",
        },
    );
}

fn binary_fails(case: &str, says: &str) {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["inspect", "--json"])
        .arg(corpus(case))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{case}");
    assert!(out.stdout.is_empty(), "{case}: nothing on stdout");
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{case}: one line: {err}");
    assert!(
        err.starts_with("strapcal: error: ") && err.contains(says),
        "{case}: {err}"
    );
}

#[test]
fn binary_reports_one_line_and_exit_code_2() {
    binary_fails("malformed-row", "a.csv:5:3: field 'gy'");
    binary_fails("unknown-key", "dataset.toml:24:1: field 'samples.colour'");
    binary_fails("short-log", "shorter than the procedure");
    binary_fails("nan-value", "a.csv:4:5: field 'ax'");
}

#[test]
fn binary_inspect_json_on_a_good_dataset() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/dataset-small");
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["inspect", "--json"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let steps = v["dataset"]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 4);
    assert_eq!(steps[0]["average"]["label"], "up");
    assert_eq!(steps[0]["average"]["count"], 600);
    assert!(steps[0]["static_check"]["moving"] == false);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("NaN"));
    // Human table too.
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .arg("inspect")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("spin") && text.contains("integrated angle"),
        "{text}"
    );
}
