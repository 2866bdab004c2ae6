//! `strapcal history SERIAL`: every recorded calibration of one unit in
//! time order; per parameter the value with U (k = 2), the change between
//! consecutive calibrations, z = Δ/√(σ₁² + σ₂²), drift per year, and a
//! flag when |z| > 3 or, with `--spec`, when |Δ| exceeds the
//! specification's stability limit (`strapcal::records::history`);
//! `--plot FILE` one panel per parameter group (SVG or PNG by extension).
//! `--json` the document (SI).

use std::path::PathBuf;
use strapcal::error::{Error, Location, Result};
use strapcal::io::number_format::{exponent, exponent_signed, fixed_signed};
use strapcal::records::history::{figure, history_with, History};
use strapcal::records::Filter;
use strapcal::report::spec::Spec;

/// Arguments of `strapcal history`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The unit's serial.
    pub serial: String,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
    /// A specification (TOML, as for `report --spec`): its stability limits
    /// (`bias_stability_deg_h`, `bias_stability_mg`, `scale_stability_ppm`,
    /// `misalignment_stability_arcsec`) flag a change beyond them.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Plot value ± U (k = 2) against the date, one panel per parameter
    /// group, flagged changes ringed (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Replace output files that already exist (without it an existing
    /// output is refused).
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Run `strapcal history`.
pub fn run(a: &Args) -> Result<()> {
    let format = a
        .plot
        .as_deref()
        .map(|p| strapcal::plot::format_of(p, "plot"))
        .transpose()?;
    let spec = a.spec.as_deref().map(Spec::from_path).transpose()?;
    let t = a.db.target()?;
    let mut s = strapcal::records::open(&t)?;
    let records = s.list(&Filter {
        serial: Some(a.serial.clone()),
        command: Some("calibrate".into()),
        ..Filter::default()
    })?;
    if records.is_empty() {
        return Err(Error::input(
            Location::argument("serial"),
            format!(
                "no calibration of serial '{}' is recorded in {}",
                a.serial,
                t.display()
            ),
        ));
    }
    let h = history_with(&a.serial, &records, spec.as_ref());
    if let (Some(p), Some(f)) = (&a.plot, format) {
        let fig = figure(&h);
        if fig.panels.is_empty() {
            return Err(Error::input(
                Location::argument("plot"),
                format!("serial '{}' has no determined parameter to plot", a.serial),
            ));
        }
        // The database file is an input too: never replaced by the plot.
        if let strapcal::records::Target::Sqlite(db) = &t {
            strapcal::io::atomic::ensure_not_input(p, &[db.as_path()], "plot")?;
        }
        let bytes = strapcal::plot::render(&fig, f)?;
        strapcal::io::atomic::write_atomic(p, &bytes, "plot", a.force)?;
    }
    crate::cli::output::emit(&h, a.json, crate::cli::output::KeyOrder::Declared, text)
}

/// The text of `strapcal history`: the calibrations, then each determined
/// parameter's values with U, the changes and their z, and the drift.
fn text(h: &History) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "history of {}: {} calibration(s); U with k = {}; changes flagged when |z| > {}{}",
        h.serial,
        h.calibrations.len(),
        h.coverage_k,
        h.flag_z,
        if h.stability_from_spec {
            " or |Δ| > the specification's stability limit"
        } else {
            ""
        }
    );
    for c in &h.calibrations {
        let _ = writeln!(
            s,
            "  record {:>5}  {}  {}  fingerprint {}",
            c.record_id, c.date, c.procedure, c.fingerprint
        );
    }
    for p in &h.parameters {
        if !p.points.iter().any(|x| x.observable) {
            continue;
        }
        let _ = writeln!(s, "\n{} [{}]", p.name, p.unit);
        for (i, x) in p.points.iter().enumerate() {
            let u = x
                .expanded_uncertainty
                .map_or("—".into(), |u| exponent(u, 4));
            let ch = if i == 0 {
                String::new()
            } else {
                let c = &p.changes[i - 1];
                format!(
                    "  Δ {}  z {}{}",
                    exponent_signed(c.delta, 4),
                    c.z.map_or("—".into(), |z| fixed_signed(z, 2)),
                    c.flag.map_or(String::new(), |f| format!("  FLAG ({f})"))
                )
            };
            let _ = writeln!(
                s,
                "  record {:>5}  {} ± {u}{ch}",
                x.record_id,
                exponent_signed(x.value, 6)
            );
        }
        if let (Some(d), Some(e)) = (p.drift_per_year, p.drift_per_year_sigma) {
            let _ = writeln!(
                s,
                "  drift {} ± {} per year",
                exponent_signed(d, 4),
                exponent(e, 2)
            );
        }
    }
    let _ = writeln!(s, "\n{} flagged change(s)", h.flagged_changes);
    s
}
