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

use crate::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use crate::calibrate::{expected_averages, plan, CalibrationOptions};
use crate::cli::output::fmt_num;
use crate::dataset::procedure::resolve;
use crate::error::{Error, Location, Result};
use crate::geo::earth::Site;
use crate::geo::units::parse_angle_deg;
use crate::io::json::to_json;
use crate::sensor::imu::resolve_imu;
use serde::Serialize;

/// Arguments of `strapcal plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Procedure: a shipped name (tumble-24, heading-sweep-30, …) or a path.
    #[arg(long)]
    pub procedure: String,
    /// Re-orient a one-face procedure (+x … -z).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<crate::geo::frames::Face>,
    /// IMU preset name or file.
    #[arg(long)]
    pub imu: String,
    /// Site latitude (degrees or D:M:S).
    #[arg(long, default_value = "45", allow_hyphen_values = true)]
    pub latitude_deg: String,
    /// Dwell of every static position, s (default: the procedure's, else 300 s).
    #[arg(long)]
    pub dwell_s: Option<f64>,
    /// Sensor-error model: bias-scale or full.
    #[arg(long, default_value = "bias-scale")]
    pub model: ModelKind,
    /// Include the gyro g-sensitivity.
    #[arg(long)]
    pub g_sensitivity: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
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
    observability: &'a crate::calibrate::ObservabilityReport,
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

/// Run `strapcal plan`.
pub fn run(a: &Args) -> Result<()> {
    let cwd = std::env::current_dir().map_err(|e| Error::io(".", e))?;
    let mut procedure = resolve(&a.procedure, &cwd)?;
    if let Some(f) = a.up {
        procedure = procedure.reoriented(f)?;
    }
    let imu = resolve_imu(&a.imu, &cwd)?.instance(0);
    let lat = parse_angle_deg(&a.latitude_deg)
        .map_err(|m| Error::input(Location::argument("latitude_deg"), m))?;
    if !(-89.0..=89.0).contains(&lat) {
        return Err(Error::input(
            Location::argument("latitude_deg"),
            "latitude must be within ±89°",
        ));
    }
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
            kind: a.model,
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
            display_unit: q.display_unit.clone(),
            expected_sigma_display: q.display_sigma,
            observable: q.observable,
        })
        .collect();
    let lat_arcmin = p.latitude_sigma_rad.map(|s| s.to_degrees() * 60.0);
    if a.json {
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
        print!("{}", to_json(&doc)?);
        return Ok(());
    }
    println!(
        "plan          procedure {} ({} steps), IMU {} (preset {}), latitude {}°, model {}",
        procedure.name,
        procedure.steps.len(),
        imu.name,
        imu.preset,
        fmt_num(lat, 4),
        opts.model.kind
    );
    println!(
        "noise         gyro white {} rad/√s, bias instability {} rad/s; accel white {} m/s/√s, bias instability {} m/s²",
        fmt_e(noise.gyro.white),
        fmt_e(noise.gyro.bias_instability),
        fmt_e(noise.accel.white),
        fmt_e(noise.accel.bias_instability)
    );
    println!(
        "observability rank {} of {}; condition number {}",
        p.observability.rank,
        p.observability.n_params,
        fmt_num(p.observability.condition, 1)
    );
    println!();
    println!("{:<26} {:>14}  unit", "parameter", "expected 1σ");
    for q in &params {
        match (q.observable, q.expected_sigma_display) {
            (true, Some(s)) => println!("{:<26} {:>14}  {}", q.name, fmt_e(s), q.display_unit),
            _ => println!("{:<26} {:>14}", q.name, "not observable"),
        }
    }
    if !p.observability.combinations.is_empty() {
        println!();
        println!("not determined by this procedure:");
        for c in &p.observability.combinations {
            println!("  - {}", c.description);
        }
    }
    println!();
    match lat_arcmin {
        Some(s) => println!(
            "latitude fitted with the sensor errors: expected 1σ {}′",
            fmt_num(s, 3)
        ),
        None => println!(
            "latitude fitted with the sensor errors: not observable with this procedure and model"
        ),
    }
    Ok(())
}

fn fmt_e(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "—".into()
    }
}
