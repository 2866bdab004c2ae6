//! `calibrate --fixture free` on a dataset: the accelerometer fit of
//! [`super`] on the static positions, the gyro bias from their means, and
//! the gyro fit of [`super::gyro`] on the motions between them (read again
//! from a continuous recording) and on the procedure's known-angle turns;
//! the result in the sensor-model form every other command applies, with
//! its covariance, and the even/odd holdout check.
//!
//! # Frames and units
//! Body frame = the calibrated accelerometer frame of [`super`] (z along
//! the z accelerometer's sensitive axis, y in the plane of the y and z
//! sensitive axes: `M_a` upper triangular). SI throughout: m/s²,
//! rad/s, rad, dimensionless scale and cross-axis terms.
//!
//! # Sensor-model form
//! The fitted `f = T K (f̃ − b_a)` and `ω = A (ω̃ − b_g)` are the sensor
//! model of [`crate::sensor::errors`], `f̃ = b_a + (I + M_a) f`,
//! `ω̃ = b_g + (I + M_g) ω`, with `M_a = (T K)⁻¹ − I` (upper triangular:
//! the accelerometer's lower cross-axis terms are zero by the choice of
//! frame, not estimated) and `M_g = A⁻¹ − I` (full). The covariance is
//! carried over by the exact derivative `dM = −U⁻¹ dU U⁻¹`. The accelerometer
//! and gyro stages are fitted one after the other (as imu_tk does): the
//! gyro fit treats the calibrated gravity directions as data with their
//! own σ, and the cross-covariance of the two stages is not carried.
//!
//! # Earth rate
//! The gyro bias is the weighted mean of the static means. When the caller
//! says the grade can see the Earth rate (navigation, tactical) and the
//! latitude is known, each position's vertical component `Ω sin φ · u_k`
//! is subtracted first; the horizontal part (unknown heading) stays in the
//! bias σ through the scatter of the means.

use super::gyro::{self, GyroData, KnownTurn};
use super::{FreeAccelCalibration, FreePosition, Split, Weighting};
use crate::calibrate::estimate::Estimate;
use crate::calibrate::misfit::{GroupMisfit, MisfitGroup, NamedStep};
use crate::dataset::procedure::Step;
use crate::dataset::Dataset;
use crate::error::{Error, Location, Result};
use crate::geo::earth::EARTH_RATE_RAD_S;
use crate::io::number_format::fixed;
use crate::sensor::errors::{SensorErrors, TriadErrors};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// A stretch between two holds is used as a motion only when the raw
/// gyro (no calibration) carries the first hold's gravity direction to
/// within this angle of the second's, degrees: real motions miss by the
/// gyro's raw scale and misalignment errors (a few degrees for a MEMS
/// part), a gap in the log by anything up to 180°.
pub const MOTION_GATE_DEG: f64 = 20.0;

/// The gate of the first gyro fit when too few motions pass
/// [`MOTION_GATE_DEG`] with the raw gyro, degrees: a nominal scale wrong
/// by 30 % misses a 90° motion by 27°; a gap in the log by anything. The
/// motions are then re-gated at [`MOTION_GATE_DEG`] with the gyro that
/// first fit calibrated.
pub const LOOSE_GATE_DEG: f64 = 60.0;

/// The gyro fit's error when the gate left it too few motions: how many
/// were rejected, by how much, and the likely cause.
fn gate_error(e: Error, skipped: &[(usize, f64)], candidates: usize) -> Error {
    if skipped.is_empty() {
        return e;
    }
    let mut misses: Vec<f64> = skipped.iter().map(|s| s.1.to_degrees()).collect();
    misses.sort_by(f64::total_cmp);
    let median = misses[misses.len() / 2];
    Error::input(
        Location::field("motions"),
        format!(
            "{e}; {} of {candidates} motions were rejected by the {MOTION_GATE_DEG}° gate (median \
             miss {median}°, largest {}°): when most motions miss, the gyro's declared scale \
             or unit is likely far off (check `[gyro] unit` and the counts scale)",
            skipped.len(),
            fixed(misses[misses.len() - 1], 1),
            median = fixed(median, 1)
        ),
    )
}

/// Options of [`calibrate_free`].
#[derive(Debug, Clone, Copy)]
pub struct FreeOptions {
    /// Weighting of the accelerometer positions (default: SEM with a
    /// common floor, [`Weighting::SemWithFloor`]).
    pub weighting: Weighting,
    /// `Ω sin φ`, rad/s, when the vertical Earth rate is to be removed from
    /// the static gyro means (see the module docs); `None` otherwise.
    pub earth_vertical_rad_s: Option<f64>,
    /// Fit on the even positions and even motions only and evaluate the
    /// rest ([`FreeHoldout`]).
    pub holdout: bool,
    /// Site latitude, rad, when known (the Earth rate's horizontal part in
    /// the motions' σ; `Ω` itself otherwise).
    pub latitude_rad: Option<f64>,
    /// Also fit the gyro g-sensitivity `G` (ω̃ = b + (I + M) ω + G f), from
    /// the static means together with the bias
    /// ([`gyro::static_bias_g_sensitivity`]); the motions' rates are then
    /// corrected by `G f` sample by sample with the calibrated
    /// accelerometer.
    pub g_sensitivity: bool,
    /// Solver iterations allowed per fit (`calibrate --max-iters`).
    pub max_iters: u64,
    /// Plausible ranges of the sensor terms at the declared grade
    /// ([`crate::calibrate::determined`]): a gyro scale or misalignment term
    /// whose σ exceeds the limit is held at 0 and the gyro refitted without
    /// it; an undetermined accelerometer or bias term is an input error
    /// naming what the attitudes lack.
    pub tolerances: crate::calibrate::determined::Tolerances,
}

impl Default for FreeOptions {
    fn default() -> Self {
        FreeOptions {
            weighting: Weighting::SemWithFloor,
            earth_vertical_rad_s: None,
            holdout: false,
            latitude_rad: None,
            g_sensitivity: false,
            max_iters: crate::solver::lm::LmOptions::default().max_iters,
            tolerances: crate::calibrate::determined::Tolerances::default(),
        }
    }
}

/// One static position of the dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionData {
    /// Step label.
    pub label: String,
    /// The accelerometer mean and SEM.
    pub accel: FreePosition,
    /// Per-axis accelerometer SEM, m/s².
    pub f_sem_m_s2: Vector3<f64>,
    /// Gyro mean and SEM, rad/s (when the dataset has a gyro).
    pub omega: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Duration, s.
    pub duration_s: f64,
    /// Rows `[first, end)` in the recording (continuous layouts).
    pub sample_range: Option<[u64; 2]>,
}

/// A turn step's data.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnData {
    /// Step label.
    pub label: String,
    /// Raw integrated gyro `θ̃`, rad, sensor frame.
    pub integrated_rad: Vector3<f64>,
    /// Its SEM, rad.
    pub sem_rad: Vector3<f64>,
    /// Duration, s.
    pub duration_s: f64,
    /// Mean specific force during the turn, m/s² (raw).
    pub f_mean_m_s2: Vector3<f64>,
    /// Declared body axis (unit) and angle, rad.
    pub axis: Vector3<f64>,
    /// Declared angle, rad.
    pub angle_rad: f64,
}

/// The raw gyro samples of one motion (sensor frame).
#[derive(Debug, Clone, PartialEq)]
pub struct RawMotion {
    /// Index of the position it starts from (and ends at `from + 1`).
    pub from: usize,
    /// Time stamps, s (rates: one per sample, the first the last sample of
    /// position `from`, the last the first of `from + 1`).
    pub t_s: Vec<f64>,
    /// Rates, rad/s, or increments, rad, per sample.
    pub gyro: Vec<Vector3<f64>>,
    /// The accelerometer's samples alongside (m/s², or m/s increments).
    pub accel: Vec<Vector3<f64>>,
    /// `gyro` holds increments (over `dt_s`) rather than rates.
    pub increments: bool,
    /// Sample interval for increments, s.
    pub dt_s: f64,
}

/// What the free fixture reads from a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeInput {
    /// The static positions, in recording order.
    pub positions: Vec<PositionData>,
    /// Known-angle turns.
    pub turns: Vec<TurnData>,
    /// Motions between consecutive positions (empty when the layout has no
    /// continuous recording).
    pub motions: Vec<RawMotion>,
    /// Gravity of the site, m/s².
    pub gravity_m_s2: f64,
}

/// The static positions and turns of a dataset.
///
/// # Errors
/// A static step without accelerometer SEMs, a non-finite mean.
pub fn input_from_dataset(ds: &Dataset) -> Result<FreeInput> {
    let mut positions = Vec::new();
    let mut turns = Vec::new();
    for (i, s) in ds.steps.iter().enumerate() {
        let a = &s.average;
        let field = || Location::file(&ds.manifest_path).with_field(format!("step '{}'", a.label));
        if s.kind == "static" {
            let sem = a.f_sem_m_s2.ok_or_else(|| {
                Error::input(
                    field(),
                    "no accelerometer SEM: the free fixture weights each position by it",
                )
            })?;
            let accel = FreePosition::from_mean(a.f_m_s2, sem)
                .map_err(|e| Error::input(field(), crate::error::one_line(&e.to_string())))?;
            let omega = match (ds.gyro_present, a.omega_sem_rad_s) {
                (true, Some(se)) => Some((a.omega_rad_s, se)),
                _ => None,
            };
            positions.push(PositionData {
                label: a.label.clone(),
                accel,
                f_sem_m_s2: sem,
                omega,
                duration_s: a.duration_s,
                sample_range: s.sample_range,
            });
        } else if let Some(Step::Turn {
            axis, angle_deg, ..
        }) = ds.procedure.steps.get(i)
        {
            if !ds.gyro_present {
                continue;
            }
            let (Some(th), Some(se)) = (a.integrated_angle_rad, a.integrated_angle_sem_rad) else {
                continue;
            };
            let mut e = Vector3::zeros();
            e[axis.index()] = 1.0;
            turns.push(TurnData {
                label: a.label.clone(),
                integrated_rad: th,
                sem_rad: se,
                duration_s: a.duration_s,
                f_mean_m_s2: a.f_m_s2,
                axis: e,
                angle_rad: angle_deg.to_radians(),
            });
        }
    }
    // Recording order (the motions join consecutive holds).
    if positions.iter().all(|p| p.sample_range.is_some()) {
        positions.sort_by_key(|p| p.sample_range.map_or(0, |r| r[0]));
    }
    Ok(FreeInput {
        positions,
        turns,
        motions: Vec::new(),
        gravity_m_s2: ds.site.gravity_m_s2,
    })
}

/// Read the gyro samples of the motions between consecutive static
/// positions from a continuous recording (a second pass over the file;
/// `progress` gets bytes read and total). Leaves `input.motions` empty for
/// other layouts, or without a gyro or sample ranges.
///
/// # Errors
/// Those of [`crate::dataset::for_each_sample`].
pub fn read_motions(
    ds: &Dataset,
    input: &mut FreeInput,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<()> {
    use crate::dataset::manifest::Layout;
    input.motions.clear();
    if ds.manifest.samples.layout != Layout::Continuous || !ds.gyro_present {
        return Ok(());
    }
    let ranges: Vec<[u64; 2]> = match input
        .positions
        .iter()
        .map(|p| p.sample_range)
        .collect::<Option<Vec<_>>>()
    {
        Some(r) if r.len() >= 2 => r,
        _ => return Ok(()),
    };
    // Motion m covers rows [end_m − 1, start_{m+1}] (inclusive).
    let spans: Vec<(u64, u64)> = ranges
        .windows(2)
        .map(|w| (w[0][1].saturating_sub(1), w[1][0]))
        .collect();
    if spans.iter().any(|&(a, b)| b <= a) {
        return Ok(());
    }
    let src = crate::dataset::sample_source(&ds.manifest_path)?;
    let rate = src.rate_hz;
    let mut motions: Vec<RawMotion> = (0..spans.len())
        .map(|m| RawMotion {
            from: m,
            t_s: Vec::new(),
            gyro: Vec::new(),
            accel: Vec::new(),
            increments: src.increment,
            dt_s: rate.map_or(0.0, |r| 1.0 / r),
        })
        .collect();
    let mut row: u64 = 0;
    let mut cur = 0usize;
    crate::dataset::for_each_sample(&ds.manifest_path, progress, |s| {
        while cur < spans.len() && row > spans[cur].1 {
            cur += 1;
        }
        let mut k = cur;
        while k < spans.len() && spans[k].0 <= row {
            if row <= spans[k].1 {
                let t = match (rate, s.t) {
                    (Some(r), _) if src.time_name.is_none() => row as f64 / r,
                    (_, Some(t)) => t,
                    (Some(r), None) => row as f64 / r,
                    (None, None) => row as f64,
                };
                motions[k].t_s.push(t);
                motions[k].gyro.push(Vector3::new(s.x[0], s.x[1], s.x[2]));
                motions[k].accel.push(Vector3::new(s.x[3], s.x[4], s.x[5]));
            }
            k += 1;
        }
        row += 1;
        Ok(())
    })?;
    if src.increment && rate.is_none() {
        // Increments need a sample interval: take the median step of the
        // time stamps.
        for m in &mut motions {
            let mut d: Vec<f64> = m.t_s.windows(2).map(|w| w[1] - w[0]).collect();
            d.sort_by(f64::total_cmp);
            m.dt_s = d.get(d.len() / 2).copied().unwrap_or(0.0);
        }
    }
    motions.retain(|m| m.gyro.len() >= 2);
    input.motions = motions;
    Ok(())
}

/// The gyro bias and its σ as estimated, rad/s.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroBias {
    /// Bias, sensor frame, rad/s.
    pub bias_rad_s: Vector3<f64>,
    /// Its 1σ per axis, rad/s.
    pub sigma_rad_s: Vector3<f64>,
    /// The g-sensitivity `G` (rows, (rad/s)/(m/s²)) when fitted.
    pub g_sensitivity: Option<Matrix3<f64>>,
    /// Covariance of `[b, G row-major]` (3 × 3, or 12 × 12 with `G`).
    pub covariance: DMatrix<f64>,
}

/// The holdout check (`calibrate --holdout`): fitted on the even-indexed
/// positions and the even-indexed motions, evaluated on the rest.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeHoldout {
    /// Labels of the held-out positions.
    pub test_positions: Vec<String>,
    /// `|f_cal| − g` at each held-out position, m/s².
    pub test_norm_residuals_m_s2: Vec<f64>,
    /// Their RMS, m/s².
    pub test_norm_rms_m_s2: f64,
    /// Held-out motions as (from label, to label).
    pub test_motions: Vec<(String, String)>,
    /// Gravity-direction error of each held-out motion, rad.
    pub test_motion_errors_rad: Vec<f64>,
    /// Their RMS, rad (`None` without motions).
    pub test_motion_rms_rad: Option<f64>,
    /// In-sample figures of the training fit: RMS `|f_cal| − g`, m/s², and
    /// RMS direction error of the training motions, rad.
    pub train_norm_rms_m_s2: f64,
    /// See [`Self::train_norm_rms_m_s2`].
    pub train_motion_rms_rad: Option<f64>,
}

/// A complete free-fixture calibration.
#[derive(Debug, Clone)]
pub struct FreeCalibration {
    /// Position labels, in order.
    pub labels: Vec<String>,
    /// The accelerometer fit.
    pub accel: FreeAccelCalibration,
    /// The gyro bias (`None` without a gyro).
    pub gyro_bias: Option<GyroBias>,
    /// The gyro fit (`None` without a gyro, or without motions and turns).
    pub gyro: Option<gyro::FreeGyroCalibration>,
    /// The data the gyro fit saw.
    pub gyro_data: Option<GyroData>,
    /// Motions as (from label, to label), in [`Self::gyro_data`] order.
    pub motion_labels: Vec<(String, String)>,
    /// Turn labels and the calibrated integrated angle about the turn
    /// axis, rad.
    pub turn_angles_rad: Vec<(String, f64)>,
    /// The sensor errors in the form every command applies.
    pub errors: SensorErrors,
    /// The sensor parameters, the order of [`sensor_param_kinds_with`]:
    /// value, σ (those without one are `observable: false` and held at 0),
    /// and why a term is not determined when its σ was too large for its
    /// range ([`crate::calibrate::determined`]; such a value is 0).
    pub estimates: Vec<Estimate>,
    /// Covariance of [`Self::estimates`] (SI); rows of parameters without σ
    /// are zero.
    pub covariance: DMatrix<f64>,
    /// Warnings (design, rank, too few motions…).
    pub warnings: Vec<String>,
    /// The holdout check, when asked for.
    pub holdout: Option<FreeHoldout>,
}

/// The sensor parameters a free-fixture calibration file carries, in file
/// order: gyro bias, gyro scale, accelerometer bias, accelerometer scale,
/// the accelerometer's upper cross-axis terms `(0,1), (0,2), (1,2)`, the
/// six gyro cross-axis terms (the order of
/// [`crate::calibrate::model::Model::new`]); without a gyro, the
/// accelerometer's only.
pub fn sensor_param_kinds(gyro: bool) -> Vec<crate::calibrate::model::ParamKind> {
    sensor_param_kinds_with(gyro, false)
}

/// [`sensor_param_kinds`], followed by the nine gyro g-sensitivity terms
/// when `g_sensitivity` (and a gyro).
pub fn sensor_param_kinds_with(
    gyro: bool,
    g_sensitivity: bool,
) -> Vec<crate::calibrate::model::ParamKind> {
    use crate::calibrate::model::ParamKind as P;
    let mut v = Vec::new();
    if gyro {
        v.extend((0..3).map(P::GyroBias));
        v.extend((0..3).map(P::GyroScale));
    }
    v.extend((0..3).map(P::AccelBias));
    v.extend((0..3).map(P::AccelScale));
    v.extend([
        P::AccelCross(0, 1),
        P::AccelCross(0, 2),
        P::AccelCross(1, 2),
    ]);
    if gyro {
        for i in 0..3 {
            for j in 0..3 {
                if i != j {
                    v.push(P::GyroCross(i, j));
                }
            }
        }
        if g_sensitivity {
            for i in 0..3 {
                for j in 0..3 {
                    v.push(P::GyroGSens(i, j));
                }
            }
        }
    }
    v
}

/// Names of [`sensor_param_kinds`].
pub fn sensor_param_names(gyro: bool) -> Vec<String> {
    sensor_param_kinds(gyro).iter().map(|k| k.name()).collect()
}

/// `d vec(M)/d x` for `M = U(x)⁻¹ − I`: `dM = −U⁻¹ dU U⁻¹`, given the
/// nine `dU/dx_p`.
fn inverse_derivative(u: &Matrix3<f64>, du: &[Matrix3<f64>]) -> Option<Vec<Matrix3<f64>>> {
    let ui = u.try_inverse()?;
    Some(du.iter().map(|d| -(ui * d * ui)).collect())
}

fn accel_u_and_derivatives(p: &super::FreeAccelParams) -> (Matrix3<f64>, Vec<Matrix3<f64>>) {
    let (t, k) = (p.t(), p.k());
    let u = t * k;
    let e = |r: usize, c: usize| {
        let mut m = Matrix3::zeros();
        m[(r, c)] = 1.0;
        m
    };
    let mut du = vec![
        e(0, 1) * -(1.0 + p.scale.y),
        e(0, 2) * (1.0 + p.scale.z),
        e(1, 2) * -(1.0 + p.scale.z),
    ];
    for c in 0..3 {
        let mut m = Matrix3::zeros();
        for r in 0..3 {
            m[(r, c)] = t[(r, c)];
        }
        du.push(m);
    }
    (u, du)
}

/// Fit the free fixture to `input` (positions, turns, motions).
///
/// # Errors
/// Too few positions for the accelerometer fit (six for bias and scale,
/// [`super::MIN_POSITIONS`] for all nine), no motions or turns for a gyro,
/// non-finite data ([`Error::Input`]); a solver failure
/// ([`Error::Computation`]).
pub fn calibrate_free(input: &FreeInput, opts: &FreeOptions) -> Result<FreeCalibration> {
    if opts.holdout {
        return calibrate_with_holdout(input, opts);
    }
    fit_determined(input, opts, Split::All)
}

/// [`fit_all`], then the determined-ness rule
/// ([`crate::calibrate::determined`]) on every sensor value: a gyro scale
/// or misalignment term whose σ is too large for its range is held at 0
/// and the gyro refitted without it (repeated until every fitted term is
/// determined); an undetermined accelerometer term or bias is an input
/// error that names the term, its σ and what the attitudes lack — the
/// accelerometer model's terms cannot be held one by one without changing
/// the frame the fit defines.
fn fit_determined(input: &FreeInput, opts: &FreeOptions, which: Split) -> Result<FreeCalibration> {
    use crate::calibrate::model::ParamKind as P;
    let mut mask = [true; gyro::N_PARAMS];
    let mut held: Vec<(usize, crate::calibrate::determined::Undetermined)> = Vec::new();
    loop {
        let mut cal = fit_all(input, opts, which, mask)?;
        let mut new_gyro = false;
        for (r, e) in cal.estimates.iter().enumerate() {
            let (Some(k), Some(sigma)) = (e.kind(), e.sigma) else {
                continue;
            };
            let Some(u) = opts.tolerances.judge(k, sigma) else {
                continue;
            };
            match k {
                P::GyroScale(i) | P::GyroCross(i, _) => {
                    let j = match k {
                        P::GyroCross(_, j) => j,
                        _ => i,
                    };
                    mask[3 * i + j] = false;
                    held.push((r, u));
                    new_gyro = true;
                }
                _ => return Err(undetermined_design_error(input, k, &u)),
            }
        }
        if new_gyro && mask.iter().any(|&f| f) {
            continue;
        }
        if new_gyro {
            // Nothing of the gyro's scale and misalignment is determined:
            // fit its bias only.
            cal = fit_all(input, opts, which, mask)?;
        }
        hold_values(&mut cal, &held);
        return Ok(cal);
    }
}

/// Set the held values to 0 (and their covariance rows and columns), mark
/// them undetermined with their verdicts, and keep the sensor errors in
/// step.
fn hold_values(
    cal: &mut FreeCalibration,
    held: &[(usize, crate::calibrate::determined::Undetermined)],
) {
    use crate::calibrate::model::ParamKind as P;
    for (r, u) in held {
        let r = *r;
        let e = &mut cal.estimates[r];
        if let Some(P::GyroScale(i) | P::GyroCross(i, _)) = e.kind() {
            let j = match e.kind() {
                Some(P::GyroCross(_, j)) => j,
                _ => i,
            };
            cal.errors.gyro.m[(i, j)] = 0.0;
        }
        e.value = 0.0;
        e.sigma = None;
        e.observable = false;
        e.held_at_prior = true;
        e.mark_undetermined(u.clone());
        cal.covariance.row_mut(r).fill(0.0);
        cal.covariance.column_mut(r).fill(0.0);
    }
    if let Some((first, _)) = held.first() {
        let names: Vec<&str> = held
            .iter()
            .map(|(r, _)| cal.estimates[*r].name.as_str())
            .collect();
        let needs = cal.estimates[*first]
            .kind()
            .map_or("", crate::calibrate::determined::needs);
        cal.warnings.push(format!(
            "not determined by this session and held at 0 (not applied): {} — {}",
            names.join(", "),
            needs
        ));
    }
}

/// The input error for an accelerometer or bias term the attitudes do not
/// determine: the term, its σ, and the axis gravity never came near.
fn undetermined_design_error(
    input: &FreeInput,
    kind: crate::calibrate::model::ParamKind,
    u: &crate::calibrate::determined::Undetermined,
) -> Error {
    let ax = ["x", "y", "z"];
    let mut reach = [0.0f64; 3];
    for p in &input.positions {
        let f = p.accel.f_m_s2;
        let n = f.norm();
        if n > 0.0 {
            for (i, r) in reach.iter_mut().enumerate() {
                *r = r.max((f[i] / n).abs());
            }
        }
    }
    let (worst, w) = reach
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, &v)| (i, v))
        .unwrap_or((0, 0.0));
    Error::input(
        Location::field("positions"),
        format!(
            "the static holds do not determine {}: {}; gravity came no closer to the {} axis \
             than {}° ({} holds) — add holds with {} up and {} down, or spread the attitudes \
             over the sphere",
            kind.name(),
            u.reason,
            ax[worst],
            fixed(w.clamp(-1.0, 1.0).acos().to_degrees(), 1),
            input.positions.len(),
            ax[worst],
            ax[worst]
        ),
    )
}

/// `which`: the positions and motions fitted ([`Split`]).
/// `gyro_mask`: which of the nine gyro scale and misalignment terms are
/// fitted (the others held at 0).
///
/// The steps, in order: the accelerometer from the fitted positions
/// ([`fit_accel_stage`]), the calibrated gravity directions at every
/// position ([`gravity_directions`]), the gyro when every position has one
/// ([`fit_gyro_stage`]), and the sensor-model form of the whole
/// ([`sensor_form`]).
fn fit_all(
    input: &FreeInput,
    opts: &FreeOptions,
    which: Split,
    gyro_mask: [bool; gyro::N_PARAMS],
) -> Result<FreeCalibration> {
    let AccelStage {
        all_acc,
        train_idx,
        accel,
        mut warnings,
    } = fit_accel_stage(input, opts, which)?;
    let (dirs, dir_sigma) = gravity_directions(input, &accel, &all_acc);
    let gyro_present =
        input.positions.iter().all(|p| p.omega.is_some()) && !input.positions.is_empty();
    let gyro = if gyro_present {
        let ctx = GyroContext {
            input,
            opts,
            which,
            gyro_mask,
            accel: &accel,
            all_acc: &all_acc,
            train_idx: &train_idx,
            dirs: &dirs,
            dir_sigma: &dir_sigma,
        };
        fit_gyro_stage(&ctx, &mut warnings)?
    } else {
        GyroStage::default()
    };
    let (errors, estimates, covariance) = sensor_form(
        &accel,
        gyro.bias.as_ref(),
        gyro.fit.as_ref(),
        gyro.cross.as_ref(),
    )?;
    Ok(FreeCalibration {
        labels: input.positions.iter().map(|p| p.label.clone()).collect(),
        accel,
        gyro_bias: gyro.bias,
        gyro: gyro.fit,
        gyro_data: gyro.data,
        motion_labels: gyro.motion_labels,
        turn_angles_rad: gyro.turn_angles_rad,
        errors,
        estimates,
        covariance,
        warnings,
        holdout: None,
    })
}

/// The accelerometer half of [`fit_all`]: every position's accelerometer
/// mean, the indices of the fitted ones, their fit and its warnings.
struct AccelStage {
    all_acc: Vec<FreePosition>,
    train_idx: Vec<usize>,
    accel: FreeAccelCalibration,
    warnings: Vec<String>,
}

/// Fit the accelerometer on the positions `which` picks (misalignment
/// held at 0, with a warning, below [`super::MIN_POSITIONS`]).
fn fit_accel_stage(input: &FreeInput, opts: &FreeOptions, which: Split) -> Result<AccelStage> {
    let g = input.gravity_m_s2;
    let all_acc: Vec<FreePosition> = input.positions.iter().map(|p| p.accel).collect();
    let train_idx: Vec<usize> = which.pick(&(0..input.positions.len()).collect::<Vec<_>>());
    let train: Vec<FreePosition> = train_idx.iter().map(|&i| all_acc[i]).collect();
    let fitted = super::fitted_for(train.len());
    let accel = super::fit_subset_within(&train, g, opts.weighting, fitted, opts.max_iters)?;
    let mut warnings = accel.warnings.clone();
    if !fitted.iter().all(|&f| f) {
        warnings.push(format!(
            "{} static positions: the free fixture fits the accelerometer bias and scale only \
             (the three misalignment angles need at least {} positions spanning the sphere; \
             they are held at 0 and marked not observable)",
            train.len(),
            super::MIN_POSITIONS
        ));
    }
    Ok(AccelStage {
        all_acc,
        train_idx,
        accel,
        warnings,
    })
}

/// Calibrated gravity directions at every position (the held-out ones
/// included: their directions are data for the held-out motions), and
/// each direction's σ, rad (the mean's SEM with the fit's noise floor,
/// over |f|).
fn gravity_directions(
    input: &FreeInput,
    accel: &FreeAccelCalibration,
    all_acc: &[FreePosition],
) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let dirs: Vec<Vector3<f64>> = all_acc
        .iter()
        .map(|q| accel.params.calibrate(&q.f_m_s2).normalize())
        .collect();
    let dir_sigma: Vec<f64> = input
        .positions
        .iter()
        .map(|p| {
            let f = p.accel.f_m_s2.norm();
            let s = (p.f_sem_m_s2.norm_squared() / 3.0)
                .sqrt()
                .hypot(accel.noise_floor_m_s2);
            s / f
        })
        .collect();
    (dirs, dir_sigma)
}

/// What the gyro half of [`fit_all`] reads: the input, the options, the
/// accelerometer fit and the gravity directions it gave.
struct GyroContext<'a> {
    input: &'a FreeInput,
    opts: &'a FreeOptions,
    which: Split,
    gyro_mask: [bool; gyro::N_PARAMS],
    accel: &'a FreeAccelCalibration,
    all_acc: &'a [FreePosition],
    train_idx: &'a [usize],
    dirs: &'a [Vector3<f64>],
    dir_sigma: &'a [f64],
}

/// The gyro half of [`fit_all`]'s result (all empty without a gyro).
#[derive(Default)]
struct GyroStage {
    bias: Option<GyroBias>,
    fit: Option<gyro::FreeGyroCalibration>,
    data: Option<GyroData>,
    motion_labels: Vec<(String, String)>,
    turn_angles_rad: Vec<(String, f64)>,
    cross: Option<CrossBlocks>,
}

/// The gyro: its static bias (with the g-sensitivity when asked), the
/// motions through the gate, the scale and misalignment from the motions
/// and turns (re-gated with the calibrated gyro), and the two-stage
/// sensitivities to the accelerometer fit. Warnings go to `warnings`.
fn fit_gyro_stage(ctx: &GyroContext<'_>, warnings: &mut Vec<String>) -> Result<GyroStage> {
    let input = ctx.input;
    let (bias, b, gmat) = static_gyro_bias(ctx)?;
    let arw = angle_random_walk(input);
    // The motions to use: this subset's, through the gate — first with
    // the raw gyro (identity scale), then with the gyro calibrated by
    // that first fit (below), so that a nominal scale far off does not
    // reject real motions.
    let candidates: Vec<(usize, gyro::Motion)> = input
        .motions
        .iter()
        .enumerate()
        .filter(|(mi, _)| ctx.which.contains(*mi))
        .map(|(mi, m)| motion_of(m, &b, &gmat, &ctx.accel.params).map(|mo| (mi, mo)))
        .collect::<Result<Vec<_>>>()?;
    let gate = |a: &Matrix3<f64>| gate_motions(&candidates, a, ctx.dirs);
    let (mut kept, mut skipped) = gate(&Matrix3::identity());
    // With too few motions through the raw gate, a first fit on the
    // motions that miss by less than LOOSE_GATE_DEG gives the gyro
    // scale the strict gate is then judged with.
    let needed = ctx.gyro_mask.iter().filter(|&&f| f).count();
    if 2 * kept.len() + 3 * input.turns.len() < needed + 1 && !candidates.is_empty() {
        let loose: Vec<usize> = candidates
            .iter()
            .filter(|(_, mo)| {
                direction_miss(&Matrix3::identity(), mo, ctx.dirs) <= LOOSE_GATE_DEG.to_radians()
            })
            .map(|(mi, _)| *mi)
            .collect();
        if 2 * loose.len() + 3 * input.turns.len() > needed {
            kept = loose;
        }
    }
    let builder = GyroDataBuilder {
        input,
        all_acc: ctx.all_acc,
        dir_sigma: ctx.dir_sigma,
        arw_rad_sqrt_s: arw,
        earth_horizontal_rad_s: ctx
            .opts
            .latitude_rad
            .map_or(EARTH_RATE_RAD_S, |l| EARTH_RATE_RAD_S * l.cos()),
        turns_used: ctx.which == Split::All,
    };
    let fit_mask = |data: &GyroData| fit_masked(data, ctx.gyro_mask, ctx.opts.max_iters);
    let mut data = builder.build(&kept, &ctx.accel.params, &b, &gmat)?;
    let mut first = fit_mask(&data);
    // Re-gate with the calibrated gyro and refit while the set of
    // motions changes (a few rounds at most).
    for _ in 0..4 {
        let Ok(Some(gf)) = &first else {
            break;
        };
        let (k2, s2) = gate(&gf.a());
        if k2 == kept {
            skipped = s2;
            break;
        }
        kept = k2;
        skipped = s2;
        data = builder.build(&kept, &ctx.accel.params, &b, &gmat)?;
        first = fit_mask(&data);
    }
    if !skipped.is_empty() {
        warnings.push(skipped_motions_warning(input, &skipped, candidates.len()));
    }
    let make = |ap: &super::FreeAccelParams,
                bb: &Vector3<f64>,
                gg: &Matrix3<f64>|
     -> Result<GyroData> { builder.build(&kept, ap, bb, gg) };
    let first = first.map_err(|e| gate_error(e, &skipped, candidates.len()))?;
    let (mut fit, mut cross, mut turn_angles_rad) = (None, None, Vec::new());
    if first.is_none() {
        if ctx.gyro_mask.iter().any(|&f| f) {
            warnings.push(
                "no motions between the static positions (the recording is not continuous) and no \
                 known-angle turns: the gyro scale and misalignment are not observable and stay \
                 uncorrected; only the gyro bias is estimated"
                    .into(),
            );
        }
    } else if let Some(mut gf) = first {
        let n_fit = ctx.gyro_mask.iter().filter(|&&f| f).count();
        if gf.rank < n_fit {
            warnings.push(format!(
                "the gyro residuals determine only {} of the {n_fit} gyro scale and misalignment \
                 terms: the motions (or turns) do not rotate about all three axes",
                gf.rank
            ));
        }
        cross = two_stage(ctx.accel, &bias, &data, &mut gf, &make)?;
        let a = gf.a();
        turn_angles_rad = input
            .turns
            .iter()
            .zip(&data.turns)
            .map(|(t, k)| {
                (
                    t.label.clone(),
                    (a * k.integrated_rad).dot(&turn_axis(&ctx.accel.params, t)),
                )
            })
            .collect();
        fit = Some(gf);
    }
    let motion_labels = kept
        .iter()
        .map(|&mi| {
            let m = &input.motions[mi];
            (
                input.positions[m.from].label.clone(),
                input.positions[m.from + 1].label.clone(),
            )
        })
        .collect();
    Ok(GyroStage {
        bias: Some(bias),
        fit,
        data: Some(data),
        motion_labels,
        turn_angles_rad,
        cross,
    })
}

/// The gyro's static bias from the fitted positions' means (with the
/// g-sensitivity `G` when asked; the vertical Earth rate removed where
/// known), and the bias and `G` (zero when not fitted) the motions are
/// corrected with.
fn static_gyro_bias(ctx: &GyroContext<'_>) -> Result<(GyroBias, Vector3<f64>, Matrix3<f64>)> {
    let (input, opts) = (ctx.input, ctx.opts);
    let means: Vec<Vector3<f64>> = ctx
        .train_idx
        .iter()
        .map(|&i| input.positions[i].omega.map(|o| o.0).unwrap_or_default())
        .collect();
    let sems: Vec<Vector3<f64>> = ctx
        .train_idx
        .iter()
        .map(|&i| input.positions[i].omega.map(|o| o.1).unwrap_or_default())
        .collect();
    // The vertical Earth rate is along f_k: with the g-sensitivity it
    // would alias into G's diagonal, so it is removed whenever the
    // latitude is known.
    let vertical = opts.earth_vertical_rad_s.or(if opts.g_sensitivity {
        opts.latitude_rad.map(|l| EARTH_RATE_RAD_S * l.sin())
    } else {
        None
    });
    let earth: Option<Vec<Vector3<f64>>> =
        vertical.map(|w| ctx.train_idx.iter().map(|&i| ctx.dirs[i] * w).collect());
    let (b, sb, gsens, bcov) = if opts.g_sensitivity {
        let fk: Vec<Vector3<f64>> = ctx
            .train_idx
            .iter()
            .map(|&i| ctx.accel.params.calibrate(&ctx.all_acc[i].f_m_s2))
            .collect();
        let (b, g, covs) = gyro::static_bias_g_sensitivity(&means, &sems, &fk, earth.as_deref())?;
        // [b, G row-major]: per axis i, b_i ↔ 0 + i, G_i· ↔ 3 + 3i + j.
        let mut c = DMatrix::zeros(12, 12);
        for (i, ci) in covs.iter().enumerate() {
            let idx = [i, 3 + 3 * i, 4 + 3 * i, 5 + 3 * i];
            for (p, &a) in idx.iter().enumerate() {
                for (q, &bq) in idx.iter().enumerate() {
                    c[(a, bq)] = ci[(p, q)];
                }
            }
        }
        let sb = Vector3::new(c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt());
        (b, sb, Some(g), c)
    } else {
        let (b, sb) = gyro::static_bias(&means, &sems, earth.as_deref())?;
        let c = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            3,
            sb.iter().map(|v| v * v),
        ));
        (b, sb, None, c)
    };
    let gmat = gsens.unwrap_or_else(Matrix3::zeros);
    let bias = GyroBias {
        bias_rad_s: b,
        sigma_rad_s: sb,
        g_sensitivity: gsens,
        covariance: bcov,
    };
    Ok((bias, b, gmat))
}

/// Angle random walk, rad/√s: the median over positions and axes of
/// SEM·√T.
fn angle_random_walk(input: &FreeInput) -> f64 {
    let mut arw: Vec<f64> = input
        .positions
        .iter()
        .filter_map(|p| p.omega.map(|o| (o.1, p.duration_s)))
        .flat_map(|(s, t)| {
            s.iter()
                .map(move |v| v * t.max(0.0).sqrt())
                .collect::<Vec<_>>()
        })
        .filter(|v| v.is_finite())
        .collect();
    arw.sort_by(f64::total_cmp);
    arw.get(arw.len() / 2).copied().unwrap_or(0.0)
}

/// The motion gate for the gyro scale `a`: the candidates kept, and those
/// skipped with their miss, rad. A stretch whose gyro rotation misses the
/// next hold's direction by more than [`MOTION_GATE_DEG`] was not recorded
/// as a motion (a log of concatenated sections, a gap).
fn gate_motions(
    candidates: &[(usize, gyro::Motion)],
    a: &Matrix3<f64>,
    dirs: &[Vector3<f64>],
) -> (Vec<usize>, Vec<(usize, f64)>) {
    let mut kept = Vec::new();
    let mut skipped = Vec::new();
    for (mi, mo) in candidates {
        let miss = direction_miss(a, mo, dirs);
        if miss > MOTION_GATE_DEG.to_radians() {
            skipped.push((*mi, miss));
        } else {
            kept.push(*mi);
        }
    }
    (kept, skipped)
}

/// The warning naming the stretches the gate skipped.
fn skipped_motions_warning(
    input: &FreeInput,
    skipped: &[(usize, f64)],
    candidates: usize,
) -> String {
    let listed: Vec<String> = skipped
        .iter()
        .map(|(mi, miss)| {
            let m = &input.motions[*mi];
            format!(
                "'{}' → '{}' ({}°)",
                input.positions[m.from].label,
                input.positions[m.from + 1].label,
                fixed(miss.to_degrees(), 1)
            )
        })
        .collect();
    format!(
        "{} of {} stretches between consecutive holds are not used as motions: the gyro's \
         rotation over them (calibrated by a first fit where one was possible) misses the \
         next hold's gravity direction by more than {MOTION_GATE_DEG}° (a log of concatenated \
         sections or a gap in the recording; if most are rejected, a gyro scale or unit far \
         off): {}",
        skipped.len(),
        candidates,
        listed.join(", ")
    )
}

/// The gyro fit of the terms `gyro_mask` frees; `None` when none is freed
/// or there is nothing to fit them to.
fn fit_masked(
    data: &GyroData,
    gyro_mask: [bool; gyro::N_PARAMS],
    max_iters: u64,
) -> Result<Option<gyro::FreeGyroCalibration>> {
    if gyro_mask.iter().all(|&f| !f) || (data.motions.is_empty() && data.turns.is_empty()) {
        return Ok(None);
    }
    gyro::fit_within(data, gyro_mask, max_iters).map(Some)
}

/// Builds the gyro fit's data for accelerometer parameters, gyro bias and
/// g-sensitivity (rebuilt for the two-stage sensitivities, [`two_stage`]).
struct GyroDataBuilder<'a> {
    input: &'a FreeInput,
    all_acc: &'a [FreePosition],
    dir_sigma: &'a [f64],
    arw_rad_sqrt_s: f64,
    earth_horizontal_rad_s: f64,
    /// The known-angle turns are data only when every position is fitted.
    turns_used: bool,
}

impl GyroDataBuilder<'_> {
    /// The data of the motions `kept` with accelerometer parameters `ap`,
    /// bias `bb` and g-sensitivity `gg`.
    fn build(
        &self,
        kept: &[usize],
        ap: &super::FreeAccelParams,
        bb: &Vector3<f64>,
        gg: &Matrix3<f64>,
    ) -> Result<GyroData> {
        let input = self.input;
        let d: Vec<Vector3<f64>> = self
            .all_acc
            .iter()
            .map(|q| ap.calibrate(&q.f_m_s2).normalize())
            .collect();
        let motions = kept
            .iter()
            .map(|&mi| motion_of(&input.motions[mi], bb, gg, ap))
            .collect::<Result<Vec<_>>>()?;
        let turns = if self.turns_used {
            input
                .turns
                .iter()
                .map(|t| KnownTurn {
                    label: t.label.clone(),
                    integrated_rad: t.integrated_rad
                        - bb * t.duration_s
                        - gg * ap.calibrate(&t.f_mean_m_s2) * t.duration_s,
                    declared_rad: turn_axis(ap, t) * t.angle_rad,
                    sem_rad: t.sem_rad.map(|v| v.max(1e-9)),
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(GyroData {
            directions: d,
            direction_sigma_rad: self.dir_sigma.to_vec(),
            motions,
            arw_rad_sqrt_s: self.arw_rad_sqrt_s,
            earth_horizontal_rad_s: self.earth_horizontal_rad_s,
            turns,
        })
    }
}

fn calibrate_with_holdout(input: &FreeInput, opts: &FreeOptions) -> Result<FreeCalibration> {
    let mut cal = fit_determined(input, opts, Split::Training)?;
    let g = input.gravity_m_s2;
    let test_idx: Vec<usize> = Split::HeldOut.pick(&(0..input.positions.len()).collect::<Vec<_>>());
    if test_idx.is_empty() {
        return Err(Error::input(
            Location::argument("holdout"),
            "a single static position: nothing to hold out",
        ));
    }
    let test: Vec<FreePosition> = test_idx.iter().map(|&i| input.positions[i].accel).collect();
    let (test_r, test_rms) = super::norm_residuals(&cal.accel.params, &test, g);
    let (mut test_motions, mut test_err) = (Vec::new(), Vec::new());
    if let (Some(b), Some(gf), Some(data)) = (&cal.gyro_bias, &cal.gyro, &cal.gyro_data) {
        let mut held = Vec::new();
        let g = b.g_sensitivity.unwrap_or_else(Matrix3::zeros);
        let held_out = (input.motions.iter().enumerate())
            .filter(|(i, _)| Split::HeldOut.contains(*i))
            .map(|(_, m)| m);
        for m in held_out {
            // The held-out motions get the same corrections (bias,
            // g-sensitivity) and the same gate as the fitted ones.
            let mo = motion_of(m, &b.bias_rad_s, &g, &cal.accel.params)?;
            if direction_miss(&gf.a(), &mo, &data.directions) > MOTION_GATE_DEG.to_radians() {
                continue;
            }
            test_motions.push((
                input.positions[m.from].label.clone(),
                input.positions[m.from + 1].label.clone(),
            ));
            held.push(mo);
        }
        let test_data = GyroData {
            motions: held,
            turns: Vec::new(),
            ..data.clone()
        };
        test_err = gyro::direction_errors(&gf.a(), &test_data);
    }
    let rms = |v: &[f64]| {
        (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
    };
    cal.holdout = Some(FreeHoldout {
        test_positions: test_idx
            .iter()
            .map(|&i| input.positions[i].label.clone())
            .collect(),
        test_norm_residuals_m_s2: test_r,
        test_norm_rms_m_s2: test_rms,
        test_motion_rms_rad: rms(&test_err),
        test_motions,
        test_motion_errors_rad: test_err,
        train_norm_rms_m_s2: cal.accel.rms_m_s2,
        train_motion_rms_rad: cal.gyro.as_ref().and_then(|g| rms(&g.motion_errors_rad)),
    });
    Ok(cal)
}

/// Cross-covariance blocks of the two-stage fit: gyro Δ × accelerometer
/// parameters (fitted order) and gyro Δ × gyro bias.
#[derive(Debug, Clone)]
struct CrossBlocks {
    gyro_accel: DMatrix<f64>,
    gyro_bias: DMatrix<f64>,
}

/// The angle (rad) by which the uncalibrated gyro (`A = I`) misses the
/// end hold's direction over motion `mo`: the [`MOTION_GATE_DEG`] test.
fn direction_miss(a: &Matrix3<f64>, mo: &gyro::Motion, dirs: &[Vector3<f64>]) -> f64 {
    let r = gyro::motion_rotation(a, mo);
    let p = r.transpose() * dirs[mo.from];
    let to = dirs[mo.to];
    p.cross(&to).norm().atan2(p.dot(&to))
}

/// A raw motion with the bias `b` and, when `g` is not zero, the
/// g-sensitivity `g · f_cal` removed (f_cal: the accelerometer samples
/// calibrated with `ap`).
fn motion_of(
    m: &RawMotion,
    b: &Vector3<f64>,
    g: &Matrix3<f64>,
    ap: &super::FreeAccelParams,
) -> Result<gyro::Motion> {
    let with_g = *g != Matrix3::zeros() && m.accel.len() == m.gyro.len();
    if m.increments {
        let inc: Vec<Vector3<f64>> = if with_g && m.dt_s > 0.0 {
            m.gyro[1..]
                .iter()
                .zip(&m.accel[1..])
                .map(|(w, v)| w - g * ap.calibrate(&(v / m.dt_s)) * m.dt_s)
                .collect()
        } else {
            m.gyro[1..].to_vec()
        };
        gyro::Motion::from_increments(m.from, m.from + 1, m.dt_s, &inc, b)
    } else if with_g {
        let r: Vec<Vector3<f64>> = m
            .gyro
            .iter()
            .zip(&m.accel)
            .map(|(w, f)| w - g * ap.calibrate(f))
            .collect();
        gyro::Motion::from_rates(m.from, m.from + 1, &m.t_s, &r, b)
    } else {
        gyro::Motion::from_rates(m.from, m.from + 1, &m.t_s, &m.gyro, b)
    }
}

/// The body axis of a declared turn under accelerometer parameters `ap`:
/// about the vertical (the calibrated mean force during the turn within
/// 15° of the declared axis) the measured direction with the declared
/// axis's sign, otherwise the declared axis.
fn turn_axis(ap: &super::FreeAccelParams, t: &TurnData) -> Vector3<f64> {
    let u = ap.calibrate(&t.f_mean_m_s2).normalize();
    if u.dot(&t.axis).abs() > 15f64.to_radians().cos() {
        u * u.dot(&t.axis).signum()
    } else {
        t.axis
    }
}

/// The two-stage covariance (Murphy & Topel 1985): the gyro Δ depends on
/// the accelerometer parameters (through the directions and turn axes) and
/// on the static stage's bias and g-sensitivity (through every motion's and
/// turn's correction). Their sensitivities come from central differences
/// of the weighted residuals at the fitted Δ (rebuilding the data with
/// `make`, step 1e-7 in SI); `Σ_Δ += S_a Σ_a S_aᵀ + S_b Σ_b S_bᵀ`, and the
/// cross blocks `S Σ` are returned. Leaves `gf` alone when it has no
/// covariance.
fn two_stage(
    accel: &FreeAccelCalibration,
    bias: &GyroBias,
    data: &GyroData,
    gf: &mut gyro::FreeGyroCalibration,
    make: &MakeData<'_>,
) -> Result<Option<CrossBlocks>> {
    let Some(cov_g) = gf.covariance.clone() else {
        return Ok(None);
    };
    let p0 = gyro::problem_of(data, gf);
    let n = p0.n_residuals();
    let h = 1e-7;
    let b = bias.bias_rad_s;
    let g0 = bias.g_sensitivity.unwrap_or_else(Matrix3::zeros);
    let acc_cols: Vec<usize> = (0..super::N_PARAMS).filter(|&c| accel.fitted[c]).collect();
    let xa = accel.params.to_array();
    let diff = |f: &dyn Fn(f64) -> Result<GyroData>| -> Result<DVectorF> {
        let rp = gyro::problem_of(&f(h)?, gf).residuals(&gf.x);
        let rm = gyro::problem_of(&f(-h)?, gf).residuals(&gf.x);
        Ok((rp - rm) / (2.0 * h))
    };
    let mut dr_da = DMatrix::zeros(n, acc_cols.len());
    for (c, &pi) in acc_cols.iter().enumerate() {
        let col = diff(&|d| {
            let mut x = xa;
            x[pi] += d;
            make(&super::FreeAccelParams::from_slice(&x), &b, &g0)
        })?;
        dr_da.set_column(c, &col);
    }
    let ne = bias.covariance.nrows();
    let mut dr_db = DMatrix::zeros(n, ne);
    for e in 0..ne {
        let col = diff(&|d| {
            let (mut bb, mut gg) = (b, g0);
            if e < 3 {
                bb[e] += d;
            } else {
                gg[((e - 3) / 3, (e - 3) % 3)] += d;
            }
            make(&accel.params, &bb, &gg)
        })?;
        dr_db.set_column(e, &col);
    }
    let (Some(sa), Some(sbm)) = (p0.sensitivity(&gf.x, &dr_da), p0.sensitivity(&gf.x, &dr_db))
    else {
        return Ok(None);
    };
    let mut total = cov_g;
    let mut gyro_accel = DMatrix::zeros(total.nrows(), acc_cols.len());
    if let Some(ca) = &accel.covariance {
        total += &sa * ca * sa.transpose();
        gyro_accel = &sa * ca;
    }
    total += &sbm * &bias.covariance * sbm.transpose();
    let gyro_bias = &sbm * &bias.covariance;
    if !total.iter().all(|v| v.is_finite()) {
        return Ok(None);
    }
    gf.covariance = Some(total);
    Ok(Some(CrossBlocks {
        gyro_accel,
        gyro_bias,
    }))
}

type DVectorF = nalgebra::DVector<f64>;

/// Rebuilds the gyro fit's data for accelerometer parameters, bias and
/// g-sensitivity.
type MakeData<'a> =
    dyn Fn(&super::FreeAccelParams, &Vector3<f64>, &Matrix3<f64>) -> Result<GyroData> + 'a;

type SensorForm = (SensorErrors, Vec<Estimate>, DMatrix<f64>);

/// The sensor-model form of the fit (see the module docs): the estimates
/// (those without a σ held at 0 and not observable) and their covariance.
fn sensor_form(
    accel: &FreeAccelCalibration,
    bias: Option<&GyroBias>,
    gyro_fit: Option<&gyro::FreeGyroCalibration>,
    cross: Option<&CrossBlocks>,
) -> Result<SensorForm> {
    use crate::calibrate::model::ParamKind as P;
    let singular = || Error::Computation("the fitted scale matrix is singular".into());
    let (u, du) = accel_u_and_derivatives(&accel.params);
    let dma = inverse_derivative(&u, &du).ok_or_else(singular)?;
    let ma = u.try_inverse().ok_or_else(singular)? - Matrix3::identity();
    let mut errors = SensorErrors::zero();
    errors.accel = TriadErrors {
        bias: accel.params.bias_m_s2,
        m: ma,
    };
    let mut mg = Matrix3::zeros();
    let mut dmg = vec![Matrix3::zeros(); gyro::N_PARAMS];
    if let Some(gf) = gyro_fit {
        let a = gf.a();
        mg = a.try_inverse().ok_or_else(singular)? - Matrix3::identity();
        let da: Vec<Matrix3<f64>> = (0..9)
            .map(|p| {
                let mut m = Matrix3::zeros();
                m[(p / 3, p % 3)] = 1.0;
                m
            })
            .collect();
        dmg = inverse_derivative(&a, &da).ok_or_else(singular)?;
    }
    if let Some(b) = bias {
        errors.gyro = TriadErrors {
            bias: b.bias_rad_s,
            m: mg,
        };
        if let Some(g) = b.g_sensitivity {
            errors.gyro_g_sensitivity = g;
        }
    }
    let gs = bias.is_some_and(|b| b.g_sensitivity.is_some());
    let kinds = sensor_param_kinds_with(bias.is_some(), gs);
    let n = kinds.len();
    // Jacobian of the file parameters with respect to the stacked fitted
    // parameters: [accel fitted…, gyro bias 3, gyro Δ fitted…].
    let acc_cols: Vec<usize> = (0..super::N_PARAMS).filter(|&c| accel.fitted[c]).collect();
    let gy_cols: Vec<usize> = gyro_fit
        .map(|g| (0..gyro::N_PARAMS).filter(|&c| g.fitted[c]).collect())
        .unwrap_or_default();
    let na = acc_cols.len();
    let nb = bias.map_or(0, |b| b.covariance.nrows());
    let m_tot = na + nb + gy_cols.len();
    let mut jac = DMatrix::zeros(n, m_tot);
    let mut values = Vec::with_capacity(n);
    for (r, k) in kinds.iter().enumerate() {
        let v = match *k {
            P::AccelBias(i) => {
                if let Some(c) = acc_cols.iter().position(|&c| c == 6 + i) {
                    jac[(r, c)] = 1.0;
                }
                errors.accel.bias[i]
            }
            P::AccelScale(i) | P::AccelCross(i, _) => {
                let j = match *k {
                    P::AccelCross(_, j) => j,
                    _ => i,
                };
                for (c, &p) in acc_cols.iter().enumerate() {
                    if p < 6 {
                        jac[(r, c)] = dma[p][(i, j)];
                    }
                }
                ma[(i, j)]
            }
            P::GyroBias(i) => {
                jac[(r, na + i)] = 1.0;
                errors.gyro.bias[i]
            }
            P::GyroGSens(i, j) => {
                jac[(r, na + 3 + 3 * i + j)] = 1.0;
                errors.gyro_g_sensitivity[(i, j)]
            }
            P::GyroScale(i) | P::GyroCross(i, _) => {
                let j = match *k {
                    P::GyroCross(_, j) => j,
                    _ => i,
                };
                for (c, &p) in gy_cols.iter().enumerate() {
                    jac[(r, na + nb + c)] = dmg[p][(i, j)];
                }
                mg[(i, j)]
            }
            _ => 0.0,
        };
        values.push(v);
    }
    // Stacked covariance (block diagonal; zero blocks where a stage has no σ).
    let mut cov_in = DMatrix::zeros(m_tot, m_tot);
    let mut have = vec![false; m_tot];
    if let Some(c) = &accel.covariance {
        cov_in.view_mut((0, 0), (na, na)).copy_from(c);
        have[..na].iter_mut().for_each(|h| *h = true);
    }
    if let Some(b) = bias {
        cov_in.view_mut((na, na), (nb, nb)).copy_from(&b.covariance);
        have[na..na + nb].iter_mut().for_each(|h| *h = true);
    }
    if let Some(c) = gyro_fit.and_then(|g| g.covariance.as_ref()) {
        let k = gy_cols.len();
        cov_in.view_mut((na + nb, na + nb), (k, k)).copy_from(c);
        have[na + nb..].iter_mut().for_each(|h| *h = true);
        if let Some(x) = cross {
            // Gyro × accelerometer and gyro × bias blocks (two-stage).
            if x.gyro_accel.ncols() == na {
                cov_in
                    .view_mut((na + nb, 0), (k, na))
                    .copy_from(&x.gyro_accel);
                cov_in
                    .view_mut((0, na + nb), (na, k))
                    .copy_from(&x.gyro_accel.transpose());
            }
            if nb > 0 && x.gyro_bias.ncols() == nb {
                cov_in
                    .view_mut((na + nb, na), (k, nb))
                    .copy_from(&x.gyro_bias);
                cov_in
                    .view_mut((na, na + nb), (nb, k))
                    .copy_from(&x.gyro_bias.transpose());
            }
        }
    }
    let covariance = &jac * cov_in * jac.transpose();
    if !covariance.iter().all(|v| v.is_finite()) {
        return Err(Error::Computation(
            "the free-fixture covariance is not finite".into(),
        ));
    }
    let estimates = kinds
        .iter()
        .zip(values)
        .enumerate()
        .map(|(r, (k, v))| {
            let uses: Vec<usize> = (0..m_tot).filter(|&c| jac[(r, c)] != 0.0).collect();
            let with_sigma = !uses.is_empty() && uses.iter().all(|&c| have[c]);
            let sigma = with_sigma.then(|| covariance[(r, r)].max(0.0).sqrt());
            Estimate::new(*k, v, sigma, with_sigma, !with_sigma)
        })
        .collect();
    Ok((errors, estimates, covariance))
}

/// The misfit check of a free-fixture calibration, in the form of
/// [`crate::calibrate::misfit`]: per group the RMS σ the fit needed
/// (SEM ⊕ the floor it raised) against what the data support — for the
/// accelerometer norms the whole-step scatter of each position's mean
/// from its static check, projected on its direction; for the motions the
/// direction σ and angle random walk alone; for turns their SEMs.
///
/// Steps: the accelerometer group and the positions' residuals
/// (`accel_misfit`), the motion and turn groups (`gyro_misfit`), the
/// steps ranked and the outliers picked (`ranked_steps`).
pub fn misfit(
    cal: &FreeCalibration,
    input: &FreeInput,
    supported: &crate::calibrate::misfit::Supported,
) -> crate::calibrate::misfit::Misfit {
    use crate::calibrate::misfit::{Misfit, MISFIT_RATIO_MAX, WORST_STEPS};
    let train: Vec<&PositionData> = if cal.holdout.is_some() {
        (input.positions.iter().enumerate())
            .filter(|(i, _)| Split::Training.contains(*i))
            .map(|(_, p)| p)
            .collect()
    } else {
        input.positions.iter().collect()
    };
    let (accel, mut named) = accel_misfit(cal, &train, supported);
    let mut groups = vec![accel];
    if let (Some(gf), Some(data)) = (&cal.gyro, &cal.gyro_data) {
        gyro_misfit(gf, data, &cal.motion_labels, &mut groups, &mut named);
    }
    let (named, outliers) = ranked_steps(named);
    let flagged = groups
        .iter()
        .any(|g| g.ratio.is_some_and(|r| r > MISFIT_RATIO_MAX));
    Misfit {
        source: supported.source.clone(),
        ratio_max: MISFIT_RATIO_MAX,
        groups,
        flagged,
        worst_steps: named.into_iter().take(WORST_STEPS).collect(),
        outliers,
        bias_scale_model: false,
        free_fixture: true,
    }
}

/// Root mean square (0 for no values).
fn rms_of(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
    }
}

/// One group's misfit: the RMS σ the fit needed against the RMS σ the
/// data support, and their ratio.
fn group_misfit(
    name: MisfitGroup,
    unit: &str,
    floor: f64,
    needed: &[f64],
    sup: &[f64],
) -> GroupMisfit {
    let (n, s) = (rms_of(needed), rms_of(sup));
    let ratio = (s > 0.0).then(|| n / s).filter(|r| r.is_finite());
    GroupMisfit {
        group: name,
        unit: unit.into(),
        noise_floor: floor,
        needed: n,
        supported: (s > 0.0).then_some(s),
        ratio,
        n_observations: needed.len(),
    }
}

/// The accelerometer norms' group (needed: SEM ⊕ floor; supported: each
/// position's whole-step scatter projected on its direction, at least its
/// SEM) and the training positions' standardized residuals.
fn accel_misfit(
    cal: &FreeCalibration,
    train: &[&PositionData],
    supported: &crate::calibrate::misfit::Supported,
) -> (GroupMisfit, Vec<NamedStep>) {
    let floor = cal.accel.noise_floor_m_s2;
    let needed_a: Vec<f64> = train
        .iter()
        .map(|p| p.accel.sem_norm_m_s2.hypot(floor))
        .collect();
    let supported_a: Vec<f64> = train
        .iter()
        .map(|p| {
            let u = p.accel.f_m_s2.normalize();
            match supported.steps.get(&p.label) {
                Some(s) if s.accel_m_s2.iter().all(Option::is_some) => (0..3)
                    .map(|i| (u[i] * s.accel_m_s2[i].unwrap_or(0.0)).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    .max(p.accel.sem_norm_m_s2),
                _ => p.accel.sem_norm_m_s2,
            }
        })
        .collect();
    let group = group_misfit(MisfitGroup::Accel, "m/s2", floor, &needed_a, &supported_a);
    // Standardized residuals by step (positions; motions named by their
    // end positions; turns).
    let named: Vec<NamedStep> = train
        .iter()
        .zip(&cal.accel.residuals_m_s2)
        .zip(&needed_a)
        .map(|((p, r), s)| NamedStep {
            step: p.label.clone(),
            standardized_residual: (r / s).abs(),
        })
        .collect();
    (group, named)
}

/// The motions' group (direction σ and angle random walk ⊕ the motion
/// floor) and the turns' (SEMs ⊕ the turn floor), when there are any,
/// with their standardized residuals.
fn gyro_misfit(
    gf: &gyro::FreeGyroCalibration,
    data: &GyroData,
    motion_labels: &[(String, String)],
    groups: &mut Vec<GroupMisfit>,
    named: &mut Vec<NamedStep>,
) {
    let base: Vec<f64> = data
        .motions
        .iter()
        .map(|m| gyro::motion_sigma(data, m))
        .collect();
    if !base.is_empty() {
        let need: Vec<f64> = base.iter().map(|b| b.hypot(gf.motion_floor_rad)).collect();
        groups.push(group_misfit(
            MisfitGroup::Motion,
            "rad",
            gf.motion_floor_rad,
            &need,
            &base,
        ));
        for ((lab, e), s) in motion_labels.iter().zip(&gf.motion_errors_rad).zip(&need) {
            named.push(NamedStep {
                step: format!("motion {} → {}", lab.0, lab.1),
                standardized_residual: (e / s).abs(),
            });
        }
    }
    let tb: Vec<f64> = data
        .turns
        .iter()
        .flat_map(|t| t.sem_rad.iter().copied())
        .collect();
    if !tb.is_empty() {
        let need: Vec<f64> = tb.iter().map(|b| b.hypot(gf.turn_floor_rad)).collect();
        groups.push(group_misfit(
            MisfitGroup::Turn,
            "rad",
            gf.turn_floor_rad,
            &need,
            &tb,
        ));
        for (t, e) in data.turns.iter().zip(&gf.turn_errors_rad) {
            let s = rms_of(
                &t.sem_rad
                    .iter()
                    .map(|b| b.hypot(gf.turn_floor_rad))
                    .collect::<Vec<_>>(),
            );
            named.push(NamedStep {
                step: t.label.clone(),
                standardized_residual: if s > 0.0 { e / s } else { 0.0 },
            });
        }
    }
}

/// The steps by decreasing |standardized residual| (non-finite ones
/// dropped) and the outliers: above [`OUTLIER_FACTOR`] × the median and 3.
///
/// [`OUTLIER_FACTOR`]: crate::calibrate::misfit::OUTLIER_FACTOR
fn ranked_steps(mut named: Vec<NamedStep>) -> (Vec<NamedStep>, Vec<NamedStep>) {
    use crate::calibrate::misfit::OUTLIER_FACTOR;
    named.retain(|n| n.standardized_residual.is_finite());
    named.sort_by(|a, b| b.standardized_residual.total_cmp(&a.standardized_residual));
    let mut mags: Vec<f64> = named.iter().map(|n| n.standardized_residual).collect();
    mags.sort_by(f64::total_cmp);
    let median = mags.get(mags.len() / 2).copied().unwrap_or(0.0);
    let outliers = named
        .iter()
        .filter(|n| {
            n.standardized_residual > OUTLIER_FACTOR * median && n.standardized_residual > 3.0
        })
        .cloned()
        .collect();
    (named, outliers)
}
