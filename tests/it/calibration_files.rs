//! Every calibration file written so far still loads as the one
//! `CalibrationFile` type (a table or a free-fixture result) and writes
//! back to the same bytes: the shipped calibration under `data/`, those of
//! the report examples in `docs/`, and free-fixture files written by
//! strapcal before the type became an enum (`tests/data/calibrations/`,
//! written by `strapcal calibrate --fixture free` of main at commit
//! 2032c125 on `simulate --procedure free-positions` sessions; the
//! industrial one without g-sensitivity has the layout of the first
//! free-fixture files, commit 110c3a4a). The expected bytes are the files
//! themselves, not anything this build writes.

use crate::support::root;
use std::path::{Path, PathBuf};
use strapcal::calibrate::determined::Undetermined;
use strapcal::calibrate::file::{CalibrationFile, Fixture};

/// Every calibration file in the checkout, with the fixture it records.
fn shipped() -> Vec<(PathBuf, Fixture)> {
    let r = root();
    let mut v = vec![(
        r.join("data/calibrations/kyiv-rlg-tumble-24-full.json"),
        Fixture::Table,
    )];
    for ex in ["kyiv", "ferraris"] {
        v.push((
            r.join(format!("docs/report-example/{ex}/calibration.json")),
            Fixture::Table,
        ));
    }
    for f in [
        "free-industrial-mems.json",
        "free-industrial-mems-g-sensitivity.json",
        "free-consumer-mems.json",
    ] {
        v.push((r.join("tests/data/calibrations").join(f), Fixture::Free));
    }
    v
}

fn load(p: &Path) -> (String, CalibrationFile) {
    let text = std::fs::read_to_string(p).unwrap();
    let f =
        CalibrationFile::from_json_str(&text, p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    (text, f)
}

#[test]
fn every_shipped_calibration_file_reserializes_byte_for_byte() {
    for (p, fixture) in shipped() {
        let (text, f) = load(&p);
        assert_eq!(f.fixture(), fixture, "{}", p.display());
        assert_eq!(f.free().is_some(), fixture == Fixture::Free);
        assert!(
            f.to_json().unwrap() == text,
            "{} does not re-serialize to its own bytes",
            p.display()
        );
    }
}

#[test]
fn an_old_free_fixture_file_loads_with_its_figures_and_parameters() {
    let p = root().join("tests/data/calibrations/free-industrial-mems.json");
    let (_, f) = load(&p);
    let free = f.free().expect("free figures");
    assert_eq!(free.positions, 14);
    assert!(free.accel_norm_rms_m_s2 > 0.0);
    // The file's sensor terms, in the free fixture's order: gyro first,
    // the accelerometer's lower cross-axis terms absent by definition.
    let names: Vec<&str> = f.parameters.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names[0], "gyro.bias.x");
    assert!(!names.contains(&"accel.cross.yx"));
    for p in &f.parameters {
        assert!(p.kind().is_some(), "{}", p.name);
        assert!(p.determined);
    }
    // Applying it uses every value.
    let e = f.sensor_errors();
    let bx = f
        .parameters
        .iter()
        .find(|p| p.name == "gyro.bias.x")
        .unwrap()
        .value;
    assert_eq!(e.gyro.bias.x, bx);
}

#[test]
fn an_undetermined_term_survives_the_round_trip_and_is_not_applied() {
    // The shape `calibrate` writes for a term the data did not pin down
    // (held at 0 with its verdict): edit one of the shipped free files.
    let p = root().join("tests/data/calibrations/free-industrial-mems.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    for q in v["parameters"].as_array_mut().unwrap() {
        if q["name"] == "gyro.scale.z" {
            q["value"] = serde_json::Value::from(0.0012);
            q["determined"] = serde_json::Value::Bool(false);
            q["undetermined"] = serde_json::to_value(Undetermined {
                sigma_if_fitted: Some(0.5),
                sigma_limit: 0.01,
                reason: "σ 50 % beyond 1 %".into(),
            })
            .unwrap();
        }
    }
    let f = CalibrationFile::from_json_str(&v.to_string(), Path::new("edited.json")).unwrap();
    // Written in the file's own field order, it reads back to the same
    // bytes and keeps the verdict.
    let text = f.to_json().unwrap();
    let again = CalibrationFile::from_json_str(&text, Path::new("edited.json")).unwrap();
    assert_eq!(again.to_json().unwrap(), text);
    assert!(text.contains("\"determined\": false"));
    assert_eq!(again, f);
    assert_eq!(f.undetermined_sensor_terms().len(), 1);
    assert_eq!(f.sensor_errors().gyro.m[(2, 2)], 0.0);
}

#[test]
fn a_fixture_tag_without_its_figures_is_refused_with_the_file() {
    let p = root().join("tests/data/calibrations/free-industrial-mems.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("free");
    let e = CalibrationFile::from_json_str(&v.to_string(), Path::new("bad.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.json") && e.contains("`free` block"), "{e}");
}

/// The free-fixture files above are what `calibrate --fixture free`
/// writes today, byte for byte (the table's shipped file is pinned by
/// `shipped_calibration.rs`): the sessions are simulated again with the
/// seeds they were made with.
#[test]
fn the_free_fixture_still_writes_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str, &[&str], &str); 3] = [
        (
            "industrial-mems",
            "14",
            "5",
            &[],
            "free-industrial-mems.json",
        ),
        (
            "industrial-mems",
            "14",
            "5",
            &["--g-sensitivity"],
            "free-industrial-mems-g-sensitivity.json",
        ),
        ("consumer-mems", "12", "7", &[], "free-consumer-mems.json"),
    ];
    for (k, (imu, positions, seed, extra, file)) in cases.iter().enumerate() {
        let ds = dir.path().join(format!("s{k}"));
        let out = crate::support::strapcal_quiet()
            .args(["simulate", "--procedure", "free-positions", "--imu", imu])
            .args([
                "--positions",
                positions,
                "--seed",
                seed,
                "--latitude-deg",
                "50.45",
            ])
            .arg("--out")
            .arg(&ds)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let cal = dir.path().join(format!("c{k}.json"));
        let out = crate::support::strapcal_quiet()
            .arg("calibrate")
            .arg(&ds)
            .args(["--fixture", "free"])
            .args(*extra)
            .arg("--out")
            .arg(&cal)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let want = std::fs::read(root().join("tests/data/calibrations").join(file)).unwrap();
        assert!(
            std::fs::read(&cal).unwrap() == want,
            "{file}: calibrate --fixture free no longer writes the committed bytes"
        );
    }
}
