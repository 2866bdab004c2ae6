//! Real data end to end: imucal's Ferraris example session
//! (`../shared/external/imucal_ferraris`, MIT, "Copyright (c) 2018 MaD-Lab
//! Erlangen"): six hand-held faces and three −360° turns of a consumer MEMS
//! IMU, deg/s and m/s², 102.4 Hz, sections from
//! `example_ferraris_session_list.json`, g = 9.81 (imucal's).
//!
//! Peer-tool check: imucal's own calibration of this session applied to
//! its first 50 samples (`upstream_ferraris_example_calibrated_head50.csv`)
//! against ours applied to the same raw samples. Skips with a notice when
//! `../shared/external` is absent.

use crate::external;
use crate::external::external;
use std::path::Path;
use strapcal::calibrate::model::{ModelKind, ModelOptions};
use strapcal::calibrate::{calibrate, CalibrationOptions};
use strapcal::dataset::{load, LoadOptions};
use strapcal::geo::units::RAD_PER_DEG;

fn rows(path: &Path, n: usize) -> Vec<[f64; 6]> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .take(n)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            [v[1], v[2], v[3], v[4], v[5], v[6]]
        })
        .collect()
}

#[test]
fn imucal_ferraris_session_calibrates_end_to_end() {
    let Some(csv) = external("imucal_ferraris/example_ferraris_session.csv") else {
        return;
    };
    let Some(head) = external("imucal_ferraris/upstream_ferraris_example_calibrated_head50.csv")
    else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/ferraris-imucal.toml"),
        d.path().join("ferraris.toml"),
    )
    .unwrap();
    let sections = external::FERRARIS_SECTIONS;
    let mut m = format!(
        "format_version = 1\nimu = \"imucal example\"\n[site]\nlatitude = \"49.6\"\ngravity_m_s2 = 9.81\n[procedure]\npath = \"ferraris.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gyr_x\", \"gyr_y\", \"gyr_z\"]\n\
         [accel]\noutput = \"rate\"\nunit = \"m/s2\"\ncolumns = [\"acc_x\", \"acc_y\", \"acc_z\"]\n\
         [samples]\nrate_hz = 102.4\nlayout = \"continuous\"\nfile = \"{}\"\nsegmentation = \"explicit\"\n",
        csv.display()
    );
    for (l, a, b) in sections {
        m.push_str(&format!("[[step]]\nlabel = \"{l}\"\nrows = [{a}, {b}]\n"));
    }
    std::fs::write(d.path().join("dataset.toml"), m).unwrap();
    let ds = load(
        d.path(),
        &LoadOptions {
            strict: false,
            ..Default::default()
        },
    )
    .unwrap();
    let o = CalibrationOptions {
        model: ModelOptions {
            kind: ModelKind::Full,
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&ds.procedure, ds.site, &ds.averages(), &o).unwrap();
    assert!(
        cal.statistics.status.starts_with("converged"),
        "{}",
        cal.statistics.status
    );
    for p in &cal.parameters {
        eprintln!(
            "{:<24} {:>14.6e} ± {:>10} {}",
            p.name,
            p.value,
            p.sigma.map_or("—".into(), |s| format!("{s:.2e}")),
            p.unit
        );
    }
    // Apply to the first 50 raw samples and compare with imucal's output.
    let raw = rows(&csv, 50);
    let theirs = rows(&head, 50);
    let e = cal.sensor_errors();
    let (mut dg, mut da) = (0.0f64, 0.0f64);
    for (r, t) in raw.iter().zip(theirs.iter()) {
        let w = nalgebra::Vector3::new(r[0], r[1], r[2]) * RAD_PER_DEG;
        let f = nalgebra::Vector3::new(r[3], r[4], r[5]);
        let (wc, fc) = e.correct(&w, &f).unwrap();
        for i in 0..3 {
            dg = dg.max((wc[i] / RAD_PER_DEG - t[i]).abs());
            da = da.max((fc[i] - t[3 + i]).abs());
        }
    }
    eprintln!(
        "largest difference from imucal over 50 samples: gyro {dg:.4} deg/s, accel {da:.4} m/s²"
    );
    // The sample noise itself is ~0.06 deg/s and ~0.02 m/s² per sample;
    // both calibrations remove errors of 0.6 deg/s and 0.5 m/s².
    assert!(dg < 0.02, "gyro {dg}");
    assert!(da < 0.02, "accel {da}");
}
