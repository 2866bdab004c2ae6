//! Shared by the records tests: the backends every test runs on (a fresh
//! SQLite file; a fresh PostgreSQL database on the server named by
//! `STRAPCAL_TEST_POSTGRES_URL`, skipped with a notice when it is not set
//! and a failure when `STRAPCAL_REQUIRE_POSTGRES=1`), simulated lots, and
//! running the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The strapcal binary.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_strapcal"));
    c.env_remove("STRAPCAL_DB");
    c.arg("--quiet");
    c
}

/// Run and return the output, failing the test on a non-zero exit.
pub fn ok(c: &mut Command) -> Output {
    let o = c.output().expect("run strapcal");
    assert!(
        o.status.success(),
        "{:?} failed ({:?}): {}",
        c,
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// stdout as JSON.
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// A database to test against.
#[derive(Debug, Clone)]
pub struct Backend {
    /// `sqlite` or `postgresql`.
    pub name: &'static str,
    /// The `--db` value.
    pub db: String,
}

/// The backends of test `test` (a fresh database on each): SQLite in
/// `dir`, and PostgreSQL when the server is configured.
pub fn backends(test: &str, dir: &Path) -> Vec<Backend> {
    let mut v = vec![Backend {
        name: "sqlite",
        db: dir.join(format!("{test}.db")).display().to_string(),
    }];
    match std::env::var("STRAPCAL_TEST_POSTGRES_URL") {
        Ok(url) if !url.is_empty() => v.push(Backend {
            name: "postgresql",
            db: fresh_postgres(&url, test),
        }),
        _ => {
            if std::env::var("STRAPCAL_REQUIRE_POSTGRES").as_deref() == Ok("1") {
                panic!("STRAPCAL_REQUIRE_POSTGRES=1 but STRAPCAL_TEST_POSTGRES_URL is not set");
            }
            eprintln!(
                "note: {test}: PostgreSQL half skipped (set STRAPCAL_TEST_POSTGRES_URL, e.g. by `. .ci/postgres`)"
            );
        }
    }
    v
}

/// A new empty database `strapcal_<test>` on the server of `url`; its URL.
fn fresh_postgres(url: &str, test: &str) -> String {
    let name = format!("strapcal_{}", test.replace('-', "_"));
    let mut c =
        postgres::Client::connect(url, postgres::NoTls).expect("connect to the test server");
    c.batch_execute(&format!("DROP DATABASE IF EXISTS {name} WITH (FORCE)"))
        .expect("drop the test database");
    c.batch_execute(&format!("CREATE DATABASE {name}"))
        .expect("create the test database");
    let (base, _) = url.rsplit_once('/').expect("a URL with a database");
    format!("{base}/{name}")
}

/// Simulate lot `name` of `units` units × `sessions` into `out` (short
/// dwells: six-position, 5 s, 50 Hz, industrial-mems).
pub fn simulate_lot(out: &Path, name: &str, units: usize, sessions: usize, drift: f64, seed: u64) {
    ok(bin()
        .args([
            "simulate",
            "--imu",
            "industrial-mems",
            "--procedure",
            "six-position",
            "--latitude-deg",
            "50.45",
            "--dwell-s",
            "5",
            "--rate-hz",
            "50",
            "--seed",
            &seed.to_string(),
            "--lot",
            &units.to_string(),
            "--lot-name",
            name,
            "--sessions",
            &sessions.to_string(),
            "--interval-days",
            "120",
            "--drift-per-year",
            &drift.to_string(),
            "--out",
        ])
        .arg(out));
}

/// The unit folders of a simulated lot.
pub fn unit_dirs(lot: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(lot)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("dataset.toml").is_file())
        .collect();
    v.sort();
    v
}

/// `records list --json` records.
pub fn records(db: &str, extra: &[&str]) -> Vec<serde_json::Value> {
    let o = ok(bin()
        .args(["records", "list", "--json", "--db", db])
        .args(extra));
    json(&o)["records"].as_array().unwrap().clone()
}

/// Every record is whole: its parameter count is the one it was written
/// with, and non-zero.
pub fn assert_whole(recs: &[serde_json::Value]) {
    for r in recs {
        let n = r["n_parameters"].as_u64().unwrap();
        assert!(n > 0, "record without parameters: {r}");
        assert_eq!(
            r["parameters"].as_array().unwrap().len() as u64,
            n,
            "partial record {}",
            r["id"]
        );
        assert!(!r["figures"].as_array().unwrap().is_empty());
    }
}
