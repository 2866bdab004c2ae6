//! One command-line language (issue 24, items 9 and 10): one default
//! sensor model for `calibrate` and `report --calibrate-on`, the names a
//! manifest writes (`per-step`, `navigation`) in text output, column
//! indices counted from 0 in flags as in manifests, and the free-fixture
//! document's fields named with their units (`null`, not 0, where a figure
//! does not exist; `latitude_mode` `null` when the latitude was not used).
//!
//! Expected values are conventions of docs/dataset.md, docs/allan.md and
//! docs/calibration.md, not numbers computed by the code under test.

use crate::support::{json, strapcal_quiet, strapcal_quiet_in};
use std::path::Path;

/// The `[default: …]` clap prints for `--model` in `strapcal CMD --help`.
fn model_default(cmd: &str) -> String {
    let out = strapcal_quiet().args([cmd, "--help"]).output().unwrap();
    let help = String::from_utf8(out.stdout).unwrap();
    let at = help.find("--model").expect("a --model option");
    let rest = &help[at..];
    let d = rest.find("[default: ").expect("a default") + "[default: ".len();
    rest[d..d + rest[d..].find(']').unwrap()].to_string()
}

#[test]
fn calibrate_and_report_fit_the_same_default_model() {
    assert_eq!(model_default("calibrate"), "bias-scale");
    assert_eq!(model_default("report"), "bias-scale");
}

#[test]
fn inspect_names_the_layout_as_a_manifest_writes_it() {
    let out = strapcal_quiet()
        .args(["inspect", "data/sim/kyiv-rlg/tumble-24"])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("layout per-step"), "{text}");
    assert!(!text.contains("PerStep"), "{text}");
}

#[test]
fn column_flags_count_from_zero_like_manifests() {
    let t = tempfile::tempdir().unwrap();
    // Seven fields, a header: index 0 is `t`, 1 is `gx`, 2 is `gy`.
    let mut log = String::from("t,gx,gy,gz,ax,ay,az\n");
    for k in 0..400u32 {
        let a = f64::from(k % 5) * 1e-4;
        let b = f64::from(k % 11) * 1e-3;
        log.push_str(&format!("{},{a},{b},0,0,0,9.8\n", f64::from(k) * 0.01));
    }
    std::fs::write(t.path().join("log.csv"), log).unwrap();
    let run = |columns: &str| {
        strapcal_quiet_in(t.path())
            .args(["allan", "log.csv", "--json", "--gyro-unit", "rad/s"])
            .args(["--accel-unit", "m/s2", "--columns", columns])
            .output()
            .unwrap()
    };
    let by_index = run("1,2");
    let by_name = run("gx,gy");
    assert!(by_index.status.success(), "{:?}", by_index);
    let err = String::from_utf8_lossy(&by_index.stderr);
    assert!(err.contains("0-based"), "{err}");
    assert!(!String::from_utf8_lossy(&by_name.stderr).contains("0-based"));
    let (i, n) = (json(&by_index.stdout), json(&by_name.stdout));
    let cols = |d: &serde_json::Value| -> Vec<String> {
        d["axes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a["column"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(cols(&i), ["gx", "gy"]);
    assert_eq!(i["axes"], n["axes"]);
    // Out of range for 0-based counting: 7 fields are 0..=6.
    let out = run("7");
    assert_eq!(out.status.code(), Some(2));
}

/// A hand-held session of `positions` holds, simulated into `dir/hh`.
fn handheld(dir: &Path) -> std::path::PathBuf {
    strapcal_quiet_in(dir)
        .args([
            "simulate",
            "--imu",
            "industrial-mems",
            "--procedure",
            "free-positions",
            "--positions",
            "18",
        ])
        .args(["--latitude-deg", "50", "--rate-hz", "50", "--dwell-s", "5"])
        .args(["--seed", "3", "--out", "hh"])
        .assert()
        .success();
    dir.join("hh")
}

#[test]
fn the_free_fixture_document_names_its_units_and_its_missing_latitude() {
    let t = tempfile::tempdir().unwrap();
    let hh = handheld(t.path());
    let calibrate = || {
        let out = strapcal_quiet_in(t.path())
            .args(["calibrate", "hh", "--fixture", "free", "--json"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        json(&out.stdout)
    };
    let d = calibrate();
    let acc = &d["accel_fit"];
    assert!(
        acc["norm_rms_m_s2"].as_f64().is_some_and(|v| v > 0.0),
        "{acc}"
    );
    assert!(acc["noise_floor_m_s2"].is_number(), "{acc}");
    for gone in ["rms", "rms_unit", "noise_floor"] {
        assert!(acc.get(gone).is_none(), "{gone}: {acc}");
    }
    let gyro = &d["gyro_fit"];
    assert!(gyro["motion_floor_rad"].is_number(), "{gyro}");
    assert!(gyro["direction_rms_deg"].is_number(), "{gyro}");
    assert_eq!(d["calibration"]["latitude_mode"], "known");
    assert_eq!(d["calibration"]["site"]["latitude_deg"], 50.0);
    // Without the site's latitude the file says the latitude was not used,
    // not `known` with a null latitude.
    let manifest = hh.join("dataset.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("latitude ="))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&manifest, text).unwrap();
    let d = calibrate();
    assert!(
        d["calibration"]["latitude_mode"].is_null(),
        "{}",
        d["calibration"]
    );
    assert!(d["calibration"]["site"]["latitude_deg"].is_null());
}

/// `--force` on every command that replaces an output (issue 24, item 9):
/// an existing output file or a non-empty report folder is refused with
/// exit 2, one line naming the flag of the output and `--force`, and left
/// as it was; with `--force` it is replaced. The convention is
/// docs/architecture.md's ("Outputs"), not a number of the code under test.
#[test]
fn every_replaced_output_needs_force_and_the_refusal_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let old = b"an earlier output\n";
    let cal = d.join("cal.json");
    let csv = d.join("adev.csv");
    let plot = d.join("fig3.svg");
    let qplot = d.join("qualify.svg");
    let unit = d.join("unit.toml");
    let reports = d.join("reports");
    std::fs::create_dir_all(reports.join("earlier")).unwrap();
    let list = d.join("lot.txt");
    let session = crate::support::root().join("data/sim/kyiv-rlg/tumble-24");
    std::fs::write(&list, format!("{}\n", session.display())).unwrap();
    for p in [&cal, &csv, &plot, &qplot, &unit] {
        std::fs::write(p, old).unwrap();
    }
    let tumble = "data/sim/kyiv-rlg/tumble-24";
    let step = "data/sim/kyiv-rlg/heading-sweep-30/steps/step-01.csv.gz";
    let cases: Vec<(Vec<std::ffi::OsString>, &Path, &str)> = vec![
        (
            args(&["calibrate", tumble, "--out"], &cal),
            cal.as_path(),
            "--out",
        ),
        (
            args(&["allan", step, "--csv"], &csv),
            csv.as_path(),
            "--csv",
        ),
        (
            args(
                &[
                    "sweep",
                    "data/sim/kyiv-rlg/heading-sweep-30",
                    "--calibration",
                    "data/calibrations/kyiv-rlg-tumble-24-full.json",
                    "--plot",
                ],
                &plot,
            ),
            plot.as_path(),
            "--plot",
        ),
        (
            args(
                &[
                    "qualify",
                    "--imu",
                    "paper-rlg",
                    "--procedure",
                    "tumble-24",
                    "--target-arcmin",
                    "1",
                    "--plot",
                ],
                &qplot,
            ),
            qplot.as_path(),
            "--plot",
        ),
        (
            args(
                &[
                    "simulate",
                    "--imu",
                    "paper-rlg",
                    "--instance-seed",
                    "3",
                    "--draw-instance",
                ],
                &unit,
            ),
            unit.as_path(),
            "--draw-instance",
        ),
    ];
    for (a, target, flag) in &cases {
        let out = strapcal_quiet().args(a).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{a:?}: {err}");
        assert!(
            err.contains(flag) && err.contains("--force"),
            "{a:?}: {err}"
        );
        assert_eq!(std::fs::read(target).unwrap(), old, "{a:?} changed it");
        let mut forced = a.clone();
        forced.push("--force".into());
        let out = strapcal_quiet().args(&forced).output().unwrap();
        assert!(
            out.status.success(),
            "{forced:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_ne!(std::fs::read(target).unwrap(), old, "{forced:?}");
    }
    let batch = |force: bool| {
        let mut c = strapcal_quiet();
        c.arg("batch").arg(&list).arg("--report-dir").arg(&reports);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    let out = batch(false);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--report-dir") && err.contains("--force"),
        "{err}"
    );
    let out = batch(true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `prefix` followed by `path`, as command arguments.
fn args(prefix: &[&str], path: &Path) -> Vec<std::ffi::OsString> {
    let mut v: Vec<std::ffi::OsString> = prefix.iter().map(Into::into).collect();
    v.push(path.into());
    v
}
