//! `strapcal report --certificate`: the ISO/IEC 17025:2017 §7.8 items of
//! a calibration certificate, on the shipped Kyiv example.
//!
//! Expected values come from outside the code under test: the example
//! laboratory file (docs/report-example/lab-example.toml) and the unit
//! identity and conditions written into the test's copy of the Kyiv
//! manifests below; the clause list is ISO/IEC 17025:2017 §7.8.2.1 a–p and
//! §7.8.4.1 a–f. The shipped Kyiv datasets predate the manifests'
//! identity and `[conditions]`, so the complete certificate is made from a
//! copy of them with those added (the shipped data stay as they are); the
//! shipped datasets as they are give the certificate with its missing
//! items listed. The PDF checks need /usr/bin/chromium and pdftotext:
//! skipped with a notice without them, failed when
//! `STRAPCAL_REQUIRE_CHROMIUM=1`.

use crate::support::root;
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

const SERIAL: &str = "SN-0011";
const MODEL: &str = "PRLG-3";
const DATE_SWEEP: &str = "2026-06-02T09:30:00Z";
const DATE_TUMBLE: &str = "2026-06-01T08:00:00Z";
const TEMPERATURE: &str = "22.5";

fn strapcal(cwd: &Path) -> Command {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.current_dir(cwd)
        .env("SOURCE_DATE_EPOCH", "1781568000")
        .env_remove("STRAPCAL_DB")
        .arg("--quiet");
    c
}

fn lab() -> PathBuf {
    root().join("docs/report-example/lab-example.toml")
}

fn spec() -> PathBuf {
    root().join("docs/report-example/spec-example.toml")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), &t).unwrap();
        }
    }
}

/// A copy of a shipped Kyiv dataset with the unit's identity and the
/// conditions of its recording added to the manifest.
fn with_identity(dir: &Path, name: &str, date: &str) -> PathBuf {
    let to = dir.join(name);
    copy_dir(&root().join("data/sim/kyiv-rlg").join(name), &to);
    let m = to.join("dataset.toml");
    let text = std::fs::read_to_string(&m).unwrap();
    let i = text.find("imu = ").unwrap();
    let eol = i + text[i..].find('\n').unwrap() + 1;
    let new = format!(
        "{}serial = \"{SERIAL}\"\nmodel = \"{MODEL}\"\nlot = \"L-2026-06\"\n{}\n[conditions]\ndate = \"{date}\"\ntemperature_c = {TEMPERATURE}\noperator = \"I. Tester\"\nstation = \"table T-2\"\n",
        &text[..eol],
        &text[eol..]
    );
    std::fs::write(&m, new).unwrap();
    to
}

/// The Kyiv example's report (docs/report-example/regenerate.sh, without
/// the noise section) with `extra` arguments, into `cwd/out`.
fn kyiv(cwd: &Path, sweep: &Path, tumble: &Path, out: &str, extra: &[&str]) -> (PathBuf, String) {
    let o = strapcal(cwd)
        .arg("report")
        .arg("--sweep")
        .arg(sweep)
        .arg("--calibrate-on")
        .arg(tumble)
        .arg("--spec")
        .arg(spec())
        .args(extra)
        .args(["--out", out])
        .assert()
        .success()
        .get_output()
        .clone();
    (cwd.join(out), String::from_utf8(o.stderr).unwrap())
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// What every complete certificate must show, from the laboratory file
/// and the manifests (outside the code under test).
fn expected_items() -> Vec<(&'static str, &'static str)> {
    vec![
        ("7.8.2.1 a title", "Calibration certificate"),
        (
            "7.8.2.1 b laboratory",
            "Example Inertial Calibration Laboratory",
        ),
        (
            "7.8.2.1 b address",
            "12 Example Avenue, 03056 Kyiv, Ukraine",
        ),
        ("7.8.2.1 c place", "permanent laboratory, room 104"),
        ("7.8.2.1 d end mark", "End of certificate EICL-"),
        ("7.8.2.1 e customer", "Example Navigation Systems Ltd."),
        ("7.8.2.1 e contact", "quality@example.invalid"),
        ("7.8.2.1 f procedure", "heading-sweep-30, tumble-24"),
        ("7.8.2.1 f method document", "EICL-WI-07 rev. 3"),
        ("7.8.2.1 g model", MODEL),
        ("7.8.2.1 g serial", SERIAL),
        ("7.8.2.1 g condition", "as received, no visible damage"),
        ("7.8.2.1 h receipt", "2026-05-28"),
        ("7.8.2.1 i date sweep", DATE_SWEEP),
        ("7.8.2.1 i date tumble", DATE_TUMBLE),
        ("7.8.2.1 j issue", "2026-06-16"),
        (
            "7.8.2.1 l",
            "The results relate only to the item calibrated.",
        ),
        ("7.8.2.1 o authoriser", "O. Example"),
        ("7.8.2.1 o function", "Head of laboratory"),
        ("7.8.4.1 a k = 2", "coverage factor k = 2"),
        ("7.8.4.1 a 95 %", "approximately 95 %"),
        ("7.8.4.1 b temperature", TEMPERATURE),
        ("7.8.4.1 c certificate", "UA-CAL-2025/0417"),
        ("7.8.4.1 c due", "2027-01-31"),
        ("7.8.4.1 c traceable to", "national standards of Ukraine"),
        (
            "7.8.4.1 d before/after",
            "RMS latitude error over the heading sweep",
        ),
        (
            "7.8.4.1 e decision rule",
            "guarded acceptance with guard band w = U",
        ),
        ("7.8.4.1 e statement", "the specification"),
    ]
}

fn complete(cwd: &Path, extra: &[&str]) -> PathBuf {
    let sweep = with_identity(cwd, "heading-sweep-30", DATE_SWEEP);
    let tumble = with_identity(cwd, "tumble-24", DATE_TUMBLE);
    let mut args = vec!["--certificate", "--lab"];
    let lab = lab();
    args.push(lab.to_str().unwrap());
    args.extend_from_slice(extra);
    kyiv(cwd, &sweep, &tumble, "cert", &args).0
}

#[test]
fn every_item_is_in_the_html_and_the_markdown() {
    let t = tempfile::tempdir().unwrap();
    let dir = complete(t.path(), &[]);
    let c = read_json(&dir.join("certificate.json"));
    assert_eq!(c["format"], "strapcal-certificate");
    assert_eq!(
        c["missing"].as_array().unwrap().len(),
        0,
        "{:#}",
        c["missing"]
    );
    for cl in c["clauses"].as_array().unwrap() {
        assert_ne!(cl["status"], "missing", "{cl}");
    }
    // Every clause of §7.8.2.1 a–p and §7.8.4.1 a–f is accounted for.
    let clauses: Vec<&str> = c["clauses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["clause"].as_str().unwrap())
        .collect();
    for l in "abcdefghijklmnop".chars() {
        assert!(clauses.contains(&format!("7.8.2.1 {l}").as_str()), "{l}");
    }
    for l in "abcdef".chars() {
        assert!(clauses.contains(&format!("7.8.4.1 {l}").as_str()), "{l}");
    }
    let number = c["number"].as_str().unwrap();
    assert!(number.starts_with("EICL-"), "{number}");
    assert_eq!(c["number_source"], "dataset-fingerprint");
    let html = unescape(&std::fs::read_to_string(dir.join("certificate.html")).unwrap());
    let md = std::fs::read_to_string(dir.join("certificate.md"))
        .unwrap()
        .replace('\\', "");
    for (what, needle) in expected_items() {
        assert!(html.contains(needle), "HTML lacks {what}: {needle}");
        assert!(
            unescape(&md).contains(needle),
            "Markdown lacks {what}: {needle}"
        );
    }
    assert!(!html.contains("MISSING"));
    assert!(!html.contains("missing from this certificate"));
    // The number on every printed page, with page x of y (CSS margin boxes).
    assert!(html.contains(&format!("Certificate No. {number}")));
    assert!(html.contains("counter(page) \" of \" counter(pages)"));
    // No network references, no scripts: one self-contained file.
    assert!(!html.contains("<script") && !html.contains("http://") && !html.contains("https://"));
}

/// U (k = 2) beside every result: every result row of the HTML holds a
/// `± U` cell, equal to twice the calibration file's σ in display units.
#[test]
fn u_beside_every_result() {
    let t = tempfile::tempdir().unwrap();
    let dir = complete(t.path(), &[]);
    let c = read_json(&dir.join("certificate.json"));
    let cal = read_json(&dir.join("calibration.json"));
    let html = unescape(&std::fs::read_to_string(dir.join("certificate.html")).unwrap());
    let results = c["results"].as_array().unwrap();
    assert!(results.len() >= 12, "{}", results.len());
    for r in results {
        let name = r["parameter"].as_str().unwrap();
        let p = cal["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap();
        let sigma_si = p["sigma"].as_f64().unwrap();
        let value_si = p["value"].as_f64().unwrap();
        // The display factor is the ratio of the displayed to the SI value;
        // U must be 2σ in the same unit (relative 1e-12: arithmetic only).
        let k = r["value"].as_f64().unwrap() / value_si;
        let u = r["expanded_uncertainty"].as_f64().unwrap();
        assert!(
            ((u - 2.0 * sigma_si * k) / u).abs() < 1e-12,
            "{name}: U {u} vs 2σ {}",
            2.0 * sigma_si * k
        );
        assert_eq!(r["coverage_factor"], 2.0);
        let row_start = html
            .find(&format!("<tr><td>{name}</td>"))
            .unwrap_or_else(|| panic!("no row for {name}"));
        let row = &html[row_start..row_start + html[row_start..].find("</tr>").unwrap()];
        assert!(row.contains("± "), "{row}");
    }
    // Parameters the procedure does not determine are excluded, and said so.
    let excl = c["exclusions"].as_array().unwrap();
    for p in cal["parameters"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        if !results.iter().any(|r| r["parameter"] == name) {
            assert!(
                excl.iter().any(|e| e.as_str().unwrap().starts_with(name)),
                "{name} neither reported nor excluded"
            );
        }
    }
    assert!(html.contains("U (k = 2)"));
}

/// Guarded acceptance with w = U: each line's acceptance limit is the
/// limit less its U, and a line conforms exactly when |value| ≤ limit − U.
#[test]
fn conformity_follows_the_decision_rule() {
    let t = tempfile::tempdir().unwrap();
    let dir = complete(t.path(), &[]);
    let c = read_json(&dir.join("certificate.json"));
    let k = &c["conformity"];
    assert_eq!(k["decision_rule"], "guarded");
    let mut decided = 0;
    for l in k["lines"].as_array().unwrap() {
        let (Some(v), Some(u)) = (l["abs_value"].as_f64(), l["expanded_uncertainty"].as_f64())
        else {
            continue;
        };
        let limit = l["limit"].as_f64().unwrap();
        assert!((l["acceptance_limit"].as_f64().unwrap() - (limit - u)).abs() <= 1e-12 * limit);
        let expect = if v <= limit - u {
            "conforms"
        } else {
            "does not conform"
        };
        assert_eq!(l["decision"], expect, "{l}");
        decided += 1;
    }
    assert!(decided > 0);
}

/// A due date before the measurement is a warning on the certificate and
/// on stderr.
#[test]
fn an_overdue_reference_is_warned() {
    let t = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(lab())
        .unwrap()
        .replace("due = \"2027-01-31\"", "due = \"2026-05-01\"");
    let lab2 = t.path().join("lab.toml");
    std::fs::write(&lab2, text).unwrap();
    let sweep = with_identity(t.path(), "heading-sweep-30", DATE_SWEEP);
    let tumble = with_identity(t.path(), "tumble-24", DATE_TUMBLE);
    let (dir, stderr) = kyiv(
        t.path(),
        &sweep,
        &tumble,
        "cert",
        &["--certificate", "--lab", lab2.to_str().unwrap()],
    );
    assert!(
        stderr.contains("warning: the calibration of reference table T-2 was due 2026-05-01"),
        "{stderr}"
    );
    let html = std::fs::read_to_string(dir.join("certificate.html")).unwrap();
    assert!(html.contains("was due 2026-05-01 before the measurement"));
}

/// Without a laboratory file, on the shipped Kyiv datasets as they are
/// (no identity, no conditions): the missing items are listed on the first
/// page, before any section.
#[test]
fn without_lab_the_missing_items_are_listed() {
    let t = tempfile::tempdir().unwrap();
    let d = root().join("data/sim/kyiv-rlg");
    let (dir, stderr) = kyiv(
        t.path(),
        &d.join("heading-sweep-30"),
        &d.join("tumble-24"),
        "cert",
        &["--certificate"],
    );
    assert!(stderr.contains("lacks"), "{stderr}");
    let c = read_json(&dir.join("certificate.json"));
    let missing: Vec<String> = c["missing"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_string())
        .collect();
    for clause in [
        "7.8.2.1 b",
        "7.8.2.1 c",
        "7.8.2.1 e",
        "7.8.2.1 g",
        "7.8.2.1 i",
        "7.8.2.1 j",
        "7.8.2.1 o",
        "7.8.4.1 b",
        "7.8.4.1 c",
        "7.8.4.1 e",
    ] {
        assert!(
            missing
                .iter()
                .any(|m| m.starts_with(&format!("§{clause} "))),
            "{clause} not listed: {missing:?}"
        );
    }
    // Items the inputs do supply are not listed.
    for clause in ["7.8.2.1 a", "7.8.2.1 f", "7.8.2.1 m", "7.8.4.1 a"] {
        assert!(!missing
            .iter()
            .any(|m| m.starts_with(&format!("§{clause} "))));
    }
    assert!(c["number"].as_str().unwrap().starts_with("CAL-"));
    let html = unescape(&std::fs::read_to_string(dir.join("certificate.html")).unwrap());
    let block = html.find("missing from this certificate").unwrap();
    assert!(block < html.find("<section>").unwrap());
    for m in &missing {
        assert!(html[block..].contains(m.as_str()), "{m}");
    }
    let md = std::fs::read_to_string(dir.join("certificate.md")).unwrap();
    assert!(md.contains("missing from this certificate"));
    // The issue date is never the clock's.
    assert!(c["issue_date"].is_null());
}

/// The number is deterministic without a record, and the certificate's
/// files byte-identical between runs; the report's own files are those of
/// the report without --certificate (but for the command line recorded).
#[test]
fn deterministic_and_the_report_unchanged() {
    let t = tempfile::tempdir().unwrap();
    let d = root().join("data/sim/kyiv-rlg");
    let (s, c) = (d.join("heading-sweep-30"), d.join("tumble-24"));
    let lab = lab();
    let args = ["--certificate", "--lab", lab.to_str().unwrap()];
    let (a, _) = kyiv(t.path(), &s, &c, "a", &args);
    let (b, _) = kyiv(t.path(), &s, &c, "b", &args);
    let (plain, _) = kyiv(t.path(), &s, &c, "plain", &[]);
    for f in ["certificate.html", "certificate.md", "certificate.json"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between runs");
    }
    let files = |dir: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with("certificate."))
            .collect();
        v.sort();
        v
    };
    assert_eq!(files(&a), files(&plain));
    let strip = |p: &Path| -> String {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.contains(" --out ") && !l.contains("\"command_line\""))
            .collect::<Vec<_>>()
            .join("\n")
    };
    for f in files(&plain) {
        if f.ends_with(".svg") {
            assert_eq!(
                std::fs::read(a.join(&f)).unwrap(),
                std::fs::read(plain.join(&f)).unwrap()
            );
        } else {
            assert_eq!(strip(&a.join(&f)), strip(&plain.join(&f)), "{f}");
        }
    }
}

/// A bad laboratory file or issue date is exit 2 at its place.
#[test]
fn bad_lab_and_issue_date() {
    let t = tempfile::tempdir().unwrap();
    let d = root().join("data/sim/kyiv-rlg");
    let lab2 = t.path().join("lab.toml");
    std::fs::write(
        &lab2,
        "decision_rule = \"guarded\"\n[customer]\nname = \"x\"\nphone = 1\n",
    )
    .unwrap();
    let o = strapcal(t.path())
        .arg("report")
        .arg("--sweep")
        .arg(d.join("heading-sweep-30"))
        .args(["--certificate", "--lab"])
        .arg(&lab2)
        .args(["--out", "x"])
        .assert()
        .code(2)
        .get_output()
        .clone();
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("lab.toml:4:"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    let o = strapcal(t.path())
        .arg("report")
        .arg("--sweep")
        .arg(d.join("heading-sweep-30"))
        .args(["--certificate", "--issue-date", "16.06.2026", "--out", "x"])
        .assert()
        .code(2)
        .get_output()
        .clone();
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("--issue-date"), "{e}");
    assert!(!t.path().join("x").exists());
}

/// The printed certificate: every item in the PDF's text, the number and
/// "page x of y" on every page, U beside every result.
#[test]
fn every_item_and_page_x_of_y_in_the_pdf() {
    if !crate::support::pdf_tools() {
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let dir = complete(t.path(), &["--pdf"]);
    let c = read_json(&dir.join("certificate.json"));
    let number = c["number"].as_str().unwrap();
    let out = std::process::Command::new("pdftotext")
        .arg(dir.join("certificate.pdf"))
        .arg("-")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let pages: Vec<&str> = text
        .split('\u{c}')
        .filter(|p| !p.trim().is_empty())
        .collect();
    let n = pages.len();
    assert!(n >= 2, "{n} pages");
    for (i, p) in pages.iter().enumerate() {
        assert!(
            p.contains(&format!("Certificate No. {number}")),
            "page {} lacks the number",
            i + 1
        );
        assert!(
            p.contains(&format!("page {} of {n}", i + 1)),
            "page {} lacks 'page {} of {n}'",
            i + 1,
            i + 1
        );
    }
    // pdftotext breaks lines where the PDF does: compare without white space.
    let flat: String = text.split_whitespace().collect();
    for (what, needle) in expected_items() {
        let n: String = needle.split_whitespace().collect();
        assert!(flat.contains(&n), "PDF lacks {what}: {needle}");
    }
    let layout = std::process::Command::new("pdftotext")
        .arg("-layout")
        .arg(dir.join("certificate.pdf"))
        .arg("-")
        .output()
        .unwrap();
    let layout = String::from_utf8(layout.stdout).unwrap();
    for r in c["results"].as_array().unwrap() {
        let name = r["parameter"].as_str().unwrap();
        let line = layout
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no line for {name} in the PDF"));
        assert!(line.contains('±'), "{line}");
    }
    assert!(flat.contains(&format!("—Endofcertificate{number}—")));
}
