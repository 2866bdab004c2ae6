//! `apply` writes a corrected sample log (the real-data issue, item 7):
//! the input's layout, columns, units, time stamps and compression, every
//! sample corrected; `--averages-only` keeps the averages dataset.
//!
//! References: the correction is affine per sample, so the corrected log's
//! step means must equal the corrected step means of `--averages-only`
//! (the same calibration applied to the averages) to rounding; time stamps,
//! headers and non-IMU cells must be the input's bytes; a simulated
//! session corrected with a calibration fitted on itself reads its faces at
//! the simulator's gravity.

use crate::external;
use crate::support::{os, root};

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn ok(args: &[&std::ffi::OsStr]) -> String {
    let o = Command::cargo_bin("strapcal")
        .unwrap()
        .current_dir(root())
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn steps(dataset: &Path) -> Vec<Value> {
    let out = ok(&[os("inspect"), dataset.as_os_str(), os("--json")]);
    let doc: Value = serde_json::from_str(&out).unwrap();
    doc["dataset"]["steps"].as_array().unwrap().clone()
}

fn vec3(v: &Value) -> [f64; 3] {
    [0, 1, 2].map(|i| v[i].as_f64().unwrap())
}

/// A 20 s-dwell tumble of the industrial-MEMS preset at `rate_hz`.
fn simulate_tumble(out: &Path, rate_hz: &str, gzip: bool) {
    let mut args = vec![
        os("simulate"),
        os("--imu"),
        os("industrial-mems"),
        os("--procedure"),
        os("tumble-24"),
        os("--latitude-deg"),
        os("50.45"),
        os("--dwell-s"),
        os("20"),
        os("--rate-hz"),
        os(rate_hz),
        os("--out"),
        out.as_os_str(),
    ];
    if gzip {
        args.push(os("--gzip"));
    }
    ok(&args);
}

#[test]
fn corrected_sample_log_keeps_the_layout_and_equals_the_corrected_averages() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate_tumble(&sim, "50", true);
    let cal = d.path().join("cal.json");
    ok(&[
        os("calibrate"),
        sim.as_os_str(),
        os("--model"),
        os("full"),
        os("--g-sensitivity"),
        os("--out"),
        cal.as_os_str(),
    ]);
    let log = d.path().join("log");
    let avg = d.path().join("avg");
    let json = ok(&[
        os("apply"),
        sim.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--out"),
        log.as_os_str(),
        os("--json"),
    ]);
    let doc: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["layout"], "per-step");
    assert_eq!(doc["sample_files"].as_array().unwrap().len(), 24);
    ok(&[
        os("apply"),
        sim.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--out"),
        avg.as_os_str(),
        os("--averages-only"),
    ]);
    assert!(avg.join("averages.csv").exists());
    // Same layout, same compression, same header and time stamps.
    let manifest = std::fs::read_to_string(log.join("dataset.toml")).unwrap();
    assert!(manifest.contains("per-step") && manifest.contains("(corrected)"));
    let first = log.join("samples/step-01.csv.gz");
    let bytes = std::fs::read(&first).unwrap();
    assert_eq!(&bytes[..2], &[0x1f, 0x8b], "gzip like the input");
    let text = |p: &Path| {
        use std::io::Read;
        let mut s = String::new();
        flate2::read::MultiGzDecoder::new(std::fs::File::open(p).unwrap())
            .read_to_string(&mut s)
            .unwrap();
        s
    };
    let (a, b) = (text(&sim.join("steps/step-01.csv.gz")), text(&first));
    assert_eq!(a.lines().count(), b.lines().count());
    assert_eq!(a.lines().next(), b.lines().next(), "header");
    for (la, lb) in a.lines().zip(b.lines()).skip(1) {
        assert_eq!(la.split(',').next(), lb.split(',').next(), "time stamp");
    }
    // The corrected log's step means = the corrected averages.
    let (s_log, s_avg) = (steps(&log), steps(&avg));
    assert_eq!(s_log.len(), 24);
    for (x, y) in s_log.iter().zip(&s_avg) {
        assert_eq!(x["average"]["label"], y["average"]["label"]);
        for key in ["omega_rad_s", "f_m_s2"] {
            let (p, q) = (vec3(&x["average"][key]), vec3(&y["average"][key]));
            for k in 0..3 {
                let tol = 1e-9 * q[k].abs().max(1e-3);
                assert!(
                    (p[k] - q[k]).abs() <= tol,
                    "{key}[{k}]: {} vs {}",
                    p[k],
                    q[k]
                );
            }
        }
    }
    // The corrected faces read the simulator's gravity on their up axis
    // (within the table model's residual, 1 mg here).
    let g: f64 = {
        let t: Value =
            serde_json::from_str(&std::fs::read_to_string(sim.join("truth.json")).unwrap())
                .unwrap();
        t["site"]["gravity_m_s2"].as_f64().unwrap()
    };
    for st in &s_log {
        let f = vec3(&st["average"]["f_m_s2"]);
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        assert!(
            (norm - g).abs() < 0.01,
            "{}: |f| {norm} vs {g}",
            st["average"]["label"]
        );
    }
    // The corrected log calibrates to (nearly) no error.
    let json = ok(&[
        os("calibrate"),
        log.as_os_str(),
        os("--model"),
        os("full"),
        os("--json"),
    ]);
    let doc: Value = serde_json::from_str(&json).unwrap();
    for p in doc["calibration"]["parameters"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        if name.contains("bias") || name.contains("scale") {
            let (v, s) = (p["value"].as_f64().unwrap(), p["sigma"].as_f64());
            if let Some(s) = s {
                assert!(v.abs() <= 4.0 * s + 1e-12, "{name}: {v} ± {s}");
            }
        }
    }
}

#[test]
fn whu_headerless_increments_gzip_log_is_corrected_in_its_own_format() {
    let Some(gz) = external::external("whu_imu_course/six_position_acc_increments.csv.gz") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let ds = external::whu_six_position_dataset(&d.path().join("whu"), &gz);
    let cal = d.path().join("cal.json");
    ok(&[
        os("calibrate"),
        ds.as_os_str(),
        os("--out"),
        cal.as_os_str(),
    ]);
    let out = d.path().join("out");
    ok(&[
        os("apply"),
        ds.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--out"),
        out.as_os_str(),
    ]);
    let m = std::fs::read_to_string(out.join("dataset.toml")).unwrap();
    assert!(
        m.contains("increment") && m.contains("procedure.toml"),
        "{m}"
    );
    let log = out.join("samples/six_position_acc_increments.csv.gz");
    assert_eq!(&std::fs::read(&log).unwrap()[..2], &[0x1f, 0x8b]);
    // Read back: six faces, each at the local gravity within the table
    // model's misfit on this hand-placed recording.
    let s = steps(&out);
    assert_eq!(s.len(), 6);
    for st in &s {
        let f = vec3(&st["average"]["f_m_s2"]);
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        assert!(
            (norm - 9.7936).abs() < 0.1,
            "{}: {norm}",
            st["average"]["label"]
        );
    }
}

/// Review findings: a log with rate gyro and increment accelerometer
/// outputs, no `rate_hz` (the interval from the time column), a comment
/// after the first data row, CRLF line ends and a BOM: every triad is
/// corrected by its own kind and every other byte stays where it was.
#[test]
fn mixed_rate_and_increment_outputs_comments_and_crlf_stay_in_place() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate_tumble(&sim, "20", false);
    // Accelerometer as velocity increments over 0.05 s; the manifest
    // without rate_hz.
    let m = std::fs::read_to_string(sim.join("dataset.toml")).unwrap();
    let accel = m.find("[accel]").unwrap();
    let m = format!(
        "{}{}",
        &m[..accel],
        m[accel..]
            .replacen("output = \"rate\"", "output = \"increment\"", 1)
            .replacen("unit = \"m/s2\"", "unit = \"m/s\"", 1)
    );
    let m: String = m
        .lines()
        .filter(|l| !l.trim_start().starts_with("rate_hz"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(sim.join("dataset.toml"), m).unwrap();
    for k in 1..=24 {
        let f = sim.join(format!("steps/step-{k:02}.csv"));
        let text = std::fs::read_to_string(&f).unwrap();
        let mut out = String::from("\u{feff}");
        for (i, l) in text.lines().enumerate() {
            if i == 0 {
                out.push_str(l);
            } else {
                let mut c: Vec<String> = l.split(',').map(str::to_string).collect();
                for cell in c.iter_mut().skip(4).take(3) {
                    let v: f64 = cell.parse().unwrap();
                    *cell = format!("{:e}", v * 0.05);
                }
                out.push_str(&c.join(","));
            }
            out.push_str("\r\n");
            if i == 1 {
                out.push_str("# note after the first row\r\n");
            }
        }
        std::fs::write(&f, out).unwrap();
    }
    let cal = d.path().join("cal.json");
    ok(&[
        os("calibrate"),
        sim.as_os_str(),
        os("--model"),
        os("full"),
        os("--out"),
        cal.as_os_str(),
    ]);
    let out = d.path().join("out");
    ok(&[
        os("apply"),
        sim.as_os_str(),
        os("--calibration"),
        cal.as_os_str(),
        os("--out"),
        out.as_os_str(),
    ]);
    let a = std::fs::read(sim.join("steps/step-01.csv")).unwrap();
    let b = std::fs::read(out.join("samples/step-01.csv")).unwrap();
    let (ta, tb) = (String::from_utf8(a).unwrap(), String::from_utf8(b).unwrap());
    assert!(tb.starts_with('\u{feff}'), "BOM kept");
    let la: Vec<&str> = ta.split("\r\n").collect();
    let lb: Vec<&str> = tb.split("\r\n").collect();
    assert_eq!(la.len(), lb.len(), "CRLF kept on every line");
    assert_eq!(la[0], lb[0]);
    assert_eq!(lb[2], "# note after the first row", "comment in place");
    // Recalibrated, the corrected log has no gyro or accelerometer bias
    // left (within 4σ): each triad was corrected by its own kind.
    let json = ok(&[
        os("calibrate"),
        out.as_os_str(),
        os("--model"),
        os("full"),
        os("--json"),
    ]);
    let doc: Value = serde_json::from_str(&json).unwrap();
    for p in doc["calibration"]["parameters"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        if name.contains("bias") {
            let (v, s) = (p["value"].as_f64().unwrap(), p["sigma"].as_f64().unwrap());
            assert!(v.abs() <= 4.0 * s, "{name}: {v} ± {s}");
        }
    }
}
