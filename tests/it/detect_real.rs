//! Static-interval detection on real recordings (`../shared/external`).
//! Expected sections come from the data's own annotations: imucal's
//! `example_ferraris_session_list.json` and the WHU course README's
//! static windows. Skips with a notice when the folder is absent.

use crate::external::external;
use std::path::Path;
use strapcal::dataset::detect::{
    match_procedure, static_intervals_from_samples, DetectParams, Detection,
};
use strapcal::dataset::procedure::{Procedure, Step};
use strapcal::io::text::{for_each_block, read_header, Delimiter, Selection};
use strapcal::Location;

fn read_columns(path: &Path, cols: &[&str]) -> Vec<Vec<f64>> {
    let header = read_header(path, Delimiter::Comma).unwrap();
    let columns = cols
        .iter()
        .map(|c| header.names.iter().position(|n| n == c).unwrap())
        .collect();
    let sel = Selection::new(path, Delimiter::Comma, header, columns);
    let mut rows = Vec::new();
    for_each_block(
        &sel,
        |_| {},
        |b| {
            for r in 0..b.rows() {
                rows.push(b.row(r).to_vec());
            }
            Ok(())
        },
    )
    .unwrap();
    rows
}

fn overlap(a: (u64, u64), b: (u64, u64)) -> u64 {
    a.1.min(b.1).saturating_sub(a.0.max(b.0))
}

/// Each section `[s, e)` must be ≥ 90 % covered by exactly one detected
/// static interval (and overlapped by no other), with the given face.
fn assert_covered(det: &Detection, name: &str, range: (u64, u64), face: &str) {
    let hits: Vec<_> = det
        .statics
        .iter()
        .filter(|s| overlap((s.start, s.end), range) > 0)
        .collect();
    assert_eq!(
        hits.len(),
        1,
        "{name} {range:?}: overlapped by {} detected intervals: {:?}",
        hits.len(),
        hits.iter().map(|s| (s.start, s.end)).collect::<Vec<_>>()
    );
    let s = hits[0];
    let cover = overlap((s.start, s.end), range) as f64 / (range.1 - range.0) as f64;
    assert!(
        cover >= 0.9,
        "{name}: covered {:.1} % by {:?}",
        100.0 * cover,
        (s.start, s.end)
    );
    assert_eq!(s.face.to_string(), face, "{name}");
}

#[test]
fn ferraris_session_faces_and_turns() {
    let Some(csv) = external("imucal_ferraris/example_ferraris_session.csv") else {
        return;
    };
    let list = csv.with_file_name("example_ferraris_session_list.json");
    let sections: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(list).unwrap()).unwrap();
    let rows = read_columns(
        &csv,
        &["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"],
    );
    assert_eq!(rows.len(), 10376);
    let w: Vec<[f64; 3]> = rows
        .iter()
        .map(|r| [r[0].to_radians(), r[1].to_radians(), r[2].to_radians()])
        .collect();
    let f: Vec<[f64; 3]> = rows.iter().map(|r| [r[3], r[4], r[5]]).collect();
    let det = static_intervals_from_samples(Some(&w), &f, 102.4, &DetectParams::default());
    let range = |k: &str| {
        (
            sections[k]["start"].as_u64().unwrap(),
            sections[k]["end"].as_u64().unwrap(),
        )
    };
    for (k, face) in [
        ("x_p", "+x"),
        ("x_a", "-x"),
        ("y_p", "+y"),
        ("y_a", "-y"),
        ("z_p", "+z"),
        ("z_a", "-z"),
    ] {
        assert_covered(&det, k, range(k), face);
    }
    for k in ["x_rot", "y_rot", "z_rot"] {
        for s in &det.statics {
            assert_eq!(
                overlap((s.start, s.end), range(k)),
                0,
                "static {s:?} inside {k}"
            );
        }
    }
    // Matching to the procedure puts each turn on the annotated turn.
    let proc_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/ferraris-imucal.toml");
    let procedure = Procedure::from_path(&proc_path).unwrap();
    let located = match_procedure(&det, &procedure, &Location::file(&csv)).unwrap();
    assert_eq!(located.len(), 9);
    for l in &located {
        let step = &procedure.steps[l.step];
        let annotated = range(step.label());
        let o = overlap((l.start, l.end), annotated);
        match step {
            Step::Turn { .. } => {
                // The located motion contains the whole annotated turn.
                assert_eq!(
                    o,
                    annotated.1 - annotated.0,
                    "{} at {:?}",
                    step.label(),
                    (l.start, l.end)
                );
            }
            _ => assert!(
                o as f64 >= 0.9 * (annotated.1 - annotated.0) as f64,
                "{}",
                step.label()
            ),
        }
    }
}

#[test]
fn whu_six_position_accelerometer_only() {
    let Some(gz) = external("whu_imu_course/six_position_acc_increments.csv.gz") else {
        return;
    };
    let rows = read_columns(&gz, &["dv_x", "dv_y", "dv_z"]);
    assert_eq!(rows.len(), 431_916);
    // Velocity increments per 0.005 s → specific force.
    let f: Vec<[f64; 3]> = rows
        .iter()
        .map(|r| [r[0] / 0.005, r[1] / 0.005, r[2] / 0.005])
        .collect();
    let det = static_intervals_from_samples(None, &f, 200.0, &DetectParams::default());
    // README windows, 1-based inclusive → 0-based [start, end).
    let windows = [
        ("Z down", 1, 78_900, "-z"),
        ("Z up", 102_200, 184_600, "+z"),
        ("X up", 186_900, 232_300, "+x"),
        ("X down", 244_500, 294_500, "-x"),
        ("Y down", 296_200, 358_500, "-y"),
        ("Y up", 376_300, 425_100, "+y"),
    ];
    for (name, a, b, face) in windows {
        assert_covered(&det, name, (a - 1, b), face);
    }
    let proc_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/six-position-whu.toml");
    let procedure = Procedure::from_path(&proc_path).unwrap();
    let located = match_procedure(&det, &procedure, &Location::file(&gz)).unwrap();
    for (l, (name, a, b, _)) in located.iter().zip(windows) {
        let o = overlap((l.start, l.end), (a - 1, b));
        assert!(
            o as f64 >= 0.9 * (b - a + 1) as f64,
            "{name}: {:?}",
            (l.start, l.end)
        );
    }
}
