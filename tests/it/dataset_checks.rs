//! The dataset's checks reach the user in every command that loads a
//! dataset (the real-data issue, item 1; the reliability issue's R15):
//! a unit slip is a warning on stderr and in the JSON `warnings` of
//! `calibrate`, `sweep` and `apply`, and exit 2 under `--strict`.
//! Expected outcomes come from the unit factors themselves (57.3, 206265,
//! 9.81), not from the code under test.

use crate::support::{os, root};
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A copy of a shipped Kyiv session's manifest in `dir` (pointing at the
/// shipped step files) with `edit` applied to its text.
fn session(dir: &Path, name: &str, edit: &dyn Fn(&str) -> String) -> PathBuf {
    let src = root().join("data/sim/kyiv-rlg").join(name);
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let text = std::fs::read_to_string(src.join("dataset.toml"))
        .unwrap()
        .replace("\"steps/", &format!("\"{}/", src.join("steps").display()));
    std::fs::write(d.join("dataset.toml"), edit(&text)).unwrap();
    d
}

/// The three slips of the issue, each as a manifest edit and the words
/// that must name it. The IMU is declared navigation grade (an RLG).
type Edit = Box<dyn Fn(&str) -> String>;

fn slips() -> Vec<(&'static str, Edit, &'static str)> {
    // The shipped manifests declare their preset's grade (`simulate`
    // writes it); the slips are checked at navigation grade.
    let nav = |t: &str| {
        let t: String = t
            .lines()
            .filter(|l| !l.starts_with("imu_grade = "))
            .map(|l| format!("{l}\n"))
            .collect();
        t.replacen("\nimu = ", "\nimu_grade = \"navigation\"\nimu = ", 1)
    };
    vec![
        (
            "m/s2 data declared as g",
            Box::new(move |t: &str| nav(&t.replace("unit = \"m/s2\"", "unit = \"g\""))),
            "m/s2 data declared as g",
        ),
        (
            "rad/s data declared as deg/s",
            Box::new(move |t: &str| nav(&t.replace("unit = \"rad/s\"", "unit = \"deg/s\""))),
            "rad/s data declared as deg/s",
        ),
        (
            "rad/s data declared as deg/h",
            Box::new(move |t: &str| nav(&t.replace("unit = \"rad/s\"", "unit = \"deg/h\""))),
            "rad/s data declared as deg/h",
        ),
    ]
}

fn run(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    // `apply` refuses an existing output folder: each run starts without it.
    if let Some(k) = args.iter().position(|a| *a == "--out") {
        let _ = std::fs::remove_dir_all(args[k + 1]);
    }
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn unit_slips_warn_in_calibrate_sweep_and_apply_and_fail_under_strict() {
    let t = tempfile::tempdir().unwrap();
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    for (what, edit, words) in slips() {
        let tumble = session(t.path(), "tumble-24", &edit);
        let sweep = session(t.path(), "heading-sweep-30", &edit);
        let out = t.path().join("applied");
        let commands: Vec<Vec<&std::ffi::OsStr>> = vec![
            vec![os("calibrate"), tumble.as_os_str()],
            vec![
                os("sweep"),
                sweep.as_os_str(),
                os("--calibration"),
                cal.as_os_str(),
            ],
            vec![
                os("apply"),
                sweep.as_os_str(),
                os("--calibration"),
                cal.as_os_str(),
                os("--out"),
                out.as_os_str(),
            ],
        ];
        for args in commands {
            let name = args[0].to_string_lossy().into_owned();
            let (code, _, err) = run(&args);
            assert_eq!(code, 0, "{what}, {name}: {err}");
            assert!(
                err.contains("warning(s) on dataset") && err.contains(words),
                "{what}, {name}: {err}"
            );
            let mut json = args.clone();
            json.push(os("--json"));
            let (code, stdout, err) = run(&json);
            assert_eq!(code, 0, "{what}, {name} --json: {err}");
            let v: Value = serde_json::from_str(&stdout).unwrap();
            let w = v["warnings"].as_array().unwrap();
            assert!(
                w.iter().any(|m| m.as_str().unwrap().contains(words)),
                "{what}, {name}: JSON warnings {w:?}"
            );
            let mut strict = args.clone();
            strict.push(os("--strict"));
            let (code, _, err) = run(&strict);
            assert_eq!(code, 2, "{what}, {name} --strict: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{err}");
            assert!(err.contains(words), "{err}");
        }
    }
}

#[test]
fn the_shipped_sessions_pass_their_checks_at_their_grade() {
    // The RLG sessions at navigation grade and the MEMS ones at industrial
    // grade: no warning (no false alarm from the turn-on biases).
    for (d, g) in [
        ("kyiv-rlg/tumble-24", "navigation"),
        ("kyiv-rlg/heading-sweep-30", "navigation"),
        ("industrial-mems/tumble-24", "industrial"),
        ("industrial-mems/rate-table", "industrial"),
    ] {
        let p = root().join("data/sim").join(d);
        let (code, _, err) = run(&[
            os("inspect"),
            p.as_os_str(),
            os("--grade"),
            os(g),
            os("--strict"),
        ]);
        assert_eq!(code, 0, "{d} at {g}: {err}");
    }
}

#[test]
fn a_swapped_pair_of_faces_is_refused_before_the_fit_naming_both_steps() {
    let t = tempfile::tempdir().unwrap();
    let swapped = session(t.path(), "tumble-24", &|s: &str| {
        s.replace("label = \"+x 000\"", "label = \"@@\"")
            .replace("label = \"-x 000\"", "label = \"+x 000\"")
            .replace("label = \"@@\"", "label = \"-x 000\"")
    });
    for extra in [&[][..], &["--model", "full"][..], &["--strict"][..]] {
        let mut args = vec![os("calibrate"), swapped.as_os_str()];
        args.extend(extra.iter().map(|s| os(s)));
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains("'+x 000'") && err.contains("'-x 000'") && err.contains("swapped"),
            "{err}"
        );
    }
}

#[test]
fn positions_that_all_hold_the_same_samples_are_refused_before_the_fit() {
    // R14: every step reads the first step's file.
    let t = tempfile::tempdir().unwrap();
    let same = session(t.path(), "tumble-24", &|s: &str| {
        let first = s
            .lines()
            .find_map(|l| l.trim().strip_prefix("file = "))
            .unwrap()
            .to_string();
        s.lines()
            .map(|l| {
                if l.trim().starts_with("file = ") {
                    format!("file = {first}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    });
    let (code, _, err) = run(&[os("calibrate"), same.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("do not point along their declared faces"),
        "{err}"
    );
}

#[test]
fn a_calibration_of_another_imu_warns_fails_under_strict_and_is_accepted_knowingly() {
    let t = tempfile::tempdir().unwrap();
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    let mems = root().join("data/sim/industrial-mems/tumble-24");
    let out = t.path().join("o");
    let base = [
        os("apply"),
        mems.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--out"),
        out.as_os_str(),
    ];
    let (code, stdout, err) = run(&[&base[..], &[os("--json")]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("is of IMU 'paper-rlg #11'") && err.contains("industrial-mems #1"),
        "{err}"
    );
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("another unit")));
    let (code, _, err) = run(&[&base[..], &[os("--strict")]].concat());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--calibration"), "{err}");
    let (code, _, err) = run(&[&base[..], &[os("--strict"), os("--allow-other-imu")]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("another unit"), "{err}");
    // The IMU's own calibration: no identity warning.
    let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let (code, _, err) = run(&[
        os("sweep"),
        sweep.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--strict"),
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn sweep_of_a_tumble_says_it_is_not_a_heading_sweep_unless_positions_pick_one_face() {
    let tumble = root().join("data/sim/kyiv-rlg/tumble-24");
    let (code, _, err) = run(&[os("sweep"), tumble.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("not a heading sweep") && err.contains("--positions"),
        "{err}"
    );
    let (code, stdout, err) = run(&[
        os("sweep"),
        tumble.as_os_str(),
        os("--positions"),
        os("+z 000,+z 090,+z 180,+z 270"),
        os("--json"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["positions"].as_array().unwrap().len(), 4);
}
