//! Regression tests of the fault catalogue (the reliability issue), each
//! named after its case: the outcome is the documented rule — bad input
//! (malformed or a user's mistake) exits 2 with exactly one line naming
//! file:line:column and the field or the option; the file system refusing
//! exits 1; nothing panics (exit 101).

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn strapcal(cwd: &Path) -> Command {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.current_dir(cwd).arg("--quiet");
    c
}

/// Exit code and stderr of a run.
fn run(c: &mut Command) -> (i32, String) {
    let out = c.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn one_line(err: &str) {
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
}

/// A copy of the shipped Kyiv sweep's manifest in `dir`, pointing at the
/// shipped step files.
fn sweep_copy(dir: &Path) -> PathBuf {
    let src = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let d = dir.join("sweep");
    std::fs::create_dir_all(&d).unwrap();
    let text = std::fs::read_to_string(src.join("dataset.toml")).unwrap();
    let steps = src.join("steps");
    let text = text.replace("\"steps/", &format!("\"{}/", steps.display()));
    std::fs::write(d.join("dataset.toml"), text).unwrap();
    d
}

#[test]
fn r8_invalid_utf8_in_a_manifest_is_bad_input_with_its_position() {
    let t = tempfile::tempdir().unwrap();
    let d = sweep_copy(t.path());
    let mut bytes = std::fs::read(d.join("dataset.toml")).unwrap();
    bytes.extend_from_slice(b"\n# caf\xe9\n");
    std::fs::write(d.join("dataset.toml"), &bytes).unwrap();
    let (code, err) = run(strapcal(t.path()).arg("inspect").arg(&d));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(
        err.contains("dataset.toml:") && err.contains("not UTF-8"),
        "{err}"
    );
}

#[test]
fn r8_invalid_utf8_in_a_calibration_or_procedure_is_bad_input() {
    let t = tempfile::tempdir().unwrap();
    std::fs::write(t.path().join("cal.json"), b"{\"format\": \"\xff\"}").unwrap();
    let (code, err) = run(strapcal(t.path())
        .arg("sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .args(["--calibration", "cal.json"]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("cal.json:1:"), "{err}");
    std::fs::write(t.path().join("p.toml"), b"name = \"\xc3\x28\"\n").unwrap();
    let (code, err) = run(strapcal(t.path()).args(["procedure", "show", "p.toml"]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
}

#[test]
fn r7_toml_syntax_errors_are_one_line() {
    let t = tempfile::tempdir().unwrap();
    let d = sweep_copy(t.path());
    let text = std::fs::read_to_string(d.join("dataset.toml")).unwrap();
    let text = text.replacen("[site]", "[site\nbroken = ", 1);
    std::fs::write(d.join("dataset.toml"), text).unwrap();
    let (code, err) = run(strapcal(t.path()).arg("inspect").arg(&d));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("dataset.toml:"), "{err}");
}

#[test]
fn r11_imu_toml_syntax_error_has_its_position_not_kind() {
    let t = tempfile::tempdir().unwrap();
    std::fs::write(t.path().join("imu.toml"), "kind = \"preset\"\nname = \n").unwrap();
    let (code, err) = run(strapcal(t.path()).args([
        "qualify",
        "--imu",
        "imu.toml",
        "--procedure",
        "heading-sweep-30",
        "--target-arcmin",
        "1",
    ]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("imu.toml:2:"), "{err}");
    assert!(!err.contains("'kind'"), "{err}");
}

#[test]
fn r12_small_files_have_a_size_limit() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("cal.json");
    let f = std::fs::File::create(&p).unwrap();
    f.set_len((16 << 20) + 10).unwrap();
    let (code, err) = run(strapcal(t.path())
        .arg("sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .args(["--calibration", "cal.json"]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("16 MiB"), "{err}");
}

#[test]
fn r16_byte_order_mark_in_calibration_json_is_accepted() {
    let t = tempfile::tempdir().unwrap();
    let cal = std::fs::read(root().join("data/calibrations/kyiv-rlg-tumble-24-full.json")).unwrap();
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend_from_slice(&cal);
    std::fs::write(t.path().join("cal.json"), bom).unwrap();
    let (code, err) = run(strapcal(t.path())
        .arg("sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .args(["--calibration", "cal.json"]));
    assert_eq!(code, 0, "{err}");
}

#[cfg(unix)]
#[test]
fn r4_non_utf8_out_path_does_not_panic() {
    use std::os::unix::ffi::OsStrExt;
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join(std::ffi::OsStr::from_bytes(b"ds-\xff"));
    let (code, err) = run(strapcal(t.path())
        .args([
            "simulate",
            "--procedure",
            "six-position",
            "--imu",
            "nav-rlg",
        ])
        .args([
            "--latitude-deg",
            "50",
            "--dwell-s",
            "1",
            "--rate-hz",
            "10",
            "--out",
        ])
        .arg(&out));
    assert_eq!(code, 0, "{err}");
    assert!(out.join("dataset.toml").is_file());
    assert!(out.join("README.md").is_file());
}

#[test]
fn apply_refuses_step_labels_the_averages_csv_cannot_hold() {
    for bad in ["#up", " down "] {
        assert!(
            strapcal::dataset::write::check_label(bad).is_err(),
            "{bad:?}"
        );
    }
}

#[test]
fn r7_user_text_in_errors_is_escaped_to_one_line() {
    let t = tempfile::tempdir().unwrap();
    let d = sweep_copy(t.path());
    let text = std::fs::read_to_string(d.join("dataset.toml")).unwrap();
    // A unit with a newline, an ANSI escape and a right-to-left override.
    let text = text.replacen(
        "unit = \"rad/s\"",
        "unit = \"fur\\nlong\\u001b[31m\\u202e\"",
        1,
    );
    std::fs::write(d.join("dataset.toml"), text).unwrap();
    let (code, err) = run(strapcal(t.path()).arg("inspect").arg(&d));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(
        !err.contains('\u{1b}') && !err.contains('\u{202e}'),
        "{err:?}"
    );
    assert!(err.contains("fur\\nlong"), "{err}");
}

/// Found by fuzzing (`fuzz/artifacts-found/averages_csv/`): a value or its
/// rounding that overflows when converted to SI is bad input, never an
/// infinite specific force.
#[test]
fn r13_averages_values_that_overflow_in_si_are_bad_input() {
    let t = tempfile::tempdir().unwrap();
    for (i, body) in [
        "label,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_g,f_y_g,f_z_g\na,1,2,3,1e308,1,1\n",
        "label,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2\na,0e400,2,3,1,1,1\n",
    ]
    .iter()
    .enumerate()
    {
        let p = t.path().join(format!("a{i}.csv"));
        std::fs::write(&p, body).unwrap();
        let (code, err) = run(strapcal(t.path()).arg("latitude").arg("--averages").arg(&p));
        assert_eq!(code, 2, "{err}");
        one_line(&err);
        assert!(err.contains(":2:") && err.contains("out of range"), "{err}");
    }
}

/// A copy of the shipped Kyiv tumble's manifest in `dir`, pointing at the
/// shipped step files, with step 3 replaced by a plain CSV whose row 10
/// (line 11) column `ax` is `value`.
fn tumble_with_sample(dir: &Path, value: &str) -> PathBuf {
    let src = root().join("data/sim/kyiv-rlg/tumble-24");
    let d = dir.join("tumble");
    std::fs::create_dir_all(&d).unwrap();
    let steps = src.join("steps");
    let text = std::fs::read_to_string(src.join("dataset.toml"))
        .unwrap()
        .replace("\"steps/step-03.csv.gz\"", "\"step-03.csv\"")
        .replace("\"steps/", &format!("\"{}/", steps.display()));
    std::fs::write(d.join("dataset.toml"), text).unwrap();
    let mut gz = String::new();
    std::io::Read::read_to_string(
        &mut flate2::read::GzDecoder::new(
            std::fs::File::open(steps.join("step-03.csv.gz")).unwrap(),
        ),
        &mut gz,
    )
    .unwrap();
    let lines: Vec<String> = gz
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 10 {
                let mut c: Vec<&str> = l.split(',').collect();
                c[4] = value;
                c.join(",")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(d.join("step-03.csv"), lines.join("\n") + "\n").unwrap();
    d
}

#[test]
fn r0_a_sample_past_the_physical_bound_is_refused_at_ingest_not_a_hang() {
    let t = tempfile::tempdir().unwrap();
    let d = tumble_with_sample(t.path(), "1.7976931348623157e308");
    for args in [
        vec!["calibrate"],
        vec!["calibrate", "--model", "full"],
        vec!["inspect"],
    ] {
        let (code, err) = run(strapcal(t.path())
            .args(&args)
            .arg(&d)
            .timeout(std::time::Duration::from_secs(60)));
        assert_eq!(code, 2, "{args:?}: {err}");
        one_line(&err);
        assert!(
            err.contains("step-03.csv:11:5")
                && err.contains("ax")
                && err.contains("specific force"),
            "{args:?}: {err}"
        );
    }
    // Within the bound (a corrupt but finite 5e5 m/s²) the fit stays finite
    // and terminates: the result is a misfit, not a hang.
    let d = tumble_with_sample(t.path(), "5e5");
    let (code, err) = run(strapcal(t.path())
        .args(["calibrate", "--out"])
        .arg(t.path().join("c.json"))
        .arg(&d)
        .timeout(std::time::Duration::from_secs(60)));
    assert!(code == 0 || code == 2, "{code}: {err}");
    assert!(!err.contains("NaN") && !err.contains("inf"), "{err}");
}
