//! The calibrate / sweep / apply / plan commands on the shipped simulated
//! data (`data/sim`, expected values from each dataset's `truth.json`), and
//! bad input: exit code 2 with one line on stderr.

use crate::support::{json, root, strapcal};
use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn fails_with_one_line(cmd: &mut Command, needle: &str) {
    let out = cmd.output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(needle), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn kyiv_tumble_calibration_flattens_the_shipped_sweep() {
    let d = tempfile::tempdir().unwrap();
    let cal = d.path().join("kyiv.json");
    strapcal()
        .args([
            "calibrate",
            "data/sim/kyiv-rlg/tumble-24",
            "--model",
            "full",
            "--out",
        ])
        .arg(&cal)
        .current_dir(root())
        .assert()
        .success();
    let svg = d.path().join("fig3.svg");
    let png = d.path().join("fig3.png");
    let out = strapcal()
        .args([
            "sweep",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--json",
            "--calibration",
        ])
        .arg(&cal)
        .arg("--plot")
        .arg(&svg)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out.stdout);
    assert_eq!(v["after"], "out-of-sample");
    assert_eq!(v["positions"].as_array().unwrap().len(), 12);
    for k in [
        "heading_deg",
        "latitude_deg",
        "error_arcmin",
        "error_after_arcmin",
        "sigma_arcmin",
    ] {
        assert!(v["positions"][0][k].is_number(), "{k}");
    }
    // Truth of the sweep session.
    let truth: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("data/sim/kyiv-rlg/heading-sweep-30/truth.json"))
            .unwrap(),
    )
    .unwrap();
    let b = &truth["errors"]["accel_bias_m_s2"];
    let g = truth["site"]["gravity_m_s2"].as_f64().unwrap();
    let (bx, bz) = (b[0].as_f64().unwrap(), b[2].as_f64().unwrap());
    let expect = (bx.hypot(bz) / g).to_degrees() * 60.0; // +y up: x, z horizontal
    let amp = v["harmonic_before"]["amplitude_arcmin"].as_f64().unwrap();
    let amp_s = v["harmonic_before"]["amplitude_sigma_arcmin"]
        .as_f64()
        .unwrap();
    assert!(
        (amp - expect).abs() <= 0.05 * expect || (amp - expect).abs() <= 2.0 * amp_s,
        "{amp} ± {amp_s} vs {expect}"
    );
    // Noise-allowed σ per point: vertical gyro white noise and bias-instability
    // floor over the 2400 s dwell, σ_φ = √(N²/T + (0.664 B)²)/(Ω cos φ)
    // (the nominal estimator's sensitivity to the vertical gyro; the
    // accelerometer terms are 100× smaller here).
    let n = truth["noise"]["gyro"]["white"].as_f64().unwrap();
    let bi = truth["noise"]["gyro"]["bias_instability"].as_f64().unwrap();
    let lat = truth["site"]["latitude_deg"].as_f64().unwrap().to_radians();
    let sg = (n * n / 2400.0 + (0.664 * bi).powi(2)).sqrt();
    let allowed = (sg / (strapcal::geo::earth::EARTH_RATE_RAD_S * lat.cos())).to_degrees() * 60.0;
    let before = v["rms_before_arcmin"].as_f64().unwrap();
    let after = v["rms_after_arcmin"].as_f64().unwrap();
    eprintln!("shipped Kyiv: before {before:.3}′, after {after:.3}′, noise-allowed {allowed:.3}′, amplitude {amp:.3}′ vs {expect:.3}′");
    assert!(after <= 1.5 * allowed, "after {after} vs allowed {allowed}");
    assert!(before >= 5.0 * after, "before {before} after {after}");
    // The figure: SVG with text, PNG with its signature.
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("latitude error, arc-minutes") && text.contains("before calibration"));
    strapcal()
        .args([
            "sweep",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--calibration",
        ])
        .arg(&cal)
        .arg("--plot")
        .arg(&png)
        .current_dir(root())
        .assert()
        .success();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");

    // apply: the corrected sweep has the "after" errors as its "before".
    let outdir = d.path().join("corrected");
    strapcal()
        .args([
            "apply",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--calibration",
        ])
        .arg(&cal)
        .arg("--out")
        .arg(&outdir)
        .current_dir(root())
        .assert()
        .success();
    let out = strapcal()
        .arg("sweep")
        .arg(&outdir)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w = json(&out.stdout);
    for k in 0..12 {
        let a = v["positions"][k]["error_after_arcmin"].as_f64().unwrap();
        let c = w["positions"][k]["error_arcmin"].as_f64().unwrap();
        assert!((a - c).abs() < 1e-6, "{k}: {a} vs {c}");
    }
}

#[test]
fn plan_reports_the_unobservable_combinations_of_a_sweep() {
    let out = strapcal()
        .args([
            "plan",
            "--procedure",
            "heading-sweep-30",
            "--imu",
            "nav-rlg",
            "--latitude-deg",
            "50.45",
            "--json",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success());
    let v = json(&out.stdout);
    assert_eq!(v["observability"]["rank"], 13);
    let un: Vec<String> = v["observability"]["unobservable"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    for n in [
        "gyro.bias.y",
        "gyro.scale.y",
        "accel.bias.y",
        "accel.scale.y",
        "accel.scale.x",
        "accel.scale.z",
    ] {
        assert!(un.contains(&n.to_string()), "{n}: {un:?}");
    }
    let out = strapcal()
        .args([
            "plan",
            "--procedure",
            "tumble-24",
            "--imu",
            "nav-rlg",
            "--latitude-deg",
            "50.45",
            "--json",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    let v = json(&out.stdout);
    assert_eq!(v["observability"]["rank"], 17);
    assert!(v["latitude_sigma_arcmin"].as_f64().unwrap() > 0.0);
}

fn cal_file(dir: &Path) -> PathBuf {
    let cal = dir.join("cal.json");
    strapcal()
        .args(["calibrate", "data/sim/kyiv-rlg/tumble-24", "--out"])
        .arg(&cal)
        .current_dir(root())
        .assert()
        .success();
    cal
}

#[test]
fn calibration_files_for_other_models_units_or_newer_formats_are_rejected() {
    let d = tempfile::tempdir().unwrap();
    let cal = cal_file(d.path());
    let text = std::fs::read_to_string(&cal).unwrap();
    let cases = [
        (
            "units.json",
            text.replacen("\"gyro\": \"rad/s\"", "\"gyro\": \"deg/h\"", 1),
            "units",
        ),
        (
            "model.json",
            text.replacen("\"model\": \"bias-scale\"", "\"model\": \"full\"", 1),
            "needs parameter",
        ),
        (
            "newer.json",
            text.replacen("\"format_version\": 1", "\"format_version\": 7", 1),
            "newer",
        ),
        (
            "other.json",
            text.replacen("strapcal-calibration", "imucal", 1),
            "format",
        ),
    ];
    for (name, body, needle) in cases {
        assert_ne!(body, text, "{name}: edit did not apply");
        let p = d.path().join(name);
        std::fs::write(&p, body).unwrap();
        fails_with_one_line(
            strapcal()
                .args([
                    "sweep",
                    "data/sim/kyiv-rlg/heading-sweep-30",
                    "--calibration",
                ])
                .arg(&p)
                .current_dir(root()),
            needle,
        );
    }
}

fn averages_dataset(dir: &Path, procedure_steps: &[(&str, &str)], rows: &[&str]) -> PathBuf {
    let mut p = String::from("name = \"tiny\"\n");
    for (label, face) in procedure_steps {
        p.push_str(&format!(
            "[[step]]\nkind = \"static\"\nlabel = \"{label}\"\nface = \"{face}\"\n"
        ));
    }
    std::fs::write(dir.join("proc.toml"), p).unwrap();
    let mut csv = String::from(
        "label,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2\n",
    );
    for r in rows {
        csv.push_str(r);
        csv.push('\n');
    }
    std::fs::write(dir.join("avg.csv"), csv).unwrap();
    std::fs::write(
        dir.join("dataset.toml"),
        "format_version = 1\nimu = \"x\"\n[site]\nlatitude = \"50.45\"\n[procedure]\npath = \"proc.toml\"\n[gyro]\noutput = \"rate\"\nunit = \"deg/h\"\n[accel]\noutput = \"rate\"\nunit = \"m/s2\"\n[samples]\nlayout = \"averages\"\nfile = \"avg.csv\"\n",
    )
    .unwrap();
    dir.to_path_buf()
}

#[test]
fn a_single_position_dataset_is_rejected() {
    let d = tempfile::tempdir().unwrap();
    let ds = averages_dataset(d.path(), &[("a", "+z")], &["a,0,9.6,11.6,0.01,0.02,9.81"]);
    fails_with_one_line(strapcal().arg("calibrate").arg(&ds), "at least two");
}

#[test]
fn a_procedure_dataset_mismatch_is_rejected() {
    let d = tempfile::tempdir().unwrap();
    let ds = averages_dataset(
        d.path(),
        &[("a", "+z"), ("b", "-z")],
        &[
            "a,0,9.6,11.6,0.01,0.02,9.81",
            "c,0,-9.6,-11.6,0.01,0.02,-9.81",
        ],
    );
    fails_with_one_line(strapcal().arg("calibrate").arg(&ds), "not in procedure");
}

#[test]
fn a_fit_that_cannot_converge_is_rejected() {
    fails_with_one_line(
        strapcal()
            .args([
                "calibrate",
                "data/sim/kyiv-rlg/tumble-24",
                "--max-iters",
                "1",
            ])
            .current_dir(root()),
        "did not converge",
    );
}

#[test]
fn holdout_is_labelled_and_corrects_every_position() {
    let out = strapcal()
        .args([
            "sweep",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--holdout",
            "--json",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out.stdout);
    assert_eq!(v["after"], "holdout");
    for p in v["positions"].as_array().unwrap() {
        assert!(p["error_after_arcmin"].is_number());
    }
}
