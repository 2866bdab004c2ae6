//! The misfit check: is the scatter of a calibration's residuals what the
//! sensor's noise and drift explain, or does the model not describe the
//! data (a mislabelled face, a hand-held or imprecise fixture, an
//! unmodelled error term)?
//!
//! The fit adds a noise floor per residual group (gyro means, accelerometer
//! means, turn angles; [`super::NoiseFloors`]) until the residuals match
//! their σ, so χ²/dof ≈ 1 says nothing about the model. This check compares
//! what the fit **needed** with what the **data support**:
//!
//! * needed, per group: the RMS over the group's observations of the σ the
//!   fit used, √(SEM² + floor²);
//! * supported, per group: the RMS over the same observations of the
//!   scatter a whole-step mean shows by itself. From the dataset's static
//!   check ([`crate::dataset::StaticCheck`]): with `s` the standard
//!   deviation of the step's `W` sub-window means and `SEM` the step
//!   mean's white-noise standard error, √(SEM² + max(s² − W·SEM², 0)) —
//!   the white part averages down over the step, the excess of the
//!   sub-window scatter over white noise (in-run drift) does not. Or, when
//!   an Allan analysis is given,
//!   the Allan deviation of the axis at τ = the step's duration (IEEE Std
//!   952-1997: the expected scatter of successive τ-means). Steps without
//!   either figure (turns, rate segments, averages files) are left out.
//!
//! The ratio needed/supported is ≈ 1 or less for a model that fits; above
//! [`MISFIT_RATIO_MAX`] the check says so. All values SI (rad/s, m/s², rad).
//!
//! The worst steps are named by their largest |standardized residual|
//! (residual over the σ of the final fit); a step whose largest
//! |standardized residual| exceeds [`OUTLIER_FACTOR`] × the median over
//! all steps (and 3) is named an outlier: one step out of line with the
//! rest, unlike a misfit shared by all.

use super::model::ObsKind;
use super::CalibrationResult;
use crate::dataset::Dataset;
use crate::io::number_format::{fixed, short};
use serde::Serialize;
use std::collections::BTreeMap;

/// Ratio of the needed to the supported scatter above which the check
/// reports a misfit. A model that describes the data reads about 1 (the
/// shipped simulated tumbles with the `full` model: 0.7–1.2); 3 leaves room
/// for the scatter estimate's own uncertainty (16 sub-windows: ±18 % at 1σ)
/// and for drift between steps that a step's own sub-windows do not show.
pub const MISFIT_RATIO_MAX: f64 = 3.0;

/// A step is an outlier when its largest |standardized residual| exceeds
/// this many times the median over the steps (and 3σ).
pub const OUTLIER_FACTOR: f64 = 5.0;

/// How many of the worst steps are named.
pub const WORST_STEPS: usize = 3;

/// The scatter one step's means show by themselves, SI, per axis
/// (`None`: not known).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepScatter {
    /// Gyro means, rad/s.
    pub gyro_rad_s: [Option<f64>; 3],
    /// Accelerometer means, m/s².
    pub accel_m_s2: [Option<f64>; 3],
}

/// What the data support, per step label, and where the figures come from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Supported {
    /// Per step label.
    pub steps: BTreeMap<String, StepScatter>,
    /// `static check` or `allan`.
    pub source: String,
}

impl Supported {
    /// From the dataset's static checks: the standard deviation of each
    /// static step's sub-window means.
    pub fn from_dataset(ds: &Dataset) -> Supported {
        let mut steps = BTreeMap::new();
        for s in &ds.steps {
            let Some(c) = &s.static_check else {
                continue;
            };
            let mut sc = StepScatter::default();
            let w = c.windows as f64;
            // The scatter of a whole-step mean: the white part averages
            // down over the step (its SEM), the excess of the sub-window
            // scatter over white noise (in-run drift) does not.
            let whole = |scatter: f64, sem: Option<f64>| -> f64 {
                match sem {
                    Some(sem) if sem.is_finite() && sem > 0.0 => {
                        (sem * sem + (scatter * scatter - w * sem * sem).max(0.0)).sqrt()
                    }
                    _ => scatter,
                }
            };
            for a in 0..3 {
                sc.accel_m_s2[a] = Some(whole(
                    c.window_scatter_f_m_s2[a],
                    s.average.f_sem_m_s2.map(|v| v[a]),
                ));
                sc.gyro_rad_s[a] = c
                    .window_scatter_omega_rad_s
                    .map(|ws| whole(ws[a], s.average.omega_sem_rad_s.map(|v| v[a])));
            }
            steps.insert(s.average.label.clone(), sc);
        }
        Supported {
            steps,
            source: "static check".into(),
        }
    }

    /// From an Allan analysis of the same IMU (`strapcal allan --json`,
    /// `allan::report::AllanDoc::adev_at`): `adev(axis, τ)` is the Allan
    /// deviation of axis `gx`, `gy`, `gz`, `ax`, `ay` or `az` (rad/s,
    /// m/s²) at τ = the step's duration, for the static steps of `ds`;
    /// `None` for an axis the analysis does not give. `source` names the
    /// figures in the report (`"allan"`).
    pub fn from_adev(
        ds: &Dataset,
        source: &str,
        adev: impl Fn(&str, f64) -> Option<f64>,
    ) -> Supported {
        let names = ["gx", "gy", "gz", "ax", "ay", "az"];
        let mut steps = BTreeMap::new();
        for (p, s) in ds.procedure.steps.iter().zip(&ds.steps) {
            if !p.is_static() || s.average.duration_s <= 0.0 {
                continue;
            }
            let tau = s.average.duration_s;
            let mut sc = StepScatter::default();
            for (c, name) in names.iter().enumerate() {
                let v = adev(name, tau);
                if c < 3 {
                    sc.gyro_rad_s[c] = v;
                } else {
                    sc.accel_m_s2[c - 3] = v;
                }
            }
            steps.insert(s.average.label.clone(), sc);
        }
        Supported {
            steps,
            source: source.into(),
        }
    }
}

/// A group of residuals the misfit check compares: the table fit's gyro
/// means (rad/s), accelerometer means (m/s²) and turn angles (rad); the
/// free fixture's accelerometer norms (m/s²), motions (gravity direction
/// after each, rad) and turns (rad). Serialized lowercase (`gyro`,
/// `accel`, `turn`, `motion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MisfitGroup {
    /// Gyro means, rad/s.
    Gyro,
    /// Accelerometer means (table) or norms (free fixture), m/s².
    Accel,
    /// Known-angle turns, rad.
    Turn,
    /// Motions between holds (free fixture), rad.
    Motion,
}

impl MisfitGroup {
    /// The name as written in JSON and text.
    pub fn name(self) -> &'static str {
        match self {
            MisfitGroup::Gyro => "gyro",
            MisfitGroup::Accel => "accel",
            MisfitGroup::Turn => "turn",
            MisfitGroup::Motion => "motion",
        }
    }

    /// The unit its figures are shown in and the factor SI → that unit:
    /// °/h for the gyro, mg for the accelerometer, arcsec for angles.
    pub fn display(self) -> (&'static str, f64) {
        match self {
            MisfitGroup::Gyro => ("deg/h", 1.0 / crate::geo::units::RAD_S_PER_DEG_H),
            MisfitGroup::Accel => ("mg", 1000.0 / crate::geo::units::STANDARD_GRAVITY_M_S2),
            MisfitGroup::Turn | MisfitGroup::Motion => {
                ("arcsec", 1.0 / crate::geo::units::RAD_PER_ARCSEC)
            }
        }
    }
}

impl std::fmt::Display for MisfitGroup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// One residual group's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupMisfit {
    /// Which residuals.
    pub group: MisfitGroup,
    /// SI unit of `needed` and `supported` (`rad/s`, `m/s2`, `rad`).
    pub unit: String,
    /// The noise floor the fit added, SI.
    pub noise_floor: f64,
    /// RMS of the σ the fit used, √(SEM² + floor²), SI.
    pub needed: f64,
    /// RMS of the scatter the data support, SI (`None`: no figure for this
    /// group, e.g. turns).
    pub supported: Option<f64>,
    /// `needed / supported`.
    pub ratio: Option<f64>,
    /// Observations compared.
    pub n_observations: usize,
}

/// One step named by the check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NamedStep {
    /// Step label.
    pub step: String,
    /// Its largest |standardized residual| (σ of the final fit).
    pub standardized_residual: f64,
}

/// The misfit check of one calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Misfit {
    /// Where `supported` comes from: `static check` or `allan`.
    pub source: String,
    /// The threshold on `ratio` ([`MISFIT_RATIO_MAX`]).
    pub ratio_max: f64,
    /// Per residual group.
    pub groups: Vec<GroupMisfit>,
    /// `true` when some group's ratio exceeds the threshold.
    pub flagged: bool,
    /// The worst steps, largest |standardized residual| first.
    pub worst_steps: Vec<NamedStep>,
    /// Steps out of line with the rest ([`OUTLIER_FACTOR`] × the median).
    pub outliers: Vec<NamedStep>,
    /// The model was `bias-scale` (the warning then suggests `full`).
    #[serde(skip)]
    pub bias_scale_model: bool,
    /// The check is of a free-fixture fit (the warning then names the
    /// causes that fixture can have).
    #[serde(skip)]
    pub free_fixture: bool,
}

/// Assess a calibration against what the data support.
pub fn assess(cal: &CalibrationResult, supported: &Supported) -> Misfit {
    let floors = cal.statistics.noise_floor;
    let specs = [
        (MisfitGroup::Gyro, "rad/s", floors.gyro_rad_s),
        (MisfitGroup::Accel, "m/s2", floors.accel_m_s2),
        (MisfitGroup::Turn, "rad", floors.angle_rad),
    ];
    let mut groups = Vec::new();
    for (g, (name, unit, floor)) in specs.iter().enumerate() {
        let (mut need2, mut sup2, mut n, mut n_sup) = (0.0, 0.0, 0usize, 0usize);
        for o in &cal.observations {
            let (og, axis) = match o.kind {
                ObsKind::GyroMean(a) => (0, a),
                ObsKind::AccelMean(a) => (1, a),
                ObsKind::TurnAngle(a) => (2, a),
            };
            if og != g {
                continue;
            }
            // `o.sigma` already holds the floor (the final fit's σ).
            let label = &cal.model.labels[o.step];
            let s = supported.steps.get(label).and_then(|sc| match og {
                0 => sc.gyro_rad_s[axis],
                1 => sc.accel_m_s2[axis],
                _ => None,
            });
            if let Some(s) = s {
                // The step's own SEM: the final σ without the floor.
                let sem = (o.sigma * o.sigma - floor * floor).max(0.0).sqrt();
                let sup = s.max(sem);
                sup2 += sup * sup;
                need2 += o.sigma * o.sigma;
                n_sup += 1;
            }
            n += 1;
        }
        if n == 0 {
            continue;
        }
        let (needed, supported_rms) = if n_sup > 0 {
            (
                (need2 / n_sup as f64).sqrt(),
                Some((sup2 / n_sup as f64).sqrt()),
            )
        } else {
            let all: f64 = cal
                .observations
                .iter()
                .filter(|o| {
                    matches!(
                        (g, o.kind),
                        (0, ObsKind::GyroMean(_))
                            | (1, ObsKind::AccelMean(_))
                            | (2, ObsKind::TurnAngle(_))
                    )
                })
                .map(|o| o.sigma * o.sigma)
                .sum();
            ((all / n as f64).sqrt(), None)
        };
        let ratio = supported_rms
            .filter(|s| *s > 0.0 && s.is_finite())
            .map(|s| needed / s)
            .filter(|r| r.is_finite());
        groups.push(GroupMisfit {
            group: *name,
            unit: (*unit).into(),
            noise_floor: *floor,
            needed,
            supported: supported_rms,
            ratio,
            n_observations: if n_sup > 0 { n_sup } else { n },
        });
    }
    let flagged = groups
        .iter()
        .any(|g| g.ratio.is_some_and(|r| r > MISFIT_RATIO_MAX));
    let (worst_steps, outliers) = steps_named(cal);
    Misfit {
        source: supported.source.clone(),
        ratio_max: MISFIT_RATIO_MAX,
        groups,
        flagged,
        worst_steps,
        outliers,
        bias_scale_model: cal.model.options.kind == super::model::ModelKind::BiasScale,
        free_fixture: false,
    }
}

/// The worst steps and the outliers, from the standardized residuals of
/// the final fit.
fn steps_named(cal: &CalibrationResult) -> (Vec<NamedStep>, Vec<NamedStep>) {
    let (pred, _) = cal.model.predict(&cal.theta, &cal.observations);
    let scale = if cal.statistics.sigma_scale.is_finite() && cal.statistics.sigma_scale > 0.0 {
        cal.statistics.sigma_scale
    } else {
        1.0
    };
    let mut per_step: Vec<f64> = vec![0.0; cal.model.labels.len()];
    for (i, o) in cal.observations.iter().enumerate() {
        let r = ((pred[i] - o.value) / (o.sigma * scale)).abs();
        if r.is_finite() && r > per_step[o.step] {
            per_step[o.step] = r;
        }
    }
    let mut named: Vec<NamedStep> = per_step
        .iter()
        .enumerate()
        .filter(|(k, _)| cal.observations.iter().any(|o| o.step == *k))
        .map(|(k, &r)| NamedStep {
            step: cal.model.labels[k].clone(),
            standardized_residual: r,
        })
        .collect();
    named.sort_by(|a, b| b.standardized_residual.total_cmp(&a.standardized_residual));
    let mut sorted: Vec<f64> = named.iter().map(|n| n.standardized_residual).collect();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.is_empty() {
        0.0
    } else if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    let outliers = named
        .iter()
        .filter(|n| {
            n.standardized_residual > 3.0 && n.standardized_residual > OUTLIER_FACTOR * median
        })
        .cloned()
        .collect();
    named.truncate(WORST_STEPS);
    (named, outliers)
}

impl Misfit {
    /// The warning to print, when the check flags the fit or names an
    /// outlier: the ratio, what it means, the likely causes, the worst
    /// steps.
    pub fn warning(&self) -> Option<String> {
        let mut parts = Vec::new();
        if self.flagged {
            let worst = self
                .groups
                .iter()
                .filter(|g| g.ratio.is_some_and(|r| r > self.ratio_max))
                .map(|g| {
                    format!(
                        "{} residuals {}× what the sensor's noise and drift explain ({} {} needed, {} {} supported by the {})",
                        g.group,
                        fixed(g.ratio.unwrap_or(0.0), 1),
                        short(g.needed),
                        g.unit,
                        short(g.supported.unwrap_or(0.0)),
                        g.unit,
                        self.source
                    )
                })
                .collect::<Vec<_>>()
                .join("; ");
            let causes = if self.free_fixture {
                "linear acceleration or vibration at the ends of the holds, a time offset between the gyro and accelerometer streams, gyro g-sensitivity or scale nonlinearity at the motion rates, a hold that was not static"
            } else {
                "a mislabelled face, a hand-held or imprecise fixture, an unmodelled error term"
            };
            parts.push(format!(
                "misfit: {worst}; the σ are inflated to cover it. Likely causes: {causes}{}. Worst steps: {}",
                if self.bias_scale_model {
                    " (the cross-axis terms of the full model)"
                } else {
                    ""
                },
                self.worst_steps
                    .iter()
                    .map(|s| format!("'{}' ({} σ)", s.step, fixed(s.standardized_residual, 1)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if !self.outliers.is_empty() {
            parts.push(format!(
                "outlier step(s) out of line with the rest (over {OUTLIER_FACTOR}× the median |standardized residual|): {}",
                self.outliers
                    .iter()
                    .map(|s| format!("'{}' ({} σ)", s.step, fixed(s.standardized_residual, 1)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        (!parts.is_empty()).then(|| parts.join(". "))
    }
}
