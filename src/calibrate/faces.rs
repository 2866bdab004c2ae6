//! The face check: before any fit, every static position's mean specific
//! force must point along the face its procedure step declares.
//!
//! Body frame = accelerometer axes. At rest the accelerometer measures the
//! reaction to gravity, so the mean `f` points up: along `+axis` for a face
//! `+axis` up. The angle between `f/|f|` and the declared up axis must stay
//! within [`FACE_TOLERANCE_DEG`] — far beyond table tilt, mounting and
//! hand-placement errors (≤ a few degrees) and far below the 90° of a
//! wrong face. A mislabelled face would otherwise be absorbed by the fit
//! (scale factors of −48 %, χ²/dof ≈ 1 once the noise floors inflate), and
//! positions that all hold the same samples (the reliability issue's R14)
//! would calibrate to −10⁶ ppm scale factors.

use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::frames::Face;
use crate::io::number_format::fixed;
use crate::sensor::average::StepAverage;
use nalgebra::Vector3;

/// Largest angle between a static position's mean specific force and its
/// declared up axis, degrees.
pub const FACE_TOLERANCE_DEG: f64 = 20.0;

/// One static position whose specific force does not point along its face.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceMismatch {
    /// Step label.
    pub label: String,
    /// The face the procedure declares.
    pub declared: Face,
    /// The face closest to the measured specific force.
    pub measured: Face,
    /// Angle between the specific force and the declared up axis, degrees.
    pub angle_deg: f64,
}

/// The body-frame unit vector of a face's up axis.
fn up_of(face: Face) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[face.axis.index()] = if face.up { 1.0 } else { -1.0 };
    v
}

/// The static positions of `procedure` whose mean in `averages` points
/// more than [`FACE_TOLERANCE_DEG`] away from the declared face (steps
/// without an average, or with a zero specific force, are skipped: the
/// model's own checks name them).
pub fn mismatches(procedure: &Procedure, averages: &[StepAverage]) -> Vec<FaceMismatch> {
    let mut out = Vec::new();
    for step in &procedure.steps {
        let Step::Static { label, face, .. } = step else {
            continue;
        };
        let Some(a) = averages.iter().find(|a| &a.label == label) else {
            continue;
        };
        let n = a.f_m_s2.norm();
        if !(n.is_finite() && n > 0.0) {
            continue;
        }
        let f = a.f_m_s2 / n;
        let angle_deg = f.dot(&up_of(*face)).clamp(-1.0, 1.0).acos().to_degrees();
        if angle_deg > FACE_TOLERANCE_DEG {
            out.push(FaceMismatch {
                label: label.clone(),
                declared: *face,
                measured: Face::closest_to(&f),
                angle_deg,
            });
        }
    }
    out
}

/// Refuse a session whose static positions do not point along their
/// declared faces (see the module documentation).
///
/// # Errors
/// Bad input (exit 2) naming the first mismatched step, its declared and
/// measured up axis and the angle; when two steps carry each other's face
/// they are named as a swap; the count of all mismatches.
pub fn check(procedure: &Procedure, averages: &[StepAverage]) -> Result<()> {
    if !procedure.declares_faces() {
        return Err(Error::input(
            Location::field("procedure"),
            format!(
                "procedure '{}' has free positions without declared faces: the table fixture needs declared faces (a procedure with a face per step); calibrate such a session with the free fixture",
                procedure.name
            ),
        ));
    }
    let bad = mismatches(procedure, averages);
    let Some(first) = bad.first() else {
        return Ok(());
    };
    let swap = bad.iter().find(|o| {
        o.label != first.label && o.declared == first.measured && o.measured == first.declared
    });
    let what = match swap {
        Some(o) => format!(
            "steps '{}' and '{}' look swapped: '{}' is declared {} up but {} is up, '{}' is declared {} up but {} is up",
            first.label,
            o.label,
            first.label,
            first.declared,
            first.measured,
            o.label,
            o.declared,
            o.measured
        ),
        None => format!(
            "step '{}' is declared {} up but the mean specific force points {}° away from it ({} is up)",
            first.label, first.declared, fixed(first.angle_deg, 1), first.measured
        ),
    };
    let count = if bad.len() > 1 {
        format!(
            "; {} of the static positions do not point along their declared faces",
            bad.len()
        )
    } else {
        String::new()
    };
    Err(Error::input(
        Location::field("steps").with_field(first.label.clone()),
        format!(
            "{what}{count} (tolerance {FACE_TOLERANCE_DEG}°): check the step labels, the segmentation and the mounting before calibrating"
        ),
    ))
}
