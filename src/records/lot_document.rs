//! The lot report as a document, through the report's machinery: the
//! [`LotReport`] laid out as report sections ([`crate::report::layout`]
//! blocks), rendered by the report's HTML page (`lot.html`, one
//! self-contained file, every user string escaped) and Markdown
//! (`lot.md`, the figures beside it), with one histogram per parameter
//! ([`crate::plot::histogram`]: its bins, the specification limits LSL =
//! −L and USL = +L and the mean), `lot.json`, and with `pdf` the HTML
//! printed by headless Chromium ([`crate::report::pdf::print_to_pdf`]).
//! Everything is published in one step through
//! [`crate::io::atomic::StagedDir`]. Values are shown in the
//! specification's units ([`super::history::display_unit`]); the JSON
//! stays SI.

use super::history::{display_unit, FLAG_Z};
use super::lot::{LotParameter, LotReport, ROBUST_Z_MAX};
use crate::error::Result;
use crate::io::atomic::StagedDir;
use crate::io::number_format::{fixed, fixed_opt, fixed_signed, signed, signed_opt};
use crate::plot::histogram::Histogram;
use crate::report::layout::{Block, Section, Table};
use crate::report::Paper;
use std::path::Path;

/// The file name of a parameter's histogram (`hist-gyro.bias.x.svg`).
pub fn histogram_file(p: &LotParameter) -> String {
    let safe: String = p
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("hist-{safe}.svg")
}

/// The histogram figure of one parameter, in display units.
pub fn histogram(lot: &str, p: &LotParameter) -> Histogram {
    let (k, unit) = display_unit(&p.name, &p.unit);
    Histogram {
        title: format!("{} — lot {lot}, {} unit(s)", p.name, p.n),
        x_label: format!("{} ({unit})", p.name),
        edges: p.histogram.edges.iter().map(|e| e * k).collect(),
        counts: p.histogram.counts.clone(),
        limits: p.limit.map(|l| (-l * k, l * k)),
        mean: p.mean * k,
    }
}

fn cell(v: Option<f64>, k: f64) -> String {
    signed_opt(v.map(|x| x * k))
}

fn table(headers: &[&str], numeric: &[bool], rows: Vec<Vec<String>>) -> Block {
    Block::Table(Table {
        headers: headers.iter().map(|s| s.to_string()).collect(),
        numeric: numeric.to_vec(),
        rows,
    })
}

/// The lot report's sections: summary with the yield and the decision
/// rule, the units with their verdicts, the parameters (mean, SD, limit,
/// Cp, Cpk) with one histogram each, outliers and moved units.
///
/// # Errors
/// A histogram that cannot be drawn.
pub fn sections(r: &LotReport) -> Result<Vec<Section>> {
    Ok(vec![
        Section {
            id: "summary",
            title: "1 Summary".into(),
            blocks: summary_blocks(r),
        },
        Section {
            id: "units",
            title: "2 Units".into(),
            blocks: vec![units_table(r)],
        },
        Section {
            id: "parameters",
            title: "3 Parameters".into(),
            blocks: parameter_blocks(r)?,
        },
        Section {
            id: "outliers",
            title: "4 Outliers and moved units".into(),
            blocks: outlier_blocks(r),
        },
    ])
}

/// 1: the lot, its yield and decision rule, and how the statistics are
/// made (Montgomery 2013, §8.3; Iglewicz & Hoaglin 1993).
fn summary_blocks(r: &LotReport) -> Vec<Block> {
    let mut summary = vec![
        Block::KeyValues(vec![
            ("Lot".into(), r.lot.clone()),
            ("Units".into(), r.units.len().to_string()),
            ("Passed".into(), r.passed.to_string()),
            (
                "Yield".into(),
                format!(
                    "{} of {} ({} %)",
                    r.passed,
                    r.units.len(),
                    fixed(100.0 * r.yield_fraction, 1)
                ),
            ),
            ("Decision rule".into(), r.decision_rule.clone()),
        ]),
        Block::Para(format!(
            "Per parameter: mean and sample standard deviation over the lot's last calibrations; with a specification limit L (|x| ≤ L): Cp = 2L/(6s), Cpk = min(L − x̄, x̄ + L)/(3s), over one lot's overall spread, i.e. Pp/Ppk in AIAG terms (Montgomery 2013, §8.3). Outliers: robust z = 0.6745 (x − median)/MAD beyond ±{ROBUST_Z_MAX} (Iglewicz & Hoaglin 1993). Moved: the last change of a unit's parameter had |z| > {FLAG_Z}."
        )),
    ];
    if r.spec.is_none() {
        summary.push(Block::Para(
            "No specification was given: no limits are drawn and no Cp/Cpk is computed.".into(),
        ));
    }
    summary
}

/// 2: every unit with its verdict, the parameters that failed and moved.
fn units_table(r: &LotReport) -> Block {
    table(
        &[
            "serial",
            "record",
            "calibrations",
            "verdict",
            "failed",
            "moved",
        ],
        &[false, true, true, false, false, false],
        r.units
            .iter()
            .map(|u| {
                vec![
                    u.serial.clone(),
                    u.record_id.to_string(),
                    u.calibrations.to_string(),
                    u.verdict.clone(),
                    u.failed.join(", "),
                    u.moved.join(", "),
                ]
            })
            .collect(),
    )
}

/// 3: the parameter table (mean, SD, limit, Cp, Cpk) and one histogram per
/// parameter with its specification limits.
///
/// # Errors
/// A histogram that cannot be drawn.
fn parameter_blocks(r: &LotReport) -> Result<Vec<Block>> {
    let mut rows = Vec::new();
    for p in &r.parameters {
        let (k, unit) = display_unit(&p.name, &p.unit);
        rows.push(vec![
            p.name.clone(),
            unit,
            p.n.to_string(),
            cell(Some(p.mean), k),
            cell(p.sd, k),
            cell(p.limit, k),
            fixed_opt(p.cp, 3),
            fixed_opt(p.cpk, 3),
        ]);
    }
    let mut params = vec![table(
        &[
            "parameter",
            "unit",
            "n",
            "mean",
            "SD",
            "limit L",
            "Cp",
            "Cpk",
        ],
        &[false, false, true, true, true, true, true, true],
        rows,
    )];
    for p in &r.parameters {
        let (k, unit) = display_unit(&p.name, &p.unit);
        let svg = crate::plot::render_svg(&histogram(&r.lot, p))?;
        let limits = p.limit.map_or("no specification limit".to_string(), |l| {
            format!(
                "specification limits LSL {} and USL {} {unit}",
                signed(-l * k),
                signed(l * k)
            )
        });
        params.push(Block::Heading(p.name.clone()));
        params.push(Block::Figure {
            file: histogram_file(p),
            svg,
            caption: format!(
                "{}: {} unit(s) in {} bins (Sturges), mean {} {unit}, SD {} {unit}; {limits} (red).",
                p.name,
                p.n,
                p.histogram.counts.len(),
                signed(p.mean * k),
                signed_opt(p.sd.map(|s| s * k)),
            ),
        });
    }
    Ok(params)
}

/// 4: the outliers by robust z and the units whose last calibration moved.
fn outlier_blocks(r: &LotReport) -> Vec<Block> {
    let mut notes = Vec::new();
    for p in &r.parameters {
        for (serial, z) in &p.outliers {
            notes.push(format!(
                "{}: {serial} is an outlier (robust z {z})",
                p.name,
                z = fixed_signed(*z, 2)
            ));
        }
    }
    let outliers = if notes.is_empty() {
        Block::Para(format!("No unit has |robust z| > {ROBUST_Z_MAX}."))
    } else {
        Block::List(notes)
    };
    let moved: Vec<String> = r
        .units
        .iter()
        .filter(|u| !u.moved.is_empty())
        .map(|u| format!("{}: {}", u.serial, u.moved.join(", ")))
        .collect();
    let moved = if moved.is_empty() {
        Block::Para("No unit's last calibration moved significantly from its previous one.".into())
    } else {
        Block::List(moved)
    };
    vec![
        Block::Heading("Outliers".into()),
        outliers,
        Block::Heading("Moved since the previous calibration".into()),
        moved,
    ]
}

fn title(r: &LotReport) -> String {
    format!("Lot report — {}", r.lot)
}

fn subtitle(r: &LotReport) -> String {
    format!(
        "strapcal {} · lot {} · {} unit(s) · yield {} of {}",
        env!("CARGO_PKG_VERSION"),
        r.lot,
        r.units.len(),
        r.passed,
        r.units.len()
    )
}

/// Write the lot report into `out` in one step: `lot.html`, `lot.md`
/// with its histograms (`hist-*.svg`), `lot.json`, and with `pdf`
/// `lot.pdf` printed by headless Chromium. Returns the file names written.
///
/// # Errors
/// As [`StagedDir::new`]; I/O; drawing; printing to PDF.
pub fn write_lot_report(
    r: &LotReport,
    out: &Path,
    inputs: &[&Path],
    force: bool,
    pdf: bool,
    paper: Paper,
) -> Result<Vec<String>> {
    let sections = sections(r)?;
    let page = crate::report::html::render_page(
        &title(r),
        &subtitle(r),
        env!("CARGO_PKG_VERSION"),
        paper,
        &sections,
    );
    let (md, figures) = crate::report::markdown::render_page(&title(r), &subtitle(r), &sections);
    let json = crate::io::json::to_json(r)?;
    if pdf {
        crate::report::pdf::timeout()?;
    }
    let staging = StagedDir::new(out, inputs, force)?;
    let mut names = vec!["lot.html".to_string(), "lot.md".into(), "lot.json".into()];
    staging.write("lot.html", page.as_bytes())?;
    staging.write("lot.md", md.as_bytes())?;
    staging.write("lot.json", json.as_bytes())?;
    for (name, svg) in &figures {
        staging.write(name, svg.as_bytes())?;
        names.push(name.clone());
    }
    if pdf {
        crate::report::pdf::print_to_pdf(
            &staging.dir().join("lot.html"),
            &staging.dir().join("lot.pdf"),
        )?;
        names.push("lot.pdf".into());
    }
    staging.publish()?;
    Ok(names)
}
