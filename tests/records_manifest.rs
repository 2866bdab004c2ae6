//! Identity and conditions in the manifest: recorded when present, shown
//! in the calibrate document, a bad value refused at its line and column
//! with its field (exit 2).

mod records_support;
use records_support::*;

fn unit(dir: &std::path::Path) -> std::path::PathBuf {
    let lot = dir.join("lot");
    simulate_lot(&lot, "M", 1, 1, 0.0, 3);
    lot.join("unit-0001")
}

#[test]
fn identity_and_conditions_reach_the_calibrate_document() {
    let dir = tempfile::tempdir().unwrap();
    let u = unit(dir.path());
    let d = json(&ok(bin().args(["calibrate", "--json"]).arg(&u)));
    assert_eq!(d["unit"]["serial"], "M-0001");
    assert_eq!(d["unit"]["lot"], "M");
    assert_eq!(d["unit"]["model"], "industrial-mems");
    assert_eq!(d["unit"]["conditions"]["date"], "2024-01-01T00:00:00Z");
}

#[test]
fn a_bad_date_or_temperature_is_an_error_at_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let u = unit(dir.path());
    let m = u.join("dataset.toml");
    let text = std::fs::read_to_string(&m).unwrap();
    for (bad, field) in [
        ("date = \"2024-02-30T10:00:00Z\"", "conditions.date"),
        ("date = \"2024-03-01T10:00:00\"", "conditions.date"),
        ("temperature_c = nan", "conditions.temperature_c"),
    ] {
        let t = text.replace("[conditions]\n", &format!("[conditions]\n{bad}\n"));
        let t = if bad.starts_with("date") {
            // Replace the simulated date by the bad one.
            t.lines()
                .filter(|l| !l.starts_with("date = \"2024-01-01"))
                .collect::<Vec<_>>()
                .join("\n")
        } else {
            t
        };
        std::fs::write(&m, &t).unwrap();
        let line = t.lines().position(|l| l == bad).unwrap() + 1;
        let o = bin().args(["inspect"]).arg(&u).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{bad}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert!(e.contains(&format!("dataset.toml:{line}:")), "{bad}: {e}");
        assert!(e.contains(field), "{bad}: {e}");
    }
}
