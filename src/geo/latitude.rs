//! The geodetic latitude φ of a site, with the one range rule every flag,
//! manifest and library entry point applies.
//!
//! Radians inside ([`Latitude::rad`]), degrees (or D:M:S, through
//! [`crate::geo::units::parse_angle_deg`]) at the edges. Two rules, and
//! only two:
//!
//! * **a site** ([`Latitude::from_deg`], [`Latitude::parse`]): any
//!   latitude on the Earth, |φ| ≤ 90° ([`SITE_MAX_DEG`]);
//! * **a latitude to be estimated or qualified**
//!   ([`Latitude::estimable`]): |φ| ≤ 89° ([`ESTIMABLE_MAX_DEG`]). The
//!   horizontal Earth rate `Ω cos φ` that eq. 1.4 of the method divides by
//!   vanishes at the poles, so the latitude's first-order sensitivity to
//!   the sensor errors grows as `1/cos φ` (paper eq. 4.3; 57× at 89°, ∞ at
//!   90°): `plan` and `qualify` refuse a site where the prediction would be
//!   meaningless.
//!
//! A third, narrower check belongs to one table only: the §4 requirements
//! table ([`Latitude::off_pole`], strictly inside ±90°) divides by cos φ.
//!
//! **Defaults.** A command that can run without a latitude takes the one
//! default of its use, defined here and nowhere else (every flag's
//! `default_value_t` names one of these constants):
//!
//! * [`PAPER_TABLE_DEG`] (60°) for `budget`: the latitude of the paper's
//!   §4 requirements table, so that the default output is that table;
//! * [`KYIV_DEG`] (50°27′00″) for `procedure show`: the site of the
//!   paper's Kyiv experiment, where the shipped procedures were measured;
//! * [`PLANNING_DEG`] (45°) for `plan` and `qualify`: a mid-latitude, where
//!   the horizontal and vertical Earth rates are equal, for predictions
//!   made before the site is known.

use crate::geo::units::parse_angle_deg;
use std::fmt;

/// Largest |latitude| of a site, degrees.
pub const SITE_MAX_DEG: f64 = 90.0;
/// Largest |latitude| at which a latitude is estimated or qualified,
/// degrees (see the module docs).
pub const ESTIMABLE_MAX_DEG: f64 = 89.0;

/// The default latitude of `budget`, degrees: the paper's §4 requirements
/// table is computed at φ = 60° (method §4, `requirements-table.csv`).
pub const PAPER_TABLE_DEG: f64 = 60.0;
/// The default latitude of `procedure show`, degrees: Kyiv, 50°27′00″, the
/// site of the paper's first experiment (method, experiments table).
pub const KYIV_DEG: f64 = 50.45;
/// The default latitude of `plan` and `qualify`, degrees: 45°, where
/// `Ω cos φ = Ω sin φ`, for a prediction made before the site is known.
pub const PLANNING_DEG: f64 = 45.0;

/// A site latitude within ±90°. It keeps the value as given and its
/// conversion (degrees given → radians by `to_radians`, or the reverse),
/// so that a latitude passed through the type is bit for bit the number
/// the code computed before the type existed.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Latitude {
    deg: f64,
    rad: f64,
}

impl Latitude {
    /// A latitude in degrees under the site rule (finite, |φ| ≤ 90°).
    ///
    /// # Errors
    /// The one-line reason, without the flag or field (the caller names it).
    pub fn from_deg(deg: f64) -> Result<Latitude, String> {
        if deg.is_finite() && deg.abs() <= SITE_MAX_DEG {
            Ok(Latitude {
                deg,
                rad: deg.to_radians(),
            })
        } else {
            Err("latitude must be within ±90°".into())
        }
    }

    /// A latitude in radians under the site rule.
    ///
    /// # Errors
    /// As [`Latitude::from_deg`].
    pub fn from_rad(rad: f64) -> Result<Latitude, String> {
        if rad.is_finite() && rad.abs() <= std::f64::consts::FRAC_PI_2 {
            Ok(Latitude {
                deg: rad.to_degrees(),
                rad,
            })
        } else {
            Err("latitude must be within ±90°".into())
        }
    }

    /// Parse degrees (`50.45`) or D:M:S (`50:27:00`) under the site rule.
    ///
    /// # Errors
    /// Not an angle, or beyond ±90°.
    ///
    /// # Examples
    /// ```
    /// use strapcal::geo::latitude::Latitude;
    /// assert!((Latitude::parse("50:27:00").unwrap().deg() - 50.45).abs() < 1e-12);
    /// assert!(Latitude::parse("91").is_err());
    /// assert!(Latitude::parse("89.5").unwrap().estimable().is_err());
    /// ```
    pub fn parse(text: &str) -> Result<Latitude, String> {
        Latitude::from_deg(parse_angle_deg(text)?)
    }

    /// The second rule: the latitude is one at which a latitude can be
    /// estimated (|φ| ≤ 89°, see the module docs).
    ///
    /// # Errors
    /// The reason, naming the poles.
    pub fn estimable(self) -> Result<Latitude, String> {
        if self.deg().abs() <= ESTIMABLE_MAX_DEG {
            Ok(self)
        } else {
            Err(
                "latitude must be within ±89°: the latitude's sensitivity diverges at the poles"
                    .into(),
            )
        }
    }

    /// The rule of the §4 requirements table: strictly inside ±90°, where
    /// cos φ > 0 (the table's eqs. 4.5 and 4.8 divide by it).
    ///
    /// # Errors
    /// The reason, for a latitude at a pole.
    pub fn off_pole(self) -> Result<Latitude, String> {
        if self.rad().abs() < std::f64::consts::FRAC_PI_2 {
            Ok(self)
        } else {
            Err("latitude must be strictly between -90 and 90 degrees".into())
        }
    }

    /// Radians.
    pub fn rad(self) -> f64 {
        self.rad
    }

    /// Degrees.
    pub fn deg(self) -> f64 {
        self.deg
    }
}

impl std::str::FromStr for Latitude {
    type Err = String;
    fn from_str(s: &str) -> Result<Latitude, String> {
        Latitude::parse(s)
    }
}

impl fmt::Display for Latitude {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}°", self.deg())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_rules_at_their_edges() {
        assert!(Latitude::from_deg(90.0).is_ok());
        assert!(Latitude::from_deg(-90.0).is_ok());
        assert!(Latitude::from_deg(90.000001).is_err());
        assert!(Latitude::from_deg(f64::NAN).is_err());
        assert!(Latitude::from_deg(89.0).unwrap().estimable().is_ok());
        assert!(Latitude::from_deg(-89.0).unwrap().estimable().is_ok());
        assert!(Latitude::from_deg(89.01).unwrap().estimable().is_err());
        assert!(Latitude::from_rad(std::f64::consts::FRAC_PI_2).is_ok());
        assert!(Latitude::parse("-0:30:00").unwrap().deg() == -0.5);
        assert!(Latitude::from_deg(89.999).unwrap().off_pole().is_ok());
        assert!(Latitude::from_deg(-90.0).unwrap().off_pole().is_err());
        assert!(Latitude::from_rad(std::f64::consts::FRAC_PI_2)
            .unwrap()
            .off_pole()
            .is_err());
    }
}
