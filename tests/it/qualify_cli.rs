//! `strapcal qualify` as a user runs it.

use crate::support::strapcal;

#[test]
fn preset_verdict_json_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("q.svg");
    let out = strapcal()
        .args([
            "qualify",
            "--imu",
            "nav-rlg",
            "--procedure",
            "heading-sweep-30",
            "--target-arcmin",
            "1",
            "--latitude-deg",
            "45",
            "--dwell-s",
            "300",
            "--json",
            "--plot",
        ])
        .arg(&plot)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let q = &v["qualification"];
    // One-face procedure: as given and with flips, two estimators each.
    assert_eq!(q["variants"].as_array().unwrap().len(), 4);
    // Method notes, "Noise limits": N/(Ω cos φ √T) with N = 0.002 °/√h
    // (nav-rlg's ARW), T = 300 s, φ = 45°: 0.002·60/15.041067/cos45°/√300 °.
    let n = v["qualification"]["classical"]["white_nominal_arcmin"]
        .as_f64()
        .unwrap();
    let arw = strapcal::sensor::imu::ImuPreset::builtin("nav-rlg")
        .unwrap()
        .gyro
        .arw_deg_rt_h;
    let expected = arw * 60.0 / 15.041067 / 45f64.to_radians().cos() / 300f64.sqrt()
        * (180.0 * 60.0 / std::f64::consts::PI);
    assert!((n / expected - 1.0).abs() < 1e-6, "{n} vs {expected}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.contains("<svg") && svg.contains("dwell per position"));
}

#[test]
fn datasheet_values_and_bad_input() {
    let out = strapcal()
        .args([
            "qualify",
            "--imu",
            "datasheet",
            "--arw-deg-rt-h",
            "0.15",
            "--bias-instability-deg-h",
            "0.5",
            "--procedure",
            "heading-sweep-30-flip",
            "--target-arcmin",
            "60",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("verdict"));
    for (args, needle) in [
        (
            vec![
                "--imu",
                "datasheet",
                "--procedure",
                "six-position",
                "--target-arcmin",
                "1",
            ],
            "--arw-deg-rt-h",
        ),
        (
            vec![
                "--imu",
                "nav-rlg",
                "--procedure",
                "six-position",
                "--target-arcmin",
                "-1",
            ],
            "--target-arcmin",
        ),
        (
            vec![
                "--imu",
                "no-such-imu",
                "--procedure",
                "six-position",
                "--target-arcmin",
                "1",
            ],
            "no IMU",
        ),
        (
            vec![
                "--imu",
                "nav-rlg",
                "--procedure",
                "no-such",
                "--target-arcmin",
                "1",
            ],
            "no procedure",
        ),
        (
            vec![
                "--imu",
                "nav-rlg",
                "--procedure",
                "six-position",
                "--target-arcmin",
                "1",
                "--latitude-deg",
                "90",
            ],
            "--latitude-deg",
        ),
        (
            vec![
                "--imu",
                "nav-rlg",
                "--procedure",
                "six-position",
                "--target-arcmin",
                "1",
                "--plot",
                "x.gif",
            ],
            "--plot",
        ),
    ] {
        let out = strapcal().arg("qualify").args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
