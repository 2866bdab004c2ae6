//! IMU presets and IMU instances for the simulator.
//!
//! A **preset** (`data/imu/NAME.toml`, [`ImuPreset`]) describes a *class* of
//! IMU: the distributions its constant errors are drawn from (bias, scale
//! factor, cross-axis terms, gyro g-sensitivity) and its noise parameters
//! (white noise, bias instability, rate random walk, quantisation), each
//! with the datasheet or paper it comes from. An **instance**
//! ([`ImuInstance`]) is one unit of that class: its constant errors, drawn
//! once from the preset with an *instance seed* and saved as a file, plus
//! the preset's noise parameters. Two simulated sessions of one instance
//! differ only by their noise and in-run drift (the session seed), as two
//! real runs of one IMU would.
//!
//! # Units
//! Files use the units engineers read on datasheets, named in every key:
//! gyro bias `_deg_h`, angle random walk `_deg_rt_h` (°/√h), bias
//! instability `_deg_h`, rate random walk `_deg_h_rt_h` (°/h/√h),
//! quantisation `_arcsec` (angle-increment LSB); accelerometer bias `_mg`
//! (1 mg = 9.80665e-3 m/s²), velocity random walk `_m_s_rt_h` (m/s/√h),
//! bias instability `_mg`, acceleration random walk `_m_s3_rt_hz`
//! (m/s³/√Hz, Kalibr's `accelerometer_random_walk`), quantisation `_m_s`
//! (velocity-increment LSB); scale factors and cross-axis terms `_ppm`;
//! g-sensitivity `_deg_h_per_g`. Inside the library everything is SI
//! ([`SensorErrors`], [`TriadNoise`]).
//!
//! # Error model
//! [`SensorErrors`] conventions (`crate::sensor::errors`): accelerometer `M_a`
//! lower triangular (the body frame is the accelerometer frame), gyro `M_g`
//! full, `G_g` full.
//!
//! # Noise model (IEEE Std 952-1997, Annex C)
//! Per axis, on top of the constant errors:
//! * white rate noise of density `N` (ARW / VRW): the Allan deviation is
//!   `N/√τ`;
//! * bias instability `B`: the flat part of the Allan curve at `0.664 B`,
//!   generated as a sum of first-order Gauss–Markov processes with
//!   correlation times `bias_instability_tau_s` (one per decade by default)
//!   whose variances are scaled so that the Allan deviation of the sum
//!   averages `0.664 B` (in log) over the band (see [`gm_sigma_for_flicker`]);
//! * rate random walk `K`: `K √(τ/3)`;
//! * quantisation of the increments with LSB `q` (the residual is carried,
//!   so the quantisation error of a mean over `n` samples is `≤ q/(n Δt)`).

use crate::error::{Error, Location, Result};
use crate::geo::units::{RAD_PER_ARCSEC, RAD_PER_DEG, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::io::number_format::exponent;
use crate::sensor::errors::{SensorErrors, TriadErrors};
use crate::sensor::grade::Grade;
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The newest preset / instance file format this build understands.
pub const IMU_FORMAT_VERSION: u32 = 1;

/// Default Gauss–Markov correlation times of the bias-instability model, s
/// (one process per decade from 3 s to 30 000 s).
pub const DEFAULT_GM_TAU_S: [f64; 5] = [3.0, 30.0, 300.0, 3000.0, 30000.0];

/// 1 ppm.
const PPM: f64 = 1e-6;
/// m/s² per mg.
const M_S2_PER_MG: f64 = STANDARD_GRAVITY_M_S2 * 1e-3;
/// rad/√s per °/√h.
const RAD_RT_S_PER_DEG_RT_H: f64 = RAD_PER_DEG / 60.0;
/// rad/s/√s per °/h/√h.
const RAD_S_RT_S_PER_DEG_H_RT_H: f64 = RAD_S_PER_DEG_H / 60.0;
/// (m/s)/√s per (m/s)/√h.
const M_S_RT_S_PER_M_S_RT_H: f64 = 1.0 / 60.0;
/// (rad/s)/(m/s²) per (°/h)/g.
const RAD_S_PER_M_S2_PER_DEG_H_PER_G: f64 = RAD_S_PER_DEG_H / STANDARD_GRAVITY_M_S2;

/// The same value on every axis, or one per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis {
    /// One value for x, y and z.
    All(f64),
    /// x, y, z.
    Each([f64; 3]),
}

impl PerAxis {
    /// The three values.
    pub fn values(&self) -> [f64; 3] {
        match *self {
            PerAxis::All(v) => [v; 3],
            PerAxis::Each(v) => v,
        }
    }
}

impl Default for PerAxis {
    fn default() -> Self {
        PerAxis::All(0.0)
    }
}

/// A per-axis Gaussian distribution of a constant error: `mean + sigma · N(0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    /// Mean (default 0).
    #[serde(default)]
    pub mean: PerAxis,
    /// Standard deviation (1σ).
    pub sigma: PerAxis,
}

/// Gyro triad of a preset (file units, see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroPresetSpec {
    /// Bias, °/h.
    pub bias_deg_h: Draw,
    /// Scale-factor error, ppm.
    pub scale_ppm: Draw,
    /// 1σ of each of the six off-diagonal terms of `M_g`, ppm (1 µrad ≈ 1 ppm).
    pub cross_axis_sigma_ppm: f64,
    /// 1σ of each of the nine terms of `G_g`, (°/h)/g.
    #[serde(default)]
    pub g_sensitivity_sigma_deg_h_per_g: f64,
    /// Angle random walk N, °/√h.
    pub arw_deg_rt_h: f64,
    /// Bias instability B (IEEE 952 coefficient; Allan floor 0.664 B), °/h.
    #[serde(default)]
    pub bias_instability_deg_h: f64,
    /// Rate random walk K, °/h/√h.
    #[serde(default)]
    pub rrw_deg_h_rt_h: f64,
    /// Angle-increment LSB, arcsec (0 = not quantised).
    #[serde(default)]
    pub quantization_arcsec: f64,
}

/// Accelerometer triad of a preset (file units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelPresetSpec {
    /// Bias, mg.
    pub bias_mg: Draw,
    /// Scale-factor error, ppm.
    pub scale_ppm: Draw,
    /// 1σ of each of the three below-diagonal terms of `M_a`, ppm.
    pub cross_axis_sigma_ppm: f64,
    /// Velocity random walk, m/s/√h.
    pub vrw_m_s_rt_h: f64,
    /// Bias instability B, mg.
    #[serde(default)]
    pub bias_instability_mg: f64,
    /// Acceleration random walk, m/s³/√Hz.
    #[serde(default)]
    pub rrw_m_s3_rt_hz: f64,
    /// Velocity-increment LSB, m/s (0 = not quantised).
    #[serde(default)]
    pub quantization_m_s: f64,
}

/// An IMU preset file (`kind = "preset"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuPreset {
    /// File format version (1).
    pub format_version: u32,
    /// `"preset"`.
    pub kind: FileKind,
    /// Preset name (`industrial-mems`).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// The grade of the class (`navigation`, `tactical`, `industrial`,
    /// `consumer`): its tolerances and plausible ranges
    /// ([`crate::sensor::grade::Grade`]); `simulate` writes it into its
    /// manifests as `imu_grade`. Optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grade: Option<Grade>,
    /// Where the numbers come from (datasheets, papers).
    #[serde(default)]
    pub sources: Vec<String>,
    /// Correlation times of the bias-instability Gauss–Markov processes, s.
    #[serde(default = "default_tau")]
    pub bias_instability_tau_s: Vec<f64>,
    /// Gyro triad.
    pub gyro: GyroPresetSpec,
    /// Accelerometer triad.
    pub accel: AccelPresetSpec,
}

fn default_tau() -> Vec<f64> {
    DEFAULT_GM_TAU_S.to_vec()
}

/// Which kind of IMU file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FileKind {
    /// A class of IMU: distributions.
    Preset,
    /// One unit: drawn values.
    Instance,
}

/// Noise parameters of one triad, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriadNoise {
    /// White rate noise density: gyro rad/√s (ARW), accel m/s/√s (VRW).
    pub white: f64,
    /// Bias instability coefficient B: rad/s or m/s².
    pub bias_instability: f64,
    /// Rate random walk K: rad/s/√s or m/s²/√s.
    pub random_walk: f64,
    /// Increment LSB: rad or m/s (0 = none).
    pub quantization: f64,
}

/// Gyro noise from datasheet units to SI: ARW °/√h → rad/√s, bias
/// instability °/h → rad/s, RRW °/h/√h → rad/s/√s, LSB arcsec → rad.
pub fn gyro_noise_si(
    arw_deg_rt_h: f64,
    bias_instability_deg_h: f64,
    rrw_deg_h_rt_h: f64,
    quantization_arcsec: f64,
) -> TriadNoise {
    TriadNoise {
        white: arw_deg_rt_h * RAD_RT_S_PER_DEG_RT_H,
        bias_instability: bias_instability_deg_h * RAD_S_PER_DEG_H,
        random_walk: rrw_deg_h_rt_h * RAD_S_RT_S_PER_DEG_H_RT_H,
        quantization: quantization_arcsec * RAD_PER_ARCSEC,
    }
}

/// Accelerometer noise from datasheet units to SI: VRW m/s/√h → m/s/√s,
/// bias instability mg → m/s², random walk m/s³/√Hz (already SI), LSB m/s.
pub fn accel_noise_si(
    vrw_m_s_rt_h: f64,
    bias_instability_mg: f64,
    rrw_m_s3_rt_hz: f64,
    quantization_m_s: f64,
) -> TriadNoise {
    TriadNoise {
        white: vrw_m_s_rt_h * M_S_RT_S_PER_M_S_RT_H,
        bias_instability: bias_instability_mg * M_S2_PER_MG,
        random_walk: rrw_m_s3_rt_hz,
        quantization: quantization_m_s,
    }
}

/// Noise model of an IMU, SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Gyro triad.
    pub gyro: TriadNoise,
    /// Accelerometer triad.
    pub accel: TriadNoise,
    /// Bias-instability Gauss–Markov correlation times, s.
    pub bias_instability_tau_s: Vec<f64>,
}

/// One IMU unit: constant errors and noise parameters (SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImuInstance {
    /// Name of the unit.
    pub name: String,
    /// The preset it was drawn from.
    pub preset: String,
    /// The seed it was drawn with (`None` when written by hand).
    pub instance_seed: Option<u64>,
    /// The grade, from its preset or its file (`None`: not declared).
    pub grade: Option<Grade>,
    /// Constant errors.
    pub errors: SensorErrors,
    /// Noise parameters.
    pub noise: NoiseModel,
    /// Sources of the preset.
    pub sources: Vec<String>,
}

fn draw3(d: &Draw, k: f64, rng: &mut ChaCha20Rng) -> Vector3<f64> {
    let (m, s) = (d.mean.values(), d.sigma.values());
    let mut v = Vector3::zeros();
    for i in 0..3 {
        let z: f64 = StandardNormal.sample(rng);
        v[i] = (m[i] + s[i] * z) * k;
    }
    v
}

impl ImuPreset {
    /// Parse a preset from TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<ImuPreset> {
        let p: ImuPreset = parse_toml(text, origin)?;
        if p.kind != FileKind::Preset {
            return Err(Error::input(
                Location::file(origin).with_field("kind"),
                "expected kind = \"preset\"",
            ));
        }
        p.validate(origin)
            .map_err(|e| crate::io::toml::locate(e, text, origin))?;
        Ok(p)
    }

    /// A shipped preset by name.
    pub fn builtin(name: &str) -> Option<ImuPreset> {
        BUILTIN_PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| {
                ImuPreset::from_toml_str(text, Path::new(&format!("data/imu/{n}.toml")))
                    .expect("shipped presets parse (tested)")
            })
    }

    fn validate(&self, origin: &Path) -> Result<()> {
        check_version(self.format_version, origin)?;
        let g = &self.gyro;
        let a = &self.accel;
        let mut nums: Vec<(&str, f64)> = vec![
            ("gyro.cross_axis_sigma_ppm", g.cross_axis_sigma_ppm),
            (
                "gyro.g_sensitivity_sigma_deg_h_per_g",
                g.g_sensitivity_sigma_deg_h_per_g,
            ),
            ("gyro.arw_deg_rt_h", g.arw_deg_rt_h),
            ("gyro.bias_instability_deg_h", g.bias_instability_deg_h),
            ("gyro.rrw_deg_h_rt_h", g.rrw_deg_h_rt_h),
            ("gyro.quantization_arcsec", g.quantization_arcsec),
            ("accel.cross_axis_sigma_ppm", a.cross_axis_sigma_ppm),
            ("accel.vrw_m_s_rt_h", a.vrw_m_s_rt_h),
            ("accel.bias_instability_mg", a.bias_instability_mg),
            ("accel.rrw_m_s3_rt_hz", a.rrw_m_s3_rt_hz),
            ("accel.quantization_m_s", a.quantization_m_s),
        ];
        for (name, d) in [
            ("gyro.bias_deg_h", &g.bias_deg_h),
            ("gyro.scale_ppm", &g.scale_ppm),
            ("accel.bias_mg", &a.bias_mg),
            ("accel.scale_ppm", &a.scale_ppm),
        ] {
            for v in d.sigma.values() {
                nums.push((name, v));
            }
            for v in d.mean.values() {
                if !v.is_finite() {
                    return Err(Error::input(
                        Location::file(origin).with_field(format!("{name}.mean")),
                        "not finite: expected a finite number",
                    ));
                }
            }
        }
        for (name, v) in nums {
            check_term(origin, name, v)?;
        }
        check_taus(origin, &self.bias_instability_tau_s)
    }

    /// The preset's noise model in SI units.
    pub fn noise(&self) -> NoiseModel {
        let g = &self.gyro;
        let a = &self.accel;
        NoiseModel {
            gyro: gyro_noise_si(
                g.arw_deg_rt_h,
                g.bias_instability_deg_h,
                g.rrw_deg_h_rt_h,
                g.quantization_arcsec,
            ),
            accel: accel_noise_si(
                a.vrw_m_s_rt_h,
                a.bias_instability_mg,
                a.rrw_m_s3_rt_hz,
                a.quantization_m_s,
            ),
            bias_instability_tau_s: self.bias_instability_tau_s.clone(),
        }
    }

    /// Draw one unit's constant errors with a seeded ChaCha20 generator.
    ///
    /// Draw order (part of the format: changing it changes every instance):
    /// gyro bias x,y,z; gyro scale x,y,z; gyro off-diagonals row-major
    /// (01, 02, 10, 12, 20, 21); accel bias; accel scale; accel below-diagonal
    /// terms (10, 20, 21); the nine `G_g` terms row-major.
    pub fn draw_instance(&self, instance_seed: u64) -> ImuInstance {
        let mut rng = ChaCha20Rng::seed_from_u64(instance_seed);
        let g = &self.gyro;
        let a = &self.accel;
        let gb = draw3(&g.bias_deg_h, RAD_S_PER_DEG_H, &mut rng);
        let gs = draw3(&g.scale_ppm, PPM, &mut rng);
        let mut mg = Matrix3::from_diagonal(&gs);
        for (r, c) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)] {
            let z: f64 = StandardNormal.sample(&mut rng);
            mg[(r, c)] = z * g.cross_axis_sigma_ppm * PPM;
        }
        let ab = draw3(&a.bias_mg, M_S2_PER_MG, &mut rng);
        let as_ = draw3(&a.scale_ppm, PPM, &mut rng);
        let mut ma = Matrix3::from_diagonal(&as_);
        for (r, c) in [(1, 0), (2, 0), (2, 1)] {
            let z: f64 = StandardNormal.sample(&mut rng);
            ma[(r, c)] = z * a.cross_axis_sigma_ppm * PPM;
        }
        let mut gg = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                let z: f64 = StandardNormal.sample(&mut rng);
                gg[(r, c)] = z * g.g_sensitivity_sigma_deg_h_per_g * RAD_S_PER_M_S2_PER_DEG_H_PER_G;
            }
        }
        ImuInstance {
            name: format!("{} #{instance_seed}", self.name),
            preset: self.name.clone(),
            instance_seed: Some(instance_seed),
            grade: self.grade,
            errors: SensorErrors {
                gyro: TriadErrors { bias: gb, m: mg },
                accel: TriadErrors { bias: ab, m: ma },
                gyro_g_sensitivity: gg,
            },
            noise: self.noise(),
            sources: self.sources.clone(),
        }
    }
}

/// Presets shipped in `data/imu/`, embedded in the binary: `(name, TOML)`.
pub const BUILTIN_PRESETS: &[(&str, &str)] = &[
    ("nav-rlg", include_str!("../../data/imu/nav-rlg.toml")),
    ("paper-rlg", include_str!("../../data/imu/paper-rlg.toml")),
    (
        "tactical-fog",
        include_str!("../../data/imu/tactical-fog.toml"),
    ),
    (
        "industrial-mems",
        include_str!("../../data/imu/industrial-mems.toml"),
    ),
    (
        "consumer-mems",
        include_str!("../../data/imu/consumer-mems.toml"),
    ),
];

/// Names of the shipped presets.
pub fn builtin_preset_names() -> Vec<&'static str> {
    BUILTIN_PRESETS.iter().map(|(n, _)| *n).collect()
}

/// Gyro triad of an instance file (file units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroInstanceFile {
    /// Bias, °/h.
    pub bias_deg_h: [f64; 3],
    /// `M_g` rows (scale factors on the diagonal), ppm.
    pub m_ppm: [[f64; 3]; 3],
    /// `G_g` rows, (°/h)/g.
    pub g_sensitivity_deg_h_per_g: [[f64; 3]; 3],
    /// Angle random walk, °/√h.
    pub arw_deg_rt_h: f64,
    /// Bias instability B, °/h.
    pub bias_instability_deg_h: f64,
    /// Rate random walk, °/h/√h.
    pub rrw_deg_h_rt_h: f64,
    /// Angle-increment LSB, arcsec.
    pub quantization_arcsec: f64,
}

/// Accelerometer triad of an instance file (file units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelInstanceFile {
    /// Bias, mg.
    pub bias_mg: [f64; 3],
    /// `M_a` rows, ppm; must be lower triangular.
    pub m_ppm: [[f64; 3]; 3],
    /// Velocity random walk, m/s/√h.
    pub vrw_m_s_rt_h: f64,
    /// Bias instability B, mg.
    pub bias_instability_mg: f64,
    /// Acceleration random walk, m/s³/√Hz.
    pub rrw_m_s3_rt_hz: f64,
    /// Velocity-increment LSB, m/s.
    pub quantization_m_s: f64,
}

/// An IMU instance file (`kind = "instance"`), as written by
/// `strapcal simulate --draw-instance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceFile {
    /// File format version (1).
    pub format_version: u32,
    /// `"instance"`.
    pub kind: FileKind,
    /// Name of the unit.
    pub name: String,
    /// Preset it was drawn from.
    pub preset: String,
    /// Seed it was drawn with.
    #[serde(default)]
    pub instance_seed: Option<u64>,
    /// The grade of its preset (optional; see [`ImuPreset::grade`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grade: Option<Grade>,
    /// Sources of the preset.
    #[serde(default)]
    pub sources: Vec<String>,
    /// Bias-instability Gauss–Markov correlation times, s.
    #[serde(default = "default_tau")]
    pub bias_instability_tau_s: Vec<f64>,
    /// Gyro triad.
    pub gyro: GyroInstanceFile,
    /// Accelerometer triad.
    pub accel: AccelInstanceFile,
}

/// Round to 12 significant digits (and turn −0 into 0), so that unit
/// conversions do not leave `0.05000000000000001` in files.
fn tidy(x: f64) -> f64 {
    let v: f64 = exponent(x, 11).parse().unwrap_or(x);
    if v == 0.0 {
        0.0
    } else {
        v
    }
}

fn tidy3(v: Vector3<f64>) -> [f64; 3] {
    [tidy(v.x), tidy(v.y), tidy(v.z)]
}

fn rows(m: &Matrix3<f64>, k: f64) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = tidy(m[(i, j)] / k);
        }
    }
    r
}

fn from_rows(r: &[[f64; 3]; 3], k: f64) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| r[i][j] * k)
}

impl ImuInstance {
    /// The instance in file form (file units).
    pub fn to_file(&self) -> InstanceFile {
        let e = &self.errors;
        let n = &self.noise;
        InstanceFile {
            format_version: IMU_FORMAT_VERSION,
            kind: FileKind::Instance,
            name: self.name.clone(),
            preset: self.preset.clone(),
            instance_seed: self.instance_seed,
            grade: self.grade,
            sources: self.sources.clone(),
            bias_instability_tau_s: n.bias_instability_tau_s.clone(),
            gyro: GyroInstanceFile {
                bias_deg_h: tidy3(e.gyro.bias / RAD_S_PER_DEG_H),
                m_ppm: rows(&e.gyro.m, PPM),
                g_sensitivity_deg_h_per_g: rows(
                    &e.gyro_g_sensitivity,
                    RAD_S_PER_M_S2_PER_DEG_H_PER_G,
                ),
                arw_deg_rt_h: tidy(n.gyro.white / RAD_RT_S_PER_DEG_RT_H),
                bias_instability_deg_h: tidy(n.gyro.bias_instability / RAD_S_PER_DEG_H),
                rrw_deg_h_rt_h: tidy(n.gyro.random_walk / RAD_S_RT_S_PER_DEG_H_RT_H),
                quantization_arcsec: tidy(n.gyro.quantization / RAD_PER_ARCSEC),
            },
            accel: AccelInstanceFile {
                bias_mg: tidy3(e.accel.bias / M_S2_PER_MG),
                m_ppm: rows(&e.accel.m, PPM),
                vrw_m_s_rt_h: tidy(n.accel.white / M_S_RT_S_PER_M_S_RT_H),
                bias_instability_mg: tidy(n.accel.bias_instability / M_S2_PER_MG),
                rrw_m_s3_rt_hz: tidy(n.accel.random_walk),
                quantization_m_s: tidy(n.accel.quantization),
            },
        }
    }

    /// The instance as TOML text (deterministic: shortest round-trip floats).
    pub fn to_toml_string(&self) -> Result<String> {
        let body = toml::to_string(&self.to_file())
            .map_err(|e| Error::Computation(format!("cannot write IMU instance: {e}")))?;
        Ok(format!(
            "# IMU instance: one unit's constant errors, drawn from preset '{}'{}.\n# Units are in the key names (see docs/simulate.md).\n{body}",
            self.preset,
            self.instance_seed.map(|s| format!(" with instance seed {s}")).unwrap_or_default()
        ))
    }

    /// Build an instance from its file form.
    pub fn from_file(f: &InstanceFile, origin: &Path) -> Result<ImuInstance> {
        check_version(f.format_version, origin)?;
        if f.kind != FileKind::Instance {
            return Err(Error::input(
                Location::file(origin).with_field("kind"),
                "expected kind = \"instance\"",
            ));
        }
        let ma = from_rows(&f.accel.m_ppm, PPM);
        if ma[(0, 1)] != 0.0 || ma[(0, 2)] != 0.0 || ma[(1, 2)] != 0.0 {
            return Err(Error::input(
                Location::file(origin).with_field("accel.m_ppm"),
                "the accelerometer matrix must be lower triangular (m_ppm[0][1], m_ppm[0][2], m_ppm[1][2] = 0): the body frame is the accelerometer frame",
            ));
        }
        let g = &f.gyro;
        let a = &f.accel;
        let scalars = [
            ("gyro.arw_deg_rt_h", g.arw_deg_rt_h),
            ("gyro.bias_instability_deg_h", g.bias_instability_deg_h),
            ("gyro.rrw_deg_h_rt_h", g.rrw_deg_h_rt_h),
            ("gyro.quantization_arcsec", g.quantization_arcsec),
            ("accel.vrw_m_s_rt_h", a.vrw_m_s_rt_h),
            ("accel.bias_instability_mg", a.bias_instability_mg),
            ("accel.rrw_m_s3_rt_hz", a.rrw_m_s3_rt_hz),
            ("accel.quantization_m_s", a.quantization_m_s),
        ];
        for (name, v) in scalars {
            check_term(origin, name, v)?;
        }
        let all = g
            .bias_deg_h
            .iter()
            .chain(a.bias_mg.iter())
            .chain(g.m_ppm.iter().flatten())
            .chain(a.m_ppm.iter().flatten())
            .chain(g.g_sensitivity_deg_h_per_g.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(Error::input(
                Location::file(origin).with_field("gyro/accel"),
                "an error term is not finite",
            ));
        }
        check_taus(origin, &f.bias_instability_tau_s)?;
        Ok(ImuInstance {
            name: f.name.clone(),
            preset: f.preset.clone(),
            instance_seed: f.instance_seed,
            grade: f.grade,
            errors: SensorErrors {
                gyro: TriadErrors {
                    bias: Vector3::from(g.bias_deg_h) * RAD_S_PER_DEG_H,
                    m: from_rows(&g.m_ppm, PPM),
                },
                accel: TriadErrors {
                    bias: Vector3::from(a.bias_mg) * M_S2_PER_MG,
                    m: ma,
                },
                gyro_g_sensitivity: from_rows(
                    &g.g_sensitivity_deg_h_per_g,
                    RAD_S_PER_M_S2_PER_DEG_H_PER_G,
                ),
            },
            noise: NoiseModel {
                gyro: gyro_noise_si(
                    g.arw_deg_rt_h,
                    g.bias_instability_deg_h,
                    g.rrw_deg_h_rt_h,
                    g.quantization_arcsec,
                ),
                accel: accel_noise_si(
                    a.vrw_m_s_rt_h,
                    a.bias_instability_mg,
                    a.rrw_m_s3_rt_hz,
                    a.quantization_m_s,
                ),
                bias_instability_tau_s: f.bias_instability_tau_s.clone(),
            },
            sources: f.sources.clone(),
        })
    }

    /// Parse an instance from TOML text.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<ImuInstance> {
        let f: InstanceFile = parse_toml(text, origin)?;
        ImuInstance::from_file(&f, origin).map_err(|e| crate::io::toml::locate(e, text, origin))
    }
}

/// What `--imu` named: a preset (to draw from) or a ready instance.
#[derive(Debug, Clone, PartialEq)]
pub enum ImuSource {
    /// A preset; the instance is drawn with the instance seed.
    Preset(ImuPreset),
    /// A saved instance.
    Instance(ImuInstance),
}

impl ImuSource {
    /// The instance: the saved one, or one drawn from the preset.
    pub fn instance(&self, instance_seed: u64) -> ImuInstance {
        match self {
            ImuSource::Preset(p) => p.draw_instance(instance_seed),
            ImuSource::Instance(i) => i.clone(),
        }
    }
}

/// Resolve `--imu`: a shipped preset name, or a path (relative to
/// `base_dir`) to a preset or instance file (TOML, or JSON for instances:
/// the [`InstanceFile`] fields).
pub fn resolve_imu(name_or_path: &str, base_dir: &Path) -> Result<ImuSource> {
    if let Some(p) = ImuPreset::builtin(name_or_path) {
        return Ok(ImuSource::Preset(p));
    }
    let path = base_dir.join(name_or_path);
    if !path.is_file() {
        return Err(Error::input(
            Location::argument("imu"),
            format!(
                "no IMU '{name_or_path}': expected a shipped preset ({}) or a path to a preset or instance file",
                builtin_preset_names().join(", ")
            ),
        ));
    }
    let text = crate::io::open::read_text(&path)?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        let f: InstanceFile = serde_json::from_str(&text).map_err(|e| {
            Error::input(
                Location::file(&path).at(e.line() as u64, e.column() as u64),
                e.to_string(),
            )
        })?;
        return ImuInstance::from_file(&f, &path).map(ImuSource::Instance);
    }
    // Look only at `kind` first, so the error for a bad file names its kind's fields.
    // A syntax error is reported as such, with its position.
    let table: toml::Table = crate::io::toml::parse(&text, &path)?;
    let kind = table
        .get("kind")
        .and_then(|k| k.as_str())
        .map(str::to_owned);
    match kind.as_deref() {
        Some("preset") => ImuPreset::from_toml_str(&text, &path).map(ImuSource::Preset),
        Some("instance") => ImuInstance::from_toml_str(&text, &path).map(ImuSource::Instance),
        _ => Err(Error::input(
            Location::file(&path).with_field("kind"),
            "missing or unknown kind: expected kind = \"preset\" or kind = \"instance\"",
        )),
    }
}

fn check_version(v: u32, origin: &Path) -> Result<()> {
    if v == 0 || v > IMU_FORMAT_VERSION {
        return Err(Error::input(
            Location::file(origin).with_field("format_version"),
            format!("format version {v} is not understood by this strapcal (expected 1..={IMU_FORMAT_VERSION})"),
        ));
    }
    Ok(())
}

fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, origin: &Path) -> Result<T> {
    crate::io::toml::parse(text, origin)
}

/// Allan variance of a first-order Gauss–Markov process of variance `s2`
/// and correlation time `tc` at averaging time `tau`
/// (IEEE Std 952-1997, Annex C, C.10; El-Sheimy, Hou & Niu 2008, eq. 11):
///
/// `σ²(τ) = (s2 τc/τ)·2·[1 − (τc/(2τ))(3 − 4e^{−τ/τc} + e^{−2τ/τc})]`.
pub fn gauss_markov_avar(s2: f64, tc: f64, tau: f64) -> f64 {
    let x = tau / tc;
    if x < 1e-4 {
        // Series for short τ: the process looks like a constant plus a
        // random walk with K² = 2 s2/τc → σ² = K² τ/3.
        return 2.0 * s2 / tc * tau / 3.0;
    }
    2.0 * s2 / x * (1.0 - (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp()) / (2.0 * x))
}

/// The common standard deviation σ of the Gauss–Markov processes with
/// correlation times `taus` such that the Allan deviation of their sum has
/// a log-mean of `0.664 B` (the IEEE 952 flicker floor, `√(2 ln 2/π) B`)
/// over the band `[taus.min, taus.max]`.
///
/// With one process per decade the ripple of the sum over the band's
/// interior is about ±1.5 dB (see the test).
pub fn gm_sigma_for_flicker(b: f64, taus: &[f64]) -> f64 {
    if b == 0.0 || taus.is_empty() {
        return 0.0;
    }
    let floor = (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt() * b;
    let lo = taus.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = taus.iter().cloned().fold(0.0, f64::max);
    let n = 64;
    let mut log_sum = 0.0;
    for k in 0..=n {
        let tau = lo * (hi / lo).powf(k as f64 / n as f64);
        let avar: f64 = taus.iter().map(|&tc| gauss_markov_avar(1.0, tc, tau)).sum();
        log_sum += 0.5 * avar.ln();
    }
    let unit_adev = (log_sum / (n + 1) as f64).exp();
    floor / unit_adev
}

/// The shortest correlation time of a bias-instability Gauss–Markov
/// process, s: 1 µs, far below any sample interval the simulator accepts
/// (its rate is at most 10⁵ Hz). A subnormal time (1e-320) next to a normal
/// one made the flicker fit's band ratio infinite and the simulator write
/// NaN (the second reliability campaign's case 5).
pub const MIN_GM_TAU_S: f64 = 1e-6;

/// The longest correlation time, s (≈ 32 years).
pub const MAX_GM_TAU_S: f64 = 1e9;

/// Check the correlation times: a non-empty list, each from
/// [`MIN_GM_TAU_S`] to [`MAX_GM_TAU_S`]; the element is named
/// (`bias_instability_tau_s[k]`).
fn check_taus(origin: &Path, taus: &[f64]) -> Result<()> {
    if taus.is_empty() {
        return Err(Error::input(
            Location::file(origin).with_field("bias_instability_tau_s"),
            "expected a non-empty list of correlation times (s)",
        ));
    }
    for (k, t) in taus.iter().enumerate() {
        if !(t.is_finite() && (MIN_GM_TAU_S..=MAX_GM_TAU_S).contains(t)) {
            return Err(Error::input(
                Location::file(origin).with_field(format!("bias_instability_tau_s[{k}]")),
                format!(
                    "{t:e} s is out of range: a correlation time must be from {MIN_GM_TAU_S:e} to {MAX_GM_TAU_S:e} s"
                ),
            ));
        }
    }
    Ok(())
}

/// The documented range of a noise or error term of an IMU file (in the
/// unit its name carries): finite, from 0 to 1e9, and a quantisation step
/// 0 (none) or at least 1e-12 — a subnormal step (5e-324) made the
/// simulator divide by zero and write NaN (the reliability issue's R5).
fn check_term(origin: &Path, name: &str, v: f64) -> Result<()> {
    let quantization = name.contains("quantization");
    let ok = v.is_finite() && (0.0..=1e9).contains(&v) && !(quantization && v != 0.0 && v < 1e-12);
    if ok {
        return Ok(());
    }
    Err(Error::input(
        Location::file(origin).with_field(name),
        if v.is_finite() {
            format!(
                "{v:e} is out of range: expected {}",
                if quantization {
                    "0 (none) or a step from 1e-12 to 1e9"
                } else {
                    "a value from 0 to 1e9"
                }
            )
        } else {
            "not finite: expected a number from 0 to 1e9".to_string()
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_presets_parse_and_draw() {
        for (name, _) in BUILTIN_PRESETS {
            let p = ImuPreset::builtin(name).unwrap();
            assert_eq!(&p.name, name);
            assert!(!p.sources.is_empty(), "{name} cites no source");
            let i = p.draw_instance(1);
            let ma = i.errors.accel.m;
            assert!(ma[(0, 1)] == 0.0 && ma[(0, 2)] == 0.0 && ma[(1, 2)] == 0.0);
        }
    }

    #[test]
    fn instance_round_trips_through_toml() {
        let p = ImuPreset::builtin("industrial-mems").unwrap();
        let i = p.draw_instance(42);
        let text = i.to_toml_string().unwrap();
        let j = ImuInstance::from_toml_str(&text, Path::new("x.toml")).unwrap();
        // Files keep 12 significant digits.
        assert!(
            (i.errors.gyro.bias - j.errors.gyro.bias).norm() < 1e-11 * i.errors.gyro.bias.norm()
        );
        assert!((i.errors.accel.m - j.errors.accel.m).norm() < 1e-11 * i.errors.accel.m.norm());
        assert!((i.noise.gyro.white - j.noise.gyro.white).abs() < 1e-11 * i.noise.gyro.white);
        // Deterministic text.
        assert_eq!(text, j.to_toml_string().unwrap());
    }

    #[test]
    fn gm_sum_approximates_the_flicker_floor() {
        // IEEE 952 flicker floor 0.664 B; the Gauss-Markov sum (one process
        // per decade) must stay within ±20 % of it inside the band
        // [10 τ_min, τ_max / 10] — the tolerance is this approximation's
        // documented accuracy, not a fitted value.
        let b = 1.0;
        let taus = DEFAULT_GM_TAU_S;
        let s = gm_sigma_for_flicker(b, &taus);
        let floor = crate::sensor::noise::FLICKER_FACTOR * b;
        let mut worst: f64 = 0.0;
        for k in 0..=40 {
            let tau = 30.0 * (3000.0f64 / 30.0).powf(k as f64 / 40.0);
            let adev = taus
                .iter()
                .map(|&tc| gauss_markov_avar(s * s, tc, tau))
                .sum::<f64>()
                .sqrt();
            worst = worst.max((adev / floor - 1.0).abs());
        }
        assert!(worst < 0.20, "ripple {worst}");
    }

    #[test]
    fn gm_avar_matches_an_independent_simulation() {
        // tests/reference/gauss_markov_adev.py: a numpy-simulated
        // Gauss-Markov process (σ = 1, τc = 10 s, 4e6 samples) and
        // allantools' overlapping ADEV. Tolerance 3 %: the statistical
        // scatter of the long-τ points (~1000 independent correlation times).
        let text = include_str!("../../tests/reference/gauss_markov_adev.txt");
        let mut checked = 0;
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            let adev = gauss_markov_avar(1.0, 10.0, v[0]).sqrt();
            assert!(
                (adev / v[1] - 1.0).abs() < 0.03,
                "tau {}: {adev} vs {}",
                v[0],
                v[1]
            );
            checked += 1;
        }
        assert_eq!(checked, 6);
        // Long τ: σ² → 2 s2 τc / τ (the white-noise limit).
        let a = gauss_markov_avar(1.0, 1.0, 1e4);
        assert!((a - 2e-4).abs() / 2e-4 < 1e-3);
    }

    #[test]
    fn gm_short_tau_series_matches_closed_form() {
        // Continuity of the two branches at x = 1e-4.
        let a = gauss_markov_avar(1.0, 1.0, 0.99999e-4);
        let b = gauss_markov_avar(1.0, 1.0, 1.00001e-4);
        assert!((a - b).abs() / b < 1e-3);
    }
}
