//! The simulated datasets shipped in `data/sim/` (written by the simulate
//! helper's generator) load cleanly: every step present in procedure order,
//! no warnings, and the static means agree with gravity and Earth rate to
//! the magnitude checks' tolerances.

use std::path::Path;
use strapcal::dataset::{load, LoadOptions};

#[test]
fn shipped_simulated_datasets_load_without_warnings() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sim");
    let Ok(entries) = std::fs::read_dir(&root) else {
        eprintln!("skipping: {} absent", root.display());
        return;
    };
    let mut n = 0;
    for imu in entries.flatten() {
        let Ok(sessions) = std::fs::read_dir(imu.path()) else {
            continue;
        };
        for s in sessions.flatten() {
            let manifest = s.path().join("dataset.toml");
            if !manifest.is_file() {
                continue;
            }
            let ds = load(
                &manifest,
                &LoadOptions {
                    strict: true,
                    ..Default::default()
                },
            )
            .unwrap_or_else(|e| panic!("{}: {e}", manifest.display()));
            let labels: Vec<&str> = ds.procedure.steps.iter().map(|s| s.label()).collect();
            let got: Vec<String> = ds.averages().into_iter().map(|a| a.label).collect();
            assert_eq!(got, labels, "{}", manifest.display());
            assert!(ds.steps.iter().all(|s| s.average.count > 0));
            n += 1;
        }
    }
    eprintln!("{n} shipped datasets checked");
}

#[test]
fn unknown_up_face_is_an_input_error_at_its_line() {
    let d = tempfile::tempdir().unwrap();
    let m = "format_version = 1\nimu = \"t\"\n[site]\n[procedure]\nname = \"heading-sweep-30\"\nup = \"+w\"\n\
             [gyro]\noutput = \"rate\"\nunit = \"deg/h\"\n[accel]\noutput = \"rate\"\nunit = \"m/s2\"\n\
             [samples]\nlayout = \"averages\"\nfile = \"avg.csv\"\n";
    std::fs::write(d.path().join("dataset.toml"), m).unwrap();
    let e = load(d.path(), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dataset.toml:6:") && e.contains("procedure.up") && e.contains("+w"),
        "{e}"
    );
}
