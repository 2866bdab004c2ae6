//! Concurrent writers on one database (SQLite file and PostgreSQL): four
//! `batch --shard I/4` processes at once record every unit exactly once;
//! eight concurrent `calibrate --record` processes give eight records; a
//! repeated `calibrate --record` is idempotent.

mod records_support;
use records_support::*;
use std::collections::BTreeMap;

#[test]
fn four_shards_at_once_record_every_unit_once() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "SH", 12, 1, 0.0, 11);
    for b in backends("records_shards", dir.path()) {
        let kids: Vec<_> = (0..4)
            .map(|i| {
                bin()
                    .args(["batch", "--record", "--json", "--db", &b.db, "--shard"])
                    .arg(format!("{i}/4"))
                    .arg(&lot)
                    .stdout(std::process::Stdio::piped())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let mut taken = 0;
        for k in kids {
            let o = k.wait_with_output().unwrap();
            assert!(
                o.status.success(),
                "{}: {}",
                b.name,
                String::from_utf8_lossy(&o.stderr)
            );
            let d = json(&o);
            assert_eq!(d["failed"], 0);
            taken += d["units"].as_array().unwrap().len();
        }
        assert_eq!(taken, 12, "{}: the shards partition the list", b.name);
        let recs = records(&b.db, &[]);
        assert_whole(&recs);
        let mut per: BTreeMap<String, usize> = BTreeMap::new();
        for r in &recs {
            *per.entry(r["serial"].as_str().unwrap().to_string())
                .or_default() += 1;
        }
        assert_eq!(per.len(), 12, "{}: {per:?}", b.name);
        assert!(per.values().all(|&n| n == 1), "{}: {per:?}", b.name);
    }
}

#[test]
fn eight_concurrent_calibrate_record_give_eight_records() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "C8", 8, 1, 0.0, 12);
    let units = unit_dirs(&lot);
    for b in backends("records_eight", dir.path()) {
        let kids: Vec<_> = units
            .iter()
            .map(|u| {
                bin()
                    .args(["calibrate", "--record", "--db", &b.db])
                    .arg(u)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for k in kids {
            let o = k.wait_with_output().unwrap();
            assert!(
                o.status.success(),
                "{}: {}",
                b.name,
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(String::from_utf8_lossy(&o.stderr).contains("recorded as record"));
        }
        let recs = records(&b.db, &[]);
        assert_eq!(recs.len(), 8, "{}", b.name);
        assert_whole(&recs);
        // The same run again: nothing new.
        let o = ok(bin()
            .args(["calibrate", "--record", "--db", &b.db])
            .arg(&units[0]));
        assert!(String::from_utf8_lossy(&o.stderr).contains("already recorded"));
        assert_eq!(records(&b.db, &[]).len(), 8);
        // records migrate on an up-to-date database applies nothing.
        let m = json(&ok(
            bin().args(["records", "migrate", "--json", "--db", &b.db])
        ));
        assert_eq!(m["applied"].as_array().unwrap().len(), 0);
        assert_eq!(m["to_version"], 1);
    }
}
