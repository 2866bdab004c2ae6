//! The foundation commands as a user runs them: `latitude` and `budget`,
//! good and bad input (exit code 2, one line naming the argument or
//! file:line:column and field, nothing panics).

use crate::support::{json, strapcal};
use std::io::Write;

#[test]
fn latitude_kyiv_json() {
    let out = strapcal()
        .args([
            "latitude",
            "--gyro",
            "9.426,11.663,-1.055",
            "--gyro-unit",
            "deg/h",
            "--accel",
            "-0.0437,9.8117,-0.0070",
            "--accel-unit",
            "m/s2",
            "--gravity",
            "9.81",
            "--reference-deg",
            "50:27:00",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    // Method document: 50°36'22.6" = 50.606285°; error vs 50°27' = 562.6".
    assert!((v["latitude_deg"].as_f64().unwrap() - 50.606285).abs() < 1.0 / 3600.0);
    assert!((v["error_arcsec"].as_f64().unwrap() - 562.6).abs() < 1.0);
    assert_eq!(v["estimator"], "nominal");
    assert_eq!(v["gravity_m_s2"].as_f64().unwrap(), 9.81);
    for k in [
        "roll_deg",
        "pitch_deg",
        "heading_deg",
        "omega_norm_deg_h",
        "f_norm_m_s2",
        "warnings",
    ] {
        assert!(!v[k].is_null(), "{k}");
    }
}

#[test]
fn latitude_dms_and_units() {
    // The same Kyiv inputs in rad/s and g give the same latitude.
    let d = std::f64::consts::PI / 180.0 / 3600.0;
    let g0 = 9.80665;
    let gyro = format!("{},{},{}", 9.426 * d, 11.663 * d, -1.055 * d);
    let acc = format!("{},{},{}", -0.0437 / g0, 9.8117 / g0, -0.0070 / g0);
    let out = strapcal()
        .args([
            "latitude",
            "--gyro",
            &gyro,
            "--gyro-unit",
            "rad/s",
            "--accel",
            &acc,
            "--accel-unit",
            "g",
            "--gravity",
            "9.81",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    assert!((v["latitude_deg"].as_f64().unwrap() - 50.606285).abs() < 1.0 / 3600.0);
}

#[test]
fn averages_file_reports_kharkiv_inconsistency() {
    let out = strapcal()
        .args([
            "latitude",
            "--averages",
            "data/paper/experiments.csv",
            "--gravity",
            "9.81",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert!((rows[1]["latitude_deg"].as_f64().unwrap() - 49.765257).abs() < 1.0 / 3600.0);
    let warnings = rows[1]["warnings"].as_array().unwrap();
    assert!(warnings
        .iter()
        .any(|w| w.as_str().unwrap().contains("14.9215")));
    assert!(rows[0]["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn unit_mistake_is_named() {
    // deg/s numbers declared as rad/s: |ω| is 57.3× the Earth rate.
    let d = 1.0 / 3600.0;
    let gyro = format!("{},{},{}", 9.426 * d, 11.663 * d, -1.055 * d);
    let out = strapcal()
        .args([
            "latitude",
            "--gyro",
            &gyro,
            "--gyro-unit",
            "rad/s",
            "--accel",
            "-0.0437,9.8117,-0.0070",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    let w: Vec<String> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect();
    assert!(
        w.iter().any(|m| m.contains("deg/s data declared as rad/s")),
        "{w:?}"
    );
    assert!(w.iter().any(|m| m.contains("clamped")), "{w:?}");
    assert!(v["latitude_deg"].as_f64().unwrap().is_finite());
}

#[test]
fn budget_table_json() {
    let out = strapcal()
        .args(["budget", "--latitude-deg", "60", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    assert_eq!(v["rows"].as_array().unwrap().len(), 7);
    let out = strapcal()
        .args([
            "budget",
            "--latitude-deg",
            "45",
            "--target-deg",
            "0:01:00",
            "--json",
        ])
        .output()
        .unwrap();
    let v = json(&out.stdout);
    let r = &v["rows"][0];
    // Eq. (4.5) by hand: (1/60)° in rad × 15.041067 deg/h × cos 45°.
    let expected = (1.0f64 / 60.0).to_radians() * 15.041067 * 45f64.to_radians().cos();
    assert!((r["vertical_gyro_drift_deg_h"].as_f64().unwrap() / expected - 1.0).abs() < 1e-6);
    assert!(r["paper_vertical_gyro_drift_deg_h"].is_null());
}

fn assert_bad(args: &[&str], needle: &str) {
    let out = strapcal().args(args).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected '{needle}' in: {err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_vectors() {
    let acc = "-0.0437,9.8117,-0.0070";
    assert_bad(
        &["latitude", "--gyro", "9.4,11.6", "--accel", acc],
        "--gyro",
    );
    assert_bad(
        &["latitude", "--gyro", "9.4,abc,1", "--accel", acc],
        "'abc' is not a number",
    );
    assert_bad(
        &["latitude", "--gyro", "9.4,NaN,1", "--accel", acc],
        "--gyro",
    );
    assert_bad(
        &["latitude", "--gyro", "0,0,0", "--accel", acc],
        "zero vector",
    );
    assert_bad(
        &["latitude", "--gyro", "1,2,3", "--accel", "0,0,0"],
        "--accel",
    );
    assert_bad(
        &[
            "latitude",
            "--gyro",
            "1,2,3",
            "--gyro-unit",
            "furlong/s",
            "--accel",
            acc,
        ],
        "--gyro-unit",
    );
    assert_bad(
        &[
            "latitude",
            "--gyro",
            "1,2,3",
            "--accel",
            acc,
            "--accel-unit",
            "ft/s2",
        ],
        "--accel-unit",
    );
    assert_bad(
        &[
            "latitude",
            "--gyro",
            "1,2,3",
            "--accel",
            acc,
            "--estimator",
            "magic",
        ],
        "--estimator",
    );
    assert_bad(
        &[
            "latitude",
            "--gyro",
            "1,2,3",
            "--accel",
            acc,
            "--gravity",
            "-3",
        ],
        "--gravity",
    );
    assert_bad(
        &[
            "latitude",
            "--gyro",
            "1,2,3",
            "--accel",
            acc,
            "--reference-deg",
            "50:75:00",
        ],
        "--reference-deg",
    );
    assert_bad(&["budget", "--latitude-deg", "90"], "--latitude-deg");
    assert_bad(&["budget", "--target-deg", "-1"], "--target-deg");
}

fn csv_file(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".csv").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

#[test]
fn bad_averages_csv() {
    let header = "label,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2";
    // Missing column.
    let f = csv_file("label,omega_x_deg_h,omega_y_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2\na,1,2,3,4,5\n");
    assert_bad(
        &["latitude", "--averages", f.path().to_str().unwrap()],
        "field 'omega_z_<unit>': missing column",
    );
    // Bad cell: line 3, column 4.
    let f = csv_file(&format!(
        "{header}\na,9.4,11.6,-1,0,9.8,0\nb,9.4,11.6,x,0,9.8,0\n"
    ));
    let p = f.path().to_str().unwrap().to_string();
    assert_bad(
        &["latitude", "--averages", &p],
        &format!("{p}:3:4: field 'omega_z_deg_h'"),
    );
    // NaN cell.
    let f = csv_file(&format!("{header}\na,9.4,NaN,-1,0,9.8,0\n"));
    assert_bad(
        &["latitude", "--averages", f.path().to_str().unwrap()],
        "not finite",
    );
    // Short row.
    let f = csv_file(&format!("{header}\na,9.4,11.6,-1,0,9.8\n"));
    assert_bad(
        &["latitude", "--averages", f.path().to_str().unwrap()],
        ":2:7: field 'f_z_m_s2': row has 6 field(s)",
    );
    // Unknown column.
    let f = csv_file(&format!("{header},colour\na,9.4,11.6,-1,0,9.8,0,red\n"));
    assert_bad(
        &["latitude", "--averages", f.path().to_str().unwrap()],
        "field 'colour': unknown column",
    );
    // Duplicated column.
    let f = csv_file(&format!("{header},f_z_m_s2\na,9.4,11.6,-1,0,9.8,0,0\n"));
    assert_bad(
        &["latitude", "--averages", f.path().to_str().unwrap()],
        "duplicated column",
    );
    // Zero vector in a row: the file and line 2 (the message names no
    // column: the rate vector spans three).
    let f = csv_file(&format!("{header}\na,0,0,0,0,9.8,0\n"));
    let p = f.path().to_str().unwrap();
    assert_bad(
        &["latitude", "--averages", p],
        &format!("{p}:2: zero vector: its direction (and the latitude) is undefined"),
    );
    // A missing file is the file system refusing: exit 1 (the one rule
    // of docs/reliability.md), still one line naming the file.
    let out = strapcal()
        .args(["latitude", "--averages", "no/such/file.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no/such/file.csv") && err.trim_end().lines().count() == 1,
        "{err}"
    );
}

#[test]
fn error_model_flags_match_the_exact_difference() {
    // The first-order model (eq. 4.3) for a 0.01 deg/h error on the vertical
    // (y) gyro, against two exact runs of the estimator.
    let run = |gyro: &str, extra: &[&str]| {
        let mut args = vec![
            "latitude",
            "--gyro",
            gyro,
            "--accel",
            "-0.0437,9.8117,-0.0070",
            "--gravity",
            "9.81",
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&strapcal().args(&args).output().unwrap().stdout)
    };
    let base = run("9.426,11.663,-1.055", &["--gyro-error", "0,0.01,0"]);
    let moved = run("9.426,11.673,-1.055", &[]);
    let exact =
        (moved["latitude_deg"].as_f64().unwrap() - base["latitude_deg"].as_f64().unwrap()) * 3600.0;
    let model = base["model_error_arcsec"].as_f64().unwrap();
    assert!(((model - exact) / exact).abs() < 0.01, "{model} vs {exact}");
    // Eq. (4.4)/(4.5) by hand: δω/(Ω cos φ) with f_y/g = 9.8117/9.81.
    let phi = base["latitude_deg"].as_f64().unwrap().to_radians();
    let by_hand =
        0.01 / (15.041067 * phi.cos()) * (9.8117 / 9.81) * 180.0 / std::f64::consts::PI * 3600.0;
    assert!(
        (model - by_hand).abs() < 0.02 * by_hand.abs(),
        "{model} vs {by_hand}"
    );
}
