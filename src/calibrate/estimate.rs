//! One estimated parameter of a calibration, the same type for both
//! fixtures: the rotation table ([`crate::calibrate::calibrate`]) and the
//! free fixture ([`crate::calibrate::free::fixture`]), and the form the
//! calibration file carries ([`crate::calibrate::file`]).
//!
//! Units: `value` and `sigma` are SI in the parameter's `unit`
//! (`rad/s`, `m/s2`, `1` for scale and cross-axis terms, `rad` for angles,
//! `rad/s per m/s2` for g-sensitivity, [`ParamKind::si_unit`]); display
//! units (°/h, mg, ppm, arcsec) come from the kind
//! ([`ParamKind::display`]) and are never stored.
//!
//! What the flags mean follows the calibration's two questions (imucal's
//! one typed result per parameter, Küderle et al. 2022): can the procedure
//! separate the term at all (`observable`, rank —
//! [`crate::calibrate::observability`]), and did this session's data pin
//! it down (`determined`, σ against the plausible range —
//! [`crate::calibrate::determined`]).

use crate::calibrate::determined::Undetermined;
use crate::calibrate::model::ParamKind;
use serde::{Deserialize, Serialize};

/// One parameter of a calibration. Serialized as one entry of the
/// calibration file's `parameters` (field names stable since format 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimate {
    /// Stable name ([`ParamKind::name`]: `gyro.bias.x`, …).
    pub name: String,
    /// SI unit of `value` and `sigma` ([`ParamKind::si_unit`]).
    pub unit: String,
    /// Value, SI. For parameters held at their prior, the prior (0).
    pub value: f64,
    /// 1σ, SI (`null` when not individually determined).
    pub sigma: Option<f64>,
    /// Whether the procedure determined it alone.
    pub observable: bool,
    /// Held at its prior (not fitted).
    pub held_at_prior: bool,
    /// `false` when the data did not pin the term down
    /// ([`crate::calibrate::determined`]): held at 0, never applied.
    /// Written only when `false`; absent means `true`.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub determined: bool,
    /// Why it is not determined: the σ it would have had, the limit, what
    /// the procedure would need.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub undetermined: Option<Undetermined>,
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

impl Estimate {
    /// A fitted parameter of `kind` with value and σ (SI); `observable`
    /// when the procedure determines it alone, `held` when it was not
    /// fitted. Determined until [`Estimate::mark_undetermined`].
    pub fn new(
        kind: ParamKind,
        value: f64,
        sigma: Option<f64>,
        observable: bool,
        held: bool,
    ) -> Self {
        Estimate {
            name: kind.name(),
            unit: kind.si_unit().into(),
            value,
            sigma,
            observable,
            held_at_prior: held,
            determined: true,
            undetermined: None,
        }
    }

    /// The kind of parameter its name stands for (`None` only for a name no
    /// model has, which [`crate::calibrate::file::CalibrationFile`] refuses
    /// when loading).
    pub fn kind(&self) -> Option<ParamKind> {
        ParamKind::from_name(&self.name)
    }

    /// The data did not determine it ([`crate::calibrate::determined`]):
    /// keep the verdict; the value is never applied.
    pub fn mark_undetermined(&mut self, why: Undetermined) {
        self.determined = false;
        self.undetermined = Some(why);
    }

    /// Display unit (`deg/h`, `mg`, `ppm`, `arcsec`, `deg`) and the value
    /// and σ in it ([`ParamKind::display`]); the SI unit and factor 1 for
    /// an unknown name.
    pub fn display(&self) -> (&'static str, f64, Option<f64>) {
        let (unit, k) = self.kind().map_or(("", 1.0), |k| k.display());
        (unit, self.value * k, self.sigma.map(|s| s * k))
    }
}
