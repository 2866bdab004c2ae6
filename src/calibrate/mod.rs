//! Rotation-table calibration: fit the sensor errors (and the table's
//! nuisance angles) to a session's per-step averages, and say honestly what
//! the procedure determined.
//!
//! * [`model`] — parameters, expected step outputs, analytic Jacobian
//!   (frames and formulas there);
//! * [`start`] — the closed-form starting point;
//! * [`observability`] — rank, held parameters and their combinations,
//!   covariance, σ, correlations;
//! * the fit itself is in [`crate::calibrate::problem`] (argmin).
//!
//! Body frame = the frame the procedure's faces refer to; ENU navigation
//! frame; SI units inside ([`estimate::Estimate`] gives the display units).
//!
//! Parameters a procedure cannot determine are **held at their prior**
//! (zero error) and reported with `observable: false`; fitted parameters
//! that absorb a held one (e.g. the vertical gyro bias absorbing the
//! vertical gyro scale on a one-face sweep) are fitted — their value makes
//! the corrected outputs right for this procedure — but are also marked
//! `observable: false`, because only the combination is determined.

pub mod correct;
pub mod determined;
pub mod estimate;
pub mod faces;
pub mod file;
pub mod fixture_choice;
pub mod free;
pub mod misfit;
pub mod model;
pub mod observability;
pub mod problem;
pub mod session;
pub mod start;
pub mod sweep;
pub mod uncertainty;

pub use fixture_choice::{
    choose_after_table_fit, choose_fixture, FirstFit, Fixture, FixtureChoice,
};

use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Result};
use crate::geo::earth::Site;
use crate::io::number_format::fixed;
use crate::sensor::average::StepAverage;
use crate::sensor::errors::SensorErrors;
use crate::sensor::imu::NoiseModel;
use crate::sensor::noise::{angle_sem, mean_sem};
use estimate::Estimate;
use model::{DefaultSems, Model, ModelOptions, ModelState, Observation, ParamKind};
use nalgebra::{DVector, Vector3};
use observability::{Combination, Covariance, Structure};
use serde::Serialize;

/// Options of a calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// Which parameters.
    pub model: ModelOptions,
    /// SEMs used for steps that have none.
    pub defaults: DefaultSems,
    /// Iteration limit of the solver.
    pub max_iters: u64,
    /// Estimate extra noise floors per sensor group from the residuals
    /// (see [`NoiseFloors`]); on by default.
    pub estimate_noise_floor: bool,
    /// The session has no gyro (accelerometer-only,
    /// [`crate::dataset::Dataset::gyro_present`] `false`): the gyro means
    /// and turn angles are not observations, and the model has no gyro
    /// terms, heading offset or latitude ([`Model::without_gyro`]).
    pub gyro_absent: bool,
    /// Plausible ranges of the sensor terms at the declared grade: a
    /// fitted sensor term whose σ exceeds [`determined::DETERMINED_FRACTION`]
    /// of its range is held at its prior ([`determined`]).
    pub tolerances: determined::Tolerances,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            model: ModelOptions::default(),
            defaults: DefaultSems::default(),
            max_iters: 200,
            estimate_noise_floor: true,
            gyro_absent: false,
            tolerances: determined::Tolerances::default(),
        }
    }
}

/// The observability report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObservabilityReport {
    /// Number of parameters of the model.
    pub n_params: usize,
    /// Numerical rank of the weighted Jacobian at the prior.
    pub rank: usize,
    /// Condition number of the column-scaled weighted Jacobian of the fitted
    /// parameters at the estimate.
    pub condition: f64,
    /// Names of the parameters marked `observable: false`.
    pub unobservable: Vec<String>,
    /// The combinations the procedure cannot separate.
    pub combinations: Vec<Combination>,
    /// Names of the rows/columns of `correlation` (the fitted parameters).
    pub correlation_names: Vec<String>,
    /// Correlation matrix of the fitted parameters.
    pub correlation: Vec<Vec<f64>>,
}

/// Extra white noise floors per sensor group, added in quadrature to the
/// step SEMs: in-run bias drift (bias instability) and unmodelled errors
/// that the per-step standard errors do not describe.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct NoiseFloors {
    /// Gyro means, rad/s.
    pub gyro_rad_s: f64,
    /// Accelerometer means, m/s².
    pub accel_m_s2: f64,
    /// Turn angles, rad.
    pub angle_rad: f64,
}

impl NoiseFloors {
    fn as_array(&self) -> [f64; 3] {
        [self.gyro_rad_s, self.accel_m_s2, self.angle_rad]
    }
    fn from_array(a: [f64; 3]) -> Self {
        NoiseFloors {
            gyro_rad_s: a[0],
            accel_m_s2: a[1],
            angle_rad: a[2],
        }
    }
}

fn group(o: &Observation) -> usize {
    match o.kind {
        model::ObsKind::GyroMean(_) => 0,
        model::ObsKind::AccelMean(_) => 1,
        model::ObsKind::TurnAngle(_) => 2,
    }
}

/// Fit statistics of a calibration, either fixture: the fit's own summary
/// and the calibration file's `fit` block (the same type; field names
/// stable since format 1).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitStatistics {
    /// Number of scalar observations.
    pub n_observations: usize,
    /// Number of fitted parameters.
    pub n_fitted: usize,
    /// χ² of the weighted residuals.
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: i64,
    /// Factor applied to the formal σ, √(χ²/dof).
    pub sigma_scale: f64,
    /// Solver iterations.
    pub iterations: u64,
    /// Solver status.
    pub status: String,
    /// `true` when some step had no SEM and the stated default was used.
    pub default_sems_used: bool,
    /// The extra noise floors added to the step SEMs (gyro rad/s, accel
    /// m/s², angle rad; estimated from the residuals, zero when the SEMs
    /// explain the scatter). Files written before it load with zeros.
    #[serde(default)]
    pub noise_floor: NoiseFloors,
}

/// The result of a calibration.
#[derive(Debug, Clone)]
pub struct CalibrationResult {
    /// The model (parameters, steps, site).
    pub model: Model,
    /// The observations fitted.
    pub observations: Vec<Observation>,
    /// Estimated parameter vector, SI.
    pub theta: DVector<f64>,
    /// Structure (held / fitted parameters).
    pub structure: Structure,
    /// Covariance of the fitted parameters.
    pub covariance: Covariance,
    /// Per-parameter report.
    pub parameters: Vec<Estimate>,
    /// Observability.
    pub observability: ObservabilityReport,
    /// Fit statistics.
    pub statistics: FitStatistics,
    /// Largest |weighted residual|.
    pub max_abs_residual: f64,
    /// Step of the largest residual.
    pub max_residual_step: String,
}

impl CalibrationResult {
    /// The decoded estimate (sensor errors, nuisance, latitude).
    pub fn state(&self) -> ModelState {
        self.model.decode(&self.theta)
    }
    /// The estimated sensor errors.
    pub fn sensor_errors(&self) -> SensorErrors {
        self.state().errors
    }
    /// Parameter by name.
    pub fn parameter(&self, name: &str) -> Option<&Estimate> {
        self.parameters.iter().find(|p| p.name == name)
    }
}

fn reports(
    model: &Model,
    theta: &DVector<f64>,
    structure: &Structure,
    cov: &Covariance,
) -> (Vec<Estimate>, ObservabilityReport) {
    let mut params = Vec::new();
    let mut unobservable = Vec::new();
    for (j, p) in model.params.iter().enumerate() {
        let held = structure.held.contains(&j);
        let observable = !held && !structure.absorbing.contains(&j);
        let sigma = if observable { cov.sigma(j) } else { None };
        let value = theta[j];
        if !observable {
            unobservable.push(p.name());
        }
        params.push(Estimate::new(*p, value, sigma, observable, held));
    }
    let corr = cov.correlation();
    let report = ObservabilityReport {
        n_params: model.n_params(),
        rank: structure.rank,
        condition: cov.condition,
        unobservable,
        combinations: structure.combinations.clone(),
        correlation_names: cov.index.iter().map(|&j| model.params[j].name()).collect(),
        correlation: (0..corr.nrows())
            .map(|r| (0..corr.ncols()).map(|c| corr[(r, c)]).collect())
            .collect(),
    };
    (params, report)
}

/// Calibrate: fit the model to a session's step averages.
///
/// # Errors
/// Procedure/dataset mismatch or fewer than two steps (input errors);
/// nothing observable, or a fit that does not converge (computation errors,
/// with the solver's status).
pub fn calibrate(
    procedure: &Procedure,
    site: Site,
    averages: &[StepAverage],
    opts: &CalibrationOptions,
) -> Result<CalibrationResult> {
    faces::check(procedure, averages)?;
    if opts.gyro_absent {
        // The zeros an absent gyro reports are not data, and a turn (seen
        // only by the gyro) is no observation at all.
        let mut reduced = procedure.clone();
        reduced.steps.retain(|s| !matches!(s, Step::Turn { .. }));
        let kept: Vec<StepAverage> = averages
            .iter()
            .filter(|a| reduced.steps.iter().any(|s| s.label() == a.label))
            .cloned()
            .collect();
        let (model, mut obs) =
            Model::from_averages(opts.model, &reduced, site, &kept, &opts.defaults)?;
        obs.retain(|o| matches!(o.kind, model::ObsKind::AccelMean(_)));
        let model = model.without_gyro();
        let structure = observability::structure(&model, &obs, &model.prior());
        return calibrate_with_structure(model, obs, structure, opts);
    }
    let (model, obs) = Model::from_averages(opts.model, procedure, site, averages, &opts.defaults)?;
    let structure = observability::structure(&model, &obs, &model.prior());
    calibrate_with_structure(model, obs, structure, opts)
}

/// Largest formal σ, rad, of a nuisance angle (table tilt, heading offset,
/// mount) or the latitude for it to be fitted: observable in theory but
/// buried in noise beyond this (e.g. the heading offset seen only through
/// the Earth rate by a consumer gyro), it is held at its prior instead.
pub const PRACTICAL_ANGLE_SIGMA_RAD: f64 = 0.01;

/// Move nuisance angles whose formal σ at `theta` exceeds
/// [`PRACTICAL_ANGLE_SIGMA_RAD`] from the fitted to the held set.
fn hold_buried_angles(
    model: &Model,
    obs: &[Observation],
    theta: &DVector<f64>,
    structure: &mut Structure,
) {
    for _ in 0..3 {
        let Some(cov) = observability::covariance(model, obs, theta, &structure.free, None) else {
            return;
        };
        let worst = structure
            .free
            .iter()
            .filter(|&&j| !model.params[j].is_sensor())
            .filter_map(|&j| cov.sigma(j).map(|s| (j, s)))
            .filter(|&(_, s)| s > PRACTICAL_ANGLE_SIGMA_RAD)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((j, s)) = worst else {
            return;
        };
        structure.free.retain(|&k| k != j);
        structure.held.push(j);
        structure.held.sort_unstable();
        structure.combinations.push(Combination {
            held: model.params[j].name(),
            partners: Vec::new(),
            description: format!(
                "{}: observable in principle but buried in noise (σ would be {}°) — held at its prior",
                model.params[j].name(),
                fixed(s.to_degrees(), 2)
            ),
        });
    }
}

/// Calibrate with a precomputed structure (Monte-Carlo runs of one
/// procedure reuse it).
///
/// After the fit every fitted sensor term is judged by
/// [`determined::Tolerances::judge`]: those whose σ exceeds the limit of
/// their kind at the declared grade are moved to the held set (value 0,
/// never applied) and the fit is repeated without them, until every fitted
/// sensor term is determined. Each held one keeps the σ it would have had
/// and the reason.
pub fn calibrate_with_structure(
    model: Model,
    obs: Vec<Observation>,
    structure: Structure,
    opts: &CalibrationOptions,
) -> Result<CalibrationResult> {
    let mut structure = structure;
    let mut verdicts: Vec<(usize, determined::Undetermined)> = Vec::new();
    // Each round removes at least one parameter, so this ends.
    loop {
        let mut r = fit_with_structure(model.clone(), obs.clone(), structure.clone(), opts)?;
        let new: Vec<(usize, determined::Undetermined)> = r
            .structure
            .free
            .iter()
            .filter(|&&j| !r.structure.absorbing.contains(&j))
            .filter_map(|&j| {
                let kind = r.model.params[j];
                let sigma = r.covariance.sigma(j).unwrap_or(f64::INFINITY);
                opts.tolerances.judge(kind, sigma).map(|u| (j, u))
            })
            .collect();
        if new.is_empty() {
            for (j, u) in verdicts {
                r.parameters[j].mark_undetermined(u);
            }
            return Ok(r);
        }
        structure = r.structure;
        for (j, u) in new {
            structure.free.retain(|&k| k != j);
            structure.held.push(j);
            structure.combinations.push(Combination {
                held: model.params[j].name(),
                partners: Vec::new(),
                description: format!("{}: not determined — {}", model.params[j].name(), u.reason),
            });
            verdicts.push((j, u));
        }
        structure.held.sort_unstable();
        if structure.free.is_empty() {
            return Err(Error::Computation(
                "no parameter of the model is determined by this session's data".into(),
            ));
        }
    }
}

fn fit_with_structure(
    model: Model,
    obs: Vec<Observation>,
    structure: Structure,
    opts: &CalibrationOptions,
) -> Result<CalibrationResult> {
    if structure.free.is_empty() {
        return Err(Error::Computation(
            "the procedure determines none of the model's parameters".into(),
        ));
    }
    let prior = model.prior();
    let mut start = start::closed_form(&model, &obs);
    for &h in &structure.held {
        start[h] = prior[h];
    }
    let mut structure = structure;
    hold_buried_angles(&model, &obs, &start, &mut structure);
    for &h in &structure.held {
        start[h] = prior[h];
    }
    let obs_in = obs;
    let mut obs = obs_in.clone();
    let mut outcome =
        crate::calibrate::problem::fit(&model, &obs, &start, &structure.free, opts.max_iters)?;
    let mut floors = NoiseFloors::default();
    if opts.estimate_noise_floor {
        // Variance components per sensor group (Helmert-type, a few
        // fixed-point passes): an extra white floor s_g added to each
        // step's SEM so that the group's residuals match their variance.
        let n = obs.len() as f64;
        let p = structure.free.len() as f64;
        if n > p {
            for _pass in 0..4 {
                let (pred, _) = model.predict(&outcome.theta, &obs_in);
                let mut sum = [0.0f64; 3];
                let mut cnt = [0usize; 3];
                for (i, o) in obs_in.iter().enumerate() {
                    let g = group(o);
                    let e = pred[i] - o.value;
                    sum[g] += e * e - o.sigma * o.sigma;
                    cnt[g] += 1;
                }
                let mut new = [0.0f64; 3];
                for g in 0..3 {
                    if cnt[g] > 0 {
                        new[g] = (sum[g] / cnt[g] as f64 * n / (n - p)).max(0.0).sqrt();
                    }
                }
                let old = floors.as_array();
                floors = NoiseFloors::from_array(new);
                for (o, oi) in obs.iter_mut().zip(obs_in.iter()) {
                    let s = new[group(oi)];
                    o.sigma = (oi.sigma * oi.sigma + s * s).sqrt();
                }
                outcome = crate::calibrate::problem::fit(
                    &model,
                    &obs,
                    &outcome.theta,
                    &structure.free,
                    opts.max_iters,
                )?;
                let settled = (0..3).all(|g| (new[g] - old[g]).abs() <= 0.05 * new[g].max(1e-300));
                if settled {
                    break;
                }
            }
        }
    }
    let cov = observability::covariance(
        &model,
        &obs,
        &outcome.theta,
        &structure.free,
        Some(outcome.chi2),
    )
    .ok_or_else(|| {
        Error::Computation("the normal matrix of the fit is singular at the estimate".into())
    })?;
    let (parameters, observability) = reports(&model, &outcome.theta, &structure, &cov);
    let (r, _) = model.weighted(&outcome.theta, &obs);
    let (imax, rmax) = r.iter().enumerate().fold((0, 0.0f64), |acc, (i, v)| {
        if v.abs() > acc.1 {
            (i, v.abs())
        } else {
            acc
        }
    });
    let statistics = FitStatistics {
        n_observations: obs.len(),
        n_fitted: structure.free.len(),
        chi2: outcome.chi2,
        dof: obs.len() as i64 - structure.free.len() as i64,
        sigma_scale: cov.scale,
        iterations: outcome.iterations,
        status: outcome.status.clone(),
        default_sems_used: obs.iter().any(|o| o.default_sigma),
        noise_floor: floors,
    };
    let max_residual_step = model.labels[obs[imax].step].clone();
    Ok(CalibrationResult {
        model,
        observations: obs,
        theta: outcome.theta,
        structure,
        covariance: cov,
        parameters,
        observability,
        statistics,
        max_abs_residual: rmax,
        max_residual_step,
    })
}

/// Expected precision of a procedure before any data: the observability
/// report and σ of every parameter from the expected step SEMs, and the σ of
/// the latitude estimated with the calibration (latitude free).
#[derive(Debug, Clone)]
pub struct PlanResult {
    /// Parameters with expected σ (values are the prior).
    pub parameters: Vec<Estimate>,
    /// Observability.
    pub observability: ObservabilityReport,
    /// Expected σ of the latitude when it is fitted with the sensor errors,
    /// rad (`None` when the latitude is not observable).
    pub latitude_sigma_rad: Option<f64>,
}

/// Plan a calibration: `averages` carry the expected SEMs (values are
/// ignored and replaced by the error-free outputs).
///
/// # Errors
/// As [`calibrate`] for mismatches; a computation error when no parameter
/// is observable.
pub fn plan(
    procedure: &Procedure,
    site: Site,
    averages: &[StepAverage],
    opts: &CalibrationOptions,
) -> Result<PlanResult> {
    let one = |mopts: ModelOptions| -> Result<(Model, Structure, Covariance)> {
        let (model, obs) = Model::from_averages(mopts, procedure, site, averages, &opts.defaults)?;
        let prior = model.prior();
        let structure = observability::structure(&model, &obs, &prior);
        if structure.free.is_empty() {
            return Err(Error::Computation(
                "the procedure determines none of the model's parameters".into(),
            ));
        }
        let cov = observability::covariance(&model, &obs, &prior, &structure.free, None)
            .ok_or_else(|| Error::Computation("the normal matrix is singular".into()))?;
        Ok((model, structure, cov))
    };
    let (model, structure, cov) = one(opts.model)?;
    let (parameters, observability) = reports(&model, &model.prior(), &structure, &cov);
    let mut free_opts = opts.model;
    free_opts.latitude = model::LatitudeMode::Free;
    let latitude_sigma_rad = one(free_opts).ok().and_then(|(m, s, c)| {
        let j = m.params.iter().position(|p| *p == ParamKind::Latitude)?;
        if s.held.contains(&j) || s.absorbing.contains(&j) {
            None
        } else {
            c.sigma(j)
        }
    });
    Ok(PlanResult {
        parameters,
        observability,
        latitude_sigma_rad,
    })
}

/// The averages an error-free IMU with noise `noise` would give in each
/// step of `procedure`, with the standard errors its noise implies
/// ([`crate::sensor::noise`]): static positions over their dwell
/// (`dwell_override_s` overrides the procedure's; 300 s when neither gives one),
/// rate segments over their duration (72 s by default), turns as
/// integrated angles (10 s by default). The means themselves are zero; only
/// the standard errors matter to [`plan`].
pub fn expected_averages(
    procedure: &Procedure,
    noise: &NoiseModel,
    dwell_override_s: Option<f64>,
) -> Vec<StepAverage> {
    procedure
        .steps
        .iter()
        .map(|s| {
            let mut avg = StepAverage::from_means(s.label(), Vector3::zeros(), Vector3::zeros());
            match s {
                Step::Static { dwell_s, .. } => {
                    let t = dwell_override_s.or(*dwell_s).unwrap_or(300.0);
                    avg.duration_s = t;
                    avg.omega_sem_rad_s = Some(Vector3::repeat(mean_sem(&noise.gyro, t)));
                    avg.f_sem_m_s2 = Some(Vector3::repeat(mean_sem(&noise.accel, t)));
                }
                Step::Rate { duration_s, .. } => {
                    let t = duration_s.unwrap_or(72.0);
                    avg.duration_s = t;
                    avg.omega_sem_rad_s = Some(Vector3::repeat(mean_sem(&noise.gyro, t)));
                    avg.f_sem_m_s2 = Some(Vector3::repeat(mean_sem(&noise.accel, t)));
                }
                Step::Turn { duration_s, .. } => {
                    let t = duration_s.unwrap_or(10.0);
                    avg.duration_s = t;
                    avg.integrated_angle_rad = Some(Vector3::zeros());
                    avg.integrated_angle_sem_rad =
                        Some(Vector3::repeat(angle_sem(&noise.gyro, t).max(1e-12)));
                }
            }
            if let Some(v) = avg.omega_sem_rad_s.as_mut() {
                *v = v.map(|x| x.max(1e-15));
            }
            if let Some(v) = avg.f_sem_m_s2.as_mut() {
                *v = v.map(|x| x.max(1e-12));
            }
            avg
        })
        .collect()
}
