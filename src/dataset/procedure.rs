//! Rotation-table procedures: sequences of static positions, constant-rate
//! segments and known-angle turns, read from TOML files (`procedures/`).
//!
//! Frames: see [`crate::geo::frames`]. A step's nominal attitude is
//! `R_nb = R_z(−table) · R_pb(face)` (level table, no mounting error); the
//! calibration model adds the nuisance rotations of
//! `docs/method.md`:
//! `R_nb = R_tilt · R_z(−(table + ψ₀)) · R_mount · R_pb(face)`.
//! Angles in the files are in degrees, rates in deg/s, durations in seconds.

use crate::error::{Error, Location, Result};
use crate::geo::frames::{table_rotation, Axis, Face};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A procedure: a named sequence of steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Procedure {
    /// Short name (`heading-sweep-30`).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Steps in execution order. Empty for a free-positions procedure,
    /// whose steps are found in the recording.
    #[serde(rename = "step", default)]
    pub steps: Vec<Step>,
    /// Free positions (`[free]`): no list of steps; any number of static
    /// attitudes, found by the static-interval detector, whose up faces are
    /// not declared. `None`: the steps above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free: Option<FreePositions>,
}

/// The `[free]` table of a free-positions procedure (`procedures/free-positions.toml`):
/// the steps are the static intervals the detector finds, labelled
/// `pos 01`, `pos 02`, …; their up directions are unknown (no declared
/// faces), so a fit that needs faces — the table fixture — refuses it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreePositions {
    /// Fewest static positions the recording must hold (default
    /// [`FreePositions::DEFAULT_MIN_POSITIONS`]).
    #[serde(default = "FreePositions::default_min")]
    pub min_positions: usize,
}

impl FreePositions {
    /// Default of `min_positions`: 9, the number of attitudes imu_tk asks
    /// for at least (Tedaldi et al. 2014 fit 9 accelerometer parameters).
    pub const DEFAULT_MIN_POSITIONS: usize = 9;
    fn default_min() -> usize {
        Self::DEFAULT_MIN_POSITIONS
    }
}

/// The label of the `i`-th (0-based) free position: `pos 01`, `pos 02`, ….
pub fn free_position_label(i: usize) -> String {
    format!("pos {:02}", i + 1)
}

/// One step of a procedure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Step {
    /// The IMU at rest: `face` up, table at `table_deg` (heading, clockwise).
    Static {
        /// Label (unique within the procedure), e.g. `y+ 030`.
        label: String,
        /// Which body axis points up.
        face: Face,
        /// Table angle, degrees, clockwise seen from above.
        #[serde(default)]
        table_deg: f64,
        /// Suggested dwell, s.
        #[serde(default)]
        dwell_s: Option<f64>,
    },
    /// The table turning at a constant rate about the vertical, `face` up
    /// (so the rate is about the face's body axis).
    Rate {
        /// Label.
        label: String,
        /// Which body axis points up (along the table axis).
        face: Face,
        /// Table rate, deg/s, positive counter-clockwise seen from above
        /// (a positive rotation about the up axis).
        rate_deg_s: f64,
        /// Suggested duration, s.
        #[serde(default)]
        duration_s: Option<f64>,
    },
    /// A rotation through a known angle about a body axis, starting from the
    /// attitude `face` up at `table_deg`.
    Turn {
        /// Label.
        label: String,
        /// Attitude at the start of the turn.
        face: Face,
        /// Table angle at the start, degrees.
        #[serde(default)]
        table_deg: f64,
        /// Body axis of the rotation.
        axis: Axis,
        /// Signed rotation angle about `axis`, degrees (right-hand rule).
        angle_deg: f64,
        /// Suggested duration, s.
        #[serde(default)]
        duration_s: Option<f64>,
    },
}

impl Step {
    /// The step's label.
    pub fn label(&self) -> &str {
        match self {
            Step::Static { label, .. } | Step::Rate { label, .. } | Step::Turn { label, .. } => {
                label
            }
        }
    }
    /// The face up at the (start of the) step.
    pub fn face(&self) -> Face {
        match self {
            Step::Static { face, .. } | Step::Rate { face, .. } | Step::Turn { face, .. } => *face,
        }
    }
    /// Table angle (heading) at the (start of the) step, rad. Zero for rate
    /// segments (the heading changes during them).
    pub fn table_rad(&self) -> f64 {
        match self {
            Step::Static { table_deg, .. } | Step::Turn { table_deg, .. } => table_deg.to_radians(),
            Step::Rate { .. } => 0.0,
        }
    }
    /// Nominal body→ENU rotation at the (start of the) step (level table, no
    /// mounting error).
    pub fn nominal_r_nb(&self) -> Matrix3<f64> {
        table_rotation(self.table_rad()) * self.face().r_pb()
    }
    /// `true` for static positions.
    pub fn is_static(&self) -> bool {
        matches!(self, Step::Static { .. })
    }
}

impl Procedure {
    /// Parse a procedure from TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Procedure> {
        let p: Procedure = crate::io::toml::parse(text, origin)?;
        p.validate(origin)?;
        Ok(p)
    }

    /// Read a procedure file.
    pub fn from_path(path: &Path) -> Result<Procedure> {
        let text = crate::io::open::read_text(path)?;
        Procedure::from_toml_str(&text, path)
    }

    /// Check labels are unique and numbers are finite.
    pub fn validate(&self, origin: &Path) -> Result<()> {
        if let Some(free) = &self.free {
            if !self.steps.is_empty() {
                return Err(Error::input(
                    Location::file(origin).with_field("free"),
                    "a free-positions procedure ([free]) has no [[step]]: its steps are found in the recording",
                ));
            }
            if free.min_positions == 0 {
                return Err(Error::input(
                    Location::file(origin).with_field("free.min_positions"),
                    "min_positions is 0: expected at least one position",
                ));
            }
            return Ok(());
        }
        if self.steps.is_empty() {
            return Err(Error::input(
                Location::file(origin).with_field("step"),
                "a procedure needs at least one [[step]]",
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for s in &self.steps {
            if !seen.insert(s.label().to_string()) {
                return Err(Error::input(
                    Location::file(origin).with_field("label"),
                    format!("duplicate step label '{}'", s.label()),
                ));
            }
            let nums: Vec<f64> = match s {
                Step::Static {
                    table_deg, dwell_s, ..
                } => {
                    vec![*table_deg, dwell_s.unwrap_or(1.0)]
                }
                Step::Rate {
                    rate_deg_s,
                    duration_s,
                    ..
                } => {
                    vec![*rate_deg_s, duration_s.unwrap_or(1.0)]
                }
                Step::Turn {
                    table_deg,
                    angle_deg,
                    duration_s,
                    ..
                } => {
                    vec![*table_deg, *angle_deg, duration_s.unwrap_or(1.0)]
                }
            };
            if nums.iter().any(|v| !v.is_finite()) {
                return Err(Error::input(
                    Location::file(origin).with_field(s.label().to_string()),
                    "step has a non-finite number",
                ));
            }
        }
        Ok(())
    }
}

impl Procedure {
    /// Whether every step declares its up face (`false` for a
    /// free-positions procedure, [`FreePositions`]).
    pub fn declares_faces(&self) -> bool {
        self.free.is_none()
    }

    /// The same procedure with its sweep axis moved: every step's face on
    /// the axis of the first step's face `F₀` is mapped `F₀ → up` and
    /// `−F₀ → −up` (so `heading-sweep-30-flip` re-oriented to `+x` is the
    /// `+x` sweep followed by the `−x` sweep); turn axes along `F₀`'s axis
    /// move with it. Labels that start with the old face (`+y 030`) are
    /// renamed (`+x 030`). Table angles, rates and durations are kept.
    ///
    /// # Errors
    /// The procedure uses faces on more than one body axis (a tumble, the
    /// six-position test), or a turn about another axis: there is no single
    /// axis to move.
    pub fn reoriented(&self, up: Face) -> Result<Procedure> {
        let loc = || Location::field("up");
        if self.free.is_some() {
            return Err(Error::input(
                loc(),
                format!(
                    "procedure '{}' has free positions without declared faces: there is nothing to re-orient",
                    self.name
                ),
            ));
        }
        let f0 = self
            .steps
            .first()
            .ok_or_else(|| Error::input(loc(), format!("procedure '{}' has no steps", self.name)))?
            .face();
        let map_face = |f: Face| -> Option<Face> {
            (f.axis == f0.axis).then_some(Face {
                axis: up.axis,
                up: if f.up == f0.up { up.up } else { !up.up },
            })
        };
        let relabel = |label: &str, old: Face, new: Face| -> String {
            let o = old.to_string();
            match label.strip_prefix(&o) {
                Some(rest) => format!("{new}{rest}"),
                None => label.to_string(),
            }
        };
        let mut steps = Vec::with_capacity(self.steps.len());
        for s in &self.steps {
            let old = s.face();
            let new = map_face(old).ok_or_else(|| {
                Error::input(
                    loc(),
                    format!(
                        "procedure '{}' cannot be re-oriented: step '{}' has face {old}, not on the {} axis of its first step (only one-axis procedures such as the heading sweeps can be re-oriented)",
                        self.name,
                        s.label(),
                        f0.axis.name()
                    ),
                )
            })?;
            let mut t = s.clone();
            match &mut t {
                Step::Static { label, face, .. } | Step::Rate { label, face, .. } => {
                    *label = relabel(label, old, new);
                    *face = new;
                }
                Step::Turn {
                    label, face, axis, ..
                } => {
                    if *axis != f0.axis {
                        return Err(Error::input(
                            loc(),
                            format!(
                                "procedure '{}' cannot be re-oriented: turn '{label}' is about the {} axis, not the {} axis",
                                self.name,
                                axis.name(),
                                f0.axis.name()
                            ),
                        ));
                    }
                    *label = relabel(label, old, new);
                    *face = new;
                    *axis = up.axis;
                }
            }
            steps.push(t);
        }
        let p = Procedure {
            name: self.name.clone(),
            description: if up == f0 {
                self.description.clone()
            } else {
                format!("{} (re-oriented: {up} in place of {f0})", self.description)
            },
            steps,
            free: None,
        };
        p.validate(Path::new(&format!("procedures/{}.toml", self.name)))?;
        Ok(p)
    }
}

/// Procedures shipped in `procedures/`, embedded in the binary so that
/// names resolve from any working directory: `(name, TOML text)`.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "heading-sweep-30",
        include_str!("../../procedures/heading-sweep-30.toml"),
    ),
    (
        "heading-sweep-30-flip",
        include_str!("../../procedures/heading-sweep-30-flip.toml"),
    ),
    (
        "six-position",
        include_str!("../../procedures/six-position.toml"),
    ),
    ("tumble-24", include_str!("../../procedures/tumble-24.toml")),
    (
        "rate-table",
        include_str!("../../procedures/rate-table.toml"),
    ),
    ("ferraris", include_str!("../../procedures/ferraris.toml")),
    (
        "free-positions",
        include_str!("../../procedures/free-positions.toml"),
    ),
    ("static", include_str!("../../procedures/static.toml")),
];

/// Names of the shipped procedures.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// Resolve a procedure by shipped name, or by path (relative paths are
/// taken relative to `base_dir`).
pub fn resolve(name_or_path: &str, base_dir: &Path) -> Result<Procedure> {
    if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        return Procedure::from_toml_str(text, Path::new(&format!("procedures/{name}.toml")));
    }
    let p = base_dir.join(name_or_path);
    if p.is_file() {
        return Procedure::from_path(&p);
    }
    Err(Error::input(
        Location::field("procedure"),
        format!(
            "no procedure '{name_or_path}': expected a shipped name ({}) or a path to a .toml file",
            builtin_names().join(", ")
        ),
    ))
}
