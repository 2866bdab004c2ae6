//! Physical units, parsed once at the edges of the program.
//!
//! Inside the crate every angle is in radians, every angular rate in rad/s
//! and every specific force in m/s². This module converts user-facing units
//! to and from those, and parses and formats angles as decimal degrees or
//! degrees–minutes–seconds (`50:27:00`, `50°27'00"`, `50d27m00s`).
//!
//! The accelerometer unit `g` is *standard* gravity 9.80665 m/s² (ISO 80000-3),
//! a unit, not the local gravity used by the latitude formula.

use crate::error::{Error, Location, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Standard gravity, the value of the unit `g` (m/s²).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;
/// Radians per degree.
pub const RAD_PER_DEG: f64 = PI / 180.0;
/// Radians per arc-minute.
pub const RAD_PER_ARCMIN: f64 = PI / (180.0 * 60.0);
/// Radians per arc-second.
pub const RAD_PER_ARCSEC: f64 = PI / (180.0 * 3600.0);
/// rad/s per deg/h.
pub const RAD_S_PER_DEG_H: f64 = PI / (180.0 * 3600.0);

/// Unit of an angular rate (gyro output as a rate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RateUnit {
    /// degrees per hour
    #[serde(rename = "deg/h")]
    DegPerHour,
    /// degrees per second
    #[serde(rename = "deg/s")]
    DegPerSecond,
    /// radians per second
    #[serde(rename = "rad/s")]
    RadPerSecond,
}

impl RateUnit {
    /// Multiply a value in this unit by this factor to get rad/s.
    pub fn to_rad_s(self) -> f64 {
        match self {
            RateUnit::DegPerHour => RAD_S_PER_DEG_H,
            RateUnit::DegPerSecond => RAD_PER_DEG,
            RateUnit::RadPerSecond => 1.0,
        }
    }
    /// The unit's canonical spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            RateUnit::DegPerHour => "deg/h",
            RateUnit::DegPerSecond => "deg/s",
            RateUnit::RadPerSecond => "rad/s",
        }
    }
    /// The suffix used in column and JSON field names (`deg_h`, ...).
    pub fn suffix(self) -> &'static str {
        match self {
            RateUnit::DegPerHour => "deg_h",
            RateUnit::DegPerSecond => "deg_s",
            RateUnit::RadPerSecond => "rad_s",
        }
    }
    /// All units, for help texts and suffix matching.
    pub const ALL: [RateUnit; 3] = [
        RateUnit::DegPerHour,
        RateUnit::DegPerSecond,
        RateUnit::RadPerSecond,
    ];
}

impl FromStr for RateUnit {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().replace(' ', "").as_str() {
            "deg/h" | "deg_h" | "dph" | "°/h" => Ok(RateUnit::DegPerHour),
            "deg/s" | "deg_s" | "dps" | "°/s" => Ok(RateUnit::DegPerSecond),
            "rad/s" | "rad_s" => Ok(RateUnit::RadPerSecond),
            other => Err(format!(
                "unknown angular-rate unit '{other}': expected deg/h, deg/s or rad/s"
            )),
        }
    }
}

impl fmt::Display for RateUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Unit of a specific force (accelerometer output as an acceleration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AccelUnit {
    /// metres per second squared
    #[serde(rename = "m/s2")]
    MetrePerSecond2,
    /// standard gravity, 9.80665 m/s²
    #[serde(rename = "g")]
    StandardGravity,
    /// milli-g
    #[serde(rename = "mg")]
    MilliG,
}

impl AccelUnit {
    /// Multiply a value in this unit by this factor to get m/s².
    pub fn to_m_s2(self) -> f64 {
        match self {
            AccelUnit::MetrePerSecond2 => 1.0,
            AccelUnit::StandardGravity => STANDARD_GRAVITY_M_S2,
            AccelUnit::MilliG => STANDARD_GRAVITY_M_S2 * 1e-3,
        }
    }
    /// The unit's canonical spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            AccelUnit::MetrePerSecond2 => "m/s2",
            AccelUnit::StandardGravity => "g",
            AccelUnit::MilliG => "mg",
        }
    }
    /// The suffix used in column and JSON field names (`m_s2`, ...).
    pub fn suffix(self) -> &'static str {
        match self {
            AccelUnit::MetrePerSecond2 => "m_s2",
            AccelUnit::StandardGravity => "g",
            AccelUnit::MilliG => "mg",
        }
    }
    /// All units, for help texts and suffix matching.
    pub const ALL: [AccelUnit; 3] = [
        AccelUnit::MetrePerSecond2,
        AccelUnit::StandardGravity,
        AccelUnit::MilliG,
    ];
}

impl FromStr for AccelUnit {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().replace(' ', "").as_str() {
            "m/s2" | "m/s^2" | "m/s²" | "m_s2" | "mps2" => Ok(AccelUnit::MetrePerSecond2),
            "g" => Ok(AccelUnit::StandardGravity),
            "mg" => Ok(AccelUnit::MilliG),
            other => Err(format!(
                "unknown acceleration unit '{other}': expected m/s2, g or mg"
            )),
        }
    }
}

impl fmt::Display for AccelUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Parse a finite number, rejecting NaN and infinities.
pub fn parse_finite(text: &str, location: &Location) -> Result<f64> {
    let t = text.trim();
    let v: f64 = t.parse().map_err(|_| {
        Error::input(
            location.clone(),
            format!("'{t}' is not a number: expected a decimal number"),
        )
    })?;
    if !v.is_finite() {
        return Err(Error::input(
            location.clone(),
            format!("'{t}' is not finite: expected a finite number"),
        ));
    }
    Ok(v)
}

/// Parse `X,Y,Z` into three finite numbers.
pub fn parse_triple(text: &str, location: &Location) -> Result<[f64; 3]> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != 3 {
        return Err(Error::input(
            location.clone(),
            format!(
                "'{}' has {} component(s): expected three comma-separated numbers X,Y,Z",
                text.trim(),
                parts.len()
            ),
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = parse_finite(p, location)?;
    }
    Ok(out)
}

/// Parse an angle in degrees: decimal (`50.45`, `-12.5`) or
/// degrees–minutes–seconds (`50:27:00`, `50°27'00"`, `50d27m0s`, `50 27 00`,
/// with optional upper-case `N`/`S`/`E`/`W` hemisphere suffix; `S` and `W`
/// negate).
/// Returns degrees.
///
/// # Examples
/// ```
/// use strapcal::geo::units::parse_angle_deg;
/// assert!((parse_angle_deg("50:27:00").unwrap() - 50.45).abs() < 1e-12);
/// assert!((parse_angle_deg("50°27'00\"").unwrap() - 50.45).abs() < 1e-12);
/// assert!((parse_angle_deg("-0:30:00").unwrap() + 0.5).abs() < 1e-12);
/// ```
pub fn parse_angle_deg(text: &str) -> std::result::Result<f64, String> {
    let raw = text.trim();
    if raw.is_empty() {
        return Err("empty angle: expected degrees (50.45) or D:M:S (50:27:00)".into());
    }
    let mut s = raw.to_string();
    let mut sign = 1.0;
    if let Some(last) = s.chars().last() {
        // Hemisphere letters are upper-case; a trailing lower-case `s` is the
        // seconds marker of `50d27m00s`.
        match last {
            'N' | 'E' => {
                s.pop();
            }
            'S' | 'W' => {
                s.pop();
                sign = -1.0;
            }
            _ => {}
        }
    }
    let s = s.trim();
    let (neg, body) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    if neg {
        sign = -sign;
    }
    // Replace every separator by a space.
    let cleaned: String = body
        .chars()
        .map(|c| match c {
            ':' | '°' | '\'' | '"' | '′' | '″' | 'd' | 'D' | 'm' | 'M' | 's' => ' ',
            c => c,
        })
        .collect();
    let parts: Vec<&str> = cleaned.split_whitespace().collect();
    let bad = || {
        format!("'{raw}' is not an angle: expected degrees (50.45) or D:M:S (50:27:00, 50°27'00\")")
    };
    if parts.is_empty() || parts.len() > 3 {
        return Err(bad());
    }
    let mut vals = [0.0f64; 3];
    for (i, p) in parts.iter().enumerate() {
        let v: f64 = p.parse().map_err(|_| bad())?;
        if !v.is_finite() || v < 0.0 {
            return Err(bad());
        }
        vals[i] = v;
    }
    if parts.len() > 1 && (vals[1] >= 60.0 || vals[2] >= 60.0) {
        return Err(format!("'{raw}': minutes and seconds must be below 60"));
    }
    if parts.len() > 1 && (vals[0].fract() != 0.0 || (parts.len() == 3 && vals[1].fract() != 0.0)) {
        return Err(format!(
            "'{raw}': only the last D:M:S field may have a fraction"
        ));
    }
    Ok(sign * (vals[0] + vals[1] / 60.0 + vals[2] / 3600.0))
}

/// Format degrees as `D°MM'SS.s"` with `decimals` decimals on the seconds.
///
/// # Examples
/// ```
/// use strapcal::geo::units::format_dms;
/// assert_eq!(format_dms(50.606285, 1), "50°36'22.6\"");
/// assert_eq!(format_dms(-0.5, 0), "-0°30'00\"");
/// ```
pub fn format_dms(deg: f64, decimals: usize) -> String {
    if !deg.is_finite() {
        return "not finite".into();
    }
    let sign = if deg < 0.0 { "-" } else { "" };
    let scale = 10f64.powi(decimals as i32);
    // Round once, in units of 10^-decimals arc-seconds, then split.
    let total = (deg.abs() * 3600.0 * scale).round();
    let per_deg = 3600.0 * scale;
    let per_min = 60.0 * scale;
    let d = (total / per_deg).floor();
    let rem = total - d * per_deg;
    let m = (rem / per_min).floor();
    let s = (rem - m * per_min) / scale;
    let width = if decimals > 0 { decimals + 3 } else { 2 };
    format!(
        "{sign}{d:.0}°{m:02.0}'{s:0width$.decimals$}\"",
        width = width,
        decimals = decimals
    )
}

/// The factor to rad of a per-sample angle-increment unit: `rad`, `deg`
/// (or `°`), `arcsec` (or `"`), case-insensitive. The one parser of these
/// units (datasets and `allan`).
///
/// # Errors
/// Any other spelling, with the accepted ones.
pub fn angle_increment_to_rad(text: &str) -> std::result::Result<f64, String> {
    match text.trim().to_ascii_lowercase().as_str() {
        "rad" => Ok(1.0),
        "deg" | "°" => Ok(RAD_PER_DEG),
        "arcsec" | "\"" => Ok(RAD_PER_ARCSEC),
        other => Err(format!(
            "unknown angle-increment unit '{other}': expected rad, deg or arcsec (per sample)"
        )),
    }
}

/// The factor to m/s of a per-sample velocity-increment unit: `m/s` (or
/// `m_s`, `mps`), case-insensitive.
///
/// # Errors
/// Any other spelling.
pub fn velocity_increment_to_m_s(text: &str) -> std::result::Result<f64, String> {
    match text.trim().to_ascii_lowercase().as_str() {
        "m/s" | "m_s" | "mps" => Ok(1.0),
        other => Err(format!(
            "unknown velocity-increment unit '{other}': expected m/s (per sample)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dms_round_trip() {
        for s in [
            "50:27:00",
            "50°27'00\"",
            "50d27m00s",
            "50 27 0",
            "50:27",
            "50.45",
            "50.45N",
        ] {
            assert!((parse_angle_deg(s).unwrap() - 50.45).abs() < 1e-12, "{s}");
        }
        assert!((parse_angle_deg("12:30:00S").unwrap() + 12.5).abs() < 1e-12);
        assert!(parse_angle_deg("50:61:00").is_err());
        assert!(parse_angle_deg("abc").is_err());
        assert!(parse_angle_deg("").is_err());
        assert!(parse_angle_deg("nan").is_err());
        assert_eq!(format_dms(50.45, 0), "50°27'00\"");
        assert_eq!(format_dms(59.99999999, 1), "60°00'00.0\"");
    }

    #[test]
    fn units_parse() {
        assert_eq!("deg/h".parse::<RateUnit>().unwrap(), RateUnit::DegPerHour);
        assert_eq!(
            "m/s2".parse::<AccelUnit>().unwrap(),
            AccelUnit::MetrePerSecond2
        );
        assert!("furlong/s".parse::<RateUnit>().is_err());
        // 15.041067 deg/h is the WGS-84 Earth rate 7.292115e-5 rad/s.
        assert!((15.041067 * RateUnit::DegPerHour.to_rad_s() - 7.292115e-5).abs() < 1e-11);
    }

    #[test]
    fn triple() {
        let l = Location::argument("gyro");
        assert_eq!(parse_triple("1, 2,3", &l).unwrap(), [1.0, 2.0, 3.0]);
        assert!(parse_triple("1,2", &l).is_err());
        assert!(parse_triple("1,2,NaN", &l).is_err());
        assert!(parse_triple("1,x,3", &l).is_err());
    }
}

/// Display units of gyro rates and dimensionless errors in text output
/// (JSON keeps SI with unit-suffixed names).
///
/// Navigation-grade values read naturally in °/h and ppm; consumer and
/// industrial MEMS values (biases of tens to thousands of °/h, scale errors
/// of tenths of a percent) in °/s and %. Serialized as `nav` / `mems`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DisplayUnits {
    /// °/h, ppm.
    Nav,
    /// °/s, %.
    Mems,
}

/// Rate magnitude from which [`DisplayUnits::auto`] switches to °/s:
/// 0.01 °/s = 36 °/h, above any navigation or tactical gyro bias.
pub const MEMS_RATE_RAD_S: f64 = 0.01 * RAD_PER_DEG;
/// Dimensionless magnitude from which [`DisplayUnits::auto`] switches to
/// %: 0.1 % = 1000 ppm.
pub const MEMS_RATIO: f64 = 1e-3;

impl DisplayUnits {
    /// The units for values of these magnitudes: [`DisplayUnits::Mems`] when
    /// the largest rate is at least [`MEMS_RATE_RAD_S`] or the largest
    /// dimensionless error at least [`MEMS_RATIO`], else
    /// [`DisplayUnits::Nav`].
    pub fn auto(max_rate_rad_s: f64, max_ratio: f64) -> DisplayUnits {
        if max_rate_rad_s >= MEMS_RATE_RAD_S || max_ratio >= MEMS_RATIO {
            DisplayUnits::Mems
        } else {
            DisplayUnits::Nav
        }
    }
    /// Name and factor (display value per rad/s) of a rate.
    pub fn rate(self) -> (&'static str, f64) {
        match self {
            DisplayUnits::Nav => ("deg/h", 1.0 / RAD_S_PER_DEG_H),
            DisplayUnits::Mems => ("deg/s", 1.0 / RAD_PER_DEG),
        }
    }
    /// Name and factor of a dimensionless error (scale, cross-axis).
    pub fn ratio(self) -> (&'static str, f64) {
        match self {
            DisplayUnits::Nav => ("ppm", 1e6),
            DisplayUnits::Mems => ("%", 1e2),
        }
    }
}
