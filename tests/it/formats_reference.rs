//! Issue 20 acceptance on reference files written independently of
//! strapcal by `tests/reference/formats/make.py` (Python `rosbags` 0.11 and
//! `mcap` 1.6) from a simulated six-position session (`strapcal simulate`,
//! its step files under `tests/reference/formats/sim/`): ROS 1 bags
//! (uncompressed, lz4, bz2 chunks), a ROS 2 sqlite3 bag, MCAP with zstd
//! and lz4 chunks, binary f64 increments, big-endian i16 counts with an
//! offset and a file header, a CSV with a four-line preamble, split triads
//! with different delimiters, a dataset without `rate_hz`.
//!
//! Every recording holds the same samples as its text twin, so the fitted
//! parameters must agree to 1e-12 relative (they are in fact identical:
//! the same f64 values reach the same accumulation in the same order).

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/formats")
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .current_dir(dir())
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// The fitted parameter values of `calibrate --json` on a manifest.
fn parameters(manifest: &str) -> Vec<(String, f64)> {
    let (code, out, err) = run(&[
        "calibrate",
        "--json",
        "--quiet",
        "--model",
        "full",
        manifest,
    ]);
    assert_eq!(code, 0, "{manifest}: {err}");
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    doc["calibration"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap_or_default().to_string(),
                p["value"].as_f64().unwrap(),
            )
        })
        .collect()
}

fn assert_same_fit(twin: &str, other: &str) {
    let a = parameters(twin);
    let b = parameters(other);
    assert_eq!(a.len(), b.len());
    assert!(!a.is_empty());
    for ((na, va), (nb, vb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        // 1e-12 relative (the tolerance), 1e-300 absolute for zeros.
        assert!(
            (va - vb).abs() <= 1e-12 * va.abs().max(vb.abs()) + 1e-300,
            "{other}: parameter {na} = {vb} but {twin} gives {va}"
        );
    }
}

#[test]
fn ros_recordings_calibrate_as_their_csv_twin() {
    for m in [
        "ros1.toml",
        "ros1_lz4.toml",
        "ros1_bz2.toml",
        "ros2.toml",
        "zstd_mcap.toml",
        "lz4_mcap.toml",
    ] {
        assert_same_fit("twin.toml", m);
    }
}

#[test]
fn binary_records_calibrate_as_their_text_twin() {
    // Seven little-endian f64: time, angle and velocity increments.
    assert_same_fit("increments_csv.toml", "increments_bin.toml");
    // Big-endian i16 counts with offset after a 16-byte header.
    assert_same_fit("counts_csv.toml", "counts_bin.toml");
}

#[test]
fn a_preamble_reads_with_skip_lines_and_is_named_without() {
    assert_same_fit("twin.toml", "preamble.toml");
    let (code, _, err) = run(&["inspect", "preamble_noskip.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("line 5") && err.contains("skip_lines = 4"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn split_triads_with_different_delimiters_and_no_rate_read() {
    // split.toml: whitespace gyro file, ';' accelerometer file, no rate_hz.
    assert_same_fit("twin.toml", "split.toml");
    assert_same_fit("twin.toml", "twin_norate.toml");
    let (code, out, err) = run(&["inspect", "twin_norate.toml"]);
    assert_eq!(code, 0, "{err}");
    // Stamps every 0.1 s: 10 Hz.
    assert!(out.contains("rate        10.000000 Hz, inferred"), "{out}");
    let (code, out, _) = run(&["inspect", "--json", "split.toml"]);
    assert_eq!(code, 0);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let hz = doc["dataset"]["inferred_rate_hz"].as_f64().unwrap();
    assert!((hz - 10.0).abs() < 1e-9, "{hz}");
}

#[test]
fn inspect_names_the_ros_topic_frame_and_counts() {
    let (code, out, err) = run(&["inspect", "ros1_lz4.toml"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("topic /imu/data (sensor_msgs/Imu), 300 messages, frame imu_link"),
        "{out}"
    );
    assert!(
        out.contains("/status (std_msgs/String, 6 messages)"),
        "{out}"
    );
}

#[test]
fn a_partial_binary_record_is_an_error_at_its_offset() {
    let tmp = tempfile::tempdir().unwrap();
    let src = dir();
    let mut bytes = std::fs::read(src.join("increments.bin")).unwrap();
    bytes.truncate(56 * 10 + 20);
    std::fs::write(tmp.path().join("increments.bin"), &bytes).unwrap();
    let m = std::fs::read_to_string(src.join("increments_bin.toml")).unwrap();
    std::fs::write(tmp.path().join("m.toml"), m).unwrap();
    let (code, _, err) = run(&["inspect", tmp.path().join("m.toml").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("partial record of 20 bytes at byte offset 560"),
        "{err}"
    );
}

#[test]
fn a_corrupt_bag_is_bad_input_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let src = dir();
    for (file, cut) in [("ros1_bz2.bag", 3000usize), ("zstd.mcap", 3000)] {
        let mut bytes = std::fs::read(src.join(file)).unwrap();
        bytes.truncate(cut);
        std::fs::write(tmp.path().join(file), &bytes).unwrap();
        let m = if file.ends_with(".bag") {
            "ros1_bz2.toml"
        } else {
            "zstd_mcap.toml"
        };
        std::fs::copy(src.join(m), tmp.path().join(m)).unwrap();
        let (code, _, err) = run(&["inspect", tmp.path().join(m).to_str().unwrap()]);
        assert_eq!(code, 2, "{file}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}
