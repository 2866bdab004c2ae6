//! `strapcal allan --manifest`: the Allan deviation of a dataset's samples
//! read by the dataset reader. Reference: the same log read by `allan`'s
//! own column flags (the output of an existing invocation), which must give
//! the same curves; and the refusals.

use crate::external::external;
use crate::support::strapcal;
use std::path::Path;

fn json(args: &[&str]) -> serde_json::Value {
    let out = strapcal().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn adevs(doc: &serde_json::Value) -> Vec<Vec<f64>> {
    doc["axes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            a["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["adev"].as_f64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn whu_staticdata_through_the_manifest_equals_the_column_flags() {
    let Some(log) = external("whu_imu_course/staticdata.txt") else {
        return;
    };
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers/whu_static");
    let m = json(&[
        "--quiet",
        "allan",
        "--json",
        "--manifest",
        manifest.to_str().unwrap(),
    ]);
    let f = json(&[
        "--quiet",
        "allan",
        "--json",
        log.to_str().unwrap(),
        "--input",
        "increment",
        "--gyro-unit",
        "rad",
        "--accel-unit",
        "m/s",
        "--rate-hz",
        "200",
        "--time-column",
        "0",
        "--columns",
        "1,2,3,4,5,6",
    ]);
    // Same samples, same units (SI either way): the same numbers, to the
    // last bit of the arithmetic.
    let (a, b) = (adevs(&m), adevs(&f));
    assert_eq!(a.len(), 6);
    assert_eq!(a, b);
    assert_eq!(m["samples"], f["samples"]);
    assert_eq!(m["tau0_s"], f["tau0_s"]);
}

fn write_dataset(dir: &Path, layout: &str) {
    let mut log = String::from("t,gx,gy,gz,ax,ay,az\n");
    for k in 0..200u32 {
        let e = f64::from(k % 7) * 1e-4;
        log.push_str(&format!(
            "{},{e},{e},{e},{e},{e},{}\n",
            f64::from(k) * 0.01,
            9.81 + e
        ));
    }
    std::fs::write(dir.join("log.csv"), log).unwrap();
    let files = if layout == "continuous" {
        "file = \"log.csv\"\n[[step]]\nlabel = \"static\"\nrows = [0, 200]\n"
    } else {
        "[[step]]\nlabel = \"static\"\nfile = \"log.csv\"\n"
    };
    std::fs::write(
        dir.join("dataset.toml"),
        format!(
            "format_version = 1\nimu = \"t\"\n[site]\n[procedure]\nname = \"static\"\n\
             [gyro]\nunit = \"deg/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n\
             [accel]\nunit = \"g\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
             [samples]\nrate_hz = 100.0\ntime_column = \"t\"\nlayout = \"{layout}\"\n{files}"
        ),
    )
    .unwrap();
}

#[test]
fn manifest_units_are_applied_and_other_layouts_refused() {
    let d = tempfile::tempdir().unwrap();
    write_dataset(d.path(), "continuous");
    let dir = d.path().to_str().unwrap();
    let m = json(&["--quiet", "allan", "--json", "--manifest", dir]);
    // deg/s and g in the manifest: the same as the column flags with those
    // units.
    let log = d.path().join("log.csv");
    let f = json(&[
        "--quiet",
        "allan",
        "--json",
        log.to_str().unwrap(),
        "--gyro-unit",
        "deg/s",
        "--accel-unit",
        "g",
    ]);
    let (a, b) = (adevs(&m), adevs(&f));
    for (x, y) in a.iter().zip(&b) {
        for (p, q) in x.iter().zip(y) {
            // Units converted per sample (manifest) or per deviation
            // (flags): equal to rounding.
            assert!((p - q).abs() <= 1e-9 * q.abs(), "{p} {q}");
        }
    }
    // Column flags conflict with --manifest (clap usage error, exit 2).
    strapcal()
        .args(["allan", "--manifest", dir, "--gyro-unit", "rad/s"])
        .assert()
        .code(2);
    // The per-step layout is refused at its key.
    write_dataset(d.path(), "per-step");
    let out = strapcal()
        .args(["--quiet", "allan", "--manifest", dir])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("dataset.toml:") && err.contains("field 'samples.layout'"),
        "{err}"
    );
}
