//! σ honest at the edges (issue 19 item 5): the free fixture's
//! accelerometer σ at 12 positions (3 residual degrees of freedom), where
//! the noise floor is itself an estimate and is widened by its Student-t
//! quantile (`calibrate::free::fit_with_floor`).
//!
//! Reference: the simulator's truth carried into the fixture's frame
//! (`tests/it/handheld_support`). The acceptance band 60–76 % within 1σ is
//! the issue's; before the widening the same sessions gave 66–67 % within
//! 1σ but an RMS z of 1.31–1.32 (the heavy tails of a 3-dof floor), after
//! it 73–74 % and 1.12–1.15 (80 sessions per preset, measured 2026-12-18).

use crate::handheld_support::{cfg, expected, input_of};
use strapcal::calibrate::free::fixture::{calibrate_free, FreeOptions};

/// z-scores of the determined accelerometer terms of one session (none
/// when the session's attitudes leave a term undetermined: an error).
fn accel_z(preset: &str, seed: u64, n: usize) -> Vec<f64> {
    let c = cfg(preset, seed, n);
    let (input, truth) = input_of(&c);
    let opts = FreeOptions {
        latitude_rad: Some(c.latitude_rad),
        ..FreeOptions::default()
    };
    let Ok(cal) = calibrate_free(&input, &opts) else {
        return Vec::new();
    };
    let exp = expected(&truth);
    cal.estimates
        .iter()
        .enumerate()
        .filter(|(_, e)| e.observable && e.determined && e.name.starts_with("accel"))
        .map(|(i, e)| {
            let want = exp.iter().find(|(n, _)| *n == e.name).unwrap().1;
            (e.value - want) / cal.covariance[(i, i)].sqrt()
        })
        .collect()
}

#[test]
fn twelve_positions_cover_sixty_to_seventy_six_percent() {
    for preset in ["consumer-mems", "industrial-mems"] {
        let z: Vec<f64> = (0..40).flat_map(|seed| accel_z(preset, seed, 12)).collect();
        assert!(z.len() >= 300, "{preset}: only {} values", z.len());
        let within = z.iter().filter(|v| v.abs() <= 1.0).count() as f64 / z.len() as f64;
        let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
        eprintln!(
            "{preset}, 12 positions, 40 sessions: {:.1} % within 1σ, RMS z {rms:.2}",
            100.0 * within
        );
        assert!(
            (0.60..=0.76).contains(&within),
            "{preset}: {:.1} % within 1σ",
            100.0 * within
        );
    }
}

#[test]
fn sweep_with_a_noise_model_includes_and_names_the_drift() {
    // The shipped Kyiv sweep and calibration with the unit's own instance
    // file: the after σ gain a drift part, and the document says what it
    // rests on; without --imu nothing is added (the shipped outputs).
    let base = [
        "sweep",
        "data/sim/kyiv-rlg/heading-sweep-30",
        "--calibration",
        "data/calibrations/kyiv-rlg-tumble-24-full.json",
        "--json",
    ];
    let run = |extra: &[&str]| -> serde_json::Value {
        let out = crate::support::strapcal_quiet()
            .args(base)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let without = run(&[]);
    let with = run(&["--imu", "data/sim/kyiv-rlg/paper-rlg-unit11.toml"]);
    assert!(without.get("bias_drift").is_none());
    let d = &with["bias_drift"];
    assert_eq!(d["basis"], "sessions-only");
    assert!(d["gyro_bias_sigma_rad_s"].as_f64().unwrap() > 0.0);
    let m = |v: &serde_json::Value| v["harmonic_after"]["mean_sigma_arcmin"].as_f64().unwrap();
    assert!(m(&with) > m(&without));
    assert!(
        with["harmonic_after"]["sigma_parts"]["mean_drift_arcmin"]
            .as_f64()
            .unwrap()
            > 0.0
    );
}

#[test]
fn report_with_imu_includes_the_drift_in_the_sweep() {
    // `report --imu` carries the same drift into the report's sweep
    // section as `sweep --imu` (the report's sweep is that document).
    let t = tempfile::tempdir().unwrap();
    let sweep_json = |extra: &[&str]| -> serde_json::Value {
        let out = crate::support::strapcal_quiet()
            .args([
                "sweep",
                "data/sim/kyiv-rlg/heading-sweep-30",
                "--calibration",
                "data/calibrations/kyiv-rlg-tumble-24-full.json",
                "--json",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success());
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let imu = "data/sim/kyiv-rlg/paper-rlg-unit11.toml";
    let out = crate::support::strapcal_quiet()
        .args([
            "report",
            "--sweep",
            "data/sim/kyiv-rlg/heading-sweep-30",
            "--calibration",
            "data/calibrations/kyiv-rlg-tumble-24-full.json",
            "--imu",
            imu,
            "--out",
        ])
        .arg(t.path().join("r"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(t.path().join("r/report.json")).unwrap()).unwrap();
    let want = sweep_json(&["--imu", imu]);
    let got = &report["sweep"]["harmonic_after"]["mean_sigma_arcmin"];
    assert!(got.is_number(), "{}", report["sweep"]);
    assert_eq!(*got, want["harmonic_after"]["mean_sigma_arcmin"]);
    assert!(report["sweep"]["bias_drift"].is_object());
}
