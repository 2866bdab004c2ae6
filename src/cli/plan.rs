//! `strapcal plan --procedure NAME --imu PRESET`: before any data, the
//! observability report of a procedure for an IMU class — rank, what cannot
//! be separated, the expected 1σ of every parameter, and the expected σ of
//! the latitude fitted with the sensor errors.
//!
//! Expected standard error of a step mean over a dwell T (per axis, from
//! the preset's noise; IEEE Std 952 terms):
//! `σ² = N²/T + (0.664 B)² + K² T/3` — white noise N, the bias-instability
//! floor 0.664 B treated as independent from step to step, rate random walk
//! K. Turns: integrated angle `σ² = N² T + (0.664 B T)²`.
//!
//! `--fixture free` plans a free-fixture (hand-held) calibration instead:
//! `--positions N` attitudes (golden-spiral up directions) or
//! `--positions-file FILE` (rows `x,y,z`, the up direction in the body
//! frame), `--dwell-s`, `--motion-s`, `--rate-hz`; the method is
//! [`strapcal::calibrate::free::plan`]'s.

use crate::cli::output::{emit, KeyOrder};
use serde::Serialize;
use std::fmt::Write as _;
use strapcal::calibrate::free::plan::{
    golden_spiral, plan_free, read_directions_path, FreePlan, FreePlanOptions, DEFAULT_PLAN_RATE_HZ,
};
use strapcal::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use strapcal::calibrate::{expected_averages, plan, CalibrationOptions};
use strapcal::dataset::procedure::resolve;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::earth::Site;
use strapcal::io::number_format::{fixed, scientific};
use strapcal::sensor::imu::{resolve_imu, ImuInstance};

/// Arguments of `strapcal plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Fixture: table (a rotation-table procedure) or free (hand-held positions).
    #[arg(long, value_enum, default_value = "table")]
    pub fixture: FixtureArg,
    /// Procedure: a shipped name (tumble-24, heading-sweep-30, …) or a path
    /// (`--fixture table`, required there).
    #[arg(long)]
    pub procedure: Option<String>,
    /// `--fixture free`: number of static positions (golden-spiral up directions).
    #[arg(long)]
    pub positions: Option<usize>,
    /// `--fixture free`: a CSV of up directions, one `x,y,z` row per position
    /// (body frame, normalised; header `x,y,z` optional).
    #[arg(long, conflicts_with = "positions")]
    pub positions_file: Option<std::path::PathBuf>,
    /// `--fixture free`: duration of each motion between positions, s (default 3).
    #[arg(long)]
    pub motion_s: Option<f64>,
    /// `--fixture free`: sample rate of the motions, Hz (default 100).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Re-orient a one-face procedure (+x … -z).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<strapcal::geo::frames::Face>,
    /// IMU preset name or file.
    #[arg(long)]
    pub imu: String,
    /// Site latitude (degrees or D:M:S).
    #[arg(long, default_value_t = strapcal::geo::latitude::PLANNING_DEG, allow_hyphen_values = true, value_parser = crate::cli::args::estimable_latitude_deg)]
    pub latitude_deg: f64,
    /// Dwell of every static position, s (default: the procedure's, else
    /// 300 s; 10 s with `--fixture free`).
    #[arg(long)]
    pub dwell_s: Option<f64>,
    /// Sensor-error model of the table fit: bias-scale (default) or full.
    #[arg(long)]
    pub model: Option<ModelKind>,
    /// Include the gyro g-sensitivity.
    #[arg(long)]
    pub g_sensitivity: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--fixture`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FixtureArg {
    /// A rotation table running a procedure.
    Table,
    /// Hand-held static positions joined by motions (Tedaldi et al. 2014).
    Free,
}

#[derive(Serialize)]
struct PlanDoc<'a> {
    format: &'static str,
    format_version: u32,
    procedure: &'a str,
    imu: &'a str,
    latitude_deg: f64,
    model: String,
    parameters: Vec<PlanParam>,
    observability: &'a strapcal::calibrate::ObservabilityReport,
    latitude_sigma_arcmin: Option<f64>,
}

#[derive(Serialize)]
struct PlanParam {
    name: String,
    unit: String,
    expected_sigma: Option<f64>,
    display_unit: String,
    expected_sigma_display: Option<f64>,
    observable: bool,
}

fn bad(flag: &str, m: impl Into<String>) -> Error {
    Error::input(Location::argument(flag), m)
}

/// Run `strapcal plan`.
pub fn run(a: &Args) -> Result<()> {
    if a.fixture == FixtureArg::Free {
        return run_free(a);
    }
    for (flag, set) in [
        ("positions", a.positions.is_some()),
        ("positions_file", a.positions_file.is_some()),
        ("motion_s", a.motion_s.is_some()),
        ("rate_hz", a.rate_hz.is_some()),
    ] {
        if set {
            return Err(bad(flag, "applies to --fixture free only"));
        }
    }
    let Some(name) = a.procedure.as_deref() else {
        return Err(bad(
            "procedure",
            "required with --fixture table (or plan a hand-held calibration with --fixture free --positions N)",
        ));
    };
    let cwd = std::env::current_dir().map_err(|e| Error::io(".", e))?;
    let mut procedure = resolve(name, &cwd)?;
    if let Some(f) = a.up {
        procedure = procedure.reoriented(f)?;
    }
    let imu = resolve_imu(&a.imu, &cwd)?.instance(0);
    let lat = a.latitude_deg;
    if let Some(d) = a.dwell_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::input(
                Location::argument("dwell_s"),
                "dwell must be a positive number of seconds",
            ));
        }
    }
    let site = Site::with_normal_gravity(lat.to_radians(), 0.0);
    let noise = &imu.noise;
    let averages = expected_averages(&procedure, noise, a.dwell_s);
    let opts = CalibrationOptions {
        model: ModelOptions {
            kind: a.model.unwrap_or(ModelKind::BiasScale),
            g_sensitivity: a.g_sensitivity,
            latitude: LatitudeMode::Known,
        },
        ..CalibrationOptions::default()
    };
    let p = plan(&procedure, site, &averages, &opts)?;
    let params: Vec<PlanParam> = p
        .parameters
        .iter()
        .map(|q| PlanParam {
            name: q.name.clone(),
            unit: q.unit.clone(),
            expected_sigma: q.sigma,
            display_unit: q.display().0.into(),
            expected_sigma_display: q.display().2,
            observable: q.observable,
        })
        .collect();
    let lat_arcmin = p.latitude_sigma_rad.map(|s| s.to_degrees() * 60.0);
    let doc = PlanDoc {
        format: "strapcal-plan",
        format_version: 1,
        procedure: &procedure.name,
        imu: &imu.name,
        latitude_deg: lat,
        model: opts.model.kind.to_string(),
        parameters: params,
        observability: &p.observability,
        latitude_sigma_arcmin: lat_arcmin,
    };
    emit(&doc, a.json, KeyOrder::Declared, |d| {
        table_text(d, procedure.steps.len(), &imu)
    })
}

/// The noise line of both plans: the preset's white noise and bias
/// instability.
fn noise_line(s: &mut String, imu: &ImuInstance) {
    let noise = &imu.noise;
    let _ = writeln!(
        s,
        "noise         gyro white {} rad/√s, bias instability {} rad/s; accel white {} m/s/√s, bias instability {} m/s²",
        scientific(noise.gyro.white),
        scientific(noise.gyro.bias_instability),
        scientific(noise.accel.white),
        scientific(noise.accel.bias_instability)
    );
}

/// The parameter table of both plans: the expected 1σ of each parameter
/// in its display unit.
fn parameter_rows(s: &mut String, params: &[PlanParam]) {
    let _ = writeln!(s, "{:<26} {:>14}  unit", "parameter", "expected 1σ");
    for q in params {
        let _ = match (q.observable, q.expected_sigma_display) {
            (true, Some(v)) => writeln!(
                s,
                "{:<26} {:>14}  {}",
                q.name,
                scientific(v),
                q.display_unit
            ),
            _ => writeln!(s, "{:<26} {:>14}", q.name, "not observable"),
        };
    }
}

/// The text of a table plan: the procedure, noise, rank, the parameters,
/// the undetermined combinations and the latitude's σ.
fn table_text(doc: &PlanDoc, steps: usize, imu: &ImuInstance) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "plan          procedure {} ({} steps), IMU {} (preset {}), latitude {}°, model {}",
        doc.procedure,
        steps,
        doc.imu,
        imu.preset,
        fixed(doc.latitude_deg, 4),
        doc.model
    );
    noise_line(&mut s, imu);
    let o = doc.observability;
    let _ = writeln!(
        s,
        "observability rank {} of {}; condition number {}",
        o.rank,
        o.n_params,
        fixed(o.condition, 1)
    );
    let _ = writeln!(s);
    parameter_rows(&mut s, &doc.parameters);
    if !o.combinations.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(s, "not determined by this procedure:");
        for c in &o.combinations {
            let _ = writeln!(s, "  - {}", c.description);
        }
    }
    let _ = writeln!(s);
    let _ = match doc.latitude_sigma_arcmin {
        Some(v) => writeln!(
            s,
            "latitude fitted with the sensor errors: expected 1σ {}′",
            fixed(v, 3)
        ),
        None => writeln!(
            s,
            "latitude fitted with the sensor errors: not observable with this procedure and model"
        ),
    };
    s
}

#[derive(Serialize)]
struct FreePlanDoc<'a> {
    format: &'static str,
    format_version: u32,
    fixture: &'static str,
    imu: &'a str,
    latitude_deg: f64,
    positions: usize,
    positions_source: String,
    up_directions_body: Vec<[f64; 3]>,
    dwell_s: f64,
    motion_s: f64,
    rate_hz: f64,
    motions: usize,
    accel_sem_m_s2: f64,
    gyro_sem_rad_s: f64,
    parameters: Vec<PlanParam>,
    accel_rank: usize,
    accel_n_params: usize,
    accel_condition: Option<f64>,
    gyro_rank: Option<usize>,
    gyro_n_params: usize,
    gyro_condition: Option<f64>,
    design_eigenvalues: Option<[f64; 3]>,
    design_weakest_direction: Option<[f64; 3]>,
    warnings: &'a [String],
}

fn run_free(a: &Args) -> Result<()> {
    for (flag, set) in [
        ("procedure", a.procedure.is_some()),
        ("up", a.up.is_some()),
        ("model", a.model.is_some()),
        ("g_sensitivity", a.g_sensitivity),
    ] {
        if set {
            return Err(bad(flag, "applies to --fixture table only"));
        }
    }
    let cwd = std::env::current_dir().map_err(|e| Error::io(".", e))?;
    let (directions, source) = match (a.positions, &a.positions_file) {
        (Some(0), _) => return Err(bad("positions", "0 positions: expected at least 1")),
        (Some(n), None) => (golden_spiral(n), "golden-spiral".to_string()),
        (None, Some(p)) => (read_directions_path(&cwd.join(p))?, p.display().to_string()),
        _ => {
            return Err(bad(
                "positions",
                "--fixture free needs --positions N or --positions-file FILE",
            ))
        }
    };
    let imu = resolve_imu(&a.imu, &cwd)?.instance(0);
    let lat = a.latitude_deg;
    let site = Site::with_normal_gravity(lat.to_radians(), 0.0);
    let opts = FreePlanOptions {
        dwell_s: a.dwell_s.unwrap_or(10.0),
        motion_s: a.motion_s.unwrap_or(3.0),
        rate_hz: a.rate_hz.unwrap_or(DEFAULT_PLAN_RATE_HZ),
        latitude_rad: lat.to_radians(),
        gravity_m_s2: site.gravity_m_s2,
    };
    let p = plan_free(&directions, &imu.noise, &opts)?;
    let params = free_params(&p);
    let doc = FreePlanDoc {
        format: "strapcal-plan",
        format_version: 1,
        fixture: "free",
        imu: &imu.name,
        latitude_deg: lat,
        positions: p.directions.len(),
        positions_source: source,
        up_directions_body: p.directions.iter().map(|u| [u.x, u.y, u.z]).collect(),
        dwell_s: opts.dwell_s,
        motion_s: opts.motion_s,
        rate_hz: opts.rate_hz,
        motions: p.motions,
        accel_sem_m_s2: p.accel_sem_m_s2,
        gyro_sem_rad_s: p.gyro_sem_rad_s,
        parameters: params,
        accel_rank: p.accel.rank,
        accel_n_params: p.accel.n_params,
        accel_condition: p.accel.condition,
        gyro_rank: p.gyro.map(|g| g.rank),
        gyro_n_params: strapcal::calibrate::free::gyro::N_PARAMS,
        gyro_condition: p.gyro.and_then(|g| g.condition),
        design_eigenvalues: p.design.as_ref().map(|d| d.eigenvalues),
        design_weakest_direction: p.design.as_ref().map(|d| {
            [
                d.weakest_direction.x,
                d.weakest_direction.y,
                d.weakest_direction.z,
            ]
        }),
        warnings: &p.warnings,
    };
    emit(&doc, a.json, KeyOrder::Declared, |d| free_text(d, &imu))
}

/// The text of a free-fixture plan: the session, noise, expected SEM,
/// ranks, the parameters and the warnings.
fn free_text(doc: &FreePlanDoc, imu: &ImuInstance) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "plan          free fixture, {} positions ({}), dwell {} s, motions {} s at {} Hz; IMU {} (preset {}), latitude {}°",
        doc.positions,
        doc.positions_source,
        doc.dwell_s,
        doc.motion_s,
        doc.rate_hz,
        doc.imu,
        imu.preset,
        fixed(doc.latitude_deg, 4)
    );
    noise_line(&mut s, imu);
    let _ = writeln!(
        s,
        "static mean   expected SEM per axis: accel {} m/s², gyro {} rad/s",
        scientific(doc.accel_sem_m_s2),
        scientific(doc.gyro_sem_rad_s)
    );
    let _ = writeln!(
        s,
        "accelerometer rank {} of {}; condition number {}",
        doc.accel_rank,
        doc.accel_n_params,
        doc.accel_condition.map_or("—".into(), |c| fixed(c, 1))
    );
    let _ = match doc.gyro_rank {
        Some(rank) => writeln!(
            s,
            "gyro          {} motions; rank {} of {}; condition number {}",
            doc.motions,
            rank,
            doc.gyro_n_params,
            doc.gyro_condition.map_or("—".into(), |c| fixed(c, 1))
        ),
        None => writeln!(s, "gyro          no motion"),
    };
    let _ = writeln!(s);
    parameter_rows(&mut s, &doc.parameters);
    if !doc.warnings.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(s, "warnings:");
        for w in doc.warnings {
            let _ = writeln!(s, "  - {w}");
        }
    }
    s
}

fn free_params(p: &FreePlan) -> Vec<PlanParam> {
    p.parameters
        .iter()
        .map(|q| {
            let (du, k) = q.kind.display();
            PlanParam {
                name: q.kind.name(),
                unit: q.kind.si_unit().into(),
                expected_sigma: q.sigma,
                display_unit: du.into(),
                expected_sigma_display: q.sigma.map(|s| s * k),
                observable: q.observable,
            }
        })
        .collect()
}
