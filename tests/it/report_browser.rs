//! The Kyiv report rendered by a real browser (headless Chromium, fresh
//! empty profile, no network services): a screenshot that is not blank,
//! `strapcal report --pdf` giving a PDF of several pages, and the DOM
//! Chromium builds containing every headline number of report.json.
//! Runs only when `/usr/bin/chromium` exists; otherwise prints a skip
//! notice — and fails instead when `STRAPCAL_REQUIRE_CHROMIUM=1` (CI).

use crate::support::root;
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn chromium() -> Option<PathBuf> {
    let p = Path::new("/usr/bin/chromium");
    if p.is_file() {
        return Some(p.to_path_buf());
    }
    if std::env::var("STRAPCAL_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
        panic!("STRAPCAL_REQUIRE_CHROMIUM=1 but /usr/bin/chromium is absent (apt-get install -y chromium)");
    }
    eprintln!(
        "skipping: /usr/bin/chromium not found (set STRAPCAL_REQUIRE_CHROMIUM=1 to fail instead)"
    );
    None
}

fn report(cwd: &Path, pdf: bool) -> PathBuf {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.current_dir(cwd)
        .env("SOURCE_DATE_EPOCH", "1781568000")
        .arg("report")
        .arg("--sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .args(["--model", "full"])
        .arg("--calibrate-on")
        .arg(root().join("data/sim/kyiv-rlg/tumble-24"))
        .args(["--out", "r"]);
    if pdf {
        c.arg("--pdf");
    }
    c.assert().success();
    cwd.join("r")
}

/// Run headless Chromium with the report's flags and a fresh profile.
fn headless(chromium: &Path, work: &Path, extra: &[String], html: &Path) -> std::process::Output {
    let profile = tempfile::tempdir_in(work).unwrap();
    let url = strapcal::report::pdf::file_url(&std::fs::canonicalize(html).unwrap());
    let out = strapcal::report::pdf::headless_command(chromium, profile.path())
        .args(extra)
        .arg(url)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn screenshot_is_not_blank() {
    let Some(chromium) = chromium() else { return };
    let d = tempfile::tempdir().unwrap();
    let dir = report(d.path(), false);
    let png = d.path().join("shot.png");
    headless(
        &chromium,
        d.path(),
        &[
            format!("--screenshot={}", png.display()),
            "--window-size=1000,1400".into(),
            "--hide-scrollbars".into(),
        ],
        &dir.join("report.html"),
    );
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().expect("a decodable frame size")];
    let info = reader.next_frame(&mut buf).unwrap();
    let bytes = &buf[..info.buffer_size()];
    assert!(info.width >= 800 && info.height >= 1000);
    // Luminance variance: a blank (all-white) page has 0; text and tables
    // on white give thousands.
    let ch = info.color_type.samples();
    let lum: Vec<f64> = bytes
        .chunks(ch)
        .map(|p| {
            f64::from(p[0]) * 0.299 + f64::from(p[1 % ch]) * 0.587 + f64::from(p[2 % ch]) * 0.114
        })
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let var = lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lum.len() as f64;
    assert!(var > 100.0, "variance {var}");
    let dark = lum.iter().filter(|&&v| v < 100.0).count() as f64 / lum.len() as f64;
    assert!(dark > 0.005, "dark fraction {dark}");
}

#[test]
fn pdf_has_several_pages() {
    if chromium().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let dir = report(d.path(), true);
    let pdf = std::fs::read(dir.join("report.pdf")).unwrap();
    assert!(pdf.starts_with(b"%PDF-"));
    let count = |pat: &[u8]| pdf.windows(pat.len()).filter(|w| *w == pat).count();
    // Page objects: `/Type /Page` minus the page-tree nodes `/Type /Pages`.
    let pages = count(b"/Type /Page") - count(b"/Type /Pages");
    // Five sections, each starting a page; the data-quality tables run longer.
    assert!(pages >= 5, "{pages} pages");
    // No leftovers of the print (profile folder) in the published report.
    assert!(!dir.join(".chromium-profile").exists());
}

#[test]
fn dom_holds_the_headline_numbers() {
    let Some(chromium) = chromium() else { return };
    let d = tempfile::tempdir().unwrap();
    let dir = report(d.path(), false);
    let out = headless(
        &chromium,
        d.path(),
        &["--dump-dom".into()],
        &dir.join("report.html"),
    );
    let dom = String::from_utf8(out.stdout).unwrap();
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let s = &report["summary"];
    for (k, dec) in [
        ("rms_before_arcmin", 3),
        ("rms_after_arcmin", 3),
        ("noise_sigma_rms_arcmin", 3),
        ("harmonic_amplitude_before_arcmin", 3),
        ("implied_horizontal_accel_bias_mg", 4),
        ("harmonic_amplitude_after_arcmin", 3),
    ] {
        let n = format!("{:.*}", dec, s[k].as_f64().unwrap());
        assert!(
            dom.contains(&format!("<td>{n}")),
            "{k} = {n} not in the DOM"
        );
    }
    assert!(dom.contains("1. Summary") && dom.contains("5. Latitude error versus heading"));
}
