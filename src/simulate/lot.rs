//! Simulated lots: N units of one preset, each its own instance, with
//! serials, and optionally repeat sessions of every unit months apart
//! with a drift of its biases — the data a lab's records, history, lot
//! and batch commands work on in tests and demos.
//!
//! Unit `i` (1-based) of lot `L` has serial `L-0001` …, instance seed
//! `seed·10⁶ + i` and, for session `k` (1-based), session seed
//! `seed·10⁶ + 1000·i + k`, so one seed gives the whole lot
//! byte-identically. Its folder is `unit-0001` (one session) or
//! `unit-0001-s1`, `unit-0001-s2`, … (several).
//!
//! # Drift
//! Each unit draws one constant drift rate per bias axis (gyro rad/s per
//! year, accelerometer m/s² per year) from N(0, (k·B)²), B the preset's
//! bias instability (IEEE 952 coefficient) and k `drift_per_year` (0: no
//! drift); session `k` is taken `(k − 1)·interval_days` after the first,
//! its biases moved by rate × elapsed years. The truth of every session is
//! its `truth.json` (the drifted instance).

use crate::dataset::conditions::{Conditions, Timestamp, UnitIdentity};
use crate::geo::units::{RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::sensor::imu::ImuPreset;
use crate::simulate::SimConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};

/// Days per (Julian) year, for drift rates.
pub const DAYS_PER_YEAR: f64 = 365.25;

/// What a lot is.
#[derive(Debug, Clone, PartialEq)]
pub struct LotSpec {
    /// Lot name (serial prefix).
    pub name: String,
    /// Units.
    pub units: usize,
    /// Sessions per unit (≥ 1).
    pub sessions: usize,
    /// Days between a unit's sessions.
    pub interval_days: f64,
    /// Drift σ per year in multiples of the preset's bias instability.
    pub drift_per_year: f64,
    /// Date of every unit's first session, Unix s.
    pub start_unix_s: i64,
    /// Lot seed.
    pub seed: u64,
    /// Model written to the manifests (the preset's name by default).
    pub model: String,
}

/// One dataset of a lot.
#[derive(Debug, Clone)]
pub struct LotSession {
    /// Folder name inside the lot's folder.
    pub folder: String,
    /// Serial.
    pub serial: String,
    /// 1-based session number.
    pub session: usize,
    /// The session's configuration (instance drifted, identity set).
    pub config: SimConfig,
}

/// The datasets of a lot: `base` (procedure, site, rate, table …) with
/// each unit's instance, identity and seeds (see the module docs).
pub fn sessions(base: &SimConfig, preset: &ImuPreset, lot: &LotSpec) -> Vec<LotSession> {
    let mut out = Vec::with_capacity(lot.units * lot.sessions);
    let b_gyro = preset.gyro.bias_instability_deg_h * RAD_S_PER_DEG_H;
    let b_accel = preset.accel.bias_instability_mg * 1e-3 * STANDARD_GRAVITY_M_S2;
    for i in 1..=lot.units {
        let unit_seed = lot.seed.wrapping_mul(1_000_000).wrapping_add(i as u64);
        let instance = preset.draw_instance(unit_seed);
        let mut rng = ChaCha20Rng::seed_from_u64(unit_seed ^ 0x6472_6966_7400_0000);
        let mut rate = |b: f64| -> [f64; 3] {
            std::array::from_fn(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                z * lot.drift_per_year * b
            })
        };
        let gyro_rate = rate(b_gyro);
        let accel_rate = rate(b_accel);
        let serial = format!("{}-{i:04}", lot.name);
        for k in 1..=lot.sessions {
            let days = (k - 1) as f64 * lot.interval_days;
            let years = days / DAYS_PER_YEAR;
            let mut imu = instance.clone();
            for a in 0..3 {
                imu.errors.gyro.bias[a] += gyro_rate[a] * years;
                imu.errors.accel.bias[a] += accel_rate[a] * years;
            }
            imu.name = format!("{serial} ({})", preset.name);
            let when = lot.start_unix_s + (days * 86_400.0).round() as i64;
            let mut cfg = base.clone();
            cfg.imu = imu;
            cfg.seed = lot
                .seed
                .wrapping_mul(1_000_000)
                .wrapping_add(1000 * i as u64 + k as u64);
            cfg.identity = UnitIdentity {
                serial: Some(serial.clone()),
                model: Some(lot.model.clone()),
                lot: Some(lot.name.clone()),
                conditions: Some(Conditions {
                    date: Timestamp::parse(&Timestamp::format_utc(when)).ok(),
                    temperature_c: None,
                    operator: Some("strapcal simulate".into()),
                    station: Some("simulated table".into()),
                }),
            };
            let folder = if lot.sessions == 1 {
                format!("unit-{i:04}")
            } else {
                format!("unit-{i:04}-s{k}")
            };
            out.push(LotSession {
                folder,
                serial: serial.clone(),
                session: k,
                config: cfg,
            });
        }
    }
    out
}
