//! `strapcal budget`: the paper's requirements table (§4, eqs. 4.5 and 4.8).

use crate::cli::output::{emit, KeyOrder};
use std::fmt::Write as _;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::units::parse_angle_deg;
use strapcal::io::number_format::{exponent, fixed, fixed_signed};
use strapcal::latitude::budget::requirements;
use strapcal::latitude::budget::BudgetRow;

/// Arguments of `strapcal budget`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Site latitude (degrees or D:M:S).
    #[arg(long, allow_hyphen_values = true, default_value_t = strapcal::geo::latitude::PAPER_TABLE_DEG, value_parser = crate::cli::args::latitude_deg)]
    pub latitude_deg: f64,
    /// Target latitude error, degrees (repeatable). Default: the paper's seven targets.
    #[arg(long = "target-deg", allow_hyphen_values = true)]
    pub target_deg: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The document of `strapcal budget --json` (keys printed in alphabetical
/// order).
#[derive(serde::Serialize)]
struct BudgetDoc {
    /// Site latitude, degrees.
    latitude_deg: f64,
    /// The Earth rate used, deg/h.
    earth_rate_deg_h: f64,
    /// The paper's equations, in words.
    formulas: &'static str,
    /// One row per target.
    rows: Vec<BudgetRow>,
}

/// Run `strapcal budget`.
pub fn run(a: &Args) -> Result<()> {
    let lat = a.latitude_deg;
    let mut targets = Vec::new();
    for t in &a.target_deg {
        targets.push(
            parse_angle_deg(t).map_err(|m| Error::input(Location::argument("target_deg"), m))?,
        );
    }
    let rows = requirements(lat.to_radians(), &targets)?;
    let doc = BudgetDoc {
        latitude_deg: lat,
        earth_rate_deg_h: strapcal::geo::earth::EARTH_RATE_RAD_S
            / strapcal::geo::units::RAD_S_PER_DEG_H,
        formulas: "drift = dphi * Omega * cos(phi) (4.5); accel = dphi * cos(phi) [g] (4.8)",
        rows,
    };
    emit(&doc, a.json, KeyOrder::Sorted, text)
}

/// The text of `strapcal budget`: one row per target beside the paper's.
fn text(doc: &BudgetDoc) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Requirements for latitude error at φ = {}° (WGS-84 Ω = 15.041067 deg/h, exact π)",
        doc.latitude_deg
    );
    let _ = writeln!(
        s,
        "{:>12} {:>10} | {:>14} {:>14} {:>9} | {:>12} {:>12} {:>9}",
        "Δφ deg", "Δφ arcmin", "ΔΩz deg/h", "paper", "diff", "Δg g", "paper", "diff"
    );
    for r in &doc.rows {
        let p = |v: Option<f64>| v.map_or("—".to_string(), |x| exponent(x, 6));
        let d = |v: Option<f64>| {
            v.map_or("—".to_string(), |x| {
                format!("{}%", fixed_signed(100.0 * x, 3))
            })
        };
        let _ = writeln!(
            s,
            "{:>12} {:>10} | {:>14} {:>14} {:>9} | {:>12} {:>12} {:>9}",
            fixed(r.target_deg, 9),
            fixed(r.target_arcmin, 6),
            exponent(r.vertical_gyro_drift_deg_h, 6),
            p(r.paper_vertical_gyro_drift_deg_h),
            d(r.drift_relative_difference),
            exponent(r.accelerometer_error_g, 6),
            p(r.paper_accelerometer_error_g),
            d(r.accel_relative_difference),
        );
    }
    if doc
        .rows
        .iter()
        .any(|r| r.paper_vertical_gyro_drift_deg_h.is_some())
    {
        let _ = writeln!(
            s,
            "The paper's values follow from Ω = 15 deg/h and π = 3.14; the differences are that rounding."
        );
    }
    s
}
