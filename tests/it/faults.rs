//! Regression tests of the fault catalogue (the reliability issue), each
//! named after its case: the outcome is the documented rule — bad input
//! (malformed or a user's mistake) exits 2 with exactly one line naming
//! file:line:column and the field or the option; the file system refusing
//! exits 1; nothing panics (exit 101).

use crate::support::{root, strapcal_quiet_in};
use assert_cmd::Command;
use std::path::{Path, PathBuf};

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
    let (code, err) = run(strapcal_quiet_in(t.path()).arg("inspect").arg(&d));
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
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .args(["--calibration", "cal.json"]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("cal.json:1:"), "{err}");
    std::fs::write(t.path().join("p.toml"), b"name = \"\xc3\x28\"\n").unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path()).args(["procedure", "show", "p.toml"]));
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
    let (code, err) = run(strapcal_quiet_in(t.path()).arg("inspect").arg(&d));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("dataset.toml:"), "{err}");
}

#[test]
fn r11_imu_toml_syntax_error_has_its_position_not_kind() {
    let t = tempfile::tempdir().unwrap();
    std::fs::write(t.path().join("imu.toml"), "kind = \"preset\"\nname = \n").unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path()).args([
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
    let (code, err) = run(strapcal_quiet_in(t.path())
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
    let (code, err) = run(strapcal_quiet_in(t.path())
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
    let (code, err) = run(strapcal_quiet_in(t.path())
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
    let (code, err) = run(strapcal_quiet_in(t.path()).arg("inspect").arg(&d));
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
        let (code, err) = run(strapcal_quiet_in(t.path()).arg("latitude").arg("--averages").arg(&p));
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
        let (code, err) = run(strapcal_quiet_in(t.path())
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
    // Within the bound (a corrupt but finite 5e5 m/s²) the reader cannot
    // tell the sample from a jolt, so ingest accepts it: the fit terminates
    // with finite numbers (exit 0, the calibration written) and the static
    // check of the position holding it says so on stderr. Its |f| is the
    // mean over the step file's 2400 rows with the corrupt sample
    // (218.11592 m/s², computed with awk from the file, not by strapcal).
    let d = tumble_with_sample(t.path(), "5e5");
    let cal = t.path().join("c.json");
    let (code, err) = run(strapcal_quiet_in(t.path())
        .args(["calibrate", "--out"])
        .arg(&cal)
        .arg(&d)
        .timeout(std::time::Duration::from_secs(60)));
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("NaN") && !err.contains("inf"), "{err}");
    assert!(
        err.contains("warning: position '+x 180': |f| = 218.11592 m/s2 but gravity is"),
        "{err}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let params = doc["parameters"].as_array().unwrap();
    assert!(!params.is_empty());
    for p in params {
        // A term the corrupt sample left undetermined at the declared
        // (tactical) grade is held: no σ, the σ it would have had instead.
        let sigma = if p["determined"] == false {
            "undetermined.sigma_if_fitted"
        } else {
            "sigma"
        };
        for k in ["value", sigma] {
            let v = k.split('.').fold(p, |v, f| &v[f]).as_f64();
            assert!(
                v.is_some_and(f64::is_finite),
                "{}: {k} {:?}",
                p["name"],
                p[k]
            );
        }
    }
    // Under --strict the same warning is the error: exit 2, one line at the
    // step's label in the manifest, and no calibration written.
    let strict = t.path().join("strict.json");
    let (code, err) = run(strapcal_quiet_in(t.path())
        .args(["calibrate", "--strict", "--out"])
        .arg(&strict)
        .arg(&d)
        .timeout(std::time::Duration::from_secs(60)));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(
        err.contains(
            "dataset.toml:48:8: field 'step.label': position '+x 180': |f| = 218.11592 m/s2"
        ) && err.contains("(an error in strict mode)"),
        "{err}"
    );
    assert!(!strict.exists());
}

/// A copy of the shipped Kyiv tumble (manifest and step files) in `dir`.
fn tumble_full_copy(dir: &Path) -> PathBuf {
    let src = root().join("data/sim/kyiv-rlg/tumble-24");
    let d = dir.join("tumble-copy");
    std::fs::create_dir_all(d.join("steps")).unwrap();
    for e in std::fs::read_dir(src.join("steps")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), d.join("steps").join(e.file_name())).unwrap();
    }
    std::fs::copy(src.join("dataset.toml"), d.join("dataset.toml")).unwrap();
    d
}

#[test]
fn r1_an_output_that_is_any_file_read_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let d = tumble_full_copy(t.path());
    let step = d.join("steps/step-01.csv.gz");
    let before = std::fs::read(&step).unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("calibrate")
        .arg(&d)
        .arg("--out")
        .arg(&step));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(err.contains("--out") && err.contains("input"), "{err}");
    assert_eq!(std::fs::read(&step).unwrap(), before);

    // Through a symlink to the step file: refused too (a link is not a
    // regular file, and it resolves to an input).
    #[cfg(unix)]
    {
        let link = t.path().join("link.json");
        std::os::unix::fs::symlink(&step, &link).unwrap();
        let (code, err) = run(strapcal_quiet_in(t.path())
            .arg("calibrate")
            .arg(&d)
            .arg("--out")
            .arg(&link));
        assert_eq!(code, 2, "{err}");
        assert_eq!(std::fs::read(&step).unwrap(), before);
    }

    // A step file named .svg given as the sweep's plot.
    let s = sweep_copy(t.path());
    let text = std::fs::read_to_string(s.join("dataset.toml")).unwrap();
    let first = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("file = \""))
        .map(|l| l.trim_end_matches('"').to_string())
        .unwrap();
    let svg = s.join("s.svg");
    std::fs::copy(&first, &svg).unwrap();
    std::fs::write(
        s.join("dataset.toml"),
        text.replacen(&format!("\"{first}\""), "\"s.svg\"", 1),
    )
    .unwrap();
    let before = std::fs::read(&svg).unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("sweep")
        .arg(&s)
        .arg("--plot")
        .arg(&svg));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert_eq!(std::fs::read(&svg).unwrap(), before);

    // qualify: the IMU file as its own plot.
    let imu = t.path().join("imu.svg");
    std::fs::copy(root().join("data/imu/nav-rlg.toml"), &imu).unwrap();
    let before = std::fs::read(&imu).unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path())
        .args([
            "qualify",
            "--procedure",
            "heading-sweep-30",
            "--target-arcmin",
            "1",
            "--imu",
        ])
        .arg(&imu)
        .arg("--plot")
        .arg(&imu));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert_eq!(std::fs::read(&imu).unwrap(), before);

    // apply: the calibration inside the output folder.
    let o = t.path().join("o");
    std::fs::create_dir_all(&o).unwrap();
    let cal = o.join("averages.csv");
    std::fs::copy(
        root().join("data/calibrations/kyiv-rlg-tumble-24-full.json"),
        &cal,
    )
    .unwrap();
    let before = std::fs::read(&cal).unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("apply")
        .arg(&s)
        .arg("--calibration")
        .arg(&cal)
        .arg("--out")
        .arg(&o)
        .arg("--force"));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert_eq!(std::fs::read(&cal).unwrap(), before);
}

#[test]
fn r9_exit_codes_follow_one_rule() {
    let t = tempfile::tempdir().unwrap();
    let s = sweep_copy(t.path());
    let d = tumble_full_copy(t.path());
    // The file system refusing: 1.
    // (The full model: bias-scale leaves this session's cross-axis terms
    // in the residuals, and its misfit warning would precede the error.)
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("calibrate")
        .arg(&d)
        .args(["--model", "full"])
        .arg("--out")
        .arg(t.path().join("nodir/x.json")));
    assert_eq!(code, 1, "{err}");
    one_line(&err);
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("sweep")
        .arg(&s)
        .arg("--plot")
        .arg(t.path().join("nodir/p.svg")));
    assert_eq!(code, 1, "{err}");
    one_line(&err);
    let (code, err) =
        run(strapcal_quiet_in(t.path()).args(["allan", "nonexist.csv", "--rate-hz", "10"]));
    assert_eq!(code, 1, "{err}");
    one_line(&err);
    // Malformed input: 2 — a corrupt gzip, a manifest `file` that is a folder.
    let bad = t.path().join("bad.csv.gz");
    let mut gz = std::fs::read(d.join("steps/step-01.csv.gz")).unwrap();
    gz.truncate(gz.len() / 2);
    std::fs::write(&bad, &gz).unwrap();
    let (code, err) =
        run(strapcal_quiet_in(t.path()).args(["allan", "bad.csv.gz", "--rate-hz", "1"]));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    let text = std::fs::read_to_string(d.join("dataset.toml")).unwrap();
    std::fs::create_dir_all(d.join("folder")).unwrap();
    std::fs::write(
        d.join("dataset.toml"),
        text.replacen("\"steps/step-01.csv.gz\"", "\"folder\"", 1),
    )
    .unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path()).arg("inspect").arg(&d));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(
        err.contains("step.file") && err.contains("is a folder"),
        "{err}"
    );
}

#[test]
fn r10_outputs_of_one_command_are_published_together_and_never_through_links() {
    let t = tempfile::tempdir().unwrap();
    let log = t.path().join("log.csv");
    let mut text = String::from("gx,gy,gz\n");
    for i in 0..2000u32 {
        let v = f64::from((i * 7919) % 101) * 1e-3;
        text.push_str(&format!("{v},{},{}\n", -v, 2.0 * v));
    }
    std::fs::write(&log, text).unwrap();
    let ok = t.path().join("ok.csv");
    let (code, err) = run(strapcal_quiet_in(t.path())
        .args(["allan", "log.csv", "--rate-hz", "100", "--csv"])
        .arg(&ok)
        .arg("--plot")
        .arg(t.path().join("nodir/p.svg")));
    assert_eq!(code, 1, "{err}");
    assert!(
        !ok.exists(),
        "the CSV was published although the plot failed"
    );
    let left: Vec<_> = std::fs::read_dir(t.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(left.is_empty(), "temporaries left: {left:?}");
    // A symlink as an output folder is refused (not replaced by a folder).
    #[cfg(unix)]
    {
        let real = t.path().join("real");
        std::fs::create_dir_all(&real).unwrap();
        let link = t.path().join("linked");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
        let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
        let (code, err) = run(strapcal_quiet_in(t.path())
            .arg("apply")
            .arg(&sweep)
            .arg("--calibration")
            .arg(&cal)
            .arg("--out")
            .arg(&link));
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("symbolic link"), "{err}");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        std::fs::remove_file(&link).unwrap();
    }
    // An existing non-regular target (a device node) is refused, not replaced.
    #[cfg(unix)]
    {
        let (code, err) = run(strapcal_quiet_in(t.path()).args([
            "allan",
            "log.csv",
            "--rate-hz",
            "100",
            "--csv",
            "/dev/null",
        ]));
        assert_eq!(code, 2, "{err}");
        one_line(&err);
        assert!(
            err.contains("--csv") && err.contains("regular file"),
            "{err}"
        );
        assert!(!std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_file());
    }
}

#[test]
fn r11_a_malformed_calibration_file_names_the_json_path_of_the_bad_value() {
    let t = tempfile::tempdir().unwrap();
    let s = sweep_copy(t.path());
    let text =
        std::fs::read_to_string(root().join("data/calibrations/kyiv-rlg-tumble-24-full.json"))
            .unwrap();
    // The third parameter's value replaced by null.
    let mut n = 0;
    let bad: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("\"value\":") {
                n += 1;
                if n == 3 {
                    return "      \"value\": null,".to_string();
                }
            }
            l.to_string()
        })
        .collect::<Vec<_>>()
        .join("\n");
    let cal = t.path().join("cal.json");
    std::fs::write(&cal, bad).unwrap();
    let (code, err) = run(strapcal_quiet_in(t.path())
        .arg("sweep")
        .arg(&s)
        .arg("--calibration")
        .arg(&cal));
    assert_eq!(code, 2, "{err}");
    one_line(&err);
    assert!(
        err.contains("parameters[2].value") && err.contains("cal.json:"),
        "{err}"
    );
}
