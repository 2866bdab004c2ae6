//! Issue 20 acceptance on real recordings: the `/imu/data` topic of
//! robot_localization's `test2.bag` (BSD-3-Clause, Charles River
//! Analytics) as a ROS 1 bag with bz2 chunks, a ROS 2 sqlite3 bag and an
//! MCAP file (both converted with `rosbags`) gives the same 3061 samples —
//! time stamps and the six values bit-identical — as the lossless CSV
//! extract shipped beside them (`test2_imu_data.csv.gz`, parsed here with
//! `str::parse::<f64>`, independently of strapcal's reader), through the
//! library, `inspect --json` and `allan --json`.
//!
//! Needs `../shared/external/robot_localization_bags`: skipped with a
//! notice when absent, a failure when `STRAPCAL_REQUIRE_EXTERNAL=1`.

use assert_cmd::Command;
use std::io::Read;
use std::path::{Path, PathBuf};

fn bags() -> Option<PathBuf> {
    let d =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/external/robot_localization_bags");
    if d.join("test2.bag").is_file() {
        return Some(d);
    }
    if std::env::var("STRAPCAL_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
        panic!("{} is missing and STRAPCAL_REQUIRE_EXTERNAL=1", d.display());
    }
    eprintln!("skipped: {} is absent", d.display());
    None
}

/// The CSV extract: (t_stamp_s, t_bag_s, wx, wy, wz, ax, ay, az) per row.
fn extract(d: &Path) -> Vec<[f64; 8]> {
    let f = std::fs::File::open(d.join("test2_imu_data.csv.gz")).unwrap();
    let mut text = String::new();
    flate2::read::GzDecoder::new(f)
        .read_to_string(&mut text)
        .unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]
        })
        .collect()
}

fn manifest(dir: &Path, name: &str, samples: &str, channels: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "format_version = 1\nimu = \"jackal\"\n[site]\nname = \"robot\"\n[procedure]\nname = \"static\"\n{channels}\n[samples]\nlayout = \"continuous\"\n{samples}\n[[step]]\nlabel = \"static\"\nrows = [0, 3061]\n"
        ),
    )
    .unwrap();
    p
}

/// Manifests of the four files: (name, path).
fn manifests(d: &Path, out: &Path, time: &str) -> Vec<(&'static str, PathBuf)> {
    let ros = "[gyro]\n[accel]";
    let csv_time = if time == "header" {
        "t_stamp_s"
    } else {
        "t_bag_s"
    };
    vec![
        (
            "csv",
            manifest(
                out,
                &format!("csv-{time}"),
                &format!(
                    "file = {:?}\ntime_column = \"{csv_time}\"",
                    d.join("test2_imu_data.csv.gz")
                ),
                "[gyro]\nunit = \"rad/s\"\ncolumns = [\"wx_rad_s\", \"wy_rad_s\", \"wz_rad_s\"]\n[accel]\nunit = \"m/s2\"\ncolumns = [\"ax_m_s2\", \"ay_m_s2\", \"az_m_s2\"]",
            ),
        ),
        (
            "ros1",
            manifest(
                out,
                &format!("ros1-{time}"),
                &format!(
                    "format = \"ros1\"\nfile = {:?}\ntopic = \"/imu/data\"\ntime = \"{time}\"",
                    d.join("test2.bag")
                ),
                ros,
            ),
        ),
        (
            "ros2",
            manifest(
                out,
                &format!("ros2-{time}"),
                // The bag folder, not the .db3 itself.
                &format!(
                    "format = \"ros2\"\nfile = {:?}\ntopic = \"/imu/data\"\ntime = \"{time}\"",
                    d.join("ros2/test2_sqlite3")
                ),
                ros,
            ),
        ),
        (
            "mcap",
            manifest(
                out,
                &format!("mcap-{time}"),
                // format = "auto": by the magic bytes.
                &format!(
                    "format = \"auto\"\nfile = {:?}\ntopic = \"/imu/data\"\ntime = \"{time}\"",
                    d.join("ros2/test2_mcap/test2_mcap.mcap")
                ),
                ros,
            ),
        ),
    ]
}

#[test]
fn the_four_files_give_the_csv_extract_bit_for_bit() {
    let Some(d) = bags() else { return };
    let want = extract(&d);
    assert_eq!(want.len(), 3061);
    let tmp = tempfile::tempdir().unwrap();
    for time in ["header", "receive"] {
        for (name, m) in manifests(&d, tmp.path(), time) {
            let mut got: Vec<(f64, [f64; 6])> = Vec::new();
            strapcal::dataset::for_each_sample(&m, &|_, _| {}, |s| {
                got.push((s.t.unwrap(), s.x));
                Ok(())
            })
            .unwrap();
            assert_eq!(got.len(), 3061, "{name} {time}");
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                let t_want = if time == "header" { w[0] } else { w[1] };
                assert_eq!(
                    g.0.to_bits(),
                    t_want.to_bits(),
                    "{name} {time} sample {k} time"
                );
                for c in 0..6 {
                    assert_eq!(
                        g.1[c].to_bits(),
                        w[2 + c].to_bits(),
                        "{name} {time} sample {k} value {c}"
                    );
                }
            }
        }
    }
}

fn strapcal(args: &[&str]) -> (i32, String, String) {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// A JSON document without the fields that name the input (paths,
/// fingerprints, column names).
fn neutral(text: &str) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for k in [
                    "manifest_path",
                    "dir",
                    "source",
                    "fingerprint",
                    "recording",
                    "path",
                    "file",
                    "column",
                    "columns",
                    "time_column",
                    "input",
                    "inputs",
                ] {
                    m.remove(k);
                }
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    strip(&mut v);
    v
}

#[test]
fn inspect_and_allan_agree_across_the_four_files() {
    let Some(d) = bags() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let ms = manifests(&d, tmp.path(), "header");
    let (code, csv_inspect, err) = strapcal(&["inspect", "--json", ms[0].1.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, csv_allan, err) = strapcal(&[
        "allan",
        "--json",
        "--quiet",
        "--manifest",
        ms[0].1.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let csv_doc: serde_json::Value = serde_json::from_str(&csv_inspect).unwrap();
    // One static step over the whole file; the robot was driving: the
    // static checks warn.
    let step = &csv_doc["dataset"]["steps"][0];
    assert_eq!(step["average"]["count"], 3061, "{step}");
    assert!(!step["warnings"].as_array().unwrap().is_empty());
    // The rate comes from the stamps (0.02 s apart as decimals; their f64
    // differences are within 1e-12 s of it).
    let hz = csv_doc["dataset"]["inferred_rate_hz"].as_f64().unwrap();
    assert!((hz - 50.0).abs() < 1e-6, "{hz}");
    for (name, m) in &ms[1..] {
        let (code, out, err) = strapcal(&["inspect", "--json", m.to_str().unwrap()]);
        assert_eq!(code, 0, "{name}: {err}");
        assert_eq!(neutral(&out), neutral(&csv_inspect), "{name} inspect");
        let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
        let rec = &doc["dataset"]["recording"];
        assert_eq!(rec["topic"], "/imu/data");
        assert_eq!(rec["messages"], 3061);
        assert_eq!(rec["frame_ids"][0], "base_link");
        let ty = rec["message_type"].as_str().unwrap();
        assert!(
            ty == "sensor_msgs/Imu" || ty == "sensor_msgs/msg/Imu",
            "{ty}"
        );
        assert_eq!(rec["topics"].as_array().unwrap().len(), 2, "{rec}");
        let (code, out, err) = strapcal(&[
            "allan",
            "--json",
            "--quiet",
            "--manifest",
            m.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{name}: {err}");
        assert_eq!(
            neutral(&out),
            neutral(&csv_allan),
            "{name} allan --manifest"
        );
    }
    // Without a manifest: `allan recording --topic`.
    for f in [
        "test2.bag",
        "ros2/test2_sqlite3",
        "ros2/test2_mcap/test2_mcap.mcap",
    ] {
        let p = d.join(f);
        let (code, out, err) = strapcal(&[
            "allan",
            "--json",
            "--quiet",
            p.to_str().unwrap(),
            "--topic",
            "/imu/data",
        ]);
        assert_eq!(code, 0, "{f}: {err}");
        assert_eq!(neutral(&out), neutral(&csv_allan), "allan {f} --topic");
    }
}

#[test]
fn a_wrong_topic_lists_the_topics_present() {
    let Some(d) = bags() else { return };
    let p = d.join("test2.bag");
    let (code, _, err) = strapcal(&[
        "allan",
        p.to_str().unwrap(),
        "--topic",
        "/jackal_velocity_controller/odom",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("nav_msgs/Odometry") && err.contains("expected sensor_msgs/Imu"),
        "{err}"
    );
    assert!(
        err.contains("/imu/data (sensor_msgs/Imu, 3061 messages)"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}
