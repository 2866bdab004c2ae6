//! Dataset ingest against independent numbers: the fixture in
//! `tests/reference/dataset-small/` was written by `make.py`, which also
//! computed the expected per-step statistics with numpy (`expected.json`).

use crate::external::external;
use std::io::Write;
use std::path::{Path, PathBuf};
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::Error;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/dataset-small")
}

fn expected() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture().join("expected.json")).unwrap())
        .unwrap()
}

fn arr(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300) + 1e-300,
        "{what}: {a} vs {b} (rel {})",
        ((a - b) / b).abs()
    );
}

fn quiet() -> LoadOptions<'static> {
    LoadOptions {
        strict: false,
        ..Default::default()
    }
}

/// Compare a loaded dataset with numpy's numbers. Tolerances: 1e-12
/// relative for means (both sides sum the same decimal numbers in f64;
/// differences are summation-order rounding), 1e-9 for standard
/// deviations (numpy's two-pass vs our shifted compensated sums).
fn check_against_numpy(ds: &Dataset, mean_rel: f64, with_time: bool) {
    let e = expected();
    assert_eq!(ds.steps.len(), 4);
    for st in &ds.steps {
        let x = &e[&st.average.label];
        let a = &st.average;
        assert_eq!(a.count, x["count"].as_u64().unwrap(), "{}", a.label);
        close(
            a.duration_s,
            x["duration_s"].as_f64().unwrap(),
            1e-12,
            "duration",
        );
        let (w, f) = (arr(&x["mean_omega_rad_s"]), arr(&x["mean_f_m_s2"]));
        let (sw, sf) = (arr(&x["std_omega_rad_s"]), arr(&x["std_f_m_s2"]));
        let sem_f = arr(&x["sem_f_m_s2"]);
        for i in 0..3 {
            close(
                a.omega_rad_s[i],
                w[i],
                mean_rel,
                &format!("{} ω{i}", a.label),
            );
            close(a.f_m_s2[i], f[i], mean_rel, &format!("{} f{i}", a.label));
            close(st.std_omega_rad_s.unwrap()[i], sw[i], 1e-9, "σω");
            close(st.std_f_m_s2.unwrap()[i], sf[i], 1e-9, "σf");
            close(a.f_sem_m_s2.unwrap()[i], sem_f[i], 1e-9, "SEM f");
        }
        let tr = st.time_range_s.unwrap();
        if with_time {
            close(tr[0] + 1.0, x["t0"].as_f64().unwrap() + 1.0, 1e-12, "t0");
            close(tr[1] + 1.0, x["t1"].as_f64().unwrap() + 1.0, 1e-12, "t1");
        }
        if a.label == "spin" {
            let ang = a.integrated_angle_rad.unwrap();
            let want = arr(&x["integrated_angle_rad"]);
            for i in 0..3 {
                close(ang[i], want[i], 1e-9, "integrated angle");
            }
            // 3 s at 30 °/s is the procedure's 90°, within the noise.
            assert!((ang[2].to_degrees() - 90.0).abs() < 0.05);
            assert!(a.integrated_angle_sem_rad.is_some());
        } else {
            assert!(a.integrated_angle_rad.is_none());
        }
    }
}

#[test]
fn per_step_layout_matches_numpy() {
    let ds = load(&fixture().join("dataset.toml"), &quiet()).unwrap();
    check_against_numpy(&ds, 1e-12, true);
    assert!(ds.all_warnings().is_empty(), "{:?}", ds.all_warnings());
    // Site: Kyiv reference latitude, Somigliana gravity at 50.45°, 180 m
    // (9.811103 at h = 0, minus 3.086e-6/m × 180 m; earth.rs test values).
    assert!((ds.reference_latitude_rad.unwrap().to_degrees() - 50.45).abs() < 1e-12);
    assert!((ds.site.gravity_m_s2 - (9.811103 - 3.086e-6 * 180.0)).abs() < 2e-6);
    // Averages in procedure order.
    let labels: Vec<String> = ds.averages().into_iter().map(|a| a.label).collect();
    assert_eq!(labels, ["up", "down", "spin", "rate"]);
    // Static checks ran on the static positions only, and passed.
    assert!(ds.steps[0].static_check.as_ref().is_some_and(|c| !c.moving));
    assert!(ds.steps[2].static_check.is_none());
}

#[test]
fn fingerprint_matches_independent_python() {
    // tests/reference/fingerprint.py, second line of fingerprint.out.
    let out = std::fs::read_to_string(fixture().join("../fingerprint.out")).unwrap();
    let want = out.lines().nth(1).unwrap().trim();
    let ds = load(&fixture().join("dataset.toml"), &quiet()).unwrap();
    assert_eq!(ds.fingerprint, want);
    assert_eq!(format!("{:016x}", ds.fingerprint()), want);
}

#[test]
fn continuous_gzip_with_row_and_time_ranges() {
    let ds = load(&fixture().join("continuous.toml"), &quiet()).unwrap();
    check_against_numpy(&ds, 1e-12, true);
    assert_eq!(ds.steps[1].sample_range, Some([600, 1100]));
}

/// Copy the fixture's procedure and write a manifest + files into a temp dir.
fn temp_dataset(manifest: &str, files: &[(&str, String)]) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(
        fixture().join("procedure.toml"),
        d.path().join("procedure.toml"),
    )
    .unwrap();
    std::fs::write(d.path().join("dataset.toml"), manifest).unwrap();
    for (name, text) in files {
        std::fs::File::create(d.path().join(name))
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
    }
    d
}

/// Rewrite a fixture CSV cell by cell.
fn transform(name: &str, header: &str, f: impl Fn(&[f64]) -> Vec<f64>) -> String {
    let text = std::fs::read_to_string(fixture().join(name)).unwrap();
    let mut out = format!("{header}\n");
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        let w = f(&v);
        let cells: Vec<String> = w.iter().map(|x| format!("{x:e}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

const STEPS: [&str; 4] = ["up", "down", "spin", "rate"];

fn manifest_with(gyro: &str, accel: &str, samples: &str) -> String {
    let mut m = format!(
        "format_version = 1\nimu = \"t\"\n[site]\n[procedure]\npath = \"procedure.toml\"\n[gyro]\n{gyro}\n[accel]\n{accel}\n[samples]\n{samples}\n"
    );
    for s in STEPS {
        m.push_str(&format!("[[step]]\nlabel = \"{s}\"\nfile = \"{s}.csv\"\n"));
    }
    m
}

#[test]
fn increments_counts_and_column_order() {
    // Same samples as angle increments in arcsec and velocity increments in
    // m/s, in a different column order, gyro as raw counts of 0.5 arcsec,
    // whitespace-separated, no time column.
    let dt = 0.01;
    let g = 9.80665;
    let files: Vec<(&str, String)> = STEPS
        .iter()
        .map(|s| {
            let csv = transform(&format!("{s}.csv"), "gz gy gx vz vy vx", |v| {
                vec![
                    v[6] * 3600.0 * dt / 0.5,
                    v[5] * 3600.0 * dt / 0.5,
                    v[4] * 3600.0 * dt / 0.5,
                    v[3] * g * dt,
                    v[2] * g * dt,
                    v[1] * g * dt,
                ]
            });
            (*s, csv.replace(',', " "))
        })
        .collect();
    let files: Vec<(&str, String)> = files
        .into_iter()
        .map(|(s, t)| {
            (
                match s {
                    "up" => "up.csv",
                    "down" => "down.csv",
                    "spin" => "spin.csv",
                    _ => "rate.csv",
                },
                t,
            )
        })
        .collect();
    let m = manifest_with(
        "output = \"increment\"\nunit = \"arcsec\"\ncounts_scale = 0.5\ncolumns = [\"gx\", \"gy\", \"gz\"]",
        "output = \"increment\"\nunit = \"m/s\"\ncolumns = [\"vx\", \"vy\", \"vz\"]",
        "rate_hz = 100.0\nlayout = \"per-step\"\ndelimiter = \"whitespace\"",
    );
    let d = temp_dataset(&m, &files);
    let ds = load(&d.path().join("dataset.toml"), &quiet()).unwrap();
    // Products and quotients of the decimal inputs: 1e-12 relative.
    check_against_numpy(&ds, 1e-12, false);
}

#[test]
fn averages_layout_reuses_the_averages_csv() {
    let csv = "label,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2\n\
               up,0.1,9.6,11.6,0.01,0.02,9.81\n\
               down,0.1,9.6,-11.6,0.01,0.02,-9.81\n\
               spin,0,0,0,0,0,9.81\n\
               rate,0,0,36000,0,0,9.81\n";
    let m = "format_version = 1\nimu = \"t\"\n[site]\n[procedure]\npath = \"procedure.toml\"\n\
             [gyro]\noutput = \"rate\"\nunit = \"deg/h\"\n[accel]\noutput = \"rate\"\nunit = \"m/s2\"\n\
             [samples]\nlayout = \"averages\"\nfile = \"avg.csv\"\n";
    let d = temp_dataset(m, &[("avg.csv", csv.to_string())]);
    let ds = load(&d.path().join("dataset.toml"), &quiet()).unwrap();
    let a = ds.averages();
    assert_eq!(a.len(), 4);
    // 11.6 deg/h in rad/s by hand: 11.6 · π / (180 · 3600).
    assert!((a[0].omega_rad_s[2] - 11.6 * std::f64::consts::PI / 648000.0).abs() < 1e-18);
    assert_eq!(a[1].f_m_s2[2], -9.81);
    assert_eq!(a[0].count, 0);
}

#[test]
fn motion_during_a_dwell_is_a_warning_or_a_strict_error() {
    // The 'up' step tilts by 5 mrad half-way (0.05 m/s² on x).
    let mut files: Vec<(&str, String)> = Vec::new();
    let up = std::fs::read_to_string(fixture().join("up.csv")).unwrap();
    let mut tilted = String::new();
    for (i, line) in up.lines().enumerate() {
        if i > 300 {
            let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
            let ax: f64 = cells[1].parse().unwrap();
            cells[1] = format!("{}", ax + 0.005);
            tilted.push_str(&cells.join(","));
        } else {
            tilted.push_str(line);
        }
        tilted.push('\n');
    }
    files.push(("up.csv", tilted));
    for s in ["down", "spin", "rate"] {
        files.push((
            match s {
                "down" => "down.csv",
                "spin" => "spin.csv",
                _ => "rate.csv",
            },
            std::fs::read_to_string(fixture().join(format!("{s}.csv"))).unwrap(),
        ));
    }
    let m = manifest_with(
        "output = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]",
        "output = \"rate\"\nunit = \"g\"\ncolumns = [\"ax\", \"ay\", \"az\"]",
        "rate_hz = 100.0\ntime_column = \"t\"\nlayout = \"per-step\"",
    );
    let d = temp_dataset(&m, &files);
    let ds = load(&d.path().join("dataset.toml"), &quiet()).unwrap();
    let w = ds.all_warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("position 'up'")
            && w[0].contains("motion during the dwell")
            && w[0].contains("fx"),
        "{}",
        w[0]
    );
    assert!(ds.steps[0].static_check.as_ref().unwrap().moving);
    let e = load(
        &d.path().join("dataset.toml"),
        &LoadOptions {
            strict: true,
            ..Default::default()
        },
    )
    .unwrap_err();
    match e {
        Error::Input { location, message } => {
            assert!(
                message.contains("position 'up'") && message.contains("strict mode"),
                "{message}"
            );
            assert!(location.file.unwrap().ends_with("dataset.toml"));
            assert!(location.line.is_some());
        }
        other => panic!("{other}"),
    }
}

#[test]
fn unit_mistake_is_caught_by_the_magnitude_check() {
    // Accelerometer in g declared as m/s²: |f| ≈ 1 instead of 9.81.
    let files: Vec<(&str, String)> = ["up.csv", "down.csv", "spin.csv", "rate.csv"]
        .iter()
        .map(|f| (*f, std::fs::read_to_string(fixture().join(f)).unwrap()))
        .collect();
    let m = manifest_with(
        "output = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]",
        "output = \"rate\"\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]",
        "rate_hz = 100.0\nlayout = \"per-step\"",
    );
    let d = temp_dataset(&m, &files);
    let ds = load(&d.path().join("dataset.toml"), &quiet()).unwrap();
    let w = ds.all_warnings();
    assert!(
        w.iter()
            .any(|s| s.contains("position 'up'") && s.contains("gravity")),
        "{w:?}"
    );
    assert!(!ds.steps[0].magnitude.ok);
    assert!(load(
        &d.path().join("dataset.toml"),
        &LoadOptions {
            strict: true,
            ..Default::default()
        }
    )
    .is_err());
    // Gyro in deg/s declared as rad/s: the 10 °/s rate segment reads 573 °/s.
    let m = manifest_with(
        "output = \"rate\"\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]",
        "output = \"rate\"\nunit = \"g\"\ncolumns = [\"ax\", \"ay\", \"az\"]",
        "rate_hz = 100.0\nlayout = \"per-step\"",
    );
    let d = temp_dataset(&m, &files);
    let ds = load(&d.path().join("dataset.toml"), &quiet()).unwrap();
    let w = ds.all_warnings();
    assert!(w.iter().any(|s| s.contains("rate segment 'rate'")), "{w:?}");
    assert!(w.iter().any(|s| s.contains("turn 'spin'")), "{w:?}");
}

#[test]
fn auto_segmentation_of_the_imucal_ferraris_session() {
    let Some(csv) = external("imucal_ferraris/example_ferraris_session.csv") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/ferraris-imucal.toml"),
        d.path().join("ferraris.toml"),
    )
    .unwrap();
    let m = format!(
        "format_version = 1\nimu = \"imucal example\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\npath = \"ferraris.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gyr_x\", \"gyr_y\", \"gyr_z\"]\n\
         [accel]\noutput = \"rate\"\nunit = \"m/s2\"\ncolumns = [\"acc_x\", \"acc_y\", \"acc_z\"]\n\
         [samples]\nrate_hz = 102.4\nlayout = \"continuous\"\nfile = \"{}\"\nsegmentation = \"auto\"\n",
        csv.display()
    );
    std::fs::write(d.path().join("dataset.toml"), m).unwrap();
    let ds = load(d.path(), &quiet()).unwrap();
    assert!(ds.all_warnings().is_empty(), "{:?}", ds.all_warnings());
    let det = ds.detection.as_ref().unwrap();
    assert!(det.statics.len() >= 6);
    // Turns: each about its own axis, −360° by hand within the 15 % check.
    for (k, axis) in [(6, 0), (7, 1), (8, 2)] {
        let a = ds.steps[k].average.integrated_angle_rad.unwrap();
        assert!((a[axis].to_degrees() + 360.0).abs() < 54.0, "{a:?}");
    }
    // Static faces read about ±9.81 on their axis (imucal's gravity), well
    // inside the consumer sensor's ±10 % scale/bias errors.
    for (k, axis, sign) in [
        (0, 0, 1.0),
        (1, 0, -1.0),
        (2, 1, 1.0),
        (3, 1, -1.0),
        (4, 2, 1.0),
        (5, 2, -1.0),
    ] {
        let f = ds.steps[k].average.f_m_s2[axis] * sign;
        assert!((f - 9.81).abs() < 1.0, "{k}: {f}");
    }
}

#[test]
fn auto_segmentation_of_the_whu_accelerometer_only_increments() {
    let Some(gz) = external("whu_imu_course/six_position_acc_increments.csv.gz") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/six-position-whu.toml"),
        d.path().join("whu.toml"),
    )
    .unwrap();
    let m = format!(
        "format_version = 1\nimu = \"WHU course\"\n[site]\ngravity_m_s2 = 9.7936174\n[procedure]\npath = \"whu.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"rad/s\"\nabsent = true\n\
         [accel]\noutput = \"increment\"\nunit = \"m/s\"\ncolumns = [\"dv_x\", \"dv_y\", \"dv_z\"]\n\
         [samples]\nrate_hz = 200.0\ntime_column = \"t_gps_sow\"\nlayout = \"continuous\"\nfile = \"{}\"\nsegmentation = \"auto\"\n",
        gz.display()
    );
    std::fs::write(d.path().join("dataset.toml"), &m).unwrap();
    let ds = load(d.path(), &quiet()).unwrap();
    assert!(!ds.gyro_present);
    // An absent triad needs no other key (the real-data issue, item 4):
    // `[gyro] absent = true` alone reads the same.
    let minimal = m.replace(
        "[gyro]\noutput = \"rate\"\nunit = \"rad/s\"\nabsent = true\n",
        "[gyro]\nabsent = true\n",
    );
    assert_ne!(minimal, m);
    std::fs::write(d.path().join("dataset.toml"), &minimal).unwrap();
    let ds2 = load(d.path(), &quiet()).unwrap();
    assert_eq!(ds2.averages(), ds.averages());
    // Each face reads the README's local gravity 9.7936 m/s² on its axis
    // within the course IMU's few-mg errors (1 % here).
    for (k, axis, sign) in [
        (0, 2, -1.0),
        (1, 2, 1.0),
        (2, 0, 1.0),
        (3, 0, -1.0),
        (4, 1, -1.0),
        (5, 1, 1.0),
    ] {
        let f = ds.steps[k].average.f_m_s2[axis] * sign;
        assert!((f - 9.7936).abs() < 0.1, "{k}: {f}");
        assert!(
            ds.steps[k].warnings.is_empty(),
            "{:?}",
            ds.steps[k].warnings
        );
    }
}

#[test]
fn auto_segmentation_names_the_step_it_cannot_find() {
    // The fixture log has +z and -z dwells but no +x face.
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(fixture().join("log.csv.gz"), d.path().join("log.csv.gz")).unwrap();
    std::fs::write(
        d.path().join("p.toml"),
        "name = \"three\"\n[[step]]\nkind = \"static\"\nlabel = \"up\"\nface = \"+z\"\n\
         [[step]]\nkind = \"static\"\nlabel = \"down\"\nface = \"-z\"\n\
         [[step]]\nkind = \"static\"\nlabel = \"side\"\nface = \"+x\"\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("dataset.toml"),
        "format_version = 1\nimu = \"t\"\n[site]\n[procedure]\npath = \"p.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n\
         [accel]\noutput = \"rate\"\nunit = \"g\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
         [samples]\nrate_hz = 100.0\ntime_column = \"t\"\nlayout = \"continuous\"\nfile = \"log.csv.gz\"\nsegmentation = \"auto\"\n",
    )
    .unwrap();
    let e = load(d.path(), &quiet()).unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, Error::Input { .. }));
    assert!(
        s.contains("cannot locate step 'side' (3 of 3)") && s.contains("+x up"),
        "{s}"
    );
}
