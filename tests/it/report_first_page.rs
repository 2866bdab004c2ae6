//! The report says what the commands say (issue 19, item 7): on its first
//! page (the summary) the misfit check, every warning and every parameter
//! not determined, as `strapcal calibrate` and `strapcal report` print them
//! on the terminal (the reference is the other command's terminal output
//! and the report's own JSON, not the rendering under test); labels that
//! match the numbers (first-order vs bias-only, the parts of Fig. 3's error
//! bars); the grade from the manifest or `--grade`; `--units`; σ without a
//! sign; drift marks that follow the legend; and the printed PDF of both
//! shipped examples on A4 and Letter: every table cell's text present
//! (`pdftotext -raw`), no word beyond the page's printable width
//! (`pdftotext -bbox`), no table or cell wider than its box in the browser.
//!
//! The browser and PDF checks need `/usr/bin/chromium` and poppler-utils
//! (`pdftotext`, `pdfinfo`); without them they print a skip notice, and
//! fail instead when `STRAPCAL_REQUIRE_CHROMIUM=1`.

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}
fn ferraris_input() -> PathBuf {
    root().join("docs/report-example/ferraris-input")
}
fn spec() -> PathBuf {
    root().join("docs/report-example/spec-example.toml")
}

fn strapcal(cwd: &Path) -> Command {
    let mut c = Command::cargo_bin("strapcal").unwrap();
    c.current_dir(cwd).env("SOURCE_DATE_EPOCH", "1781568000");
    c
}

/// The Ferraris example's command (docs/report-example/regenerate.sh)
/// with `extra` arguments, into `cwd/out`; returns the folder and stderr.
fn ferraris(cwd: &Path, out: &str, input: &Path, extra: &[&str]) -> (PathBuf, String) {
    let o = strapcal(cwd)
        .arg("report")
        .args(["--model", "full"])
        .arg("--calibrate-on")
        .arg(input)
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

/// The Kyiv example's command (docs/report-example/regenerate.sh) with
/// `extra` arguments, into `cwd/out`.
fn kyiv(cwd: &Path, out: &str, extra: &[&str]) -> PathBuf {
    let d = root().join("data/sim/kyiv-rlg");
    strapcal(cwd)
        .arg("report")
        .arg("--sweep")
        .arg(d.join("heading-sweep-30"))
        .args(["--model", "full"])
        .arg("--calibrate-on")
        .arg(d.join("tumble-24"))
        .arg("--allan")
        .arg(d.join("heading-sweep-30/steps/step-01.csv.gz"))
        .args(["--target-arcmin", "1", "--imu"])
        .arg(d.join("paper-rlg-unit11.toml"))
        .arg("--spec")
        .arg(spec())
        .args(extra)
        .args(["--out", out])
        .assert()
        .success();
    cwd.join(out)
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// HTML text with the entities of `report::html::escape` decoded.
fn html_unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// Markdown text with the backslash escapes of `report::markdown::escape`
/// removed.
fn md_unescape(s: &str) -> String {
    let mut o = String::new();
    let mut it = s.chars().peekable();
    while let Some(c) = it.next() {
        if c == '\\' && it.peek().is_some_and(|n| "|*_`[]\\".contains(*n)) {
            o.push(it.next().unwrap());
        } else {
            o.push(c);
        }
    }
    html_unescape(&o)
}

/// The first page's text: the summary section, decoded.
fn first_page(dir: &Path) -> (String, String) {
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let start = html.find("<section id=\"summary\"").unwrap();
    let end = start + html[start..].find("</section>").unwrap();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let ms = md.find("## 1. Summary").unwrap();
    let me = md.find("## 2. Provenance").unwrap();
    (html_unescape(&html[start..end]), md_unescape(&md[ms..me]))
}

/// The `warning: …` lines a command printed on stderr.
fn terminal_warnings(stderr: &str) -> Vec<String> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("warning: "))
        .filter(|l| !l.contains(" warning(s) on dataset "))
        .map(str::to_string)
        .collect()
}

#[test]
fn ferraris_first_page_shows_the_misfit_and_every_undetermined_term_calibrate_prints() {
    let d = tempfile::tempdir().unwrap();
    let (dir, report_err) = ferraris(d.path(), "r", &ferraris_input(), &[]);
    // Reference: `strapcal calibrate` on the same session and model, as
    // the terminal shows it.
    let cal = strapcal(d.path())
        .arg("calibrate")
        .arg(ferraris_input())
        .args(["--model", "full"])
        .assert()
        .success()
        .get_output()
        .clone();
    let cal_out = String::from_utf8(cal.stdout).unwrap();
    let mut warnings = terminal_warnings(&String::from_utf8(cal.stderr).unwrap());
    warnings.extend(terminal_warnings(&report_err));
    assert!(
        warnings.iter().any(|w| w.starts_with("misfit:")),
        "imucal's Ferraris session is expected to trip the misfit check: {warnings:?}"
    );
    let undetermined: Vec<&str> = cal_out
        .lines()
        .filter(|l| l.contains("not observable") || l.contains("combination only"))
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert!(!undetermined.is_empty());
    let (html, md) = first_page(&dir);
    for page in [&html, &md] {
        assert!(page.contains("Attention") && page.contains("MISFIT"));
        for w in &warnings {
            assert!(
                page.contains(w.as_str()),
                "warning not on the first page: {w}"
            );
        }
        for n in &undetermined {
            assert!(
                page.contains(&format!("Not determined: {n} ")),
                "{n} not on the first page"
            );
        }
    }
    // The JSON carries the same: misfit.flagged and the list.
    let r = json(&dir.join("report.json"));
    let a = &r["summary"]["attention"];
    assert_eq!(
        a["misfit_flagged"],
        r["calibration"]["calibrate"]["misfit"]["flagged"]
    );
    assert_eq!(a["misfit_flagged"], Value::Bool(true));
    let names: Vec<&str> = a["undetermined"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| u["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, undetermined);
}

#[test]
fn a_calibration_of_another_imu_is_a_warning_on_the_first_page() {
    let d = tempfile::tempdir().unwrap();
    // The shipped Kyiv calibration, claimed for another IMU.
    let mut cal = json(&root().join("data/calibrations/kyiv-rlg-tumble-24-full.json"));
    cal["imu"] = Value::String("another unit".into());
    let other = d.path().join("other.json");
    std::fs::write(&other, serde_json::to_string_pretty(&cal).unwrap()).unwrap();
    let o = strapcal(d.path())
        .arg("report")
        .arg("--sweep")
        .arg(root().join("data/sim/kyiv-rlg/heading-sweep-30"))
        .arg("--calibration")
        .arg(&other)
        .args(["--out", "r"])
        .assert()
        .success()
        .get_output()
        .clone();
    let warnings = terminal_warnings(&String::from_utf8(o.stderr).unwrap());
    assert!(!warnings.is_empty(), "the identity check should warn");
    let (html, md) = first_page(&d.path().join("r"));
    for w in &warnings {
        // The terminal adds how to silence it.
        let w = w.trim_end_matches(" (--allow-other-imu accepts it)");
        assert!(html.contains(w) && md.contains(w), "{w}");
    }
    assert!(html.contains("Misfit check: not run"));
    // As `strapcal sweep --json`, the sweep document carries it too.
    let r = json(&d.path().join("r/report.json"));
    assert!(!r["sweep"]["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn kyiv_labels_match_the_numbers() {
    let d = tempfile::tempdir().unwrap();
    let dir = kyiv(d.path(), "r", &[]);
    let r = json(&dir.join("report.json"));
    let (html, md) = first_page(&dir);
    let implied = &r["sweep"]["harmonic_before"]["implied"];
    let mg = format!(
        "{:.4}",
        implied["horizontal_accel_bias_mg"].as_f64().unwrap()
    );
    assert_eq!(
        r["summary"]["implied_basis"], implied["basis"],
        "the summary's basis is the sweep's"
    );
    assert_eq!(implied["basis"], "first-order-model");
    for page in [&html, &md] {
        // The figure quoted is the first-order one and says so.
        let line = page
            .lines()
            .find(|l| l.contains("Horizontal accelerometer bias it implies"))
            .unwrap();
        assert!(line.contains("first-order model"), "{line}");
        assert!(!line.contains("bias-only"), "{line}");
        assert!(line.contains(&mg), "{line}");
        // Fig. 3's caption names the parts of the error bars: the after
        // σ of report.json are noise ⊕ calibration ⊕ the biases' drift
        // (the example's --imu gives the noise model).
        assert!(
            page.contains("Error bars ±1σ: before, the noise"),
            "caption"
        );
        assert!(page.contains("the root-sum-square of that noise and the calibration's σ"));
        assert!(page
            .contains("The after σ also include the biases' drift since the calibration session"));
        assert!(page.contains("Misfit check passed"));
        assert!(page.contains("Every parameter of the calibration is determined."));
    }
    assert_eq!(r["sweep"]["after_sigma"], "noise-and-calibration");
    for p in r["sweep"]["positions"].as_array().unwrap() {
        let (t, n, c) = (
            p["sigma_after_arcmin"].as_f64().unwrap(),
            p["sigma_after_noise_arcmin"].as_f64().unwrap(),
            p["sigma_after_calibration_arcmin"].as_f64().unwrap(),
        );
        let d = p["sigma_after_drift_arcmin"].as_f64().unwrap();
        assert!((t - n.hypot(c).hypot(d)).abs() < 1e-12 * t.max(1.0));
    }
    // Drift marks follow the legend: a drift ratio above 5 (the legend's
    // threshold, docs/dataset.md) is never marked ok.
    let steps: Vec<&Value> = r["data_quality"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|q| q["steps"].as_array().unwrap())
        .collect();
    let high: Vec<&&Value> = steps
        .iter()
        .filter(|s| s["drift_ratio_max"].as_f64().is_some_and(|v| v > 5.0))
        .collect();
    assert!(
        !high.is_empty(),
        "the Kyiv sweep has steps with ratios 5.6–8.7"
    );
    for s in high {
        assert_ne!(s["mark"], "ok", "{}", s["label"]);
    }
    let full = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(full.contains("drift (drift ratio above 5"));
}

/// The parameter rows of the Markdown report: name → (value, σ, unit, status).
fn md_parameters(dir: &Path) -> Vec<(String, String, String, String, String)> {
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let start = md
        .find("| parameter | value | 1σ | unit | status |")
        .unwrap();
    md[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let c: Vec<String> = l
                .trim_matches('|')
                .split(" | ")
                .map(|s| md_unescape(s.trim()))
                .collect();
            (
                c[0].clone(),
                c[1].clone(),
                c[2].clone(),
                c[3].clone(),
                c[4].clone(),
            )
        })
        .collect()
}

#[test]
fn units_and_unsigned_sigma_as_calibrate_prints_them() {
    let d = tempfile::tempdir().unwrap();
    for units in ["nav", "mems", "auto"] {
        let (dir, _) = ferraris(d.path(), units, &ferraris_input(), &["--units", units]);
        let rows = md_parameters(&dir);
        // Reference: `strapcal calibrate --units` on the same session.
        let out = strapcal(d.path())
            .arg("calibrate")
            .arg(ferraris_input())
            .args(["--model", "full", "--units", units])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        let text = String::from_utf8(out).unwrap();
        let mut compared = 0;
        for l in text.lines() {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() != 4 || !(f[0].starts_with("gyro.") || f[0].starts_with("accel.")) {
                continue;
            }
            let row = rows.iter().find(|r| r.0 == f[0]).unwrap();
            assert_eq!(row.1, f[1], "{units} {} value", f[0]);
            // σ without a sign (calibrate's text prints it with one).
            assert_eq!(row.2, f[2].trim_start_matches('+'), "{units} {} σ", f[0]);
            assert_eq!(row.3, f[3], "{units} {} unit", f[0]);
            compared += 1;
        }
        assert!(compared >= 12, "{units}: {compared} rows compared");
        for r in &rows {
            assert!(!r.2.starts_with('+') && !r.2.starts_with('-'), "{r:?}");
        }
        let unit_of = |n: &str| rows.iter().find(|r| r.0 == n).unwrap().3.clone();
        let expected = match units {
            "nav" => ("deg/h", "ppm"),
            // imucal's consumer MEMS: auto decides by magnitude (0.6 °/s).
            _ => ("deg/s", "%"),
        };
        assert_eq!(unit_of("gyro.bias.x"), expected.0, "{units}");
        assert_eq!(unit_of("accel.scale.x"), expected.1, "{units}");
        assert_eq!(
            json(&dir.join("report.json"))["parameter_units"],
            if units == "nav" { "nav" } else { "mems" }
        );
    }
}

#[test]
fn grade_comes_from_the_manifest_or_the_flag() {
    let d = tempfile::tempdir().unwrap();
    // Without either: said so.
    let (dir, _) = ferraris(d.path(), "none", &ferraris_input(), &[]);
    let r = json(&dir.join("report.json"));
    assert!(r["provenance"]["grade"].is_null());
    // The manifest's imu_grade (a copy of the Ferraris input with it).
    let input = d.path().join("input");
    std::fs::create_dir_all(&input).unwrap();
    for e in std::fs::read_dir(ferraris_input()).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), input.join(e.file_name())).unwrap();
    }
    let manifest = std::fs::read_to_string(input.join("dataset.toml")).unwrap();
    let manifest = manifest.replace(
        "imu = \"imucal example\"\n",
        "imu = \"imucal example\"\nimu_grade = \"consumer\"\n",
    );
    assert!(manifest.contains("imu_grade"));
    std::fs::write(input.join("dataset.toml"), manifest).unwrap();
    let (dir, _) = ferraris(d.path(), "manifest", &input, &[]);
    let r = json(&dir.join("report.json"));
    assert_eq!(r["provenance"]["grade"], "consumer");
    assert_eq!(r["provenance"]["grade_source"], "manifest imu_grade");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("| Grade | consumer (manifest imu\\_grade) |"));
    // --grade overrides the manifest.
    let (dir, _) = ferraris(d.path(), "flag", &input, &["--grade", "industrial"]);
    let r = json(&dir.join("report.json"));
    assert_eq!(r["provenance"]["grade"], "industrial");
    assert_eq!(r["provenance"]["grade_source"], "--grade");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("<td>industrial (--grade)</td>"));
}

// ---- the printed report (Chromium, poppler-utils) ----

fn tools() -> Option<PathBuf> {
    let chromium = Path::new("/usr/bin/chromium");
    let poppler = |t: &str| {
        std::process::Command::new(t)
            .arg("-v")
            .output()
            .is_ok_and(|o| o.status.success() || !o.stderr.is_empty())
    };
    if chromium.is_file() && poppler("pdftotext") && poppler("pdfinfo") {
        return Some(chromium.to_path_buf());
    }
    if std::env::var("STRAPCAL_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
        panic!("STRAPCAL_REQUIRE_CHROMIUM=1 but /usr/bin/chromium or poppler-utils (pdftotext, pdfinfo) is absent (apt-get install -y chromium poppler-utils)");
    }
    eprintln!("skipping: /usr/bin/chromium or pdftotext/pdfinfo not found (set STRAPCAL_REQUIRE_CHROMIUM=1 to fail instead)");
    None
}

fn run(cmd: &str, args: &[&str]) -> String {
    let o = std::process::Command::new(cmd).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{cmd}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Every `<td>`/`<th>` of the HTML outside the inline SVGs, decoded.
fn html_cells(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<svg") {
        scan_cells(&rest[..i], &mut out);
        rest = &rest[i + rest[i..].find("</svg>").unwrap() + 6..];
    }
    scan_cells(rest, &mut out);
    out
}

fn scan_cells(s: &str, out: &mut Vec<String>) {
    let mut rest = s;
    loop {
        let td = rest.find("<td");
        let th = rest.find("<th");
        let Some(i) = [td, th].into_iter().flatten().min() else {
            return;
        };
        let after = &rest[i + 3..];
        // `<thead>` is not a cell.
        if !(after.starts_with('>') || after.starts_with(' ')) {
            rest = after;
            continue;
        }
        let open = after.find('>').unwrap();
        let body = &after[open + 1..];
        let close = body.find("</t").unwrap();
        out.push(html_unescape(&body[..close]));
        rest = &body[close..];
    }
}

fn squeeze(s: &str) -> String {
    s.chars().filter(|c| !c.is_whitespace()).collect()
}

/// Page size (pt) of every page, from `pdfinfo -f 1 -l N`.
fn page_sizes(pdf: &str) -> Vec<(f64, f64)> {
    let info = run("pdfinfo", &["-f", "1", "-l", "9999", pdf]);
    info.lines()
        .filter(|l| l.starts_with("Page") && l.contains(" size:"))
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .filter_map(|w| w.parse().ok())
                .collect();
            (v[1], v[2])
        })
        .collect()
}

/// Words beyond the printable width: `(page, word, xMin, xMax)` from
/// `pdftotext -bbox` (PDF points, 72 per inch).
fn words_outside(pdf: &str, margin_pt: f64) -> Vec<(usize, String, f64, f64)> {
    let xml = run("pdftotext", &["-bbox", pdf, "-"]);
    let mut out = Vec::new();
    for (k, page) in xml.split("<page ").skip(1).enumerate() {
        let attr = |s: &str, key: &str| -> f64 {
            let i = s.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
            s[i..i + s[i..].find('"').unwrap()].parse().unwrap()
        };
        let width = attr(page, "width");
        for w in page.split("<word ").skip(1) {
            let (x0, x1) = (attr(w, "xMin"), attr(w, "xMax"));
            let text = &w[w.find('>').unwrap() + 1..w.find("</word>").unwrap()];
            // Half a point of slack for glyph side bearings.
            if x1 > width - margin_pt + 0.5 || x0 < margin_pt - 0.5 {
                out.push((k + 1, text.to_string(), x0, x1));
            }
        }
    }
    out
}

#[test]
fn both_shipped_examples_print_without_clipping_on_a4_and_letter() {
    if tools().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    // ISO 216 A4 210 × 297 mm, Letter 8.5 × 11 in; 72 pt per inch.
    let pt = |mm: f64| mm / 25.4 * 72.0;
    let margin = pt(strapcal::report::paper::MARGIN_X_MM);
    for (paper, w_mm, h_mm) in [("a4", 210.0, 297.0), ("letter", 215.9, 279.4)] {
        let dirs = [
            (
                "kyiv",
                kyiv(
                    d.path(),
                    &format!("kyiv-{paper}"),
                    &["--pdf", "--paper", paper],
                ),
            ),
            (
                "ferraris",
                ferraris(
                    d.path(),
                    &format!("ferraris-{paper}"),
                    &ferraris_input(),
                    &["--pdf", "--paper", paper],
                )
                .0,
            ),
        ];
        for (name, dir) in dirs {
            let pdf = dir.join("report.pdf");
            let pdf = pdf.to_str().unwrap();
            let sizes = page_sizes(pdf);
            assert!(sizes.len() >= 5, "{name} {paper}: {} pages", sizes.len());
            for (w, h) in &sizes {
                assert!(
                    (w - pt(w_mm)).abs() < 1.0 && (h - pt(h_mm)).abs() < 1.0,
                    "{name} {paper}: page {w} × {h} pt"
                );
            }
            let outside = words_outside(pdf, margin);
            assert!(
                outside.is_empty(),
                "{name} {paper}: words beyond the margins: {:?}",
                &outside[..outside.len().min(5)]
            );
            // Every cell's text is in the PDF, in the order of the
            // content stream (`-raw`), whitespace aside (cells wrap).
            let text = squeeze(&run("pdftotext", &["-raw", pdf, "-"]));
            let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
            let cells = html_cells(&html);
            assert!(cells.len() > 100, "{name}: {} cells", cells.len());
            let missing: Vec<&String> = cells
                .iter()
                .filter(|c| !text.contains(&squeeze(c)))
                .collect();
            assert!(
                missing.is_empty(),
                "{name} {paper}: {} cells not in the PDF text, e.g. {:?}",
                missing.len(),
                &missing[..missing.len().min(5)]
            );
            // The first page carries the Attention block.
            let page1 = run("pdftotext", &["-f", "1", "-l", "1", pdf, "-"]);
            assert!(page1.contains("Attention"), "{name} {paper}");
            if name == "ferraris" {
                assert!(page1.contains("MISFIT") && page1.contains("table.tilt.y"));
            } else {
                assert!(page1.contains("Misfit check passed"));
                // Fig. 3 still fits under it (docs/report.md: the first
                // page shows the result).
                assert!(page1.contains("Latitude error vs heading"), "{paper}");
            }
        }
    }
}

#[test]
fn no_table_or_cell_is_wider_than_the_printable_width_in_the_browser() {
    let Some(chromium) = tools() else { return };
    let d = tempfile::tempdir().unwrap();
    let dirs = [
        kyiv(d.path(), "kyiv", &[]),
        ferraris(d.path(), "ferraris", &ferraris_input(), &[]).0,
    ];
    for dir in dirs {
        for (paper, width_mm) in [("a4", 210.0 - 24.0), ("letter", 215.9 - 24.0)] {
            // The report as printed: body as wide as the page between its
            // margins, the print font size; a probe script (added to a
            // copy only: the report itself carries no script) writes every
            // table and cell wider than its box into the DOM.
            let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
            let probe = format!(
                r#"<style>body {{ max-width: none !important; width: {width_mm}mm; margin: 0 !important; padding: 0 !important; font-size: 9.5pt; }}</style>
<script>
addEventListener('load', () => {{
  const bad = [];
  const body = document.body.getBoundingClientRect().width;
  for (const t of document.querySelectorAll('table')) {{
    if (t.getBoundingClientRect().width > body + 0.5) bad.push('table ' + t.getBoundingClientRect().width + ' > ' + body);
    for (const c of t.querySelectorAll('td, th')) {{
      if (c.scrollWidth > c.clientWidth + 1) bad.push('cell "' + c.textContent.slice(0, 40) + '" ' + c.scrollWidth + ' > ' + c.clientWidth);
    }}
  }}
  const p = document.createElement('pre');
  p.id = 'probe';
  p.textContent = bad.length + ' overflowing: ' + bad.join(' | ');
  document.body.appendChild(p);
}});
</script>
</body>"#
            );
            let page = dir.join(format!("probe-{paper}.html"));
            std::fs::write(&page, html.replace("</body>", &probe)).unwrap();
            let profile = tempfile::tempdir_in(d.path()).unwrap();
            let url = strapcal::report::pdf::file_url(&std::fs::canonicalize(&page).unwrap());
            let out = strapcal::report::pdf::headless_command(&chromium, profile.path())
                .args(["--dump-dom", "--window-size=1200,1600"])
                .arg(url)
                .output()
                .unwrap();
            assert!(out.status.success());
            let dom = String::from_utf8(out.stdout).unwrap();
            let i = dom.find("<pre id=\"probe\">").expect("the probe ran") + 16;
            let j = i + dom[i..].find("</pre>").unwrap();
            assert_eq!(&dom[i..j], "0 overflowing: ", "{} {paper}", dir.display());
        }
    }
}
