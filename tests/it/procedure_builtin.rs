//! The shipped procedures parse, have the advertised shapes, and the
//! one-face sweeps can be re-oriented.

use std::path::Path;
use strapcal::dataset::procedure::{builtin_names, resolve, Step, BUILTIN};
use strapcal::geo::frames::{Axis, Face};

fn get(name: &str) -> strapcal::dataset::procedure::Procedure {
    resolve(name, Path::new(".")).unwrap()
}

#[test]
fn every_shipped_file_is_builtin_and_parses() {
    let mut files: Vec<String> =
        std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/procedures"))
            .unwrap()
            .map(|e| {
                e.unwrap()
                    .file_name()
                    .to_string_lossy()
                    .trim_end_matches(".toml")
                    .to_string()
            })
            .collect();
    files.sort();
    let mut names: Vec<String> = builtin_names().iter().map(|s| s.to_string()).collect();
    names.sort();
    assert_eq!(files, names);
    for (name, _) in BUILTIN {
        assert_eq!(get(name).name, *name);
    }
}

#[test]
fn shapes() {
    // The paper's sweep: +y up, 0..330 step 30 (`docs/method.md`, Fig. 3).
    let s = get("heading-sweep-30");
    assert_eq!(s.steps.len(), 12);
    for (k, st) in s.steps.iter().enumerate() {
        assert!(st.is_static());
        assert_eq!(
            st.face(),
            Face {
                axis: Axis::Y,
                up: true
            }
        );
        assert!((st.table_rad().to_degrees() - 30.0 * k as f64).abs() < 1e-12);
    }
    let f = get("heading-sweep-30-flip");
    assert_eq!(f.steps.len(), 24);
    assert!(f.steps[12..].iter().all(|s| s.face()
        == Face {
            axis: Axis::Y,
            up: false
        }));
    let t = get("tumble-24");
    assert_eq!(t.steps.len(), 24);
    for face in Face::ALL {
        assert_eq!(t.steps.iter().filter(|s| s.face() == face).count(), 4);
    }
    assert_eq!(get("six-position").steps.len(), 6);
    let r = get("rate-table");
    assert!(r.steps.iter().all(|s| matches!(s, Step::Rate { .. })));
    for a in Axis::ALL {
        let rates: Vec<f64> = r
            .steps
            .iter()
            .filter_map(|s| match s {
                Step::Rate {
                    face, rate_deg_s, ..
                } if face.axis == a => Some(*rate_deg_s),
                _ => None,
            })
            .collect();
        assert_eq!(rates, vec![10.0, -10.0, 100.0, -100.0]);
    }
    let fe = get("ferraris");
    assert_eq!(fe.steps.iter().filter(|s| s.is_static()).count(), 6);
    let turns: Vec<Axis> = fe
        .steps
        .iter()
        .filter_map(|s| match s {
            Step::Turn {
                axis, angle_deg, ..
            } => {
                assert_eq!(*angle_deg, 360.0);
                Some(*axis)
            }
            _ => None,
        })
        .collect();
    assert_eq!(turns, vec![Axis::X, Axis::Y, Axis::Z]);
}

#[test]
fn reoriented_sweeps() {
    let up: Face = "-z".parse().unwrap();
    let s = get("heading-sweep-30").reoriented(up).unwrap();
    assert!(s.steps.iter().all(|st| st.face() == up));
    assert_eq!(s.steps[1].label(), "-z 030");
    assert!((s.steps[1].table_rad().to_degrees() - 30.0).abs() < 1e-12);
    let f = get("heading-sweep-30-flip")
        .reoriented("+x".parse().unwrap())
        .unwrap();
    assert_eq!(f.steps[0].face().to_string(), "+x");
    assert_eq!(f.steps[12].face().to_string(), "-x");
    assert_eq!(f.steps[12].label(), "-x 000");
    // Identity re-orientation changes nothing.
    let same = get("heading-sweep-30")
        .reoriented("+y".parse().unwrap())
        .unwrap();
    assert_eq!(same, get("heading-sweep-30"));
    // Multi-axis procedures refuse.
    let e = get("tumble-24").reoriented(up).unwrap_err();
    assert!(e.to_string().contains("cannot be re-oriented"), "{e}");
}

#[test]
fn unknown_key_is_rejected_with_position() {
    let text =
        "name = \"x\"\n[[step]]\nkind = \"static\"\nlabel = \"a\"\nface = \"+z\"\ncolour = 3\n";
    let e = strapcal::dataset::procedure::Procedure::from_toml_str(text, Path::new("p.toml"))
        .unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("p.toml:"), "{msg}");
    assert!(msg.contains("colour"), "{msg}");
}
