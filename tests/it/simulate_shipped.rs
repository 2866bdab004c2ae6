//! The shipped simulated datasets (`data/sim/`): reproducible byte for byte
//! from `data/sim/generate.sh`, and the Kyiv `paper-rlg` unit behaves like
//! the source paper's IMU (latitude error over the heading sweep within the
//! paper's ±10′…±17′, `docs/method.md` "The heading sweep").

use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use strapcal::latitude::estimate::{estimate, Estimator, Gravity, LatitudeOptions};
use strapcal::simulate::Truth;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "README.md" {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn shipped_datasets_regenerate_byte_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let script = std::fs::read_to_string(Path::new(ROOT).join("data/sim/generate.sh")).unwrap();
    let mut ran = 0;
    for line in script.lines().filter(|l| l.starts_with("strapcal ")) {
        let args: Vec<String> = line
            .split_whitespace()
            .skip(1)
            .map(|a| match a.strip_prefix("data/sim/") {
                Some(rest) => tmp.path().join(rest).display().to_string(),
                None => a.to_string(),
            })
            .collect();
        for a in &args {
            if a.starts_with(tmp.path().to_str().unwrap()) {
                std::fs::create_dir_all(Path::new(a).parent().unwrap()).unwrap();
            }
        }
        let o = assert_cmd::Command::cargo_bin("strapcal")
            .unwrap()
            .arg("--quiet")
            .args(&args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{line}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        ran += 1;
    }
    assert_eq!(ran, 6);
    let shipped = files(&Path::new(ROOT).join("data/sim"));
    let fresh = files(tmp.path());
    let names = |v: &[(PathBuf, Vec<u8>)]| v.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    let shipped: Vec<_> = shipped
        .into_iter()
        .filter(|(p, _)| p != Path::new("generate.sh"))
        .collect();
    assert_eq!(names(&shipped), names(&fresh));
    for ((p, a), (_, b)) in shipped.iter().zip(&fresh) {
        assert!(
            a == b,
            "{} differs from a fresh run of generate.sh",
            p.display()
        );
    }
}

fn truth(dir: &str) -> Truth {
    serde_json::from_slice(&std::fs::read(Path::new(ROOT).join(dir).join("truth.json")).unwrap())
        .unwrap()
}

fn opts(height_m: f64) -> LatitudeOptions {
    LatitudeOptions {
        estimator: Estimator::Nominal,
        gravity: Gravity::Normal { height_m },
        ..LatitudeOptions::default()
    }
}

#[test]
fn kyiv_sweep_latitude_error_is_paper_like() {
    let t = truth("data/sim/kyiv-rlg/heading-sweep-30");
    assert_eq!(t.site.latitude_deg, 50.45);
    let o = opts(t.site.height_m);
    let err_arcmin = |w: [f64; 3], f: [f64; 3]| {
        let e = estimate(&Vector3::from(w), &Vector3::from(f), &o).unwrap();
        (e.latitude_rad.to_degrees() - t.site.latitude_deg) * 60.0
    };
    // Noise-free outputs of this unit at the 12 headings.
    let clean: Vec<f64> = t
        .steps
        .iter()
        .map(|s| err_arcmin(s.expected_omega_mean_rad_s, s.expected_f_mean_m_s2))
        .collect();
    let (mn, mx) = clean
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    println!(
        "noise-free sweep: min {mn:.2}' max {mx:.2}' heading 0: {:.2}'",
        clean[0]
    );
    // The paper's Fig. 3 sweep: errors of ±10′…±17′ (`docs/method.md`).
    assert!(mn < -10.0 && mn > -17.0, "{mn}");
    assert!(mx > 10.0 && mx < 17.0, "{mx}");
    // Per-position white-noise latitude error of the vertical-gyro term,
    // σ = N / (Ω cos φ √T) (`docs/method.md`, "Noise limits"): ≤ 1′.
    let lat = t.site.latitude_deg.to_radians();
    let dwell = t.steps[0].duration_s;
    let sigma = t.noise.gyro.white / (t.site.earth_rate_rad_s * lat.cos() * dwell.sqrt());
    let sigma_arcmin = sigma.to_degrees() * 60.0;
    println!("white-noise latitude error per position: {sigma_arcmin:.3}' (dwell {dwell} s)");
    assert!(sigma_arcmin <= 1.0);
    // The recorded session: its means minus the noise-free outputs plus the
    // realised in-run drift (truth.json) are white noise, within 5 σ.
    let floor = 0.664 * t.noise.gyro.bias_instability / (t.site.earth_rate_rad_s * lat.cos());
    let floor_arcmin = floor.to_degrees() * 60.0;
    let cfg = strapcal::simulate::SimConfig::from_truth(&t).unwrap();
    let s = strapcal::simulate::simulate_session(&cfg).unwrap();
    let (mut worst, mut worst_drift): (f64, f64) = (0.0, 0.0);
    let mut recorded = Vec::new();
    for ((a, c), st) in s.averages.iter().zip(&clean).zip(&t.steps) {
        let e = err_arcmin(a.omega_rad_s.into(), a.f_m_s2.into());
        recorded.push(e);
        let add = |x: [f64; 3], y: [f64; 3]| [x[0] + y[0], x[1] + y[1], x[2] + y[2]];
        let with_drift = err_arcmin(
            add(st.expected_omega_mean_rad_s, st.gyro_drift_mean_rad_s),
            add(st.expected_f_mean_m_s2, st.accel_drift_mean_m_s2),
        );
        worst = worst.max((e - with_drift).abs());
        worst_drift = worst_drift.max((with_drift - c).abs());
    }
    println!("recorded minus (noise-free + drift): worst {worst:.3}'; drift effect worst {worst_drift:.3}' (BI floor {floor_arcmin:.3}')");
    let (rmn, rmx) = recorded
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    println!("recorded sweep: min {rmn:.2}' max {rmx:.2}'");
    assert!(worst < 5.0 * sigma_arcmin);
}
