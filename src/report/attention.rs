//! What the reader must see first: the report's "Attention" block, on its
//! first page. It gathers, from the same documents the commands print, the
//! misfit check's verdict (`misfit.flagged` of `strapcal calibrate --json`),
//! every warning the commands print on the terminal (dataset and step
//! checks, the calibration's identity check, the misfit warning, the Allan
//! analyses' warnings, the sweep's warnings) and every parameter the
//! procedure did not determine, with the reason.
//!
//! No numbers are computed here; values keep the units of the documents
//! they come from (the misfit figures are in the misfit warning's own
//! words). "Determined" is today the calibration file's `observable` flag
//! (rank of the weighted Jacobian, Golub & Van Loan 2013 §5.5); the test
//! lives in one function, [`determined`], so a richer rule (σ against the
//! plausible range of the term) enters the report in one place.

use crate::calibrate::estimate::Estimate;
use crate::calibrate::file::CalibrationFile;
use crate::io::number_format::fixed;
use serde::Serialize;

/// The first-page block.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Attention {
    /// The misfit check of the calibration fitted by the report: `true`
    /// when it flagged the fit, `false` when it passed, `null` when there
    /// is no fit to check (no calibration, or a calibration file).
    pub misfit_flagged: Option<bool>,
    /// The misfit check in one line (passed with its largest ratio, or the
    /// warning), `null` without a fit.
    pub misfit_summary: Option<String>,
    /// Every warning the commands print, each once, in the order: datasets
    /// (sweep, then calibration sessions), the calibration (identity and
    /// misfit), the sweep, the noise analyses.
    pub warnings: Vec<AttentionWarning>,
    /// Every parameter of the calibration that is not determined.
    pub undetermined: Vec<UndeterminedParam>,
}

/// One warning and where it comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttentionWarning {
    /// What raised it: `sweep dataset PATH`, `calibration dataset PATH`,
    /// `calibration`, `sweep`, `noise PATH`.
    pub source: String,
    /// The warning as the command prints it.
    pub text: String,
}

/// A parameter the procedure did not determine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UndeterminedParam {
    /// Stable name (`gyro.scale.x`, `table.tilt.y`, …).
    pub name: String,
    /// `sensor` (a term `apply` would correct) or `fixture` (a nuisance
    /// angle of the table or the mounting, never applied to the sensor).
    pub kind: &'static str,
    /// `held at prior` or `combination only`.
    pub status: &'static str,
    /// Why, in words (the procedure's combination when there is one).
    pub reason: String,
}

/// `true` when the calibration determined `p` individually.
pub fn determined(p: &Estimate) -> bool {
    p.observable && p.determined
}

/// The parameters of `file` that are not determined, with the reason.
pub fn undetermined(file: &CalibrationFile) -> Vec<UndeterminedParam> {
    file.parameters
        .iter()
        .filter(|p| !determined(p))
        .map(|p| {
            let kind = if p.name.starts_with("gyro.") || p.name.starts_with("accel.") {
                "sensor"
            } else {
                "fixture"
            };
            let combo = file
                .observability
                .combinations
                .iter()
                .find(|c| c.held == p.name)
                .or_else(|| {
                    file.observability
                        .combinations
                        .iter()
                        .find(|c| c.partners.iter().any(|(n, _)| *n == p.name))
                });
            let (status, reason) = if let Some(u) = &p.undetermined {
                ("not determined by the data", u.reason.clone())
            } else if p.held_at_prior {
                (
                    "held at prior",
                    match combo {
                        Some(c) => format!("procedure '{}': {}", file.procedure, c.description),
                        None => format!(
                            "procedure '{}' does not observe it: held at its prior 0",
                            file.procedure
                        ),
                    },
                )
            } else {
                (
                    "combination only",
                    match combo {
                        Some(c) => format!(
                            "procedure '{}' determines only a combination: {}",
                            file.procedure, c.description
                        ),
                        None => format!(
                            "procedure '{}' determines only a combination with other terms",
                            file.procedure
                        ),
                    },
                )
            };
            UndeterminedParam {
                name: p.name.clone(),
                kind,
                status,
                reason,
            }
        })
        .collect()
}

/// Collects warnings once each, keeping the first source that raised them.
#[derive(Debug, Default)]
pub struct WarningList(Vec<AttentionWarning>);

impl WarningList {
    /// Add `texts` from `source`, skipping those already listed.
    pub fn extend<'a>(&mut self, source: &str, texts: impl IntoIterator<Item = &'a String>) {
        for t in texts {
            if !self.0.iter().any(|w| w.text == *t) {
                self.0.push(AttentionWarning {
                    source: source.to_string(),
                    text: t.clone(),
                });
            }
        }
    }
    /// The list.
    pub fn into_vec(self) -> Vec<AttentionWarning> {
        self.0
    }
}

/// The misfit check in one line: the warning when flagged, else that it
/// passed with the largest ratio against the threshold.
pub fn misfit_summary(m: &crate::calibrate::misfit::Misfit) -> String {
    match m.warning() {
        Some(w) if m.flagged => w,
        _ => {
            let largest = m
                .groups
                .iter()
                .filter_map(|g| g.ratio)
                .filter(|r| r.is_finite())
                .fold(None, |a: Option<f64>, r| Some(a.map_or(r, |a| a.max(r))));
            match largest {
                Some(r) => format!(
                    "passed: the largest ratio of the σ the fit needed to the scatter the data support ({}) is {r} ≤ {}",
                    m.source, m.ratio_max,
                    r = fixed(r, 2)
                ),
                None => format!(
                    "passed: no residual group has a supported scatter to compare with ({})",
                    m.source
                ),
            }
        }
    }
}
