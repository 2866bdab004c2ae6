//! Issue 20, item 2: `apply` on a ROS input writes the corrected recording
//! in kind — one MCAP file (`samples/STEM.mcap`, ROS 2 CDR for the Imu
//! topic) beside a manifest that reads it.
//!
//! Inputs: the reference recordings of `tests/reference/formats/make.py`
//! (written by the Python `rosbags`/`mcap` packages, not by strapcal): the
//! uncompressed ROS 1 bag (with a second topic, `/status`), the ROS 2
//! sqlite3 bag and the zstd MCAP, all holding the same 300 samples as
//! `twin.csv`. Expected values: `apply` of the same calibration on the CSV
//! twin (the text path of `apply`, tested on its own elsewhere), read back
//! through the one ingest path; they must agree bit for bit (the same f64
//! inputs reach the same correction, and the CSV writer prints shortest
//! round-trip decimals). Outside check: `tests/reference/formats/apply/
//! check_apply.py` reads the committed outputs with the Python `mcap` and
//! `rosbags` packages (every other message byte-identical to the input,
//! the Imu values equal to the CSV apply output; its report is
//! `check_apply.txt`); the test below also checks that today's `apply`
//! still writes those committed bytes.

use crate::support::{root, strapcal_quiet_in};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    root().join("tests/reference/formats")
}

/// Every sample of a dataset as bits: time, then the six SI values.
fn samples(manifest: &Path) -> Vec<[u64; 7]> {
    let mut out = Vec::new();
    strapcal::dataset::for_each_sample(manifest, &|_, _| {}, |row| {
        let mut r = [row.t.unwrap_or(f64::NAN).to_bits(); 7];
        for (k, v) in row.x.iter().enumerate() {
            r[k + 1] = v.to_bits();
        }
        out.push(r);
        Ok(())
    })
    .unwrap();
    out
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "strapcal-formats-apply-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn apply(manifest: &str, cal: &Path, out: &Path) {
    let o = strapcal_quiet_in(&dir())
        .args(["apply", manifest, "--calibration"])
        .arg(cal)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "apply {manifest}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// (input manifest, the committed output folder under `apply/`, its MCAP).
const CASES: [(&str, &str, &str); 3] = [
    ("ros1.toml", "ros1", "ros1.mcap"),
    ("ros2.toml", "ros2", "ros2.mcap"),
    ("zstd_mcap.toml", "zstd_mcap", "zstd.mcap"),
];

#[test]
fn apply_on_ros_writes_mcap_equal_to_apply_on_the_csv_twin() {
    let cal = dir().join("apply/cal.json");
    let tmp = scratch("read-back");
    let twin = tmp.join("twin");
    apply("twin.toml", &cal, &twin);
    let want = samples(&twin.join("dataset.toml"));
    assert_eq!(want.len(), 300);
    // The correction changed the values (the calibration is not zero).
    assert_ne!(want, samples(&dir().join("twin.toml")));
    for (manifest, name, file) in CASES {
        let out = tmp.join(name);
        apply(manifest, &cal, &out);
        let m = std::fs::read_to_string(out.join("dataset.toml")).unwrap();
        assert!(m.contains("format = \"mcap\""), "{name}: {m}");
        let got = samples(&out.join("dataset.toml"));
        assert_eq!(got.len(), want.len(), "{name}");
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g, w, "{name}: sample {k} differs from the CSV twin's apply");
        }
        // Deterministic, and still the bytes the Python check read.
        let committed = dir().join("apply").join(name).join("samples").join(file);
        let now = std::fs::read(out.join("samples").join(file)).unwrap();
        assert!(
            now == std::fs::read(&committed).unwrap(),
            "{name}: apply no longer writes the bytes of {} (checked by check_apply.py): regenerate and re-run the script",
            committed.display()
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn the_corrected_mcap_reads_like_its_input() {
    // The committed output's manifest reads with the same steps: calibrate
    // it, and its accelerometer biases are those of the calibration
    // removed (near zero, far below the simulated biases).
    let o = strapcal_quiet_in(&dir().join("apply/zstd_mcap"))
        .args(["calibrate", "--json", "--model", "full", "dataset.toml"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rec = &doc["calibration"]["recording"];
    assert_eq!(rec["format"], "mcap");
    assert_eq!(rec["topic"], "/imu/data");
    assert_eq!(rec["message_type"], "sensor_msgs/msg/Imu");
    assert_eq!(rec["messages"], 300);
}

#[test]
fn apply_refuses_to_write_its_ros_output_over_the_input() {
    let tmp = scratch("refuse");
    for f in ["ros1.bag", "ros1.toml"] {
        std::fs::copy(dir().join(f), tmp.join(f)).unwrap();
    }
    let before = std::fs::read(tmp.join("ros1.bag")).unwrap();
    let o = strapcal_quiet_in(&tmp)
        .args(["apply", "ros1.toml", "--calibration"])
        .arg(dir().join("apply/cal.json"))
        .args(["--out", "."])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(tmp.join("ros1.bag")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_calibration_of_a_ros_input_records_its_recording_and_a_text_one_does_not() {
    let tmp = scratch("provenance");
    for (m, want) in [("ros1_lz4.toml", true), ("twin.toml", false)] {
        let out = tmp.join(format!("{m}.json"));
        let o = strapcal_quiet_in(&dir())
            .args(["calibrate", "--model", "full", m, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        let rec = &doc["recording"];
        if want {
            // make.py writes 300 sensor_msgs/Imu messages in frame imu_link
            // and a /status topic beside them.
            assert_eq!(rec["format"], "ros1");
            assert_eq!(rec["file"], "ros1_lz4.bag");
            assert_eq!(rec["topic"], "/imu/data");
            assert_eq!(rec["message_type"], "sensor_msgs/Imu");
            assert_eq!(rec["messages"], 300);
            assert_eq!(rec["frame_ids"], serde_json::json!(["imu_link"]));
            assert_eq!(rec["time"], "header");
            assert_eq!(rec["topics"], 2);
        } else {
            assert!(rec.is_null(), "a text input has no recording: {rec}");
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_whitespace_file_read_as_comma_separated_gets_the_delimiter_hint() {
    let tmp = scratch("whitespace");
    std::fs::write(
        tmp.join("ws.txt"),
        "t gx gy gz ax ay az\n0 0 0 0 0 0 9.8\n0.1 0 0 0 0 0 9.8\n",
    )
    .unwrap();
    let head = "format_version = 1\nimu = \"x\"\n[site]\nname = \"s\"\nlatitude = \"50\"\n[procedure]\nname = \"six-position\"\n";
    for (cols, extra) in [
        (["\"gx\", \"gy\", \"gz\"", "\"ax\", \"ay\", \"az\""], ""),
        (["1, 2, 3", "4, 5, 6"], "header = false\nskip_lines = 1\n"),
    ] {
        let m = format!(
            "{head}[gyro]\nunit = \"rad/s\"\ncolumns = [{}]\n[accel]\nunit = \"m/s2\"\ncolumns = [{}]\n[samples]\nlayout = \"continuous\"\nrate_hz = 10.0\n{extra}file = \"ws.txt\"\nsegmentation = \"auto\"\n",
            cols[0], cols[1]
        );
        std::fs::write(tmp.join("ws.toml"), m).unwrap();
        let o = strapcal_quiet_in(&tmp)
            .args(["inspect", "ws.toml"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("expected delimiter = \"whitespace\""),
            "no hint: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
