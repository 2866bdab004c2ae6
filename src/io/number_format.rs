//! Numbers as text: the one number formatter of every text, Markdown, SVG
//! and HTML rendering (the command tables, the report, the figures'
//! labels, the library's messages).
//!
//! Rules every function here keeps:
//!
//! * **never NaN or inf**: a non-finite value, or an absent one (the
//!   `_opt` forms), is written [`MISSING`] (`—`), so no rendering ever
//!   prints `NaN`/`inf` (the house rule);
//! * **units are the caller's**: the value is printed as given, in the
//!   display unit the caller converted it to (SI inside, converted once when
//!   printing);
//! * Rust's own rounding (`{:.N}`, `{:.Ne}` of the exact binary value),
//!   so a number printed here is byte for byte what the
//!   commands printed before this module existed.
//!
//! The styles differ on purpose, each for one kind of column:
//!
//! | function | style | for |
//! |---|---|---|
//! | [`fixed`], [`fixed_opt`] | `N` decimals | columns with a unit and a known resolution (deg/h, m/s², %) |
//! | [`signed`], [`signed_opt`] | sign, 4 decimals; `±d.dddde±x` outside [1e-3, 1e6) | parameter values (a bias's sign is information) |
//! | [`unsigned`], [`unsigned_opt`] | as [`signed`] without a forced `+` | magnitudes and limits |
//! | [`sigma`] | as [`unsigned`] of \|v\| | standard deviations (a σ has no sign) |
//! | [`compact`] | 4 significant digits; `d.ddde±x` outside [1e-3, 1e5) | noise coefficients in messages and figure labels, whose magnitudes span many decades |
//! | [`short`] | 4 decimals; `d.ddde±x` outside [1e-3, 1e4) | the misfit's noise floors in its messages (kept apart from [`compact`]: those messages are written into calibration files, and the shipped ones must stay byte-identical) |
//! | [`scientific`] | always `d.ddde±x` | `plan`'s noise densities and expected σ, compared across parameters of different units |
//! | [`fixed_signed`] | `N` decimals with a forced sign | signed quantities with a known resolution (a latitude error in ′, a sensitivity, a z score) |
//! | [`exponent`], [`exponent_signed`] | always `d.{N}e±x` (signed: a forced sign) | a unit's history (values and changes of any magnitude), `budget`'s and `history`'s columns |

/// What every formatter prints for an absent or non-finite number.
pub const MISSING: &str = "—";

/// `decimals` decimals (`{:.N}`), [`MISSING`] when not finite.
///
/// # Examples
/// ```
/// use strapcal::io::number_format::fixed;
/// assert_eq!(fixed(1.23456, 3), "1.235");
/// assert_eq!(fixed(f64::NAN, 3), "—");
/// ```
pub fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        MISSING.into()
    }
}

/// [`fixed`] of an optional number ([`MISSING`] when absent).
pub fn fixed_opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| MISSING.into(), |x| fixed(x, decimals))
}

/// Engineering style for parameter tables: a forced sign and 4 decimals,
/// a 4-decimal exponent when |v| is outside [1e-3, 1e6) (and not 0).
///
/// # Examples
/// ```
/// use strapcal::io::number_format::signed;
/// assert_eq!(signed(0.5), "+0.5000");
/// assert_eq!(signed(-2.5e-5), "-2.5000e-5");
/// assert_eq!(signed(0.0), "+0.0000");
/// ```
pub fn signed(v: f64) -> String {
    if !v.is_finite() {
        return MISSING.into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        format!("{v:+.4e}")
    } else {
        format!("{v:+.4}")
    }
}

/// [`signed`] of an optional number.
pub fn signed_opt(v: Option<f64>) -> String {
    v.map_or_else(|| MISSING.into(), signed)
}

/// [`signed`] without the forced `+` (a negative value keeps its `-`).
pub fn unsigned(v: f64) -> String {
    let s = signed(v);
    s.strip_prefix('+').map_or(s.clone(), str::to_string)
}

/// [`unsigned`] of an optional number.
pub fn unsigned_opt(v: Option<f64>) -> String {
    v.map_or_else(|| MISSING.into(), unsigned)
}

/// A standard deviation: [`unsigned`] of |v|.
pub fn sigma(v: f64) -> String {
    unsigned(v.abs())
}

/// Four significant digits, a 3-decimal exponent when |v| is outside
/// [1e-3, 1e5) (and not 0).
///
/// # Examples
/// ```
/// use strapcal::io::number_format::compact;
/// assert_eq!(compact(0.012346), "0.01235");
/// assert_eq!(compact(123.456), "123.5");
/// assert_eq!(compact(2.0e-6), "2.000e-6");
/// ```
pub fn compact(v: f64) -> String {
    if !v.is_finite() {
        return MISSING.into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        let digits = if a == 0.0 {
            0
        } else {
            (3 - a.log10().floor() as i32).max(0) as usize
        };
        format!("{v:.digits$}")
    }
}

/// Four decimals, a 3-decimal exponent when |v| is outside [1e-3, 1e4)
/// (and not 0).
///
/// # Examples
/// ```
/// use strapcal::io::number_format::short;
/// assert_eq!(short(0.25), "0.2500");
/// assert_eq!(short(12346.0), "1.235e4");
/// ```
pub fn short(v: f64) -> String {
    if !v.is_finite() {
        return MISSING.into();
    }
    if v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// Always scientific, 3 decimals on the mantissa.
///
/// # Examples
/// ```
/// use strapcal::io::number_format::scientific;
/// assert_eq!(scientific(0.00123), "1.230e-3");
/// assert_eq!(scientific(f64::INFINITY), "—");
/// ```
pub fn scientific(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        MISSING.into()
    }
}

/// `decimals` decimals with a forced sign (`{:+.N}`), [`MISSING`] when
/// not finite.
///
/// # Examples
/// ```
/// use strapcal::io::number_format::fixed_signed;
/// assert_eq!(fixed_signed(1.23456, 3), "+1.235");
/// assert_eq!(fixed_signed(-0.5, 1), "-0.5");
/// ```
pub fn fixed_signed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:+.decimals$}")
    } else {
        MISSING.into()
    }
}

/// Always scientific with `decimals` mantissa decimals (`{:.Ne}`),
/// [`MISSING`] when not finite.
///
/// # Examples
/// ```
/// use strapcal::io::number_format::exponent;
/// assert_eq!(exponent(0.00123, 1), "1.2e-3");
/// ```
pub fn exponent(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$e}")
    } else {
        MISSING.into()
    }
}

/// [`exponent`] with a forced sign (`{:+.Ne}`).
///
/// # Examples
/// ```
/// use strapcal::io::number_format::exponent_signed;
/// assert_eq!(exponent_signed(1234.0, 2), "+1.23e3");
/// ```
pub fn exponent_signed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:+.decimals$e}")
    } else {
        MISSING.into()
    }
}

/// [`fixed`] appended to `out` without a new `String` (the simulator's
/// sample lines, millions of cells: the same bytes as `fixed`).
pub fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    use std::fmt::Write as _;
    if v.is_finite() {
        let _ = write!(out, "{v:.decimals$}");
    } else {
        out.push_str(MISSING);
    }
}

/// [`exponent`] appended to `out` without a new `String` (as
/// [`push_fixed`]).
pub fn push_exponent(out: &mut String, v: f64, decimals: usize) {
    use std::fmt::Write as _;
    if v.is_finite() {
        let _ = write!(out, "{v:.decimals$e}");
    } else {
        out.push_str(MISSING);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected strings written by hand from the rules in the module docs
    /// and checked against Python's `format(v, '+.4f')`, `'.3e'`, … (the
    /// same digits; Python writes the exponent as `e-04`, Rust as `e-4`).
    /// The appending forms print what the returning ones print.
    #[test]
    fn appending_forms_equal_the_returning_ones() {
        for v in [
            0.0,
            -0.0,
            1.5e-9,
            -123.456789,
            9.99e7,
            f64::NAN,
            f64::NEG_INFINITY,
        ] {
            for d in [0, 3, 9] {
                let mut s = String::from("x");
                push_fixed(&mut s, v, d);
                push_exponent(&mut s, v, d);
                assert_eq!(s, format!("x{}{}", fixed(v, d), exponent(v, d)));
            }
        }
    }

    #[test]
    fn styles_at_their_edges() {
        assert_eq!(fixed(-0.0004, 3), "-0.000");
        assert_eq!(fixed_opt(None, 2), "—");
        assert_eq!(signed(1e-3), "+0.0010");
        assert_eq!(signed(9.99e-4), "+9.9900e-4");
        assert_eq!(signed(1e6), "+1.0000e6");
        assert_eq!(signed_opt(Some(f64::NAN)), "—");
        assert_eq!(unsigned(-1.5), "-1.5000");
        assert_eq!(unsigned(1.5), "1.5000");
        assert_eq!(unsigned_opt(None), "—");
        assert_eq!(sigma(-0.25), "0.2500");
        assert_eq!(compact(0.0), "0");
        assert_eq!(compact(1e5), "1.000e5");
        assert_eq!(compact(99999.0), "99999");
        assert_eq!(compact(-0.5), "-0.5000");
        assert_eq!(short(1e-4), "1.000e-4");
        assert_eq!(short(0.0), "0.0000");
        assert_eq!(short(f64::NAN), "—");
        assert_eq!(scientific(0.0), "0.000e0");
        for f in [
            fixed(f64::INFINITY, 1),
            signed(f64::NEG_INFINITY),
            compact(f64::NAN),
        ] {
            assert_eq!(f, MISSING);
        }
    }
}
