//! Finding every hold (issue 19 item 3): the static-interval detector on
//! hand-held sessions with short holds, on imu_tk's Xsens recording, and
//! its report of the holds it rejected.
//!
//! Expected values come from outside the detector: the simulator's truth
//! (each hold's sample range, `truth.json`), imu_tk's own count on its
//! recording (38 static intervals; Tedaldi, Pretto & Menegatti 2014,
//! imu_tk's `test_imu_calib` with its 50 s initial rest), and synthetic
//! logs whose holds are placed by construction. The Xsens tests skip with
//! a notice when `../shared/external` is absent (fail under
//! `STRAPCAL_REQUIRE_EXTERNAL=1`).

mod external;

use assert_cmd::Command;
use external::external;
use serde_json::Value;
use std::path::{Path, PathBuf};
use strapcal::dataset::detect::{
    static_intervals_from_samples, DetectParams, RejectReason, FREE_MIN_DWELL_S,
};
use strapcal::dataset::procedure::resolve;
use strapcal::dataset::{load, LoadOptions};
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::handheld::Handheld;
use strapcal::simulate::{write_dataset, SimConfig};

/// A hand-held session of 25 holds of 2–9 s joined by motions of 1–3 s.
fn session(preset: &str, seed: u64, dir: &Path) -> strapcal::simulate::Truth {
    let proc = resolve("free-positions", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin(preset).unwrap().draw_instance(seed);
    let mut c = SimConfig::new(proc, imu, 50.45f64.to_radians(), seed);
    c.handheld = Some(Handheld {
        dwell_range_s: Some([2.0, 9.0]),
        motion_range_s: Some([1.0, 3.0]),
        ..Handheld::new(25)
    });
    let (s, _) = write_dataset(&c, dir, false, &[], &[], &mut |_| {}).unwrap();
    s.truth
}

#[test]
fn twenty_five_short_holds_are_found() {
    for (preset, seed) in [
        ("industrial-mems", 1),
        ("industrial-mems", 2),
        ("industrial-mems", 4),
        ("industrial-mems", 5),
        ("consumer-mems", 4),
        ("consumer-mems", 5),
        ("tactical-fog", 3),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hh");
        let truth = session(preset, seed, &dir);
        let hh = truth.handheld.unwrap();
        // The holds really are 2–9 s and the motions 1–3 s (truth).
        for p in &hh.position {
            let d = (p.sample_range[1] - p.sample_range[0]) as f64 / truth.rate_hz;
            assert!((2.0..=9.0).contains(&d), "{d}");
        }
        for m in &hh.motion {
            assert!((1.0..=3.0).contains(&m.duration_s), "{}", m.duration_s);
        }
        let ds = load(&dir.join("dataset.toml"), &LoadOptions::default()).unwrap();
        let det = ds.detection.as_ref().unwrap();
        assert_eq!(det.params.min_static_s, FREE_MIN_DWELL_S);
        eprintln!(
            "{preset} seed {seed}: {} of 25 holds found, {} rejected",
            det.statics.len(),
            det.rejected.len()
        );
        // Acceptance (issue 19): at least 24 of 25.
        assert!(
            det.statics.len() >= 24,
            "{preset} {seed}: {}",
            det.statics.len()
        );
        // Every hold found lies inside one true hold, up to the block that
        // straddles its edge (no motion taken for a hold), and no true
        // hold is found twice.
        let tol = det.block_len;
        let mut hit = vec![0; hh.position.len()];
        for s in &det.statics {
            let k = hh
                .position
                .iter()
                .position(|p| {
                    s.start + tol >= p.sample_range[0] && s.end <= p.sample_range[1] + tol
                })
                .unwrap_or_else(|| panic!("{preset} {seed}: {s:?} is not inside a hold"));
            hit[k] += 1;
        }
        assert!(hit.iter().all(|&h| h <= 1), "{hit:?}");
        assert_eq!(ds.steps.len(), det.statics.len());
    }
}

/// The simulator's duration ranges: deterministic, and a range is refused
/// for a table procedure (exit 2, naming the flag).
#[test]
fn simulator_duration_ranges() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |out: &Path| {
        Command::cargo_bin("strapcal")
            .unwrap()
            .args([
                "simulate",
                "--procedure",
                "free-positions",
                "--positions",
                "5",
                "--dwell-s",
                "2:9",
                "--motion-s",
                "1:3",
                "--imu",
                "industrial-mems",
                "--latitude-deg",
                "50.45",
                "--seed",
                "3",
                "--quiet",
                "--out",
            ])
            .arg(out)
            .assert()
            .success();
    };
    run(&tmp.path().join("a"));
    run(&tmp.path().join("b"));
    for f in ["log.csv", "truth.json", "dataset.toml"] {
        assert_eq!(
            std::fs::read(tmp.path().join("a").join(f)).unwrap(),
            std::fs::read(tmp.path().join("b").join(f)).unwrap(),
            "{f}"
        );
    }
    let truth: Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("a/truth.json")).unwrap()).unwrap();
    assert_eq!(
        truth["handheld"]["dwell_range_s"],
        serde_json::json!([2.0, 9.0])
    );
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "simulate",
            "--procedure",
            "six-position",
            "--dwell-s",
            "2:9",
            "--imu",
            "industrial-mems",
            "--latitude-deg",
            "50.45",
            "--quiet",
            "--out",
        ])
        .arg(tmp.path().join("c"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--dwell-s") && err.contains("hand-held"),
        "{err}"
    );
    assert!(!tmp.path().join("c").exists());
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "simulate",
            "--procedure",
            "free-positions",
            "--positions",
            "5",
            "--motion-s",
            "3:1",
            "--imu",
            "industrial-mems",
            "--latitude-deg",
            "50.45",
            "--quiet",
            "--out",
        ])
        .arg(tmp.path().join("d"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--motion-s"));
}

fn xsens_manifest(dir: &Path, detect: &str) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers/imutk_xsens");
    let text = std::fs::read_to_string(src.join("dataset.toml")).unwrap();
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    let text = text.replace("../../../../../shared", shared.to_str().unwrap());
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("dataset.toml"), format!("{text}\n{detect}")).unwrap();
    dir.to_path_buf()
}

/// imu_tk finds 38 static intervals in its Xsens recording (its test
/// program, 50 s initial rest); so must the detector, with the quantile
/// floor and with the threshold from imu_tk's 50 s initial rest.
#[test]
fn xsens_still_38_positions() {
    if external("imutk_xsens").is_none() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    for (name, detect, method) in [
        ("default", "", "quantile"),
        ("rest50", "[detect]\ninit_rest_s = 50.0\n", "initial_rest"),
        (
            "rest50-min1",
            "[detect]\ninit_rest_s = 50.0\nmin_dwell_s = 1.0\n",
            "initial_rest",
        ),
    ] {
        let m = xsens_manifest(&tmp.path().join(name), detect);
        let ds = load(&m.join("dataset.toml"), &LoadOptions::default()).unwrap();
        let det = ds.detection.as_ref().unwrap();
        assert_eq!(det.statics.len(), 38, "{name}");
        assert_eq!(det.floor.method, method, "{name}");
        // The first position is the initial rest (about 52 s).
        let first_s = (det.statics[0].end - det.statics[0].start) as f64 * det.dt_s;
        assert!(first_s > 45.0, "{name}: {first_s}");
        assert!(det.warnings.is_empty(), "{name}: {:?}", det.warnings);
    }
}

/// Synthetic 100 Hz log (accelerometer and gyro): every stretch placed by
/// construction. Noise: a deterministic ±0.05 m/s², ±5e-4 rad/s pattern.
fn synthetic() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let g = 9.81;
    let (mut w, mut f) = (Vec::new(), Vec::new());
    let noise = |i: usize, k: usize| (((i * 7919 + k * 104_729) % 101) as f64 - 50.0) / 50.0;
    let mut push = |w0: [f64; 3], f0: [f64; 3], i: usize| {
        w.push([
            w0[0] + 5e-4 * noise(i, 0),
            w0[1] + 5e-4 * noise(i, 1),
            w0[2] + 5e-4 * noise(i, 2),
        ]);
        f.push([
            f0[0] + 0.05 * noise(i, 3),
            f0[1] + 0.05 * noise(i, 4),
            f0[2] + 0.05 * noise(i, 5),
        ]);
    };
    let mut i = 0;
    let mut segment = |n: usize, at: &dyn Fn(usize) -> ([f64; 3], [f64; 3])| {
        for k in 0..n {
            let (a, b) = at(k);
            push(a, b, i);
            i += 1;
        }
    };
    let tumble = |k: usize| {
        let a = k as f64 * 0.1;
        ([1.0, 0.5, 0.0], [g * a.sin(), 0.0, g * a.cos()])
    };
    // 0–20 s: rest, +z up.
    segment(2000, &|_| ([0.0; 3], [0.0, 0.0, g]));
    // 20–22 s: tumble; 22–22.75 s: a 0.75 s hold, +x up (too short).
    segment(200, &tumble);
    segment(75, &|_| ([0.0; 3], [g, 0.0, 0.0]));
    // 22.75–24.75 s: tumble; 24.75–34.75 s: hold, +y up.
    segment(200, &tumble);
    segment(1000, &|_| ([0.0; 3], [0.0, g, 0.0]));
    // 34.75–36.75 s: tumble; 36.75–42.75 s: +z up, turning to and fro
    // about the vertical, 10 °/s peak at 1 Hz (accelerometer still, gyro
    // turning). A turn about gravity at a constant rate would pass for a
    // hold with a gyro bias: the detector cannot tell them apart.
    segment(200, &tumble);
    segment(600, &|k| {
        let r = 10f64.to_radians() * (2.0 * std::f64::consts::PI * k as f64 / 100.0).sin();
        ([0.0, 0.0, r], [0.0, 0.0, g])
    });
    // 42.75–44.75 s: tumble; 44.75–54.75 s: hold, −x up.
    segment(200, &tumble);
    segment(1000, &|_| ([0.0; 3], [-g, 0.0, 0.0]));
    (w, f)
}

#[test]
fn rejected_holds_are_reported_with_their_reason() {
    let (w, f) = synthetic();
    let det = static_intervals_from_samples(Some(&w), &f, 100.0, &DetectParams::free_positions());
    // The three holds placed: 0–20 s, 24.75–34.75 s, 44.75–54.75 s.
    let found: Vec<(f64, f64)> = det
        .statics
        .iter()
        .map(|s| (s.start as f64 / 100.0, s.end as f64 / 100.0))
        .collect();
    assert_eq!(found.len(), 3, "{found:?}");
    for ((a, b), (ta, tb)) in found
        .iter()
        .zip([(0.0, 20.0), (24.75, 34.75), (44.75, 54.75)])
    {
        assert!(
            *a >= ta - 0.01 && *b <= tb + 0.01 && b - a >= tb - ta - 0.51,
            "{a}–{b}"
        );
    }
    let rej: Vec<_> = det
        .rejected
        .iter()
        .map(|h| (h.reason, h.start, h.end))
        .collect();
    assert_eq!(rej.len(), 2, "{:?}", det.rejected);
    // The 0.75 s hold at 22–22.75 s (a block or so lost at its edges).
    let (r, s, e) = rej[0];
    assert_eq!(r, RejectReason::TooShort);
    assert!(s >= 2200 && e <= 2275 && e - s >= 50, "{s}–{e}");
    // The turns about the vertical at 36.75–42.75 s (whole periods: mean
    // rate near zero).
    let (r, s, e) = rej[1];
    assert_eq!(r, RejectReason::GyroMoving);
    assert!(s >= 3675 && e <= 4275 && e - s >= 500, "{s}–{e}");
    // With a 0.5 s minimum the short hold is kept.
    let p = DetectParams {
        min_static_s: 0.5,
        ..DetectParams::free_positions()
    };
    let det = static_intervals_from_samples(Some(&w), &f, 100.0, &p);
    assert_eq!(det.statics.len(), 4);
    assert_eq!(det.statics[1].face.to_string(), "+x");
}

/// The synthetic log as a free-positions dataset; `detect` is appended.
fn synthetic_dataset(dir: &Path, detect: &str) -> PathBuf {
    let (w, f) = synthetic();
    let mut csv = String::from("t,gx,gy,gz,ax,ay,az\n");
    for (i, (a, b)) in w.iter().zip(&f).enumerate() {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            i as f64 / 100.0,
            a[0],
            a[1],
            a[2],
            b[0],
            b[1],
            b[2]
        ));
    }
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("log.csv"), csv).unwrap();
    std::fs::write(
        dir.join("procedure.toml"),
        "name = \"free-3\"\n[free]\nmin_positions = 3\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("dataset.toml"),
        format!(
            "format_version = 1\nimu = \"synthetic\"\n[site]\nlatitude = \"50\"\n[procedure]\npath = \"procedure.toml\"\n\
             [gyro]\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n\
             [accel]\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
             [samples]\nrate_hz = 100.0\ntime_column = \"t\"\nlayout = \"continuous\"\nfile = \"log.csv\"\nsegmentation = \"auto\"\n{detect}"
        ),
    )
    .unwrap();
    dir.to_path_buf()
}

fn inspect(dir: &Path) -> std::process::Output {
    Command::cargo_bin("strapcal")
        .unwrap()
        .arg("inspect")
        .arg(dir)
        .arg("--json")
        .output()
        .unwrap()
}

#[test]
fn inspect_reports_rejected_holds() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = synthetic_dataset(&tmp.path().join("a"), "");
    let out = inspect(&dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    let det = &j["dataset"]["detection"];
    assert_eq!(det["statics"].as_array().unwrap().len(), 3);
    let rej = det["rejected"].as_array().unwrap();
    assert_eq!(rej.len(), 2);
    assert_eq!(rej[0]["reason"], "too_short");
    assert_eq!(rej[1]["reason"], "gyro_moving");
    assert_eq!(det["params"]["min_static_s"], 1.0);
    assert_eq!(det["floor"]["method"], "quantile");
    let w: Vec<&str> = j["dataset"]["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let line = w
        .iter()
        .find(|w| w.contains("rejected 2 candidate hold(s)"))
        .unwrap_or_else(|| panic!("{w:?}"));
    assert!(
        line.contains("too short") && line.contains("gyro turning"),
        "{line}"
    );
    // The text output lists them too.
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .arg("inspect")
        .arg(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("rejected    2 candidate hold(s)"), "{text}");
    // The threshold from the initial 20 s rest: same holds.
    let dir = synthetic_dataset(&tmp.path().join("b"), "[detect]\ninit_rest_s = 15\n");
    let j: Value = serde_json::from_slice(&inspect(&dir).stdout).unwrap();
    let det = &j["dataset"]["detection"];
    assert_eq!(det["floor"]["method"], "initial_rest");
    assert_eq!(det["floor"]["init_rest_s"], 15.0);
    assert_eq!(det["statics"].as_array().unwrap().len(), 3);
    // An initial rest longer than the rest the log starts with: warned.
    let dir = synthetic_dataset(&tmp.path().join("c"), "[detect]\ninit_rest_s = 30\n");
    let j: Value = serde_json::from_slice(&inspect(&dir).stdout).unwrap();
    let w = j["dataset"]["warnings"].to_string();
    assert!(w.contains("init_rest_s = 30 s"), "{w}");
}

#[test]
fn detect_table_mistakes_are_loud() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, detect, want) in [
        (
            "short",
            "[detect]\nmin_dwell_s = 0.1\n",
            "dataset.toml:20:14: field 'detect.min_dwell_s': min_dwell_s = 0.1",
        ),
        (
            "long",
            "[detect]\ninit_rest_s = 100.0\n",
            "field 'detect.init_rest_s': init_rest_s = 100 s but",
        ),
        (
            "nan",
            "[detect]\ninit_rest_s = nan\n",
            "field 'detect.init_rest_s': init_rest_s = NaN",
        ),
        (
            "unknown",
            "[detect]\nmin_hold_s = 1.0\n",
            "field 'detect.min_hold_s': unknown field",
        ),
    ] {
        let dir = synthetic_dataset(&tmp.path().join(name), detect);
        let out = inspect(&dir);
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
    }
    // [detect] without automatic segmentation.
    let dir = synthetic_dataset(
        &tmp.path().join("explicit"),
        "[detect]\nmin_dwell_s = 1.0\n",
    );
    let m = std::fs::read_to_string(dir.join("dataset.toml"))
        .unwrap()
        .replace("segmentation = \"auto\"", "segmentation = \"explicit\"")
        .replace("path = \"procedure.toml\"", "name = \"static\"");
    std::fs::write(
        dir.join("dataset.toml"),
        format!("{m}[[step]]\nlabel = \"static\"\nrows = [0, 1000]\n"),
    )
    .unwrap();
    let out = inspect(&dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("field 'detect.min_dwell_s'") && err.contains("automatic segmentation"),
        "{err}"
    );
}
