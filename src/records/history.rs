//! A unit's history: every recorded calibration of one serial in time
//! order and, per parameter, its value with the expanded uncertainty
//! U = k·σ (k = 2, about 95 % coverage for a normal distribution; GUM,
//! JCGM 100:2008 §6.2–6.3), the change between consecutive calibrations
//! with its standardised size z = Δ/√(σ₁² + σ₂²) (the two calibrations
//! taken as independent, as in the E_n number of ISO 13528:2015 §9.7 with
//! standard instead of expanded uncertainties), the drift rate of each
//! change per year, and the weighted least-squares drift over the whole
//! history. A change with |z| > 3 is flagged: a recalibration or a repair
//! is due. With a specification that gives a stability limit S for the
//! parameter (`bias_stability_deg_h`, `bias_stability_mg`,
//! `scale_stability_ppm`, `misalignment_stability_arcsec`), a change with
//! |Δ| > S is flagged too; each change says which rule flagged it (`z`,
//! `stability` or `both`). SI values and units as recorded.

use super::Record;
use crate::dataset::conditions::Timestamp;
use crate::geo::units::{RAD_PER_ARCSEC, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::report::spec::Spec;
use crate::simulate::lot::DAYS_PER_YEAR;
use serde::Serialize;

/// Coverage factor of the expanded uncertainties.
pub const COVERAGE_K: f64 = 2.0;
/// |z| above which a change is flagged.
pub const FLAG_Z: f64 = 3.0;

/// The document of `strapcal history SERIAL --json`.
#[derive(Debug, Clone, Serialize)]
pub struct History {
    /// `strapcal-history`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// The serial.
    pub serial: String,
    /// Coverage factor of every `expanded_uncertainty` (2).
    pub coverage_k: f64,
    /// The flag threshold on |z| (3).
    pub flag_z: f64,
    /// Whether a specification's stability limits were applied.
    pub stability_from_spec: bool,
    /// The calibrations, oldest first.
    pub calibrations: Vec<HistoryRun>,
    /// Per parameter.
    pub parameters: Vec<ParameterHistory>,
    /// Flagged changes over all parameters.
    pub flagged_changes: usize,
}

/// One calibration of the history.
#[derive(Debug, Clone, Serialize)]
pub struct HistoryRun {
    /// Record id.
    pub record_id: i64,
    /// When (data taken, else recorded), RFC 3339.
    pub date: String,
    /// The same, Unix s.
    pub time_unix_s: f64,
    /// Dataset fingerprint.
    pub fingerprint: String,
    /// Procedure.
    pub procedure: String,
    /// Command key (model and options).
    pub command_key: String,
}

/// One parameter's history.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterHistory {
    /// Name (`gyro.bias.x`).
    pub name: String,
    /// SI unit.
    pub unit: String,
    /// Its values, oldest first.
    pub points: Vec<HistoryPoint>,
    /// Changes between consecutive points.
    pub changes: Vec<Change>,
    /// Weighted least-squares slope of value against time, unit per year
    /// (`null`: fewer than two points with σ at distinct times).
    pub drift_per_year: Option<f64>,
    /// Its 1σ, unit per year.
    pub drift_per_year_sigma: Option<f64>,
    /// The specification's stability limit on |Δ|, SI (`null`: none).
    pub stability_limit: Option<f64>,
}

/// One value.
#[derive(Debug, Clone, Serialize)]
pub struct HistoryPoint {
    /// Record id.
    pub record_id: i64,
    /// Unix s.
    pub time_unix_s: f64,
    /// Value, SI.
    pub value: f64,
    /// 1σ, SI (`null`: not determined individually).
    pub sigma: Option<f64>,
    /// U = k·σ, SI.
    pub expanded_uncertainty: Option<f64>,
    /// Determined by the procedure.
    pub observable: bool,
}

/// The change between two consecutive calibrations.
#[derive(Debug, Clone, Serialize)]
pub struct Change {
    /// Earlier record.
    pub from_record_id: i64,
    /// Later record.
    pub to_record_id: i64,
    /// Δ = later − earlier, SI.
    pub delta: f64,
    /// √(σ₁² + σ₂²), SI.
    pub sigma: Option<f64>,
    /// z = Δ/σ.
    pub z: Option<f64>,
    /// Elapsed time, years.
    pub elapsed_years: f64,
    /// Δ per year (`null` when no time elapsed).
    pub drift_per_year: Option<f64>,
    /// |z| > [`FLAG_Z`] or |Δ| beyond the stability limit.
    pub flagged: bool,
    /// Which rule flagged it: `z` (|z| > 3), `stability` (|Δ| > the
    /// specification's stability limit) or `both`; `null` when not flagged.
    pub flag: Option<&'static str>,
}

/// The history of `serial` from its records (any order; only
/// `calibrate` records are used), flagged by |z| alone.
pub fn history(serial: &str, records: &[Record]) -> History {
    history_with(serial, records, None)
}

/// The stability limit of parameter `name` (`gyro.bias.x`, …) under
/// `spec`, SI.
pub fn stability_si(spec: &Spec, name: &str) -> Option<f64> {
    let mut parts = name.split('.');
    let (triad, kind) = (parts.next()?, parts.next()?);
    let t = match triad {
        "gyro" => &spec.gyro,
        "accel" => &spec.accel,
        _ => return None,
    };
    match (triad, kind) {
        ("gyro", "bias") => t.bias_stability_deg_h.map(|l| l * RAD_S_PER_DEG_H),
        ("accel", "bias") => t
            .bias_stability_mg
            .map(|l| l * 1e-3 * STANDARD_GRAVITY_M_S2),
        (_, "scale") => t.scale_stability_ppm.map(|l| l * 1e-6),
        (_, "cross") => t.misalignment_stability_arcsec.map(|l| l * RAD_PER_ARCSEC),
        _ => None,
    }
}

/// As [`history`], also flagging changes beyond `spec`'s stability limits.
pub fn history_with(serial: &str, records: &[Record], spec: Option<&Spec>) -> History {
    let mut runs: Vec<&Record> = records
        .iter()
        .filter(|r| r.run.command == "calibrate" && r.run.serial.as_deref() == Some(serial))
        .collect();
    runs.sort_by(|a, b| {
        a.time_unix_s()
            .total_cmp(&b.time_unix_s())
            .then(a.id.cmp(&b.id))
    });
    let calibrations = runs
        .iter()
        .map(|r| HistoryRun {
            record_id: r.id,
            date: r
                .run
                .taken_at
                .clone()
                .unwrap_or_else(|| r.recorded_at.clone()),
            time_unix_s: r.time_unix_s(),
            fingerprint: r.run.fingerprint.clone(),
            procedure: r.run.procedure.clone(),
            command_key: r.run.command_key.clone(),
        })
        .collect();
    // Parameter names in first-seen order.
    let mut names: Vec<(String, String)> = Vec::new();
    for r in &runs {
        for p in &r.run.parameters {
            if !names.iter().any(|(n, _)| n == &p.name) {
                names.push((p.name.clone(), p.unit.clone()));
            }
        }
    }
    let mut flagged_changes = 0;
    let parameters = names
        .into_iter()
        .map(|(name, unit)| {
            let points: Vec<HistoryPoint> = runs
                .iter()
                .filter_map(|r| {
                    r.parameter(&name).map(|p| HistoryPoint {
                        record_id: r.id,
                        time_unix_s: r.time_unix_s(),
                        value: p.value,
                        sigma: p.sigma.filter(|_| p.observable),
                        expanded_uncertainty: p
                            .sigma
                            .filter(|_| p.observable)
                            .map(|s| COVERAGE_K * s),
                        observable: p.observable,
                    })
                })
                .collect();
            let stability_limit = spec.and_then(|s| stability_si(s, &name));
            let changes: Vec<Change> = points
                .windows(2)
                .map(|w| change(&w[0], &w[1], stability_limit))
                .collect();
            flagged_changes += changes.iter().filter(|c| c.flagged).count();
            let (drift_per_year, drift_per_year_sigma) = match weighted_slope(&points) {
                Some((s, e)) => (Some(s), Some(e)),
                None => (None, None),
            };
            ParameterHistory {
                name,
                unit,
                points,
                changes,
                drift_per_year,
                drift_per_year_sigma,
                stability_limit,
            }
        })
        .collect();
    History {
        format: "strapcal-history",
        format_version: 1,
        serial: serial.to_string(),
        coverage_k: COVERAGE_K,
        flag_z: FLAG_Z,
        stability_from_spec: spec.is_some(),
        calibrations,
        parameters,
        flagged_changes,
    }
}

fn change(a: &HistoryPoint, b: &HistoryPoint, stability: Option<f64>) -> Change {
    let delta = b.value - a.value;
    let sigma = match (a.sigma, b.sigma) {
        (Some(s1), Some(s2)) => Some((s1 * s1 + s2 * s2).sqrt()).filter(|s| *s > 0.0),
        _ => None,
    };
    let z = sigma.map(|s| delta / s);
    let elapsed_years = (b.time_unix_s - a.time_unix_s) / (86_400.0 * DAYS_PER_YEAR);
    // A parameter the procedure could not determine has no meaningful Δ.
    let determined = a.observable && b.observable;
    let by_z = z.is_some_and(|z| z.abs() > FLAG_Z);
    let by_stability = determined && stability.is_some_and(|l| delta.abs() > l);
    let flag = match (by_z, by_stability) {
        (true, true) => Some("both"),
        (true, false) => Some("z"),
        (false, true) => Some("stability"),
        (false, false) => None,
    };
    Change {
        from_record_id: a.record_id,
        to_record_id: b.record_id,
        delta,
        sigma,
        z,
        elapsed_years,
        drift_per_year: (elapsed_years > 0.0).then(|| delta / elapsed_years),
        flagged: flag.is_some(),
        flag,
    }
}

/// Weighted least-squares slope (weights 1/σ²) of value against time in
/// years and its 1σ (e.g. Bevington & Robinson 2003, eq. 6.12, 6.21).
fn weighted_slope(points: &[HistoryPoint]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64, f64)> = points
        .iter()
        .filter_map(|p| {
            p.sigma.filter(|s| *s > 0.0).map(|s| {
                (
                    p.time_unix_s / (86_400.0 * DAYS_PER_YEAR),
                    p.value,
                    1.0 / (s * s),
                )
            })
        })
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let t0 = pts[0].0;
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(t, y, w) in &pts {
        let x = t - t0;
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        sxy += w * x * y;
    }
    let d = sw * sxx - sx * sx;
    if d.is_nan() || d <= 0.0 || !d.is_finite() {
        return None;
    }
    let slope = (sw * sxy - sx * sy) / d;
    let sigma = (sw / d).sqrt();
    (slope.is_finite() && sigma.is_finite()).then_some((slope, sigma))
}

/// RFC 3339 UTC text of a Unix time (whole seconds).
pub fn date_of(unix_s: f64) -> String {
    Timestamp::format_utc(unix_s.floor() as i64)
}

/// A parameter's display unit: gyro biases in deg/h, accelerometer biases
/// in mg, scale-factor errors in ppm, cross-axis terms in arcsec (the
/// specification's units); anything else as recorded. Returns the factor
/// from SI and the unit's name.
pub fn display_unit(name: &str, si_unit: &str) -> (f64, String) {
    let mut parts = name.split('.');
    match (parts.next(), parts.next()) {
        (Some("gyro"), Some("bias")) => (1.0 / RAD_S_PER_DEG_H, "deg/h".into()),
        (Some("accel"), Some("bias")) => (1.0 / (1e-3 * STANDARD_GRAVITY_M_S2), "mg".into()),
        (Some(_), Some("scale")) => (1e6, "ppm".into()),
        (Some(_), Some("cross")) => (1.0 / RAD_PER_ARCSEC, "arcsec".into()),
        _ => (1.0, si_unit.to_string()),
    }
}

/// The group of a parameter: its name without the axis (`gyro.bias`).
pub fn group_of(name: &str) -> &str {
    name.rsplit_once('.').map_or(name, |(g, _)| g)
}

/// The history figure: one panel per parameter group with a determined
/// point, in display units ([`display_unit`]), flagged changes marked.
pub fn figure(h: &History) -> crate::plot::history::HistoryFigure {
    use crate::plot::history::{HistoryFigure, Panel, Point, Series};
    let mut panels: Vec<(String, Panel)> = Vec::new();
    for p in &h.parameters {
        if !p.points.iter().any(|x| x.observable) {
            continue;
        }
        let group = group_of(&p.name).to_string();
        let (k, unit) = display_unit(&p.name, &p.unit);
        let points = p
            .points
            .iter()
            .enumerate()
            .filter(|(_, x)| x.observable)
            .map(|(i, x)| Point {
                time_unix_s: x.time_unix_s,
                value: x.value * k,
                expanded_uncertainty: x.expanded_uncertainty.map(|u| u * k),
                flagged: i > 0 && p.changes.get(i - 1).is_some_and(|c| c.flagged),
            })
            .collect();
        let series = Series {
            name: p
                .name
                .rsplit_once('.')
                .map_or(p.name.clone(), |(_, a)| a.to_string()),
            points,
        };
        match panels.iter_mut().find(|(g, _)| *g == group) {
            Some((_, panel)) => panel.series.push(series),
            None => panels.push((
                group.clone(),
                Panel {
                    title: String::new(),
                    y_label: format!(
                        "{} ({unit}), ± U (k = {COVERAGE_K})",
                        group.replace('.', " ")
                    ),
                    series: vec![series],
                },
            )),
        }
    }
    let panels = panels
        .into_iter()
        .map(|(g, mut panel)| {
            let flagged: usize = panel
                .series
                .iter()
                .map(|s| s.points.iter().filter(|p| p.flagged).count())
                .sum();
            panel.title = format!("{} — {flagged} flagged change(s)", g.replace('.', " "));
            panel
        })
        .collect();
    HistoryFigure {
        title: format!("Calibration history of {}", h.serial),
        panels,
    }
}
