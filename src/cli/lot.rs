//! `strapcal lot LOT`: the lot report from the records — every unit with
//! its verdict, the yield with the decision rule, per parameter mean, SD,
//! Cp/Cpk against the specification, robust-z outliers, units that moved
//! (`strapcal::records::lot`). `--out DIR` writes the lot report through
//! the report's machinery (`strapcal::records::lot_document`): `lot.html`,
//! `lot.md` with one histogram per parameter (`hist-*.svg`, the limits
//! drawn), `lot.json` and with `--pdf` `lot.pdf`, atomically; `--json`
//! prints the document (SI).

use std::path::PathBuf;
use strapcal::error::{Error, Location, Result};
use strapcal::records::lot::{lot_report, markdown, DecisionRule};
use strapcal::records::Filter;
use strapcal::report::spec::Spec;

/// Arguments of `strapcal lot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The lot's name (manifest `lot`).
    pub lot: String,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
    /// A specification (TOML, as for `report --spec`): limits of the verdicts and of Cp/Cpk.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Decision rule: simple (|x| ≤ L) or guarded (|x| + U ≤ L, U = 2σ; ILAC-G8).
    #[arg(long, default_value = "simple")]
    pub decision: DecisionRule,
    /// Write lot.html, lot.md, lot.json and the histograms into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also print lot.html to lot.pdf with headless Chromium (needs --out).
    #[arg(long, requires = "out")]
    pub pdf: bool,
    /// Paper of the printed lot report: a4 or letter.
    #[arg(long, default_value = "a4")]
    pub paper: strapcal::report::Paper,
    /// Replace a non-empty --out folder.
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Run `strapcal lot`.
pub fn run(a: &Args) -> Result<()> {
    if a.pdf {
        strapcal::report::pdf::require_chromium()?;
    }
    let spec = a.spec.as_deref().map(Spec::from_path).transpose()?;
    let t = a.db.target()?;
    let mut s = strapcal::records::open(&t)?;
    let records = s.list(&Filter {
        lot: Some(a.lot.clone()),
        command: Some("calibrate".into()),
        ..Filter::default()
    })?;
    if records.is_empty() {
        return Err(Error::input(
            Location::argument("lot"),
            format!(
                "no calibration of lot '{}' is recorded in {}",
                a.lot,
                t.display()
            ),
        ));
    }
    let r = lot_report(&a.lot, &records, spec.as_ref(), a.decision);
    if let Some(out) = &a.out {
        let inputs: Vec<&std::path::Path> = a.spec.iter().map(|p| p.as_path()).collect();
        let names = strapcal::records::lot_document::write_lot_report(
            &r, out, &inputs, a.force, a.pdf, a.paper,
        )?;
        crate::cli::output::warn_line(&format!("wrote {}: {}", out.display(), names.join(", ")));
    }
    crate::cli::output::emit(&r, a.json, crate::cli::output::KeyOrder::Declared, markdown)
}
