//! `strapcal allan` end to end: outputs (JSON fields, CSV, plot, Kalibr),
//! determinism, bad input (short log, constant channel, gaps, non-uniform
//! and decreasing time stamps, non-numeric cells, missing rate), and the
//! real logs in `../shared/external` (skipped with a notice when absent).

use crate::external::external;
use crate::support::strapcal;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A 6-axis CSV log with a time column: white noise, gyro in deg/s, accel
/// in g; `edit(line_index, fields)` may alter rows.
fn write_log(
    dir: &Path,
    name: &str,
    n: usize,
    rate_hz: f64,
    mut edit: impl FnMut(usize, &mut Vec<String>),
) -> PathBuf {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let path = dir.join(name);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    writeln!(f, "time,gx,gy,gz,ax,ay,az").unwrap();
    for i in 0..n {
        let mut row = vec![format!("{:.6}", i as f64 / rate_hz)];
        for j in 0..6 {
            let z: f64 = StandardNormal.sample(&mut rng);
            let scale = if j < 3 { 0.01 } else { 0.001 };
            row.push(format!("{:.7}", z * scale + if j == 5 { 1.0 } else { 0.0 }));
        }
        edit(i, &mut row);
        writeln!(f, "{}", row.join(",")).unwrap();
    }
    path
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn json_fields_csv_plot_kalibr_and_determinism() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "log.csv", 20_000, 100.0, |_, _| {});
    let run = |tag: &str| {
        let csv = dir.path().join(format!("{tag}.csv"));
        let svg = dir.path().join(format!("{tag}.svg"));
        let yaml = dir.path().join(format!("{tag}.yaml"));
        let out = strapcal()
            .args([
                "allan",
                log.to_str().unwrap(),
                "--gyro-unit",
                "deg/s",
                "--accel-unit",
                "g",
            ])
            .args([
                "--json",
                "--csv",
                csv.to_str().unwrap(),
                "--plot",
                svg.to_str().unwrap(),
            ])
            .args(["--kalibr", yaml.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr_of(&out));
        (
            out.stdout,
            std::fs::read(csv).unwrap(),
            std::fs::read(svg).unwrap(),
            std::fs::read_to_string(yaml).unwrap(),
        )
    };
    let a = run("a");
    let b = run("b");
    assert_eq!(a.0, b.0, "JSON differs between runs");
    assert_eq!(a.1, b.1, "CSV differs between runs");
    assert_eq!(a.2, b.2, "SVG differs between runs");
    let text = String::from_utf8(a.0.clone()).unwrap();
    assert!(!text.contains("NaN") && !text.contains("inf"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // Time column detected from the header; 100 Hz from its intervals.
    assert!((v["rate_hz"].as_f64().unwrap() - 100.0).abs() < 1e-6);
    assert_eq!(v["time_column"]["column"], "time");
    let axes = v["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 6);
    let gx = &axes[0];
    assert_eq!(gx["name"], "gx");
    assert_eq!(gx["unit"], "rad/s");
    let p0 = &gx["points"][0];
    for key in [
        "tau_s",
        "adev",
        "ci_low",
        "ci_high",
        "n_terms",
        "edf",
        "noise_type",
    ] {
        assert!(!p0[key].is_null(), "{key}");
    }
    // White noise of 0.01 deg/s per sample at 100 Hz: ARW = 0.01·√0.01 deg/√s
    // = 0.06 deg/√h; identified within 5 %.
    let arw = &gx["terms"]["white_noise"];
    assert_eq!(arw["identified"], true, "{arw}");
    assert_eq!(arw["values"][0]["unit"], "deg/sqrt(h)");
    let val = arw["values"][0]["value"].as_f64().unwrap();
    assert!((val / 0.06 - 1.0).abs() < 0.05, "{val}");
    assert_eq!(gx["terms"]["random_walk"]["identified"], false);
    assert!(gx["terms"]["random_walk"]["reason"].as_str().unwrap().len() > 10);
    assert!(gx["allan_minimum"]["tau_s"].as_f64().unwrap() > 0.0);
    // CSV: header + one row per axis and τ.
    let csv = String::from_utf8(a.1).unwrap();
    assert!(csv.starts_with("axis,unit,m,tau_s,adev,ci_low,ci_high,n_terms,edf,noise_type\n"));
    assert_eq!(
        csv.lines().count(),
        1 + 6 * gx["points"].as_array().unwrap().len()
    );
    // Kalibr: the four densities and the rate.
    let y = a.3;
    for key in [
        "gyroscope_noise_density:",
        "gyroscope_random_walk:",
        "accelerometer_noise_density:",
        "accelerometer_random_walk:",
        "update_rate: 100",
    ] {
        assert!(y.contains(key), "{key} missing in\n{y}");
    }
    assert!(
        y.contains("UPPER BOUND"),
        "random walk is not in white noise: bound expected\n{y}"
    );
    assert!(String::from_utf8(a.2).unwrap().starts_with("<svg"));
}

#[test]
fn png_plot_and_increment_input_agree_with_rates() {
    let dir = tempfile::tempdir().unwrap();
    let rates = write_log(dir.path(), "rates.csv", 5000, 200.0, |_, _| {});
    // Same data as increments (value × τ₀), gyro in deg, accel in m/s (×g).
    let text = std::fs::read_to_string(&rates).unwrap();
    let mut inc = String::from("time,gx,gy,gz,ax,ay,az\n");
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let mut row = vec![format!("{}", f[0])];
        for (j, v) in f[1..].iter().enumerate() {
            let si = if j < 3 { *v } else { v * 9.80665 };
            row.push(format!("{:e}", si * 0.005));
        }
        inc.push_str(&row.join(","));
        inc.push('\n');
    }
    let incp = dir.path().join("inc.csv");
    std::fs::write(&incp, inc).unwrap();
    let png = dir.path().join("p.png");
    let a = strapcal()
        .args([
            "allan",
            rates.to_str().unwrap(),
            "--gyro-unit",
            "deg/s",
            "--accel-unit",
            "g",
        ])
        .args([
            "--rate-hz",
            "200",
            "--json",
            "--plot",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(a.status.success(), "{}", stderr_of(&a));
    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[1..4], b"PNG");
    let b = strapcal()
        .args(["allan", incp.to_str().unwrap(), "--input", "increment"])
        .args([
            "--gyro-unit",
            "deg",
            "--accel-unit",
            "m/s",
            "--rate-hz",
            "200",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(b.status.success(), "{}", stderr_of(&b));
    let (va, vb) = (json_of(&a), json_of(&b));
    for ax in 0..6 {
        let pa = va["axes"][ax]["points"].as_array().unwrap();
        let pb = vb["axes"][ax]["points"].as_array().unwrap();
        assert_eq!(pa.len(), pb.len());
        for (x, y) in pa.iter().zip(pb) {
            let (x, y) = (x["adev"].as_f64().unwrap(), y["adev"].as_f64().unwrap());
            // Increments were printed with 6 significant digits.
            assert!((x - y).abs() <= 1e-4 * x, "axis {ax}: {x} vs {y}");
        }
    }
}

#[test]
fn log_shorter_than_three_tau0_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "short.csv", 2, 100.0, |_, _| {});
    let out = strapcal()
        .args(["allan", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr_of(&out);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(
        e.contains("shorter than 3 τ₀") && e.contains("short.csv"),
        "{e}"
    );
}

#[test]
fn constant_channel_is_reported_not_analysed() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "const.csv", 3000, 100.0, |_, r| {
        r[3] = "0.25".into()
    });
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    let gz = &v["axes"][2];
    assert_eq!(gz["constant"], true);
    assert!(gz["points"].as_array().unwrap().is_empty());
    assert_eq!(gz["terms"]["white_noise"]["identified"], false);
    let w = v["warnings"].as_array().unwrap();
    assert!(w
        .iter()
        .any(|w| w.as_str().unwrap().contains("gz") && w.as_str().unwrap().contains("constant")));
    assert!(stderr_of(&out).contains("constant"));
}

#[test]
fn gaps_are_detected_and_name_the_affected_tau_range() {
    let dir = tempfile::tempdir().unwrap();
    // Time jumps by 2 s after rows 3000 and 6000 (samples missing).
    let log = write_log(dir.path(), "gaps.csv", 10_000, 100.0, |i, r| {
        let shift = if i >= 6000 {
            4.0
        } else if i >= 3000 {
            2.0
        } else {
            0.0
        };
        let t: f64 = r[0].parse().unwrap();
        r[0] = format!("{:.6}", t + shift);
    });
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["time_column"]["n_gaps"], 2);
    assert_eq!(v["time_column"]["gaps"][0]["line"], 3002);
    let w = v["warnings"][0].as_str().unwrap();
    assert!(
        w.contains("2 gap(s)") && w.contains("τ ≥") && w.contains("not resampled"),
        "{w}"
    );
    // Rate from the regular intervals, not biased by the gaps.
    assert!((v["rate_hz"].as_f64().unwrap() - 100.0).abs() < 1e-3);
}

#[test]
fn non_uniform_time_stamps_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "irregular.csv", 5000, 100.0, |i, r| {
        if i % 500 == 499 {
            let t: f64 = r[0].parse().unwrap();
            r[0] = format!("{:.6}", t - 0.008);
        }
    });
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert!(v["time_column"]["n_short"].as_u64().unwrap() >= 10);
    let w: Vec<&str> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert!(
        w.iter()
            .any(|w| w.contains("non-uniform") && w.contains("τ ≲")),
        "{w:?}"
    );
}

#[test]
fn decreasing_time_is_an_error_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "back.csv", 3000, 100.0, |i, r| {
        if i == 1500 {
            r[0] = "1.0".into();
        }
    });
    let out = strapcal()
        .args(["allan", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr_of(&out);
    assert!(
        e.contains("back.csv:1502") && e.contains("field 'time'"),
        "{e}"
    );
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
}

#[test]
fn non_numeric_cell_names_file_line_column_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "bad.csv", 3000, 100.0, |i, r| {
        if i == 41 {
            r[2] = "n/a".into();
        }
    });
    let csv_out = dir.path().join("out.csv");
    let out = strapcal()
        .args([
            "allan",
            log.to_str().unwrap(),
            "--csv",
            csv_out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr_of(&out);
    assert!(
        e.contains("bad.csv:43:3: field 'gy'") && e.contains("'n/a'"),
        "{e}"
    );
    assert_eq!(e.trim_end().lines().count(), 1);
    assert!(!csv_out.exists(), "nothing is written on failure");
}

#[test]
fn missing_rate_without_time_column_and_input_overwrite_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("no_time.txt");
    let mut s = String::new();
    for i in 0..100 {
        s.push_str(&format!(
            "{} {} {}\n",
            (i % 7) as f64 * 0.1,
            (i % 3) as f64,
            (i % 5) as f64
        ));
    }
    std::fs::write(&p, s).unwrap();
    let out = strapcal()
        .args(["allan", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("--rate-hz"));
    let out = strapcal()
        .args([
            "allan",
            p.to_str().unwrap(),
            "--rate-hz",
            "10",
            "--csv",
            p.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("refusing to overwrite"));
    // Three headerless columns map to gx, gy, gz.
    let out = strapcal()
        .args([
            "allan",
            p.to_str().unwrap(),
            "--rate-hz",
            "10",
            "--json",
            "--axes",
            "gy",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["axes"].as_array().unwrap().len(), 1);
    assert_eq!(v["axes"][0]["column"], "column 2");
}

/// ADIS16405, 2.78 h at 100 Hz (SMAC-Group/imudata): the datasheet gives an
/// ARW of 2 °/√h and an in-run bias stability of 0.007 °/s = 25.2 °/h
/// (Analog Devices ADIS16405 data sheet, Rev. B). Checked loosely (the
/// datasheet values are typical, not this unit's): ARW identified on every
/// gyro within 1.5–3.5 °/√h, Allan minimum within 15–40 °/h.
#[test]
fn adis16405_real_log() {
    let Some(log) = external("smac_imudata_adis16405/adis_16405_imu1.csv.gz") else {
        return;
    };
    let out = strapcal()
        .args([
            "allan",
            log.to_str().unwrap(),
            "--gyro-unit",
            "deg/s",
            "--accel-unit",
            "g",
        ])
        .args(["--rate-hz", "100", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["samples"], 1_000_000);
    for ax in &v["axes"].as_array().unwrap()[..3] {
        let arw = &ax["terms"]["white_noise"];
        assert_eq!(arw["identified"], true, "{arw}");
        let n = arw["values"][0]["value"].as_f64().unwrap();
        assert!(
            (1.5..3.5).contains(&n),
            "{}: ARW {n} deg/sqrt(h)",
            ax["name"]
        );
        let m = ax["allan_minimum"]["adev_display"].as_f64().unwrap();
        assert!(
            (15.0..40.0).contains(&m),
            "{}: minimum {m} deg/h",
            ax["name"]
        );
    }
}

/// The ADIS16405 figure (report issue): the accelerometer panel is
/// labelled where its minima lie (220–440 µg), and the bias-instability
/// line is labelled with the level it is drawn at (the Allan minimum
/// 29.13 °/h of gz, = 0.664 B) beside B = 43.85 °/h.
#[test]
fn adis16405_plot_labels_minima_and_bias_instability_line() {
    let Some(log) = external("smac_imudata_adis16405/adis_16405_imu1.csv.gz") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("adis.svg");
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--gyro-unit", "deg/s"])
        .args(["--accel-unit", "g", "--rate-hz", "100", "--plot"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = std::fs::read_to_string(&svg).unwrap();
    // Tick labels are SVG <text> elements holding just the number.
    let labels: Vec<f64> = text
        .split("<text")
        .filter_map(|t| t.split_once('>').map(|(_, r)| r))
        .filter_map(|r| r.split('<').next())
        .filter_map(|v| v.trim().parse::<f64>().ok())
        .collect();
    assert!(
        labels.iter().any(|v| (200.0..=500.0).contains(v)),
        "no tick label within 200–500 µg: {labels:?}"
    );
    assert!(
        text.contains("gz flat at 29.13") && text.contains("B = 43.85"),
        "bias-instability label must give the drawn level and B"
    );
}

/// WHU course static data: header-less whitespace file, time in column 1,
/// increments in rad and m/s at 200 Hz (70 s).
#[test]
fn whu_staticdata_increments() {
    let Some(log) = external("whu_imu_course/staticdata.txt") else {
        return;
    };
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--input", "increment"])
        .args(["--gyro-unit", "rad", "--accel-unit", "m/s", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["time_column"]["column"], "column 1");
    assert!((v["rate_hz"].as_f64().unwrap() - 200.0).abs() < 0.1);
    assert_eq!(v["axes"].as_array().unwrap().len(), 6);
    assert!(v["samples"].as_u64().unwrap() > 13_000);
    // The parked car vibrates: slope −1 away from the shortest τ is named a
    // periodic disturbance on at least one axis, not quantisation.
    assert!(v["axes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|a| a["terms"]["quantization"]["reason"]
            .as_str()
            .is_some_and(|r| r.contains("periodic disturbance"))));
}

#[test]
fn byte_order_mark_and_crlf_are_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bom.csv");
    let mut s = String::from("\u{feff}time,gx\r\n");
    for i in 0..300 {
        s.push_str(&format!(
            "{},{}\r\n",
            i as f64 * 0.1,
            ((i * 37) % 11) as f64 * 0.01
        ));
    }
    std::fs::write(&p, s).unwrap();
    let out = strapcal()
        .args([
            "allan",
            p.to_str().unwrap(),
            "--json",
            "--gyro-unit",
            "deg/s",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["time_column"]["column"], "time");
    assert_eq!(v["samples"], 300);
}

/// Errors and comment lines far into a large file (past the first lines
/// read sequentially and past the first chunks of the parallel
/// reader) keep their exact line numbers; the first error in file order
/// wins.
#[test]
fn errors_deep_in_a_large_file_keep_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let log = write_log(dir.path(), "deep.csv", 60_000, 100.0, |i, r| {
        if i == 30_000 {
            r[0] = format!("# comment {}", r[0]);
        }
        if i == 45_000 {
            r[4] = "1.2.3".into();
        }
        if i == 55_000 {
            r[5] = "x".into();
        }
    });
    let out = strapcal()
        .args(["allan", log.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr_of(&out);
    // Row i is on line i + 2 (header on line 1).
    assert!(
        e.contains("deep.csv:45002:5: field 'ax'") && e.contains("'1.2.3'"),
        "{e}"
    );
    // Without the bad cells: the comment line is skipped, every other row read.
    let ok = write_log(dir.path(), "ok.csv", 60_000, 100.0, |i, r| {
        if i == 30_000 {
            r[0] = format!("# comment {}", r[0]);
        }
        if i == 50_000 {
            r.truncate(5);
        }
    });
    let out = strapcal()
        .args(["allan", ok.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = stderr_of(&out);
    assert!(
        e.contains("ok.csv:50002:6: field 'ay': row has 5 field(s): expected 7"),
        "{e}"
    );
    let fine = write_log(dir.path(), "fine.csv", 60_000, 100.0, |i, r| {
        if i == 30_000 {
            r[0] = format!("# comment {}", r[0]);
        }
    });
    let out = strapcal()
        .args(["allan", fine.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v = json_of(&out);
    assert_eq!(v["samples"], 59_999);
    // One sample missing in the time stamps: reported as a gap at line 30003.
    assert_eq!(v["time_column"]["n_gaps"], 1);
    assert_eq!(v["time_column"]["gaps"][0]["line"], 30_003);
}
