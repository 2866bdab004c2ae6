//! A simulated lot of 20 units batch-calibrated with `--jobs 2` into a
//! records database (SQLite and PostgreSQL): 20 records, a second run
//! records nothing new, and `lot --json` gives the yield and, per
//! parameter, mean/SD/Cpk equal (relative 1e-9) to an independent
//! computation by `tests/reference/lot_stats.py` from `records list
//! --json` (its input and output committed under tests/reference/).

mod records_support;
use records_support::*;

const SPEC: &str =
    "[gyro]\nbias_deg_h = 30.0\nscale_ppm = 3000\n[accel]\nbias_mg = 30\nscale_ppm = 3000\n";

fn close(a: f64, b: f64, what: &str) {
    // Relative 1e-9: the two computations differ only in summation order.
    let tol = 1e-9 * b.abs().max(1e-300);
    assert!((a - b).abs() <= tol, "{what}: {a} vs reference {b}");
}

#[test]
fn lot_of_twenty_batch_records_and_statistics_match_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "L20", 20, 1, 0.0, 7);
    let spec = dir.path().join("spec.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/reference/lot_stats.json"
        ))
        .unwrap(),
    )
    .unwrap();
    for b in backends("records_lot", dir.path()) {
        let run = || {
            json(&ok(bin()
                .args(["batch", "--jobs", "2", "--record", "--json", "--db", &b.db])
                .arg(&lot)))
        };
        let first = run();
        assert_eq!(first["recorded"], 20, "{}: {first}", b.name);
        assert_eq!(first["failed"], 0);
        let second = run();
        assert_eq!(
            second["recorded"], 0,
            "{}: second run recorded again",
            b.name
        );
        assert_eq!(second["skipped"], 20);
        let recs = records(&b.db, &["--lot", "L20"]);
        assert_eq!(recs.len(), 20, "{}", b.name);
        assert_whole(&recs);
        let doc = json(&ok(bin()
            .args(["lot", "L20", "--json", "--db", &b.db, "--spec"])
            .arg(&spec)));
        assert_eq!(doc["units"].as_array().unwrap().len(), 20);
        assert_eq!(doc["passed"], reference["passed"], "{}", b.name);
        close(
            doc["yield_fraction"].as_f64().unwrap(),
            reference["yield_fraction"].as_f64().unwrap(),
            "yield",
        );
        let params = doc["parameters"].as_array().unwrap();
        let refp = reference["parameters"].as_object().unwrap();
        assert_eq!(params.len(), refp.len(), "{}: parameter count", b.name);
        for p in params {
            let name = p["name"].as_str().unwrap();
            let r = &refp[name];
            for k in ["mean", "sd"] {
                close(
                    p[k].as_f64().unwrap(),
                    r[k].as_f64().unwrap(),
                    &format!("{} {name} {k}", b.name),
                );
            }
            for k in ["cp", "cpk"] {
                match r[k].as_f64() {
                    Some(v) => close(p[k].as_f64().unwrap(), v, &format!("{} {name} {k}", b.name)),
                    None => assert!(p[k].is_null(), "{name} {k}"),
                }
            }
        }
    }
}
