//! Lot qualification from the records: every unit of a lot with its last
//! calibration and verdict, the yield with the decision rule used, per
//! parameter the mean, sample standard deviation and process capability
//! against the specification's limits, robust-z outliers, and the units
//! whose last calibration moved significantly from the previous one.
//!
//! # Formulas
//! - mean x̄ and sample standard deviation s (n − 1) over the lot's units;
//! - the specification's limits are symmetric, |x| ≤ L, so LSL = −L and
//!   USL = +L; Cp = (USL − LSL)/(6s), Cpk = min(USL − x̄, x̄ − LSL)/(3s)
//!   (Montgomery 2013, *Introduction to Statistical Quality Control*,
//!   §8.3). s is the overall sample SD of one lot, so in AIAG terms these
//!   are Pp/Ppk;
//! - robust z = 0.6745 (x − median)/MAD, an outlier when |z| > 3.5
//!   (Iglewicz & Hoaglin 1993, *How to Detect and Handle Outliers*, §3.3);
//! - decision rule (ILAC-G8:09/2019 §4): *simple* acceptance passes
//!   |x| ≤ L; *guarded* acceptance with guard band w = U (k = 2) passes
//!   |x| + U ≤ L. A parameter without σ fails guarded acceptance's
//!   requirement and is `NOT DETERMINED`, as is one the procedure could
//!   not determine. Without a specification a unit passes when its fit's
//!   misfit check passed (`fit-ok`);
//! - histogram bins (Sturges 1926): k = ⌈log₂ n⌉ + 1 bins of equal width
//!   w = (max − min)/k over the lot's values; a value x falls in bin
//!   ⌊(x − min)/w⌋, the maximum in the last bin. One bin when all values
//!   are equal.

use super::history::{history, COVERAGE_K, FLAG_Z};
use super::Record;
use crate::geo::units::{RAD_PER_ARCSEC, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::io::number_format::{exponent, fixed};
use crate::report::spec::Spec;
use serde::Serialize;

/// |robust z| above which a unit is an outlier of a parameter.
pub const ROBUST_Z_MAX: f64 = 3.5;

/// The decision rule of a verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DecisionRule {
    /// |x| ≤ L.
    Simple,
    /// |x| + U ≤ L, U = 2σ.
    Guarded,
}

impl std::str::FromStr for DecisionRule {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "simple" => Ok(DecisionRule::Simple),
            "guarded" => Ok(DecisionRule::Guarded),
            o => Err(format!(
                "unknown decision rule '{o}': expected simple or guarded"
            )),
        }
    }
}

/// The document of `strapcal lot LOT --json`.
#[derive(Debug, Clone, Serialize)]
pub struct LotReport {
    /// `strapcal-lot`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// The lot.
    pub lot: String,
    /// The decision rule, in words.
    pub decision_rule: String,
    /// The rule's tag.
    pub rule: DecisionRule,
    /// The specification's limits (absent: verdicts from the misfit check).
    pub spec: Option<Spec>,
    /// Units.
    pub units: Vec<LotUnit>,
    /// Units that pass.
    pub passed: usize,
    /// passed / units.
    pub yield_fraction: f64,
    /// Per parameter.
    pub parameters: Vec<LotParameter>,
}

/// One unit of a lot.
#[derive(Debug, Clone, Serialize)]
pub struct LotUnit {
    /// Serial.
    pub serial: String,
    /// Its last calibration's record.
    pub record_id: i64,
    /// Calibrations recorded.
    pub calibrations: usize,
    /// `PASS`, `FAIL` or `NOT DETERMINED`.
    pub verdict: String,
    /// Parameters outside their limit under the rule.
    pub failed: Vec<String>,
    /// Parameters whose last change had |z| > 3.
    pub moved: Vec<String>,
}

/// One parameter over a lot.
#[derive(Debug, Clone, Serialize)]
pub struct LotParameter {
    /// Name.
    pub name: String,
    /// SI unit.
    pub unit: String,
    /// Units with a determined value.
    pub n: usize,
    /// Mean, SI.
    pub mean: f64,
    /// Sample standard deviation (n − 1), SI (`null` for n < 2).
    pub sd: Option<f64>,
    /// Specification limit L (|x| ≤ L), SI.
    pub limit: Option<f64>,
    /// Cp.
    pub cp: Option<f64>,
    /// Cpk.
    pub cpk: Option<f64>,
    /// Median, SI.
    pub median: f64,
    /// Median absolute deviation, SI.
    pub mad: f64,
    /// Units with |robust z| > 3.5: (serial, z).
    pub outliers: Vec<(String, f64)>,
    /// Values, in unit order (serial, value): for histograms.
    pub values: Vec<(String, f64)>,
    /// The histogram of the values (SI).
    pub histogram: Bins,
}

/// Histogram bins of one parameter.
#[derive(Debug, Clone, Serialize)]
pub struct Bins {
    /// Bin edges, ascending, SI (`counts` + 1 of them).
    pub edges: Vec<f64>,
    /// Units per bin.
    pub counts: Vec<usize>,
}

/// The Sturges bins of `values` (non-empty; see the module's formulas).
pub fn bins(values: &[f64]) -> Bins {
    let n = values.len();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if n == 0 || hi <= lo || !(hi - lo).is_finite() {
        let half = if lo.is_finite() && lo != 0.0 {
            lo.abs() * 1e-3
        } else {
            1e-12
        };
        let c = if lo.is_finite() { lo } else { 0.0 };
        return Bins {
            edges: vec![c - half, c + half],
            counts: vec![n],
        };
    }
    let k = (n as f64).log2().ceil() as usize + 1;
    let w = (hi - lo) / k as f64;
    let mut edges: Vec<f64> = (0..k).map(|i| lo + i as f64 * w).collect();
    edges.push(hi);
    let mut counts = vec![0usize; k];
    for &v in values {
        let i = (((v - lo) / w).floor() as usize).min(k - 1);
        counts[i] += 1;
    }
    Bins { edges, counts }
}

/// The limit of parameter `name` under `spec`, SI.
pub fn limit_si(spec: &Spec, name: &str) -> Option<f64> {
    let mut parts = name.split('.');
    let (triad, kind) = (parts.next()?, parts.next()?);
    let t = match triad {
        "gyro" => &spec.gyro,
        "accel" => &spec.accel,
        _ => return None,
    };
    match (triad, kind) {
        ("gyro", "bias") => t.bias_deg_h.map(|l| l * RAD_S_PER_DEG_H),
        ("accel", "bias") => t.bias_mg.map(|l| l * 1e-3 * STANDARD_GRAVITY_M_S2),
        (_, "scale") => t.scale_ppm.map(|l| l * 1e-6),
        (_, "cross") => t.misalignment_arcsec.map(|l| l * RAD_PER_ARCSEC),
        _ => None,
    }
}

/// The lot report of `lot` from its records (`calibrate` records; a
/// unit's last calibration counts).
pub fn lot_report(
    lot: &str,
    records: &[Record],
    spec: Option<&Spec>,
    rule: DecisionRule,
) -> LotReport {
    let mut serials: Vec<String> = records
        .iter()
        .filter(|r| r.run.command == "calibrate" && r.run.lot.as_deref() == Some(lot))
        .filter_map(|r| r.run.serial.clone())
        .collect();
    serials.sort();
    serials.dedup();
    let mut units = Vec::new();
    let mut last: Vec<&Record> = Vec::new();
    for s in &serials {
        let h = history(s, records);
        let Some(lr) = h.calibrations.last() else {
            continue;
        };
        let Some(rec) = records.iter().find(|r| r.id == lr.record_id) else {
            continue;
        };
        let moved = h
            .parameters
            .iter()
            .filter(|p| p.changes.last().is_some_and(|c| c.flagged))
            .map(|p| p.name.clone())
            .collect();
        let (verdict, failed) = verdict(rec, spec, rule);
        units.push(LotUnit {
            serial: s.clone(),
            record_id: rec.id,
            calibrations: h.calibrations.len(),
            verdict,
            failed,
            moved,
        });
        last.push(rec);
    }
    let mut names: Vec<(String, String)> = Vec::new();
    for r in &last {
        for p in &r.run.parameters {
            if p.observable && !names.iter().any(|(n, _)| n == &p.name) {
                names.push((p.name.clone(), p.unit.clone()));
            }
        }
    }
    let parameters = names
        .into_iter()
        .filter_map(|(name, unit)| {
            let values: Vec<(String, f64)> = last
                .iter()
                .filter_map(|r| {
                    r.parameter(&name)
                        .filter(|p| p.observable)
                        .map(|p| (r.run.serial.clone().unwrap_or_default(), p.value))
                })
                .collect();
            parameter(name, unit, values, spec)
        })
        .collect();
    let passed = units.iter().filter(|u| u.verdict == "PASS").count();
    LotReport {
        format: "strapcal-lot",
        format_version: 1,
        lot: lot.to_string(),
        decision_rule: match (spec, rule) {
            (None, _) => "no specification: a unit passes when its fit's misfit check passed".into(),
            (Some(_), DecisionRule::Simple) => {
                "simple acceptance (ILAC-G8 §4.2.1): pass when |x| ≤ L for every specified parameter".into()
            }
            (Some(_), DecisionRule::Guarded) => format!(
                "guarded acceptance (ILAC-G8 §4.2.2), guard band w = U (k = {COVERAGE_K}): pass when |x| + U ≤ L for every specified parameter"
            ),
        },
        rule,
        spec: spec.copied(),
        yield_fraction: if units.is_empty() {
            0.0
        } else {
            passed as f64 / units.len() as f64
        },
        passed,
        units,
        parameters,
    }
}

fn verdict(rec: &Record, spec: Option<&Spec>, rule: DecisionRule) -> (String, Vec<String>) {
    let Some(spec) = spec else {
        let v = match rec.run.verdict.as_deref() {
            Some("fit-ok") => "PASS",
            Some(_) => "FAIL",
            None => "NOT DETERMINED",
        };
        return (v.into(), Vec::new());
    };
    let mut failed = Vec::new();
    let mut undetermined = false;
    for p in &rec.run.parameters {
        let Some(l) = limit_si(spec, &p.name) else {
            continue;
        };
        if !p.observable {
            undetermined = true;
            continue;
        }
        let guard = match rule {
            DecisionRule::Simple => Some(0.0),
            DecisionRule::Guarded => p.sigma.map(|s| COVERAGE_K * s),
        };
        match guard {
            Some(w) if p.value.abs() + w <= l => {}
            Some(_) => failed.push(p.name.clone()),
            None => undetermined = true,
        }
    }
    let v = if !failed.is_empty() {
        "FAIL"
    } else if undetermined {
        "NOT DETERMINED"
    } else {
        "PASS"
    };
    (v.into(), failed)
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

fn parameter(
    name: String,
    unit: String,
    values: Vec<(String, f64)>,
    spec: Option<&Spec>,
) -> Option<LotParameter> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().map(|v| v.1).sum::<f64>() / n as f64;
    let sd = (n >= 2).then(|| {
        (values.iter().map(|v| (v.1 - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    });
    let limit = spec.and_then(|s| limit_si(s, &name));
    let (cp, cpk) = match (limit, sd) {
        (Some(l), Some(s)) if s > 0.0 => (
            Some(2.0 * l / (6.0 * s)),
            Some((l - mean).min(mean + l) / (3.0 * s)),
        ),
        _ => (None, None),
    };
    let mut sorted: Vec<f64> = values.iter().map(|v| v.1).collect();
    sorted.sort_by(f64::total_cmp);
    let med = median(&sorted);
    let mut dev: Vec<f64> = sorted.iter().map(|v| (v - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = median(&dev);
    let outliers = if mad > 0.0 {
        values
            .iter()
            .map(|(s, v)| (s.clone(), 0.6745 * (v - med) / mad))
            .filter(|(_, z)| z.abs() > ROBUST_Z_MAX)
            .collect()
    } else {
        Vec::new()
    };
    let histogram = bins(&values.iter().map(|v| v.1).collect::<Vec<_>>());
    Some(LotParameter {
        histogram,
        name,
        unit,
        n,
        mean,
        sd,
        limit,
        cp,
        cpk,
        median: med,
        mad,
        outliers,
        values,
    })
}

/// The lot report as Markdown.
pub fn markdown(r: &LotReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "# Lot {}\n", r.lot);
    let _ = writeln!(
        s,
        "Yield **{} of {}** ({} %). Decision rule: {}.\n",
        r.passed,
        r.units.len(),
        fixed(100.0 * r.yield_fraction, 1),
        r.decision_rule
    );
    let _ = writeln!(s, "## Units\n\n| serial | record | calibrations | verdict | failed | moved (z beyond ±{FLAG_Z}) |\n|---|---|---|---|---|---|");
    for u in &r.units {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            u.serial,
            u.record_id,
            u.calibrations,
            u.verdict,
            u.failed.join(", "),
            u.moved.join(", ")
        );
    }
    let _ = writeln!(s, "\n## Parameters (SI)\n\n| parameter | unit | n | mean | SD | limit | Cp | Cpk | outliers (robust z > {ROBUST_Z_MAX}) |\n|---|---|---|---|---|---|---|---|---|");
    let f = |v: Option<f64>| v.map_or("—".to_string(), |x| exponent(x, 6));
    let g = |v: Option<f64>| v.map_or("—".to_string(), |x| fixed(x, 3));
    for p in &r.parameters {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            p.name,
            p.unit,
            p.n,
            exponent(p.mean, 6),
            f(p.sd),
            f(p.limit),
            g(p.cp),
            g(p.cpk),
            p.outliers
                .iter()
                .map(|(s, z)| format!("{s} ({z})", z = fixed(*z, 1)))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    s
}
