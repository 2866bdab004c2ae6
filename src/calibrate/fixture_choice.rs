//! Which fixture model a calibration gets: the table (declared faces and
//! angles, [`crate::calibrate::model`]) or the free fixture (unknown static
//! attitudes and the motions between them, [`crate::calibrate::free`]),
//! and, for `auto`, the rule that picks one: the table first, the free
//! fixture when the procedure declares no faces or when the table fit's
//! misfit check ([`crate::calibrate::misfit`]) says the declared attitudes
//! do not describe the data.
//!
//! No units of its own; the misfit ratios are dimensionless.

use super::misfit::Misfit;
use super::model::ModelKind;
use crate::dataset::procedure::Procedure;
use crate::io::number_format::fixed;
use serde::Serialize;

/// The fixture model asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fixture {
    /// A rotation table: declared faces and table angles.
    Table,
    /// Unknown static attitudes and the motions between them.
    Free,
    /// The table first; free when the procedure declares no faces or the
    /// table fit's misfit check flags it.
    Auto,
}

/// What `auto` chose, and why (the `fixture_choice` of the calibrate
/// documents).
#[derive(Debug, Clone, Serialize)]
pub struct FixtureChoice {
    /// `table` or `free`.
    pub chosen: &'static str,
    /// Why, in words.
    pub reason: String,
    /// The table fit's largest misfit ratio, when it was fitted.
    pub table_misfit_ratio: Option<f64>,
}

/// The first fit to run for `requested` on `procedure`.
#[derive(Debug, Clone)]
pub enum FirstFit {
    /// The free fixture; with the choice when `auto` made it.
    Free(Option<FixtureChoice>),
    /// The table fit (for `auto`, to be judged by [`choose_after_table_fit`]).
    Table,
}

/// The fixture to fit first: `free` as asked, `auto` on a procedure
/// without declared faces (the table model cannot be fitted), the table
/// otherwise.
pub fn choose_fixture(requested: Fixture, procedure: &Procedure) -> FirstFit {
    match requested {
        Fixture::Free => FirstFit::Free(None),
        Fixture::Auto if !procedure.declares_faces() => FirstFit::Free(Some(FixtureChoice {
            chosen: "free",
            reason: format!(
                "procedure '{}' declares no faces: the table model cannot be fitted",
                procedure.name
            ),
            table_misfit_ratio: None,
        })),
        _ => FirstFit::Table,
    }
}

/// `auto` after the table fit: the free fixture when the table fit's
/// misfit check flagged it (the attitudes are not the declared ones), the
/// table otherwise; `model` is the table fit's sensor model (with
/// `bias-scale` the misfit may instead be the cross-axis terms, and the
/// reason says so).
pub fn choose_after_table_fit(misfit: &Misfit, model: ModelKind) -> FixtureChoice {
    let largest = misfit
        .groups
        .iter()
        .filter_map(|g| g.ratio)
        .fold(0.0, f64::max);
    if misfit.flagged {
        FixtureChoice {
            chosen: "free",
            reason: format!(
                "the table fit's misfit check flagged it (largest ratio {largest} > {}): \
                 the attitudes are not the declared ones, so the free fixture was fitted{}",
                misfit.ratio_max,
                if model == ModelKind::BiasScale {
                    " (with the bias-scale model the table misfit may instead be the cross-axis terms: try the table fixture with the full model)"
                } else {
                    ""
                },
                largest = fixed(largest, 1)
            ),
            table_misfit_ratio: Some(largest),
        }
    } else {
        FixtureChoice {
            chosen: "table",
            reason: format!(
                "the table fit's misfit check passed (largest ratio {largest} ≤ {})",
                misfit.ratio_max,
                largest = fixed(largest, 2)
            ),
            table_misfit_ratio: Some(largest),
        }
    }
}
