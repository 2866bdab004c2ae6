//! Issue 21's last parts: the lot report through the report's machinery
//! (`lot --out` HTML/Markdown/JSON with a histogram per parameter and its
//! limits, `--pdf`), `history --plot` and `history --spec` (stability
//! limits), `batch --spec --report-dir` (a report per unit). Every test
//! with a database runs on SQLite and, when configured, PostgreSQL
//! (`records_support::backends`).
//!
//! Expected numbers come from outside the code under test: histogram bin
//! counts counted here from `records list --json` (Sturges' rule, k =
//! ⌈log₂ n⌉ + 1 equal bins over [min, max]; Sturges 1926); stability
//! flags recomputed here from the values of `history --json` and the
//! specification's limit converted with this file's own constants; a
//! unit's report compared with the `report --calibrate-on` command's own
//! (the peer path) on the same dataset.

use crate::records_support::*;
use std::path::Path;

/// Limits wide enough for an industrial-MEMS lot, plus stability limits.
const SPEC: &str = "[gyro]\nbias_deg_h = 300.0\nscale_ppm = 3000\nbias_stability_deg_h = 20\n[accel]\nbias_mg = 30\nscale_ppm = 3000\nbias_stability_mg = 1.5\n";

fn write_spec(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("spec.toml");
    std::fs::write(&p, SPEC).unwrap();
    p
}

/// Sturges bins counted independently (see the module's comment).
fn sturges(values: &[f64]) -> Vec<usize> {
    let n = values.len();
    let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        return vec![n];
    }
    let k = (n as f64).log2().ceil() as usize + 1;
    let mut c = vec![0; k];
    for v in values {
        let i = ((v - lo) / ((hi - lo) / k as f64)).floor() as usize;
        c[i.min(k - 1)] += 1;
    }
    c
}

/// The `<figure>` following `<h3>name</h3>` in the lot page.
fn figure_of<'a>(html: &'a str, name: &str) -> &'a str {
    let h = format!("<h3>{name}</h3>");
    let at = html
        .find(&h)
        .unwrap_or_else(|| panic!("no heading for {name}"));
    let rest = &html[at + h.len()..];
    let end = rest.find("</figure>").expect("a figure after the heading");
    &rest[..end]
}

#[test]
fn lot_report_holds_every_unit_and_a_histogram_with_limits_per_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "H12", 12, 1, 0.0, 11);
    let spec = write_spec(dir.path());
    for b in backends("lab3_lot", dir.path()) {
        ok(bin()
            .args(["batch", "--jobs", "2", "--record", "--db", &b.db])
            .arg(&lot));
        let out = dir.path().join(format!("report-{}", b.name));
        ok(bin()
            .args(["lot", "H12", "--db", &b.db, "--spec"])
            .arg(&spec)
            .arg("--out")
            .arg(&out));
        let html = std::fs::read_to_string(out.join("lot.html")).unwrap();
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("lot.json")).unwrap()).unwrap();
        assert!(out.join("lot.md").is_file());
        // Self-contained: no script, no network reference.
        assert!(
            !html.contains("<script") && !html.contains("http://"),
            "{}",
            b.name
        );
        let recs = records(&b.db, &["--lot", "H12"]);
        assert_eq!(recs.len(), 12);
        for r in &recs {
            let serial = r["serial"].as_str().unwrap();
            assert!(
                html.contains(&format!("<td>{serial}</td>")),
                "{}: {serial}",
                b.name
            );
        }
        let params = doc["parameters"].as_array().unwrap();
        assert!(params.len() >= 6, "{}: {} parameters", b.name, params.len());
        for p in params {
            let name = p["name"].as_str().unwrap();
            // Independent count from the records: each unit's one
            // calibration, its determined values of this parameter.
            let values: Vec<f64> = recs
                .iter()
                .flat_map(|r| r["parameters"].as_array().unwrap().iter())
                .filter(|q| q["name"] == name && q["observable"] == true)
                .map(|q| q["value"].as_f64().unwrap())
                .collect();
            let counts: Vec<usize> = p["histogram"]["counts"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(counts, sturges(&values), "{} {name}", b.name);
            let fig = figure_of(&html, name);
            assert!(fig.contains("<svg"), "{name}: no inline SVG");
            assert!(
                fig.contains("LSL") && fig.contains("USL"),
                "{} {name}: limits not drawn",
                b.name
            );
            let file = out.join(format!("hist-{name}.svg"));
            let svg = std::fs::read_to_string(&file).unwrap();
            assert!(
                svg.contains("LSL") && svg.contains("USL"),
                "{}",
                file.display()
            );
        }
    }
}

/// `lot --pdf`: a complete PDF (by the report's Chromium path) whose text
/// holds the yield and the decision rule. SQLite only: the database part
/// is the previous test's.
#[test]
fn lot_pdf_holds_the_yield_and_the_decision_rule() {
    if !crate::support::pdf_tools() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "P4", 4, 1, 0.0, 5);
    let spec = write_spec(dir.path());
    let db = dir.path().join("p.db").display().to_string();
    ok(bin().args(["batch", "--record", "--db", &db]).arg(&lot));
    let out = dir.path().join("rep");
    ok(bin()
        .args([
            "lot",
            "P4",
            "--db",
            &db,
            "--decision",
            "guarded",
            "--pdf",
            "--spec",
        ])
        .arg(&spec)
        .arg("--out")
        .arg(&out));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("lot.json")).unwrap()).unwrap();
    let pdf = std::fs::read(out.join("lot.pdf")).unwrap();
    assert!(pdf.starts_with(b"%PDF-"));
    let text = std::process::Command::new("pdftotext")
        .arg(out.join("lot.pdf"))
        .arg("-")
        .output()
        .unwrap();
    // pdftotext breaks lines where the PDF does: compare without white space.
    let flat: String = String::from_utf8_lossy(&text.stdout)
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    let squash = |s: &str| s.chars().filter(|c| !c.is_whitespace()).collect::<String>();
    let passed = doc["passed"].as_u64().unwrap();
    assert!(
        flat.contains(&squash(&format!("{passed} of 4"))),
        "yield missing: {flat}"
    );
    assert!(
        flat.contains(&squash("guarded acceptance (ILAC-G8 §4.2.2)")),
        "{flat}"
    );
    assert!(
        flat.contains(&squash(doc["decision_rule"].as_str().unwrap())),
        "{flat}"
    );
}

/// `history --spec`: a change is flagged `z` when |z| > 3, `stability`
/// when |Δ| exceeds the specification's stability limit, `both` when both;
/// recomputed here from the document's values. `--plot`: one panel per
/// group with determined values, its flag count in its title; PNG by
/// extension.
#[test]
fn history_flags_by_stability_limit_and_plots_each_group() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("h");
    simulate_lot(&lot, "S", 1, 4, 100.0, 3);
    let spec = write_spec(dir.path());
    // This file's own conversions: deg/h → rad/s, mg → m/s².
    let gyro_l = 20.0 * std::f64::consts::PI / 180.0 / 3600.0;
    let accel_l = 1.5e-3 * 9.80665;
    for b in backends("lab3_history", dir.path()) {
        ok(bin().args(["batch", "--record", "--db", &b.db]).arg(&lot));
        let plain = json(&ok(
            bin().args(["history", "S-0001", "--json", "--db", &b.db])
        ));
        for p in plain["parameters"].as_array().unwrap() {
            for c in p["changes"].as_array().unwrap() {
                let z = c["z"].as_f64().is_some_and(|z| z.abs() > 3.0);
                assert_eq!(c["flag"].as_str(), z.then_some("z"), "{}: {c}", b.name);
            }
        }
        let svg = dir.path().join(format!("h-{}.svg", b.name));
        let doc = json(&ok(bin()
            .args(["history", "S-0001", "--json", "--db", &b.db, "--spec"])
            .arg(&spec)
            .arg("--plot")
            .arg(&svg)));
        assert_eq!(doc["stability_from_spec"], true);
        let mut by_stability = 0;
        let mut groups: Vec<(String, usize)> = Vec::new();
        for p in doc["parameters"].as_array().unwrap() {
            let name = p["name"].as_str().unwrap();
            let limit = if name.starts_with("gyro.bias.") {
                Some(gyro_l)
            } else if name.starts_with("accel.bias.") {
                Some(accel_l)
            } else {
                None
            };
            let pts = p["points"].as_array().unwrap();
            let mut flagged = 0;
            for (i, c) in p["changes"].as_array().unwrap().iter().enumerate() {
                let (a, b2) = (&pts[i], &pts[i + 1]);
                let delta = b2["value"].as_f64().unwrap() - a["value"].as_f64().unwrap();
                let det = a["observable"] == true && b2["observable"] == true;
                let z = c["z"].as_f64().is_some_and(|z| z.abs() > 3.0);
                let s = det && limit.is_some_and(|l| delta.abs() > l);
                let expect = match (z, s) {
                    (true, true) => Some("both"),
                    (true, false) => Some("z"),
                    (false, true) => Some("stability"),
                    (false, false) => None,
                };
                assert_eq!(c["flag"].as_str(), expect, "{} {name}: {c}", b.name);
                by_stability += usize::from(s);
                flagged += usize::from(expect.is_some());
            }
            if pts.iter().any(|x| x["observable"] == true) {
                let g = name.rsplit_once('.').unwrap().0.replace('.', " ");
                match groups.iter_mut().find(|(n, _)| *n == g) {
                    Some((_, f)) => *f += flagged,
                    None => groups.push((g, flagged)),
                }
            }
        }
        // The simulated drift (100 × the preset's stability per year over
        // 120 days) moves the biases beyond these limits.
        assert!(by_stability > 0, "{}: no stability flag", b.name);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(groups.len() >= 3, "{groups:?}");
        for (g, f) in &groups {
            let title = format!("{g} — {f} flagged change(s)");
            assert!(text.contains(&title), "{}: panel '{title}' missing", b.name);
        }
        if b.name == "sqlite" {
            // The database file is never replaced by the plot.
            let named = dir.path().join("db.svg");
            std::fs::copy(&b.db, &named).unwrap();
            let before = std::fs::read(&named).unwrap();
            let named = named.display().to_string();
            let o = bin()
                .args(["history", "S-0001", "--db", &named, "--plot", &named])
                .output()
                .unwrap();
            assert_eq!(
                o.status.code(),
                Some(2),
                "{}",
                String::from_utf8_lossy(&o.stderr)
            );
            assert_eq!(std::fs::read(&named).unwrap(), before);
        }
        let png = dir.path().join("h.png");
        ok(bin()
            .args(["history", "S-0001", "--db", &b.db, "--force", "--plot"])
            .arg(&png));
        assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    }
}

#[test]
fn a_bad_stability_limit_is_refused_at_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("x.db").display().to_string();
    for (text, field, line) in [
        (
            "[gyro]\nbias_deg_h = 1\nbias_stability_deg_h = -2\n",
            "gyro.bias_stability_deg_h",
            3,
        ),
        (
            "[gyro]\nbias_stability_mg = 2\n",
            "gyro.bias_stability_mg",
            2,
        ),
        (
            "[accel]\nscale_stability_ppm = 0\n",
            "accel.scale_stability_ppm",
            2,
        ),
    ] {
        let spec = dir.path().join("bad.toml");
        std::fs::write(&spec, text).unwrap();
        let o = bin()
            .args(["history", "S-0001", "--db", &db, "--spec"])
            .arg(&spec)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{text}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(&format!("bad.toml:{line}:")), "{text}: {e}");
        assert!(e.contains(field), "{text}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
    }
    let o = bin()
        .args(["history", "S-0001", "--db", &db, "--plot"])
        .arg(dir.path().join("h.pdf"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plot"));
}

/// `batch --spec --report-dir`: every unit's report in DIR/<serial>/, the
/// same document as `report --calibrate-on` on that dataset (but the
/// command line), its spec verdict in the batch document; a unit whose
/// report cannot be written is a failed unit, the others go on.
#[test]
fn batch_writes_a_report_per_unit_with_its_spec_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "B3", 3, 1, 0.0, 9);
    let spec = write_spec(dir.path());
    for b in backends("lab3_batch", dir.path()) {
        let reports = dir.path().join(format!("reports-{}", b.name));
        let doc = json(&ok(bin()
            .env("SOURCE_DATE_EPOCH", "1700000000")
            .args(["batch", "--jobs", "2", "--record", "--json", "--db", &b.db])
            .arg("--spec")
            .arg(&spec)
            .arg("--report-dir")
            .arg(&reports)
            .arg(&lot)));
        assert_eq!(doc["recorded"], 3, "{}: {doc}", b.name);
        for u in doc["units"].as_array().unwrap() {
            let serial = u["serial"].as_str().unwrap();
            let folder = reports.join(serial);
            assert_eq!(u["report"].as_str().map(Path::new), Some(folder.as_path()));
            let mine: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(folder.join("report.json")).unwrap())
                    .unwrap();
            let peer_dir = dir.path().join(format!("peer-{}-{serial}", b.name));
            ok(bin()
                .env("SOURCE_DATE_EPOCH", "1700000000")
                .arg("report")
                .arg("--calibrate-on")
                .arg(u["dataset"].as_str().unwrap())
                .arg("--spec")
                .arg(&spec)
                .arg("--out")
                .arg(&peer_dir));
            let peer: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(peer_dir.join("report.json")).unwrap(),
            )
            .unwrap();
            let strip = |mut v: serde_json::Value| {
                v["provenance"]["command_line"] = serde_json::Value::Null;
                v
            };
            assert_eq!(
                strip(mine.clone()),
                strip(peer.clone()),
                "{} {serial}",
                b.name
            );
            let verdict = peer["specification"]["verdict"].as_str().unwrap();
            assert_eq!(u["spec_verdict"].as_str(), Some(verdict), "{serial}");
            assert_eq!(
                std::fs::read(folder.join("calibration.json")).unwrap(),
                std::fs::read(peer_dir.join("calibration.json")).unwrap()
            );
        }
        // A unit whose report folder cannot be made fails alone.
        let blocked = reports.join("B3-0002");
        std::fs::remove_dir_all(&blocked).unwrap();
        std::fs::write(&blocked, "a file where the folder goes").unwrap();
        let o = bin()
            .args(["batch", "--record", "--json", "--force", "--db", &b.db])
            .arg("--report-dir")
            .arg(&reports)
            .arg(&lot)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(1),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(doc["failed"], 1, "{doc}");
        for u in doc["units"].as_array().unwrap() {
            if u["serial"] == "B3-0002" {
                assert_eq!(u["status"], "failed");
                assert!(u["error"].as_str().unwrap().contains("B3-0002"), "{u}");
                assert!(u["record_id"].is_i64(), "the record is kept: {u}");
            } else {
                assert_eq!(u["status"], "skipped", "{u}");
            }
        }
        assert_eq!(
            std::fs::read_to_string(&blocked).unwrap(),
            "a file where the folder goes"
        );
    }
}
