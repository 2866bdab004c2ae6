//! `strapcal history SERIAL`: every recorded calibration of one unit in
//! time order; per parameter the value with U (k = 2), the change between
//! consecutive calibrations, z = Δ/√(σ₁² + σ₂²), drift per year, and a
//! flag when |z| > 3 (`strapcal::records::history`). `--json` the
//! document (SI).

use strapcal::error::{Error, Location, Result};
use strapcal::io::json::to_json;
use strapcal::records::history::{history, History};
use strapcal::records::Filter;

/// Arguments of `strapcal history`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The unit's serial.
    pub serial: String,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Run `strapcal history`.
pub fn run(a: &Args) -> Result<()> {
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
    let h = history(&a.serial, &records);
    if a.json {
        print!("{}", to_json(&h)?);
    } else {
        print!("{}", text(&h));
    }
    Ok(())
}

fn text(h: &History) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "history of {}: {} calibration(s); U with k = {}; changes flagged when |z| > {}",
        h.serial,
        h.calibrations.len(),
        h.coverage_k,
        h.flag_z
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
                .map_or("—".into(), |u| format!("{u:.4e}"));
            let ch = if i == 0 {
                String::new()
            } else {
                let c = &p.changes[i - 1];
                format!(
                    "  Δ {:+.4e}  z {}{}",
                    c.delta,
                    c.z.map_or("—".into(), |z| format!("{z:+.2}")),
                    if c.flagged { "  FLAG" } else { "" }
                )
            };
            let _ = writeln!(s, "  record {:>5}  {:+.6e} ± {u}{ch}", x.record_id, x.value);
        }
        if let (Some(d), Some(e)) = (p.drift_per_year, p.drift_per_year_sigma) {
            let _ = writeln!(s, "  drift {d:+.4e} ± {e:.2e} per year");
        }
    }
    let _ = writeln!(s, "\n{} flagged change(s)", h.flagged_changes);
    s
}
