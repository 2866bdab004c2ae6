//! The document of `strapcal allan --json` as one typed structure, written
//! by the `allan` command and the report and read back by `qualify` and the
//! report (`--allan FILE.json`). Field names and units: `docs/allan.md`.
//!
//! Deviations and coefficients are SI (`rad/s`, `m/s2` and their √h, s
//! forms, named in `unit_si`/`unit`); `values` and the `*_display` fields
//! repeat them in the display units. Fields are declared in alphabetical
//! order, the order of the JSON text since version one. A non-finite number
//! is written as `null` and read back as NaN.

use crate::allan::analysis::{Analysis, AxisResult, TimeStats};
use crate::allan::edf::NoiseType;
use crate::allan::identify::{TermKind, TermResult};
use crate::allan::{InputKind, Sensor};
use crate::error::{Error, Location, Result};
use crate::sensor::imu::{NoiseModel, TriadNoise, DEFAULT_GM_TAU_S};
use crate::sensor::noise::FLICKER_FACTOR;
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The whole document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AllanDoc {
    /// One entry per analysed axis.
    pub axes: Vec<AxisDoc>,
    /// Confidence level of the intervals.
    #[serde(deserialize_with = "nan_if_null")]
    pub confidence: f64,
    /// Record length, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub duration_s: f64,
    /// The log analysed.
    pub file: String,
    /// `rate` or `increment`.
    pub input: InputKind,
    /// Sample rate, Hz.
    #[serde(deserialize_with = "nan_if_null")]
    pub rate_hz: f64,
    /// Samples per channel.
    pub samples: usize,
    /// Sample interval, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub tau0_s: f64,
    /// What the time column showed (absent: `null`).
    pub time_column: Option<TimeStats>,
    /// Warnings of the analysis.
    pub warnings: Vec<String>,
}

/// One axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisDoc {
    /// The Allan minimum (not the bias-instability coefficient).
    pub allan_minimum: Option<MinimumDoc>,
    /// The column read.
    pub column: String,
    /// `true` for a constant channel (nothing identified).
    pub constant: bool,
    /// The unit the column was declared in.
    pub input_unit: String,
    /// `gx` … `az`.
    pub name: String,
    /// The curve, ascending τ.
    pub points: Vec<PointDoc>,
    /// `gyro` or `accel`.
    pub sensor: Sensor,
    /// Identified terms by snake-case name (`white_noise`, `bias_instability`, …).
    pub terms: BTreeMap<String, TermDoc>,
    /// SI unit of the deviations (`rad/s` or `m/s2`).
    pub unit: String,
}

/// The Allan minimum of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinimumDoc {
    /// The smallest deviation, SI.
    #[serde(deserialize_with = "nan_if_null")]
    pub adev: f64,
    /// The same in `display_unit`.
    #[serde(deserialize_with = "nan_if_null")]
    pub adev_display: f64,
    /// `true` when it is the last point (still falling).
    pub at_longest_tau: bool,
    /// Upper end of its interval, SI.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_high: f64,
    /// The same in `display_unit`.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_high_display: f64,
    /// Lower end of its interval, SI.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_low: f64,
    /// The same in `display_unit`.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_low_display: f64,
    /// `deg/h` or `ug`.
    pub display_unit: String,
    /// What this is, in words.
    pub name: String,
    /// τ of the minimum, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub tau_s: f64,
    /// SI unit.
    pub unit: String,
}

/// One point of a curve (SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointDoc {
    /// Overlapping Allan deviation.
    #[serde(deserialize_with = "nan_if_null")]
    pub adev: f64,
    /// Upper end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_high: f64,
    /// Lower end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_low: f64,
    /// Equivalent degrees of freedom.
    #[serde(deserialize_with = "nan_if_null")]
    pub edf: f64,
    /// Averaging factor.
    pub m: usize,
    /// Terms of the estimate.
    pub n_terms: usize,
    /// Noise type assumed for the EDF.
    pub noise_type: NoiseType,
    /// τ, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub tau_s: f64,
}

/// One noise term of one axis: identified (value, interval, τ range) or not
/// (with the reason).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TermDoc {
    /// Upper end of the interval, SI (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ci_high_si: Option<f64>,
    /// Lower end of the interval, SI (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ci_low_si: Option<f64>,
    /// Whether the term was identified.
    pub identified: bool,
    /// How it was read (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Points supporting it (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_points: Option<usize>,
    /// The term's name (e.g. `angle random walk (ARW)`).
    pub name: String,
    /// τ at which the coefficient is read (identified only; `null` for
    /// bias instability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub read_at_tau_s: Option<Option<f64>>,
    /// Why it was not identified (not identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The term's slope on the log–log curve.
    #[serde(deserialize_with = "nan_if_null")]
    pub slope: f64,
    /// Upper end of the supporting τ range, s (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_max_s: Option<f64>,
    /// Lower end of the supporting τ range, s (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_min_s: Option<f64>,
    /// SI unit of the coefficient (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_si: Option<String>,
    /// The coefficient, SI (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value_si: Option<f64>,
    /// The coefficient in each display unit (identified only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<ValueDoc>>,
}

/// A coefficient in one unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValueDoc {
    /// Upper end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_high: f64,
    /// Lower end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub ci_low: f64,
    /// The unit.
    pub unit: String,
    /// The value.
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
}

/// SI unit of a sensor's deviation, and the display unit with its factor.
pub fn dev_units(s: Sensor) -> (&'static str, &'static str, f64) {
    match s {
        Sensor::Gyro => ("rad/s", "deg/h", 180.0 / std::f64::consts::PI * 3600.0),
        Sensor::Accel => (
            "m/s2",
            "ug",
            1.0 / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-6),
        ),
    }
}

fn term_doc(x: &AxisResult, kind: TermKind) -> TermDoc {
    let units = kind.units(x.sensor);
    let si_unit = units.iter().find(|u| u.1 == 1.0).map(|u| u.0).unwrap_or("");
    let mut d = TermDoc {
        ci_high_si: None,
        ci_low_si: None,
        identified: false,
        method: None,
        n_points: None,
        name: kind.name(x.sensor).into(),
        read_at_tau_s: None,
        reason: None,
        slope: kind.slope(),
        tau_max_s: None,
        tau_min_s: None,
        unit_si: None,
        value_si: None,
        values: None,
    };
    match x.terms.get(kind) {
        TermResult::Identified(i) => {
            d.identified = true;
            d.read_at_tau_s = Some(kind.read_at_tau_s());
            d.tau_min_s = Some(i.tau_min_s);
            d.tau_max_s = Some(i.tau_max_s);
            d.n_points = Some(i.n_points);
            d.unit_si = Some(si_unit.into());
            d.value_si = Some(i.value);
            d.ci_low_si = Some(i.ci_low);
            d.ci_high_si = Some(i.ci_high);
            d.values = Some(
                units
                    .iter()
                    .map(|(u, f)| ValueDoc {
                        ci_high: i.ci_high * f,
                        ci_low: i.ci_low * f,
                        unit: (*u).into(),
                        value: i.value * f,
                    })
                    .collect(),
            );
            d.method = Some(if kind == TermKind::BiasInstability {
                "allan_minimum / 0.664 (flat region)".into()
            } else {
                "fixed-slope line fitted over tau_min_s..tau_max_s".into()
            });
        }
        TermResult::NotIdentified(reason) => d.reason = Some(reason.clone()),
    }
    d
}

impl AllanDoc {
    /// The Allan deviation of the non-constant axis named `axis` (`gx` …
    /// `az`) at `tau_s` (log-log interpolation between the curve's points;
    /// the first or last point outside them); `None` when the document has
    /// no such axis or it has no positive point.
    pub fn adev_at(&self, axis: &str, tau_s: f64) -> Option<f64> {
        self.axes
            .iter()
            .find(|a| a.name == axis && !a.constant)
            .and_then(|a| a.adev_at(tau_s))
    }

    /// The document of an analysis.
    pub fn new(a: &Analysis, confidence: f64) -> AllanDoc {
        let axes = a
            .axes
            .iter()
            .map(|x| {
                let (si, disp, f) = dev_units(x.sensor);
                AxisDoc {
                    allan_minimum: x.terms.minimum.map(|m| MinimumDoc {
                        adev: m.adev,
                        adev_display: m.adev * f,
                        at_longest_tau: m.at_longest_tau,
                        ci_high: m.ci_high,
                        ci_high_display: m.ci_high * f,
                        ci_low: m.ci_low,
                        ci_low_display: m.ci_low * f,
                        display_unit: disp.into(),
                        name: "Allan minimum (not the bias-instability coefficient)".into(),
                        tau_s: m.tau_s,
                        unit: si.into(),
                    }),
                    column: x.column.clone(),
                    constant: x.constant,
                    input_unit: x.input_unit.clone(),
                    name: x.axis.as_str().into(),
                    points: x
                        .curve
                        .points
                        .iter()
                        .map(|p| PointDoc {
                            adev: p.adev,
                            ci_high: p.ci_high,
                            ci_low: p.ci_low,
                            edf: p.edf,
                            m: p.m,
                            n_terms: p.n_terms,
                            noise_type: p.noise,
                            tau_s: p.tau_s,
                        })
                        .collect(),
                    sensor: x.sensor,
                    terms: TermKind::ALL
                        .iter()
                        .map(|&k| (k.key().to_string(), term_doc(x, k)))
                        .collect(),
                    unit: si.into(),
                }
            })
            .collect();
        AllanDoc {
            axes,
            confidence,
            duration_s: a.duration_s,
            file: a.path.display().to_string(),
            input: a.input,
            rate_hz: 1.0 / a.tau0_s,
            samples: a.samples,
            tau0_s: a.tau0_s,
            time_column: a.time.clone(),
            warnings: a.warnings.clone(),
        }
    }

    /// Parse a document; `origin` names the file in errors (with the
    /// line, column and JSON path of a bad value).
    ///
    /// # Errors
    /// Not the output of `strapcal allan --json`.
    pub fn from_json_str(text: &str, origin: &Path) -> Result<AllanDoc> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let mut loc = Location::file(origin).at(inner.line() as u64, inner.column() as u64);
            if path != "." {
                loc = loc.with_field(path);
            }
            Error::input(
                loc,
                format!("{inner}: expected the JSON document of strapcal allan"),
            )
        })
    }

    /// `true` when `text` looks like this document (a JSON object with `axes`).
    pub fn is_allan_json(text: &str) -> bool {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .is_some_and(|v| v.get("axes").is_some())
    }

    /// The noise model for qualification: per triad the worst (largest)
    /// identified white noise, bias instability and random walk over its
    /// axes. Where bias instability was not identified, `B` is taken from
    /// the Allan minimum as `σ_min/0.664` (an upper bound: the minimum is
    /// never below the flat level); where white noise was not identified on
    /// any axis of a triad, its density is bounded by `min_τ σ(τ)·√τ`; a
    /// note says so each time. Without accelerometer
    /// axes their noise is zero (noted too). `origin` names the file.
    ///
    /// # Errors
    /// No gyro axis, or a triad without any curve point.
    pub fn noise_model(&self, origin: &Path) -> Result<(NoiseModel, Vec<String>)> {
        let mut notes = Vec::new();
        let term = |axis: &AxisDoc, name: &str| -> Option<f64> {
            let t = axis.terms.get(name)?;
            if t.identified {
                t.value_si.filter(|x| x.is_finite() && *x >= 0.0)
            } else {
                None
            }
        };
        let mut triads = [None, None];
        for (slot, sensor) in triads.iter_mut().zip([Sensor::Gyro, Sensor::Accel]) {
            let name = match sensor {
                Sensor::Gyro => "gyro",
                Sensor::Accel => "accel",
            };
            let mine: Vec<&AxisDoc> = self.axes.iter().filter(|a| a.sensor == sensor).collect();
            if mine.is_empty() {
                continue;
            }
            let mut white: Option<f64> = None;
            let (mut bi, mut rw) = (0.0f64, 0.0f64);
            for a in &mine {
                if let Some(n) = term(a, TermKind::WhiteNoise.key()) {
                    white = Some(white.map_or(n, |w| w.max(n)));
                }
                match term(a, TermKind::BiasInstability.key()) {
                    Some(b) => bi = bi.max(b),
                    None => {
                        if let Some(m) = a
                            .allan_minimum
                            .as_ref()
                            .map(|m| m.adev)
                            .filter(|m| m.is_finite())
                        {
                            notes.push(format!(
                                "{name} {}: bias instability not identified; using the Allan minimum / 0.664 as B (an upper bound)",
                                a.name
                            ));
                            bi = bi.max(m / FLICKER_FACTOR);
                        }
                    }
                }
                if let Some(k) = term(a, TermKind::RandomWalk.key()) {
                    rw = rw.max(k);
                }
            }
            // Unidentified white noise: σ(τ)·√τ = N for white noise and
            // every other term only adds, so min over τ of σ(τ)·√τ bounds N
            // from above.
            let white = match white {
                Some(w) => w,
                None => {
                    let bound = mine
                        .iter()
                        .flat_map(|a| a.points.iter())
                        .map(|p| p.adev * p.tau_s.sqrt())
                        .filter(|v| v.is_finite() && *v >= 0.0)
                        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))));
                    let Some(b) = bound else {
                        return Err(Error::input(
                            Location::file(origin).with_field(format!("{name} white_noise")),
                            format!("no {name} axis has an identified white-noise term or a curve: the latitude σ cannot be predicted"),
                        ));
                    };
                    notes.push(format!(
                        "{name}: white noise not identified on any axis; using min over τ of σ(τ)·√τ = {} (SI) as its density (an upper bound)",
                        crate::io::number_format::compact(b)
                    ));
                    b
                }
            };
            *slot = Some(TriadNoise {
                white,
                bias_instability: bi,
                random_walk: rw,
                quantization: 0.0,
            });
        }
        let gyro = triads[0].ok_or_else(|| {
            Error::input(
                Location::file(origin).with_field("axes"),
                "no gyro axis: latitude needs the gyros",
            )
        })?;
        let accel = triads[1].unwrap_or_else(|| {
            notes.push(format!(
                "no accelerometer axis in {}: accelerometer noise taken as zero",
                origin.display()
            ));
            TriadNoise {
                white: 0.0,
                bias_instability: 0.0,
                random_walk: 0.0,
                quantization: 0.0,
            }
        });
        Ok((
            NoiseModel {
                gyro,
                accel,
                bias_instability_tau_s: DEFAULT_GM_TAU_S.to_vec(),
            },
            notes,
        ))
    }
}

/// A noise model named as the commands' `--imu` takes it: a shipped preset,
/// a preset or instance file (TOML or JSON), or `strapcal allan --json`
/// output ([`AllanDoc::noise_model`], whose notes are returned). Returns
/// the source's name (`allan:PATH` for an Allan document), the model and
/// the notes.
///
/// # Errors
/// An unknown preset or unreadable file; an Allan document without the
/// terms a model needs.
pub fn noise_model_named(name: &str) -> Result<(String, NoiseModel, Vec<String>)> {
    use crate::sensor::imu::{resolve_imu, ImuSource};
    let path = Path::new(name);
    let allan = crate::io::open::read_text(path)
        .ok()
        .filter(|t| AllanDoc::is_allan_json(t));
    if let Some(t) = allan {
        let (m, notes) = AllanDoc::from_json_str(&t, path)?.noise_model(path)?;
        return Ok((format!("allan:{name}"), m, notes));
    }
    Ok(match resolve_imu(name, Path::new("."))? {
        ImuSource::Preset(p) => (p.name.clone(), p.noise(), Vec::new()),
        ImuSource::Instance(i) => (i.name.clone(), i.noise.clone(), Vec::new()),
    })
}

impl AxisDoc {
    /// The Allan deviation at `tau` (log-log interpolation between the
    /// curve's points; the first or last point outside them).
    pub fn adev_at(&self, tau: f64) -> Option<f64> {
        let pts: Vec<(f64, f64)> = self
            .points
            .iter()
            .filter(|p| p.tau_s > 0.0 && p.adev > 0.0 && p.adev.is_finite())
            .map(|p| (p.tau_s, p.adev))
            .collect();
        let first = *pts.first()?;
        let last = *pts.last()?;
        if tau <= first.0 {
            return Some(first.1);
        }
        if tau >= last.0 {
            return Some(last.1);
        }
        let k = pts.windows(2).position(|w| w[1].0 >= tau)?;
        let (t0, a0) = pts[k];
        let (t1, a1) = pts[k + 1];
        let x = (tau.ln() - t0.ln()) / (t1.ln() - t0.ln());
        Some((a0.ln() + x * (a1.ln() - a0.ln())).exp())
    }
}
