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
/// headless Chromium ([`crate::report::pdf`]).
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
    if pdf {
        crate::report::pdf::print_to_pdf(
            &staging.dir().join("report.html"),
            &staging.dir().join("report.pdf"),
        )?;
    }
    staging.publish()
}
