//! The paper the HTML report is laid out for when printed (`report
//! --paper`): its CSS `@page size` and the print margins. Sizes are those
//! of ISO 216 (A4, 210 × 297 mm) and ANSI/ASME Y14.1 (Letter, 8.5 × 11 in
//! = 215.9 × 279.4 mm); lengths in millimetres.

use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// Left and right print margin, mm (the `@page` rule of `report.html`).
pub const MARGIN_X_MM: f64 = 12.0;
/// Top and bottom print margin, mm.
pub const MARGIN_Y_MM: f64 = 14.0;

/// A paper size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Paper {
    /// ISO 216 A4, 210 × 297 mm.
    #[default]
    A4,
    /// US Letter, 215.9 × 279.4 mm.
    Letter,
}

impl Paper {
    /// Width and height, mm.
    pub fn size_mm(self) -> (f64, f64) {
        match self {
            Paper::A4 => (210.0, 297.0),
            Paper::Letter => (215.9, 279.4),
        }
    }
    /// The CSS `@page` `size` value.
    pub fn css(self) -> &'static str {
        match self {
            Paper::A4 => "A4",
            Paper::Letter => "letter",
        }
    }
    /// Width of the printed area between the margins, mm.
    pub fn content_width_mm(self) -> f64 {
        self.size_mm().0 - 2.0 * MARGIN_X_MM
    }
}

impl fmt::Display for Paper {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Paper::A4 => "a4",
            Paper::Letter => "letter",
        })
    }
}

impl FromStr for Paper {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "a4" => Ok(Paper::A4),
            "letter" => Ok(Paper::Letter),
            o => Err(format!("unknown paper '{o}': expected a4 or letter")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        // ISO 216: A4 210 × 297 mm; Letter 8.5 × 11 in, 25.4 mm per inch.
        assert_eq!(Paper::A4.size_mm(), (210.0, 297.0));
        let (w, h) = Paper::Letter.size_mm();
        assert!((w - 8.5 * 25.4).abs() < 1e-9 && (h - 11.0 * 25.4).abs() < 1e-9);
        assert_eq!("Letter".parse::<Paper>(), Ok(Paper::Letter));
        assert!("a5".parse::<Paper>().is_err());
    }
}
