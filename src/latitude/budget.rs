//! The error budget: which sensor errors a latitude target allows, the
//! inversions (4.5) and (4.8) of the source paper, and the paper's
//! requirements table (§4) reproduced with exact constants.
//!
//! Units: latitude errors in rad inside, gyro drift in rad/s, accelerometer
//! error in m/s² (converted to deg/h and g only for display).

use crate::error::{Error, Location, Result};
use crate::geo::earth::EARTH_RATE_RAD_S;
use crate::geo::latitude::{Latitude, PAPER_TABLE_DEG};
use crate::geo::units::{RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};

/// Allowed vertical-gyro drift for a latitude error `dlat_rad` at latitude
/// `lat_rad`, rad/s.
///
/// # Formula
/// Paper eq. (4.5): `ΔΩz = Δφ Ω cos φ`.
pub fn allowed_vertical_gyro_drift_rad_s(
    dlat_rad: f64,
    lat_rad: f64,
    earth_rate_rad_s: f64,
) -> f64 {
    dlat_rad * earth_rate_rad_s * lat_rad.cos()
}

/// Allowed accelerometer error (worst-case direction in the north–up plane)
/// for a latitude error `dlat_rad` at `lat_rad`, in units of `g`
/// (dimensionless: `Δg/g`).
///
/// # Formula
/// Paper eq. (4.8): `Δg = Δφ g cos φ`, i.e. `Δg/g = Δφ cos φ`.
pub fn allowed_accel_error_g(dlat_rad: f64, lat_rad: f64) -> f64 {
    dlat_rad * lat_rad.cos()
}

/// One row of the requirements table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BudgetRow {
    /// Target latitude error, degrees.
    pub target_deg: f64,
    /// Target latitude error, arc-minutes.
    pub target_arcmin: f64,
    /// Allowed vertical gyro drift (4.5), deg/h, exact constants.
    pub vertical_gyro_drift_deg_h: f64,
    /// Allowed accelerometer error (4.8), g, exact constants.
    pub accelerometer_error_g: f64,
    /// Allowed accelerometer error (4.8), m/s² (with standard gravity as the unit g).
    pub accelerometer_error_m_s2: f64,
    /// The paper's printed drift for this target, deg/h (paper's own targets only).
    pub paper_vertical_gyro_drift_deg_h: Option<f64>,
    /// The paper's printed accelerometer error for this target, g.
    pub paper_accelerometer_error_g: Option<f64>,
    /// (exact − paper)/paper for the drift.
    pub drift_relative_difference: Option<f64>,
    /// (exact − paper)/paper for the accelerometer error.
    pub accel_relative_difference: Option<f64>,
}

/// The paper's requirements table (φ = 60°), shipped as
/// `data/paper/requirements-table.csv` (embedded at build time): (Δφ deg,
/// ΔΩz deg/h, Δg g).
///
/// # Errors
/// A malformed row, at `data/paper/requirements-table.csv:line:column`
/// with its field ([`parse_paper_table`]).
pub fn paper_table() -> Result<Vec<(f64, f64, f64)>> {
    const TABLE: &str = include_str!("../../data/paper/requirements-table.csv");
    parse_paper_table(
        TABLE,
        std::path::Path::new("data/paper/requirements-table.csv"),
    )
}

/// The requirements table's CSV (`latitude_error_deg,
/// latitude_error_arcmin, vertical_gyro_drift_deg_h,
/// accelerometer_error_g`, one header line) read by the one text reader
/// ([`crate::io::text::records`]): (Δφ deg, ΔΩz deg/h, Δg g) per row.
///
/// # Errors
/// A row without four finite numbers, at `origin:line:column` and the
/// column's name; never a row dropped.
pub fn parse_paper_table(text: &str, origin: &std::path::Path) -> Result<Vec<(f64, f64, f64)>> {
    use crate::io::text::{records, Delimiter};
    const COLUMNS: [&str; 4] = [
        "latitude_error_deg",
        "latitude_error_arcmin",
        "vertical_gyro_drift_deg_h",
        "accelerometer_error_g",
    ];
    let mut rows = Vec::new();
    for (k, (line, cells)) in records(text, Delimiter::Comma, origin)?
        .into_iter()
        .enumerate()
    {
        if k == 0 {
            continue; // the header
        }
        if cells.len() != COLUMNS.len() {
            return Err(Error::input(
                Location::file(origin).at(line, 1),
                format!(
                    "expected {} cells ({}), found {}",
                    COLUMNS.len(),
                    COLUMNS.join(","),
                    cells.len()
                ),
            ));
        }
        let mut v = [0.0; 4];
        let mut column = 1u64;
        for (i, c) in cells.iter().enumerate() {
            v[i] = crate::io::number::parse_finite(c.trim().as_bytes()).ok_or_else(|| {
                Error::input(
                    Location::file(origin)
                        .at(line, column)
                        .with_field(COLUMNS[i]),
                    format!("'{c}' is not a finite number"),
                )
            })?;
            column += c.len() as u64 + 1;
        }
        rows.push((v[0], v[2], v[3]));
    }
    Ok(rows)
}

/// Compute the table for `targets_deg` at `lat_rad` with exact constants
/// (WGS-84 Ω, true π). When `targets_deg` is empty the paper's own targets
/// are used, and wherever a target equals one of the paper's (to 1e-9°)
/// the printed values and relative differences are added.
pub fn requirements(lat_rad: f64, targets_deg: &[f64]) -> Result<Vec<BudgetRow>> {
    Latitude::from_rad(lat_rad)
        .and_then(Latitude::off_pole)
        .map_err(|m| Error::input(Location::argument("latitude_deg"), m))?;
    let paper = paper_table()?;
    let targets: Vec<f64> = if targets_deg.is_empty() {
        paper.iter().map(|r| r.0).collect()
    } else {
        targets_deg.to_vec()
    };
    let paper_lat = PAPER_TABLE_DEG.to_radians();
    let mut rows = Vec::new();
    for t in targets {
        if !t.is_finite() || t <= 0.0 {
            return Err(Error::input(
                Location::argument("target_deg"),
                format!("target latitude error {t} must be a positive number of degrees"),
            ));
        }
        let d = t.to_radians();
        let drift =
            allowed_vertical_gyro_drift_rad_s(d, lat_rad, EARTH_RATE_RAD_S) / RAD_S_PER_DEG_H;
        let acc_g = allowed_accel_error_g(d, lat_rad);
        let printed = if (lat_rad - paper_lat).abs() < 1e-12 {
            paper.iter().find(|r| (r.0 - t).abs() < 1e-9)
        } else {
            None
        };
        rows.push(BudgetRow {
            target_deg: t,
            target_arcmin: t * 60.0,
            vertical_gyro_drift_deg_h: drift,
            accelerometer_error_g: acc_g,
            accelerometer_error_m_s2: acc_g * STANDARD_GRAVITY_M_S2,
            paper_vertical_gyro_drift_deg_h: printed.map(|r| r.1),
            paper_accelerometer_error_g: printed.map(|r| r.2),
            drift_relative_difference: printed.map(|r| drift / r.1 - 1.0),
            accel_relative_difference: printed.map(|r| acc_g / r.2 - 1.0),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_malformed_paper_row_is_an_error_at_its_line() {
        let p = std::path::Path::new("t.csv");
        let ok = "a,b,c,d\n1,60,2,3\n";
        assert_eq!(
            super::parse_paper_table(ok, p).unwrap(),
            vec![(1.0, 2.0, 3.0)]
        );
        let e = super::parse_paper_table("a,b,c,d\n1,60,2,3\n1,60,x,3\n", p).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("t.csv:3:6") && m.contains("vertical_gyro_drift_deg_h"),
            "{m}"
        );
        assert!(super::parse_paper_table("a,b,c,d\n1,60,2\n", p).is_err());
    }
}
