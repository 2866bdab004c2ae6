//! Publishing a report folder in one step ([`crate::io::atomic::StagedDir`]):
//! the files are written into a temporary sibling directory and renamed
//! into place, so a reader never sees half a report and a failure leaves
//! nothing behind. An existing non-empty folder is replaced only when asked
//! (`force`), and never when it is or holds an input.

use crate::error::Result;
use crate::io::atomic::StagedDir;
use std::path::Path;

/// Write a rendered report into `out` in one step: `report.html`,
/// `report.md` with its figures, `report.json`, the `extra` files (e.g. the
/// calibration fitted by the report), and with `pdf` the HTML printed by
/// headless Chromium ([`crate::report::pdf`]). With a `certificate`, also
/// `certificate.html`, `certificate.md`, `certificate.json` (and with
/// `pdf` `certificate.pdf`); without one the report's files are exactly
/// those of a report without a certificate.
///
/// # Errors
/// As [`StagedDir::new`]; I/O; printing to PDF.
pub fn write_report(
    report: &crate::report::Report,
    extra: &[(&str, &[u8])],
    out: &Path,
    inputs: &[&Path],
    force: bool,
    pdf: bool,
    certificate: Option<&crate::report::certificate::Certificate>,
) -> Result<()> {
    let sections = crate::report::layout::sections(report)?;
    let html = crate::report::html::render(report, &sections);
    let (md, figures) = crate::report::markdown::render(report, &sections);
    let json = crate::io::json::to_json(report)?;
    // A bad time limit is refused before anything is written.
    if pdf {
        crate::report::pdf::timeout()?;
    }
    let staging = StagedDir::new(out, inputs, force)?;
    staging.write("report.html", html.as_bytes())?;
    staging.write("report.md", md.as_bytes())?;
    for (name, svg) in &figures {
        staging.write(name, svg.as_bytes())?;
    }
    staging.write("report.json", json.as_bytes())?;
    for (name, bytes) in extra {
        staging.write(name, bytes)?;
    }
    if let Some(c) = certificate {
        use crate::report::certificate::{render_html, render_markdown};
        staging.write("certificate.html", render_html(c).as_bytes())?;
        staging.write("certificate.md", render_markdown(c).as_bytes())?;
        staging.write("certificate.json", crate::io::json::to_json(c)?.as_bytes())?;
    }
    if pdf {
        crate::report::pdf::print_to_pdf(
            &staging.dir().join("report.html"),
            &staging.dir().join("report.pdf"),
        )?;
        if certificate.is_some() {
            crate::report::pdf::print_to_pdf(
                &staging.dir().join("certificate.html"),
                &staging.dir().join("certificate.pdf"),
            )?;
        }
    }
    staging.publish()
}
