//! The dataset readers on real recordings (`../shared/external`, see its
//! README for licences): the manifests in `tests/data/readers/` read
//! imucal's label-annotated raw-count session (column segmentation),
//! imu_tk's Xsens recording (two headerless files of raw counts with an
//! offset, free positions) and the WHU course's static log (headerless
//! increments). Expected figures come from the recordings' own
//! documentation, from imu_tk, or from an independent `awk` pass over the
//! files (quoted in each test). Skips with a notice when the folder is
//! absent (fails under `STRAPCAL_REQUIRE_EXTERNAL=1`).

use crate::external::external;
use assert_cmd::Command;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use strapcal::calibrate::model::{ModelKind, ModelOptions};
use strapcal::calibrate::{calibrate, CalibrationOptions};
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::geo::units::RAD_PER_DEG;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/readers")
        .join(name)
}

fn load_fixture(name: &str) -> Dataset {
    load(&fixture(name), &LoadOptions::default()).unwrap()
}

fn full_model() -> CalibrationOptions {
    CalibrationOptions {
        model: ModelOptions {
            kind: ModelKind::Full,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Corrected |f| of every static position after the fit, m/s².
fn corrected_norms(ds: &Dataset, cal: &strapcal::calibrate::CalibrationResult) -> Vec<f64> {
    let e = cal.sensor_errors();
    ds.steps
        .iter()
        .filter(|s| s.kind == "static")
        .map(|s| {
            let (_, f) = e
                .correct(&s.average.omega_rad_s, &s.average.f_m_s2)
                .unwrap();
            f.norm()
        })
        .collect()
}

/// The table model leaves a hand-held session tens of mm/s² from g
/// (imucal's g = 9.81): measured worst 60 mm/s² (the ±y faces, 9.870 and
/// 9.750), the six within 10 mm/s² of g on average. Bounds: 100 mm/s²
/// (1 %) per face, 15 mm/s² for the mean.
fn check_norms(norms: &[f64]) {
    assert_eq!(norms.len(), 6);
    for n in norms {
        assert!((n - 9.81).abs() < 0.1, "{norms:?}");
    }
    let mean = norms.iter().sum::<f64>() / norms.len() as f64;
    assert!((mean - 9.81).abs() < 0.015, "{norms:?}");
}

#[test]
fn imucal_annotated_session_segments_by_its_part_column() {
    if external("imucal_ferraris/annotated_session.csv").is_none() {
        return;
    }
    let ds = load_fixture("imucal_annotated");
    // Rows per label and mean raw counts, from
    //   awk -F, 'NR>1{n[$1]++; s[$1]+=$3} END{...}' annotated_session.csv
    // x_p: 1028 rows, acc_x 2039.635214 counts; z_a: 1044 rows, acc_z
    // −2135.400383; x_rot: 1305 rows.
    let by = |l: &str| ds.steps.iter().find(|s| s.average.label == l).unwrap();
    assert_eq!(by("+x").average.count, 1028);
    assert_eq!(by("-z").average.count, 1044);
    assert_eq!(by("turn x").average.count, 1305);
    assert!((by("+x").average.f_m_s2.x - 2039.635214 / 208.0).abs() < 1e-6);
    assert!((by("-z").average.f_m_s2.z + 2135.400383 / 208.0).abs() < 1e-6);
    // The gyro's negative counts_scale: the hand turns integrate to about
    // −360° (clockwise, as in imucal's other session; shared README).
    // Hand-made, within 15 %.
    for (l, axis) in [("turn x", 0), ("turn y", 1), ("turn z", 2)] {
        let a = by(l).average.integrated_angle_rad.unwrap()[axis].to_degrees();
        eprintln!("{l}: {a:.2}°");
        assert!((a + 360.0).abs() < 0.15 * 360.0, "{l}: {a}");
    }
}

#[test]
fn imucal_annotated_session_calibrates_on_the_shipped_ferraris_procedure() {
    if external("imucal_ferraris/annotated_session.csv").is_none() {
        return;
    }
    let ds = load_fixture("imucal_annotated");
    let cal = calibrate(&ds.procedure, ds.site, &ds.averages(), &full_model()).unwrap();
    let st = &cal.statistics;
    assert!(st.status.starts_with("converged"), "{}", st.status);
    let norms = corrected_norms(&ds, &cal);
    eprintln!(
        "shipped ferraris: {} — corrected |f| {norms:.4?}",
        st.status
    );
    check_norms(&norms);
    // The shipped procedure declares +360° turns, the session's are −360°:
    // the fit takes the sign into the gyro scale, (1 + s) ≈ −1, i.e.
    // s ≈ −2·10⁶ ppm (within the 15 % of a hand-made turn).
    let p = |name: &str| cal.parameters.iter().find(|p| p.name == name).unwrap();
    for axis in ["x", "y", "z"] {
        let s = p(&format!("gyro.scale.{axis}")).value;
        eprintln!("gyro.scale.{axis} = {s:.4e}");
        assert!((1.0 + s + 1.0).abs() < 0.15, "gyro.scale.{axis} = {s}");
    }
    // And the binary calibrates it (exit 0).
    Command::cargo_bin("strapcal")
        .unwrap()
        .args(["--quiet", "calibrate", "--model", "full"])
        .arg(fixture("imucal_annotated"))
        .assert()
        .success();
}

#[test]
fn imucal_annotated_session_calibrates_with_its_clockwise_turns() {
    if external("imucal_ferraris/annotated_session.csv").is_none() {
        return;
    }
    let ds = load_fixture("imucal_annotated_cw");
    let cal = calibrate(&ds.procedure, ds.site, &ds.averages(), &full_model()).unwrap();
    let st = &cal.statistics;
    assert!(st.status.starts_with("converged"), "{}", st.status);
    let norms = corrected_norms(&ds, &cal);
    eprintln!("-360° procedure: {} — corrected |f| {norms:.4?}", st.status);
    check_norms(&norms);
    let p = |name: &str| cal.parameters.iter().find(|p| p.name == name).unwrap();
    // Gyro scale against the nominal 16.7 counts per deg/s: a hand turn
    // short of 360° by up to 15° and a datasheet scale a few % from the
    // nominal keep |s| within 5 %.
    for axis in ["x", "y", "z"] {
        let s = p(&format!("gyro.scale.{axis}")).value;
        eprintln!("gyro.scale.{axis} = {:.0} ppm", s * 1e6);
        assert!(s.abs() < 0.05, "gyro.scale.{axis} = {s}");
    }
    // Accelerometer scale against the nominal 208 counts per m/s²: within
    // 5 % (the nominal is rounded; a consumer part's scale error is ~1 %).
    for axis in ["x", "y", "z"] {
        let s = p(&format!("accel.scale.{axis}")).value;
        eprintln!("accel.scale.{axis} = {:.0} ppm", s * 1e6);
        assert!(s.abs() < 0.05, "accel.scale.{axis} = {s}");
    }
}

/// imu_tk's count of static positions in its Xsens recording (its
/// `calibration.cpp` on `bin/test_data`, shared/external README).
const IMU_TK_POSITIONS: usize = 38;

#[test]
fn imutk_xsens_loads_as_one_dataset_of_free_positions() {
    if external("imutk_xsens/xsens_acc.mat").is_none()
        || external("imutk_xsens/xsens_gyro.mat").is_none()
    {
        return;
    }
    let ds = load_fixture("imutk_xsens");
    let n = ds.steps.len();
    eprintln!("Xsens: {n} static positions (imu_tk: {IMU_TK_POSITIONS})");
    // Tolerance ±3 (8 %): the detectors differ (imu_tk: centred 101-sample
    // variance window, threshold from the first 50 s; ours: 0.25 s blocks,
    // a noise floor over the log, intervals ≥ 2 s), so a short or shaky
    // hold may be split, merged or dropped by one and not the other.
    assert!(n.abs_diff(IMU_TK_POSITIONS) <= 3, "{n} positions");
    assert!(!ds.procedure.declares_faces());
    assert_eq!(ds.steps[0].average.label, "pos 01");
    // The first ~50 s are at rest (shared README): the first position.
    let first = &ds.steps[0];
    assert!(
        first.average.duration_s > 45.0 && first.average.duration_s < 55.0,
        "{}",
        first.average.duration_s
    );
    // Every interval is static: its static check finds no motion, its
    // gyro mean is far below a turn (the raw gyro zero is off 32768 by a
    // few °/s: below 6 °/s), its |f| near g (raw offsets and nominal
    // scales: within 20 %).
    for s in &ds.steps {
        let c = s.static_check.as_ref().expect("static check");
        assert!(!c.moving, "{}: {:?}", s.average.label, c);
        assert!(
            s.average.omega_rad_s.norm() < 6.0 * RAD_PER_DEG,
            "{}",
            s.average.label
        );
        let g = s.average.f_m_s2.norm();
        assert!((g / 9.81744 - 1.0).abs() < 0.2, "{}: {g}", s.average.label);
        assert!(s.average.duration_s >= 2.0);
    }
    // The two files have the same stamps: nothing dropped.
    assert!(ds.warnings.iter().all(|w| !w.contains("dropped")));
    // First accelerometer row, by hand: (33108 − 32768)/414 m/s² (x);
    // the first position's mean is near that (at rest).
    let fx0 = (33108.0 - 32768.0) / 414.0;
    assert!((first.average.f_m_s2.x - fx0).abs() < 0.05);
}

#[test]
fn imutk_xsens_through_the_binary_inspects_and_refuses_the_table_fit() {
    if external("imutk_xsens/xsens_acc.mat").is_none() {
        return;
    }
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["--quiet", "inspect"])
        .arg(fixture("imutk_xsens"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("static intervals"), "{text}");
    assert!(text.contains("pos 01"), "{text}");
    // calibrate: exit 2, one line naming the manifest and the reason, even
    // before the missing latitude is asked for.
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["--quiet", "calibrate"])
        .arg(fixture("imutk_xsens"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    let last = err.lines().last().unwrap();
    assert!(
        last.contains("dataset.toml")
            && last.contains("the table fixture needs a face per step")
            && last.contains("--fixture free"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn whu_staticdata_reads_headerless_increments() {
    if external("whu_imu_course/staticdata.txt").is_none() {
        return;
    }
    let ds = load_fixture("whu_static");
    assert_eq!(ds.steps.len(), 1);
    let a = &ds.steps[0].average;
    // awk '{for(i=2;i<=7;i++)s[i]+=$i; n++} END{… s[i]/n/0.005}' staticdata.txt:
    // n = 14003; ω = (4.84956766e-05, −3.45347454e-05, −5.1327357e-05)
    // rad/s; f = (0.473043322, −0.749775251, −9.76679921) m/s².
    assert_eq!(a.count, 14003);
    let w = Vector3::new(4.84956766e-05, -3.45347454e-05, -5.1327357e-05);
    let f = Vector3::new(0.473043322, -0.749775251, -9.76679921);
    // awk prints 9 significant digits.
    assert!((a.omega_rad_s - w).norm() < 1e-12, "{}", a.omega_rad_s);
    assert!((a.f_m_s2 - f).norm() < 1e-8, "{}", a.f_m_s2);
    // −z up (forward-right-down, level): the step's face, and f along −z.
    assert_eq!(ds.procedure.steps[0].face().to_string(), "-z");
    assert!(a.f_m_s2.z < -9.7);
    // |ω| near the Earth rate (15.04 °/h) within the README's caveat (a
    // vibrating car, 70 s): within 3 °/h.
    let wn = a.omega_rad_s.norm() / RAD_PER_DEG * 3600.0;
    eprintln!(
        "WHU static: |ω| = {wn:.3} °/h, |f| = {:.5} m/s²",
        a.f_m_s2.norm()
    );
    assert!((wn - 15.041).abs() < 3.0, "{wn}");
}
