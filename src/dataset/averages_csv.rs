//! The per-position averages CSV: one row of averaged IMU outputs per
//! procedure step (the input of `latitude --averages` and of the
//! `averages` dataset layout). The text format rules (gzip by magic bytes,
//! comments, quotes, BOM, CRLF) are those of [`crate::io::text`]; this
//! module knows the columns.

use crate::error::{Error, Location, Result};
use crate::geo::units::{parse_angle_deg, AccelUnit, RateUnit};
use crate::io::text::{self, Delimiter};
use crate::sensor::average::StepAverage;
pub use crate::sensor::average::{AveragesRow, Published};
use nalgebra::Vector3;
use std::path::Path;

/// Column roles of the averages CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Col {
    Label,
    RefLat,
    Heading,
    Omega(usize, f64),
    F(usize, f64),
    OmegaSem(usize, f64),
    FSem(usize, f64),
    PubNormOmega(f64),
    PubNormF(f64),
    PubLat,
    Ignored,
}

/// Strip a unit suffix (`_deg_h`, `_m_s2`, …) and return the SI factor.
fn rate_suffix(name: &str) -> Option<(&str, f64)> {
    RateUnit::ALL.iter().find_map(|u| {
        name.strip_suffix(&format!("_{}", u.suffix()))
            .map(|b| (b, u.to_rad_s()))
    })
}
fn accel_suffix(name: &str) -> Option<(&str, f64)> {
    // `_m_s2` before `_g`/`_mg` (no ambiguity: `_mg` ends with `g` but not `_g`).
    AccelUnit::ALL.iter().find_map(|u| {
        name.strip_suffix(&format!("_{}", u.suffix()))
            .map(|b| (b, u.to_m_s2()))
    })
}

fn classify(name: &str, gyro_unit: Option<RateUnit>, accel_unit: Option<AccelUnit>) -> Option<Col> {
    let n = name.trim().to_ascii_lowercase();
    let n = n.replace("published_", "pub_").replace("paper_", "pub_");
    match n.as_str() {
        "label" | "site" | "position" => return Some(Col::Label),
        "reference_latitude" | "reference_latitude_deg" | "reference_latitude_dms" => {
            return Some(Col::RefLat)
        }
        "table_heading_deg" | "heading_deg" => return Some(Col::Heading),
        "pub_latitude" | "pub_latitude_deg" | "pub_latitude_dms" => return Some(Col::PubLat),
        "note" | "comment" | "pub_error_dms" | "pub_error" => return Some(Col::Ignored),
        _ => {}
    }
    let axis = |s: &str| match s {
        "x" => Some(0),
        "y" => Some(1),
        "z" => Some(2),
        _ => None,
    };
    if let Some((base, k)) =
        rate_suffix(&n).or_else(|| gyro_unit.map(|u| (n.as_str(), u.to_rad_s())))
    {
        if let Some(a) = base
            .strip_prefix("omega_")
            .and_then(|r| r.strip_suffix("_sem"))
            .and_then(axis)
        {
            return Some(Col::OmegaSem(a, k));
        }
        if let Some(a) = base.strip_prefix("omega_").and_then(axis) {
            return Some(Col::Omega(a, k));
        }
        if base == "pub_norm_omega" {
            return Some(Col::PubNormOmega(k));
        }
    }
    if let Some((base, k)) =
        accel_suffix(&n).or_else(|| accel_unit.map(|u| (n.as_str(), u.to_m_s2())))
    {
        if let Some(a) = base
            .strip_prefix("f_")
            .and_then(|r| r.strip_suffix("_sem"))
            .and_then(axis)
        {
            return Some(Col::FSem(a, k));
        }
        if let Some(a) = base.strip_prefix("f_").and_then(axis) {
            return Some(Col::F(a, k));
        }
        if base == "pub_norm_f" {
            return Some(Col::PubNormF(k));
        }
    }
    None
}

/// Half a unit of the last printed decimal of a numeric cell.
fn half_unit(text: &str) -> f64 {
    let t = text.trim();
    let mantissa = t.split(['e', 'E']).next().unwrap_or(t);
    let exp: i32 = t
        .split(['e', 'E'])
        .nth(1)
        .and_then(|e| e.parse().ok())
        .unwrap_or(0);
    let decimals =
        i32::try_from(mantissa.split('.').nth(1).map_or(0, |d| d.len())).unwrap_or(i32::MAX);
    // Saturating: an absurd exponent gives 0 or inf here, refused by the caller.
    0.5 * 10f64.powi(exp.saturating_sub(decimals))
}

/// Read a per-position averages CSV from a file (plain or gzip, recognised
/// by its magic bytes). See [`read_averages`].
pub fn read_averages_path(
    path: &Path,
    gyro_unit: Option<RateUnit>,
    accel_unit: Option<AccelUnit>,
) -> Result<Vec<AveragesRow>> {
    let text = crate::io::open::read_utf8(path)?;
    read_averages(&text, path, gyro_unit, accel_unit)
}

/// Parse a per-position averages CSV.
///
/// Header names (case-insensitive), one row per position:
/// `label` (or `site`); optional `reference_latitude` (degrees or D:M:S);
/// optional `table_heading_deg`; the means `omega_{x,y,z}_{deg_h|deg_s|rad_s}`
/// and `f_{x,y,z}_{m_s2|g|mg}` (or without suffix when `gyro_unit` /
/// `accel_unit` are given); optional standard errors
/// `omega_{x,y,z}_sem_{unit}`, `f_{x,y,z}_sem_{unit}`; optional published
/// values to check, `published_norm_omega_{unit}`, `published_norm_f_{unit}`,
/// `published_latitude` (the prefix `paper_` is accepted too); free-text
/// `note`/`comment`. Blank lines and lines starting with `#`, `%` or `//`
/// are comments; cells may be quoted.
///
/// # Errors
/// Unknown or duplicated columns, a missing mean, a bad cell — each with
/// `file:line:column` and the field.
pub fn read_averages(
    text: &str,
    origin: &Path,
    gyro_unit: Option<RateUnit>,
    accel_unit: Option<AccelUnit>,
) -> Result<Vec<AveragesRow>> {
    // One leading byte-order mark is skipped, in memory as from a file.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut records = text::records(text, Delimiter::Comma, origin)?.into_iter();
    let Some((header_line, headers)) = records.next() else {
        return Err(Error::input(
            Location::file(origin),
            "empty file: expected a header line naming the columns",
        ));
    };
    let cols = header_columns(&headers, header_line, origin, gyro_unit, accel_unit)?;
    require_columns(&cols, header_line, origin)?;
    let mut rows = Vec::new();
    for (line, rec) in records {
        rows.push(read_row(&cols, line, &rec, origin)?);
    }
    if rows.is_empty() {
        return Err(Error::input(Location::file(origin), "no data rows"));
    }
    Ok(rows)
}

/// The header's columns with their roles; an unknown or duplicated column
/// is an error at its header cell.
fn header_columns(
    headers: &[String],
    header_line: u64,
    origin: &Path,
    gyro_unit: Option<RateUnit>,
    accel_unit: Option<AccelUnit>,
) -> Result<Vec<(String, Col)>> {
    let mut cols = Vec::new();
    for (i, h) in headers.iter().enumerate() {
        let loc = Location::file(origin)
            .at(header_line, i as u64 + 1)
            .with_field(h.as_str());
        let c = classify(h, gyro_unit, accel_unit).ok_or_else(|| {
            Error::input(
                loc.clone(),
                "unknown column: expected label, reference_latitude, table_heading_deg, omega_{x,y,z}_{deg_h|deg_s|rad_s}, f_{x,y,z}_{m_s2|g|mg}, *_sem_*, published_*, note (or give the gyro and accelerometer units for unsuffixed names)",
            )
        })?;
        let role = |c: &Col| std::mem::discriminant(c);
        let dup = cols.iter().any(|(_, p): &(String, Col)| {
            role(p) == role(&c)
                && match (p, &c) {
                    (Col::Omega(a, _), Col::Omega(b, _))
                    | (Col::F(a, _), Col::F(b, _))
                    | (Col::OmegaSem(a, _), Col::OmegaSem(b, _))
                    | (Col::FSem(a, _), Col::FSem(b, _)) => a == b,
                    (Col::Ignored, _) => false,
                    // Two spellings of the reference latitude are allowed; checked per row.
                    (Col::RefLat, _) | (Col::PubLat, _) => false,
                    _ => true,
                }
        });
        if dup {
            return Err(Error::input(loc, "duplicated column"));
        }
        cols.push((h.clone(), c));
    }
    Ok(cols)
}

/// The label and the six means must have a column.
fn require_columns(cols: &[(String, Col)], header_line: u64, origin: &Path) -> Result<()> {
    type Pred = fn(&Col) -> bool;
    let need: [(&str, Pred); 7] = [
        ("label", |c| matches!(c, Col::Label)),
        ("omega_x_<unit>", |c| matches!(c, Col::Omega(0, _))),
        ("omega_y_<unit>", |c| matches!(c, Col::Omega(1, _))),
        ("omega_z_<unit>", |c| matches!(c, Col::Omega(2, _))),
        ("f_x_<unit>", |c| matches!(c, Col::F(0, _))),
        ("f_y_<unit>", |c| matches!(c, Col::F(1, _))),
        ("f_z_<unit>", |c| matches!(c, Col::F(2, _))),
    ];
    for (name, pred) in need {
        if !cols.iter().any(|(_, c)| pred(c)) {
            return Err(Error::input(
                Location::file(origin).line(header_line).with_field(name),
                "missing column",
            ));
        }
    }
    Ok(())
}

/// One data row (`rec`, at `line`) read against the header's columns.
fn read_row(
    cols: &[(String, Col)],
    line: u64,
    rec: &[String],
    origin: &Path,
) -> Result<AveragesRow> {
    if rec.len() != cols.len() {
        let column = rec.len().min(cols.len()) + 1;
        let mut loc = Location::file(origin).at(line, column as u64);
        if let Some((name, _)) = cols.get(column - 1) {
            loc = loc.with_field(name.as_str());
        }
        return Err(Error::input(
            loc,
            format!(
                "row has {} field(s): expected {} as in the header",
                rec.len(),
                cols.len()
            ),
        ));
    }
    let mut values = RowValues::default();
    for (i, ((name, col), cell)) in cols.iter().zip(rec.iter()).enumerate() {
        let loc = Location::file(origin)
            .at(line, i as u64 + 1)
            .with_field(name.as_str());
        values.read_cell(*col, cell.as_str(), loc)?;
    }
    values.into_row(line, origin)
}

/// The values of one row, filled in as its cells are read (SI; the means
/// zero until their cells are read).
#[derive(Default)]
struct RowValues {
    label: String,
    w: Vector3<f64>,
    f: Vector3<f64>,
    ws: Option<Vector3<f64>>,
    fs: Option<Vector3<f64>>,
    half: [f64; 6],
    reference: Option<f64>,
    heading: Option<f64>,
    published: Published,
}

impl RowValues {
    /// Read the cell of column `col` at `loc`.
    fn read_cell(&mut self, col: Col, cell: &str, loc: Location) -> Result<()> {
        match col {
            Col::Label => self.label = cell.to_string(),
            Col::RefLat => {
                if cell.is_empty() {
                    return Ok(());
                }
                let v = latitude_cell(cell, &loc)?;
                if let Some(prev) = self.reference {
                    if (prev - v).abs() > 0.5 / 3600.0 {
                        return Err(Error::input(loc, format!("reference latitude {v}° disagrees with the other reference column ({prev}°)")));
                    }
                } else {
                    self.reference = Some(v);
                }
            }
            Col::Heading => {
                if !cell.is_empty() {
                    let h = parse_cell(cell, &loc)?;
                    if h.abs() > 3600.0 {
                        return Err(Error::input(
                            loc,
                            format!("'{cell}' is not a table heading: expected −3600° to 3600°"),
                        ));
                    }
                    self.heading = Some(h.to_radians());
                }
            }
            Col::Omega(a, k) => (self.w[a], self.half[a]) = bounded(cell, k, true, &loc)?,
            Col::F(a, k) => (self.f[a], self.half[3 + a]) = bounded(cell, k, false, &loc)?,
            Col::OmegaSem(a, k) => {
                if !cell.is_empty() {
                    self.ws.get_or_insert_with(Vector3::zeros)[a] = bounded(cell, k, true, &loc)?.0;
                }
            }
            Col::FSem(a, k) => {
                if !cell.is_empty() {
                    self.fs.get_or_insert_with(Vector3::zeros)[a] =
                        bounded(cell, k, false, &loc)?.0;
                }
            }
            Col::PubNormOmega(k) => {
                if !cell.is_empty() {
                    self.published.norm_omega_rad_s = Some(bounded(cell, k, true, &loc)?);
                }
            }
            Col::PubNormF(k) => {
                if !cell.is_empty() {
                    self.published.norm_f_m_s2 = Some(bounded(cell, k, false, &loc)?);
                }
            }
            Col::PubLat => {
                if !cell.is_empty() && self.published.latitude_rad.is_none() {
                    let v = latitude_cell(cell, &loc)?;
                    let h = latitude_half_unit_deg(cell);
                    self.published.latitude_rad = Some((v.to_radians(), h.to_radians()));
                }
            }
            Col::Ignored => {}
        }
        Ok(())
    }

    /// The row, once every cell is read; an empty label is an error.
    fn into_row(self, line: u64, origin: &Path) -> Result<AveragesRow> {
        if self.label.is_empty() {
            return Err(Error::input(
                Location::file(origin).line(line).with_field("label"),
                "empty label",
            ));
        }
        let mut step = StepAverage::from_means(self.label, self.w, self.f);
        step.omega_sem_rad_s = self.ws;
        step.f_sem_m_s2 = self.fs;
        Ok(AveragesRow {
            step,
            reference_latitude_rad: self.reference.map(f64::to_radians),
            table_heading_rad: self.heading,
            rounding_half_units: self.half,
            published: self.published,
            line,
        })
    }
}

/// A value and its rounding, converted to SI by `k`: both must stay
/// finite (1e308 g is not a specific force).
fn si(cell: &str, k: f64, loc: &Location) -> Result<(f64, f64)> {
    let (v, h) = (parse_cell(cell, loc)? * k, half_unit(cell) * k);
    if v.is_finite() && h.is_finite() {
        Ok((v, h))
    } else {
        Err(Error::input(
            loc.clone(),
            format!("'{cell}' is out of range once converted to SI: expected a physical value"),
        ))
    }
}

/// A mean rate (`gyro`) or specific force within its physical bound, and
/// its rounding, SI.
fn bounded(cell: &str, k: f64, gyro: bool, loc: &Location) -> Result<(f64, f64)> {
    let (v, h) = si(cell, k, loc)?;
    crate::sensor::limits::check(gyro, v).map_err(|m| Error::input(loc.clone(), m))?;
    Ok((v, h))
}

/// A latitude cell (degrees or D:M:S) under the site rule, degrees.
fn latitude_cell(cell: &str, loc: &Location) -> Result<f64> {
    let v = parse_angle_deg(cell).map_err(|m| Error::input(loc.clone(), m))?;
    crate::geo::latitude::Latitude::from_deg(v)
        .map_err(|m| Error::input(loc.clone(), format!("'{cell}' is not a latitude: {m}")))?;
    Ok(v)
}

/// Half a unit of a published latitude's last printed field, degrees:
/// D:M:S cells are rounded to their last field (seconds or minutes),
/// decimal ones to their last decimal.
fn latitude_half_unit_deg(cell: &str) -> f64 {
    if cell.contains(['°', ':', '\'', '"', 'd']) {
        let secs = cell.contains('"') || cell.matches(':').count() == 2;
        if secs {
            0.5 / 3600.0
        } else {
            0.5 / 60.0
        }
    } else {
        half_unit(cell)
    }
}

/// A numeric cell by the readers' one number rule ([`crate::io::number`]).
fn parse_cell(cell: &str, loc: &Location) -> Result<f64> {
    match crate::io::number::parse_f64(cell.as_bytes()) {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(Error::input(
            loc.clone(),
            format!("'{cell}' is not finite: expected a finite number"),
        )),
        None => Err(Error::input(
            loc.clone(),
            format!("'{cell}' is not a number: expected a decimal number"),
        )),
    }
}
