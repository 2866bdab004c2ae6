//! The qualification table: one row per variant of a
//! [`Qualification`] (estimator × as given / with flips), its cells as
//! text, written once for both renderings — the text table of
//! `strapcal qualify` and the report's section 7.
//!
//! Every σ is in arc-minutes of latitude, 1σ (the document's `_arcmin`
//! fields, printed with 3 decimals through [`crate::io::number_format`]);
//! dwells in seconds. A σ beyond the first-order model's range
//! ([`LINEAR_LIMIT_RAD`], 10°) has no meaning, so its cell gives the bound
//! instead of a number (Method notes, "Noise limits": the σ of the latitude
//! error is the linear propagation of the noise through eq. 1.4).

use crate::geo::units::RAD_PER_ARCMIN;
use crate::io::number_format::fixed;
use crate::qualify::{Qualification, Variant, LINEAR_LIMIT_RAD};

/// Columns of a row: estimator, flips, positions, σ at the dwell, its gyro
/// white-noise, bias-instability and random-walk parts, its accelerometer
/// part, the best σ, the dwell needed and the verdict.
pub const COLUMNS: usize = 11;

/// How a σ beyond the first-order model is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeyondModel {
    /// `>10` (a terminal column; a footnote explains it).
    Bound,
    /// `> 10 (beyond the first-order model)` (a document's table cell).
    Explained,
}

/// The first-order model's range, arc-minutes.
pub fn limit_arcmin() -> f64 {
    LINEAR_LIMIT_RAD / RAD_PER_ARCMIN
}

/// One σ, arc-minutes: 3 decimals within the first-order model's range,
/// the bound beyond it.
pub fn sigma_cell(v_arcmin: f64, beyond: BeyondModel) -> String {
    let limit = limit_arcmin();
    if v_arcmin <= limit {
        fixed(v_arcmin, 3)
    } else {
        match beyond {
            BeyondModel::Bound => format!(">{limit}", limit = fixed(limit, 0)),
            BeyondModel::Explained => format!(
                "> {limit} (beyond the first-order model)",
                limit = fixed(limit, 0)
            ),
        }
    }
}

/// The cells of one variant's row (see [`COLUMNS`]).
pub fn variant_cells(v: &Variant, beyond: BeyondModel) -> [String; COLUMNS] {
    let p = v.parts_at_dwell_arcmin;
    [
        v.estimator.to_string(),
        if v.flipped { "yes" } else { "no" }.into(),
        v.positions.to_string(),
        sigma_cell(v.sigma_at_dwell_arcmin, beyond),
        sigma_cell(p.gyro_white, beyond),
        sigma_cell(p.gyro_bias_instability, beyond),
        sigma_cell(p.gyro_random_walk, beyond),
        sigma_cell(p.accel(), beyond),
        sigma_cell(v.best_sigma_arcmin, beyond),
        v.dwell_needed_s
            .map_or("none".into(), |t| format!("{t} s", t = fixed(t, 0))),
        v.verdict.clone(),
    ]
}

/// Every variant's row, in the document's order.
pub fn rows(q: &Qualification, beyond: BeyondModel) -> Vec<[String; COLUMNS]> {
    q.variants
        .iter()
        .map(|v| variant_cells(v, beyond))
        .collect()
}

/// Whether some variant's σ at the dwell or best σ lies beyond the
/// first-order model (the text table's footnote).
pub fn any_beyond_model(q: &Qualification) -> bool {
    let limit = limit_arcmin();
    q.variants
        .iter()
        .any(|v| v.sigma_at_dwell_arcmin > limit || v.best_sigma_arcmin > limit)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first-order model's range is 10° = 600′ (LINEAR_LIMIT_RAD's
    /// definition); a σ at the bound is still a number, above it the bound.
    #[test]
    fn sigma_beyond_the_model_gives_the_bound() {
        assert_eq!(limit_arcmin().round(), 600.0);
        assert_eq!(sigma_cell(0.12345, BeyondModel::Bound), "0.123");
        assert_eq!(sigma_cell(599.9994, BeyondModel::Explained), "599.999");
        assert_eq!(sigma_cell(600.5, BeyondModel::Bound), ">600");
        assert_eq!(
            sigma_cell(f64::INFINITY, BeyondModel::Explained),
            "> 600 (beyond the first-order model)"
        );
        // NaN compares false: never printed as a number.
        assert_eq!(sigma_cell(f64::NAN, BeyondModel::Bound), ">600");
    }
}
