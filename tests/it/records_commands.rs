//! `--record` on `allan`, `qualify`, `report` and `calibrate --fixture
//! free`: each stores one run with its key figures, and a second run of
//! the same inputs and options stores nothing new (idempotent by
//! fingerprint and command key). Run on both backends (SQLite, and
//! PostgreSQL when `STRAPCAL_TEST_POSTGRES_URL` is set).
//!
//! Expected values come from the commands' own `--json` documents run
//! without `--record` (the record must carry what the command reports),
//! and from the inputs (the simulated unit's serial).

use crate::records_support::*;
use crate::support::root;
use serde_json::Value;

fn by_command(db: &str, command: &str) -> Vec<Value> {
    records(db, &[])
        .into_iter()
        .filter(|r| r["command"] == command)
        .collect()
}

fn figure(r: &Value, name: &str) -> Option<f64> {
    r["figures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == name)
        .and_then(|f| f["value"].as_f64())
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn allan_records_its_noise_terms_once() {
    let dir = tempfile::tempdir().unwrap();
    let log = root().join("data/sim/kyiv-rlg/heading-sweep-30/steps/step-01.csv.gz");
    let plain = json(&ok(bin().args(["allan", "--json"]).arg(&log)));
    for b in backends("records_cmd_allan", dir.path()) {
        let o = ok(bin().args(["allan", "--record", "--db", &b.db]).arg(&log));
        assert!(stderr(&o).contains("recorded as record"), "{}", stderr(&o));
        let o = ok(bin().args(["allan", "--record", "--db", &b.db]).arg(&log));
        assert!(
            stderr(&o).contains("already recorded"),
            "{}: {}",
            b.name,
            stderr(&o)
        );
        let recs = by_command(&b.db, "allan");
        assert_eq!(recs.len(), 1, "{}", b.name);
        let r = &recs[0];
        let mut n = 0;
        for ax in plain["axes"].as_array().unwrap() {
            let name = ax["name"].as_str().unwrap();
            for (key, t) in ax["terms"].as_object().unwrap() {
                if t["identified"] == true {
                    let v = t["value_si"].as_f64().unwrap();
                    let got = figure(r, &format!("allan.{name}.{key}")).unwrap();
                    // The same number written and read back (JSON and the
                    // databases keep f64; 1e-12 relative for the text round trip).
                    assert!(((got - v) / v).abs() < 1e-12, "{name}.{key}: {got} vs {v}");
                    n += 1;
                }
            }
        }
        assert!(n > 0, "no identified term in the analysis");
        // A different option is another record.
        ok(bin()
            .args(["allan", "--record", "--confidence", "0.9", "--db", &b.db])
            .arg(&log));
        assert_eq!(by_command(&b.db, "allan").len(), 2, "{}", b.name);
    }
}

#[test]
fn qualify_records_its_verdict_once() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "qualify",
        "--imu",
        "paper-rlg",
        "--procedure",
        "tumble-24",
        "--latitude-deg",
        "50.45",
    ];
    let args = [&base[..], &["--target-arcmin", "1"]].concat();
    let plain = json(&ok(bin().args(&args).arg("--json")));
    let nominal = plain["qualification"]["variants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["estimator"] == "nominal" && v["flipped"] == false)
        .unwrap()
        .clone();
    for b in backends("records_cmd_qualify", dir.path()) {
        ok(bin().args(&args).args(["--record", "--db", &b.db]));
        ok(bin().args(&args).args(["--record", "--db", &b.db]));
        let recs = by_command(&b.db, "qualify");
        assert_eq!(recs.len(), 1, "{}", b.name);
        let r = &recs[0];
        assert_eq!(r["verdict"], nominal["verdict"]);
        assert_eq!(r["procedure"], "tumble-24");
        let s = figure(r, "qualify.nominal.sigma_at_dwell_arcmin").unwrap();
        let want = nominal["sigma_at_dwell_arcmin"].as_f64().unwrap();
        assert!(((s - want) / want).abs() < 1e-12, "{s} vs {want}");
        assert_eq!(figure(r, "qualify.target_arcmin"), Some(1.0));
        // Another target is another record.
        ok(bin()
            .args(base)
            .args(["--target-arcmin", "2", "--record", "--db", &b.db]));
        assert_eq!(by_command(&b.db, "qualify").len(), 2);
    }
}

#[test]
fn free_fixture_records_its_parameters_once() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("hh");
    ok(bin()
        .args([
            "simulate",
            "--procedure",
            "free-positions",
            "--positions",
            "12",
            "--imu",
            "industrial-mems",
            "--latitude-deg",
            "50",
            "--seed",
            "4",
            "--out",
        ])
        .arg(&ds));
    let plain = json(&ok(bin()
        .args(["calibrate", "--fixture", "free", "--json"])
        .arg(&ds)));
    for b in backends("records_cmd_free", dir.path()) {
        for _ in 0..2 {
            ok(bin()
                .args(["calibrate", "--fixture", "free", "--record", "--db", &b.db])
                .arg(&ds));
        }
        let recs = by_command(&b.db, "calibrate");
        assert_eq!(recs.len(), 1, "{}", b.name);
        let r = &recs[0];
        assert_eq!(r["fixture"], "free");
        assert_whole(&recs);
        for p in plain["calibration"]["parameters"].as_array().unwrap() {
            let name = p["name"].as_str().unwrap();
            let got = r["parameters"]
                .as_array()
                .unwrap()
                .iter()
                .find(|q| q["name"] == name)
                .unwrap_or_else(|| panic!("{name} not recorded"));
            assert_eq!(got["value"], p["value"], "{name}");
        }
        assert!(figure(r, "fit.chi2").is_some());
        // The table record of the same dataset would be another key: the
        // free one is not mistaken for it.
        assert!(r["command_key"].as_str().unwrap().contains("fixture=free"));
    }
}

#[test]
fn report_records_once_and_numbers_the_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let d = root().join("data/sim/kyiv-rlg");
    let spec = root().join("docs/report-example/spec-example.toml");
    for b in backends("records_cmd_report", dir.path()) {
        let mut numbers = Vec::new();
        for out in ["r1", "r2"] {
            let out = dir.path().join(format!("{}-{out}", b.name));
            ok(bin()
                .env("SOURCE_DATE_EPOCH", "1781568000")
                .arg("report")
                .arg("--sweep")
                .arg(d.join("heading-sweep-30"))
                .arg("--calibrate-on")
                .arg(d.join("tumble-24"))
                .arg("--spec")
                .arg(&spec)
                .args(["--certificate", "--record", "--db", &b.db, "--out"])
                .arg(&out));
            let c: Value = serde_json::from_str(
                &std::fs::read_to_string(out.join("certificate.json")).unwrap(),
            )
            .unwrap();
            assert_eq!(c["number_source"], "records-database");
            numbers.push(c["number"].as_str().unwrap().to_string());
            let rep: Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap())
                    .unwrap();
            let recs = by_command(&b.db, "report");
            assert_eq!(recs.len(), 1, "{}", b.name);
            let r = &recs[0];
            assert_eq!(
                numbers.last().unwrap(),
                &format!("CAL-{:06}", r["id"].as_i64().unwrap())
            );
            assert_eq!(r["verdict"], rep["summary"]["specification_verdict"]);
            assert_eq!(
                figure(r, "sweep.rms_after_arcmin"),
                rep["summary"]["rms_after_arcmin"].as_f64()
            );
            assert_eq!(
                figure(r, "sweep.rms_before_arcmin"),
                rep["summary"]["rms_before_arcmin"].as_f64()
            );
        }
        assert_eq!(numbers[0], numbers[1]);
    }
}
