//! Applying a calibration: step averages with the sensor errors removed
//! (`ω = (I + M_g)⁻¹(ω̃ − b_g − G_g f)`, `f = (I + M_a)⁻¹(f̃ − b_a)`), and a
//! corrected dataset in the averages layout (`dataset.toml`,
//! `averages.csv`, `procedure.toml`) that every command reads. The
//! averages layout has no integrated turn angles, so turn steps are left
//! out (the written procedure lists the kept steps). SI throughout.

use crate::calibrate::file::CalibrationFile;
use crate::dataset::manifest::{
    ChannelSpec, Layout, Manifest, OutputKind, ProcedureRef, SamplesSpec, SiteSpec,
};
use crate::dataset::procedure::{Procedure, Step};
use crate::dataset::write::averages_csv;
use crate::dataset::Dataset;
use crate::error::{Error, Location, Result};
use crate::io::number_format::fixed;
use crate::sensor::average::StepAverage;
use crate::sensor::errors::SensorErrors;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// Correct a step's averages with sensor errors (SEMs are mapped through
/// `(I + M)⁻¹`, to first order).
pub fn corrected(avg: &StepAverage, errors: &SensorErrors) -> Result<StepAverage> {
    let (w, f) = errors
        .correct(&avg.omega_rad_s, &avg.f_m_s2)
        .ok_or_else(|| {
            Error::Computation("the calibration's scale matrix I + M is singular".into())
        })?;
    let mut out = avg.clone();
    out.omega_rad_s = w;
    out.f_m_s2 = f;
    let map = |m: &Matrix3<f64>, s: Option<Vector3<f64>>| -> Option<Vector3<f64>> {
        let inv = (Matrix3::identity() + m).try_inverse()?;
        s.map(|s| {
            let a = inv.abs();
            Vector3::from_fn(|i, _| {
                (0..3)
                    .map(|j| (a[(i, j)] * s[j]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
        })
    };
    out.omega_sem_rad_s = map(&errors.gyro.m, avg.omega_sem_rad_s);
    out.f_sem_m_s2 = map(&errors.accel.m, avg.f_sem_m_s2);
    Ok(out)
}

/// A corrected dataset, ready to publish: its files (name, bytes), the
/// steps written and the turn steps left out.
#[derive(Debug, Clone)]
pub struct CorrectedDataset {
    /// `procedure.toml`, `averages.csv`, `dataset.toml` (in that order).
    pub files: Vec<(String, Vec<u8>)>,
    /// The procedure of the corrected dataset.
    pub procedure: Procedure,
    /// Labels of the turn steps left out.
    pub skipped: Vec<String>,
}

/// The dataset `ds` corrected with `cal` (read from `calibration_path`,
/// recorded in the manifest's header comment).
///
/// # Errors
/// A singular scale matrix; no static or rate step; a step label the
/// averages CSV cannot hold.
pub fn corrected_dataset(
    ds: &Dataset,
    cal: &CalibrationFile,
    calibration_path: &Path,
) -> Result<CorrectedDataset> {
    if !ds.procedure.declares_faces() {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("procedure"),
            format!(
                "procedure '{}' has free positions without declared faces: the corrected dataset's procedure would need them",
                ds.procedure.name
            ),
        ));
    }
    let errors = cal.sensor_errors();
    let mut rows = Vec::new();
    let mut kept: Vec<Step> = Vec::new();
    let mut skipped = Vec::new();
    for (step, rep) in ds.procedure.steps.iter().zip(ds.steps.iter()) {
        if matches!(step, Step::Turn { .. }) {
            skipped.push(step.label().to_string());
            continue;
        }
        rows.push(corrected(&rep.average, &errors)?);
        kept.push(step.clone());
    }
    let csv = averages_csv(&rows.iter().collect::<Vec<_>>())?;
    if kept.is_empty() {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("steps"),
            "the dataset has no static or rate steps to correct",
        ));
    }
    let procedure = Procedure {
        name: format!("{}-corrected", ds.procedure.name),
        description: format!(
            "{} (corrected with {})",
            ds.procedure.description,
            calibration_path.display()
        ),
        steps: kept,
        free: None,
    };
    let proc_text = toml::to_string(&procedure)
        .map_err(|e| Error::Computation(format!("cannot write the procedure: {e}")))?;
    let m = &ds.manifest;
    let manifest = Manifest {
        format_version: crate::dataset::manifest::FORMAT_VERSION,
        imu: format!("{} (corrected)", m.imu),
        imu_grade: m.imu_grade.clone(),
        tolerances: m.tolerances.clone(),
        serial: m.serial.clone(),
        model: m.model.clone(),
        lot: m.lot.clone(),
        conditions: m.conditions.clone(),
        site: SiteSpec {
            name: m.site.name.clone(),
            latitude: ds.reference_latitude_rad.map(|l| fixed(l.to_degrees(), 12)),
            height_m: m.site.height_m,
            gravity_m_s2: Some(ds.site.gravity_m_s2),
        },
        procedure: ProcedureRef {
            name: None,
            path: Some("procedure.toml".into()),
            up: None,
        },
        gyro: ChannelSpec {
            output: OutputKind::Rate,
            unit: "rad/s".into(),
            columns: Vec::new(),
            counts_scale: None,
            counts_offset: None,
            file: None,
            time_column: None,
            delimiter: None,
            header: None,
            skip_lines: None,
            absent: m.gyro.absent,
            saturation: None,
        },
        accel: ChannelSpec {
            output: OutputKind::Rate,
            unit: "m/s2".into(),
            columns: Vec::new(),
            counts_scale: None,
            counts_offset: None,
            file: None,
            time_column: None,
            delimiter: None,
            header: None,
            skip_lines: None,
            absent: false,
            saturation: None,
        },
        samples: SamplesSpec {
            rate_hz: None,
            time_column: None,
            header: None,
            label_column: None,
            delimiter: None,
            skip_lines: None,
            format: None,
            topic: None,
            time: None,
            record: None,
            byte_order: None,
            skip_bytes: None,
            layout: Layout::Averages,
            file: Some("averages.csv".into()),
            segmentation: None,
        },
        detect: None,
        steps: Vec::new(),
    };
    // One comment line whatever the paths hold (escaped).
    let header = format!(
        "# Corrected by strapcal apply with {} (model {}, calibration dataset {}) from {} (fingerprint {}).\n",
        calibration_path.display().to_string().escape_debug(),
        cal.model,
        cal.dataset_fingerprint,
        ds.manifest_path.display().to_string().escape_debug(),
        ds.fingerprint
    );
    let manifest_text = format!("{header}{}", manifest.to_toml_string()?);
    Ok(CorrectedDataset {
        files: vec![
            ("procedure.toml".into(), proc_text.into_bytes()),
            ("averages.csv".into(), csv.into_bytes()),
            ("dataset.toml".into(), manifest_text.into_bytes()),
        ],
        procedure,
        skipped,
    })
}

/// Per-sample correction of a sample log (what `apply` writes): the
/// inverses `(I + M)⁻¹` computed once, then for each sample
/// `f = (I + M_a)⁻¹(f̃ − b_a)`, `ω = (I + M_g)⁻¹(ω̃ − b_g − G_g f)`. Increment
/// samples (angle rad, velocity m/s over `dt_s`) are corrected as the rates
/// `increment / dt` and scaled back. SI.
#[derive(Debug, Clone)]
pub struct SampleCorrector {
    errors: SensorErrors,
    inv_gyro: Matrix3<f64>,
    inv_accel: Matrix3<f64>,
    /// The gyro terms are applied (a calibration with gyro terms and a log
    /// with a gyro).
    correct_gyro: bool,
}

impl SampleCorrector {
    /// The corrector of `errors`; `correct_gyro = false` leaves the gyro
    /// values as they are (an accelerometer-only calibration, or a log
    /// without gyro).
    ///
    /// # Errors
    /// A singular `I + M`.
    pub fn new(errors: &SensorErrors, correct_gyro: bool) -> Result<SampleCorrector> {
        let singular =
            || Error::Computation("the calibration's scale matrix I + M is singular".into());
        Ok(SampleCorrector {
            inv_gyro: (Matrix3::identity() + errors.gyro.m)
                .try_inverse()
                .ok_or_else(singular)?,
            inv_accel: (Matrix3::identity() + errors.accel.m)
                .try_inverse()
                .ok_or_else(singular)?,
            errors: *errors,
            correct_gyro,
        })
    }

    /// `true` when the gyro correction needs the specific force of the same
    /// sample (a non-zero g-sensitivity).
    pub fn gyro_needs_accel(&self) -> bool {
        self.correct_gyro && self.errors.gyro_g_sensitivity != Matrix3::zeros()
    }

    /// Correct one sample of rates `[ωx ωy ωz fx fy fz]` (rad/s, m/s²) in
    /// place.
    #[inline]
    pub fn rates(&self, x: &mut [f64; 6]) {
        let f = self.inv_accel * (Vector3::new(x[3], x[4], x[5]) - self.errors.accel.bias);
        if self.correct_gyro {
            let w = self.inv_gyro
                * (Vector3::new(x[0], x[1], x[2])
                    - self.errors.gyro.bias
                    - self.errors.gyro_g_sensitivity * f);
            x[..3].copy_from_slice(w.as_slice());
        }
        x[3..].copy_from_slice(f.as_slice());
    }

    /// Correct one sample of increments `[Δθ (rad), Δv (m/s)]` over `dt_s`
    /// in place.
    #[inline]
    pub fn increments(&self, x: &mut [f64; 6], dt_s: f64) {
        for v in x.iter_mut() {
            *v /= dt_s;
        }
        self.rates(x);
        for v in x.iter_mut() {
            *v *= dt_s;
        }
    }
}

#[cfg(test)]
mod sample_tests {
    use super::*;

    fn errors() -> SensorErrors {
        let mut e = SensorErrors::zero();
        e.gyro.bias = Vector3::new(1e-4, -2e-4, 3e-5);
        e.gyro.m = Matrix3::new(1e-3, 2e-4, 0.0, -1e-4, -2e-3, 3e-4, 0.0, 1e-4, 5e-4);
        e.accel.bias = Vector3::new(0.02, -0.01, 0.03);
        e.accel.m = Matrix3::new(2e-3, 1e-4, -2e-4, 0.0, -1e-3, 1e-4, 3e-4, 0.0, 4e-4);
        e.gyro_g_sensitivity = Matrix3::from_diagonal(&Vector3::new(1e-6, 2e-6, -1e-6));
        e
    }

    #[test]
    fn per_sample_correction_is_the_averages_correction() {
        // The per-sample map is affine, so correcting samples and averaging
        // equals correcting the average (SensorErrors::correct).
        let e = errors();
        let c = SampleCorrector::new(&e, true).unwrap();
        let w = Vector3::new(1e-3, -5e-4, 7e-5);
        let f = Vector3::new(0.1, 9.7, -0.3);
        let mut x = [w.x, w.y, w.z, f.x, f.y, f.z];
        c.rates(&mut x);
        let (wc, fc) = e.correct(&w, &f).unwrap();
        for (a, b) in x.iter().zip(wc.iter().chain(fc.iter())) {
            assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} {b}");
        }
        // Increments over dt: the same as rates × dt.
        let dt = 0.01;
        let mut y = [w.x * dt, w.y * dt, w.z * dt, f.x * dt, f.y * dt, f.z * dt];
        c.increments(&mut y, dt);
        for (a, b) in y.iter().zip(x.iter()) {
            assert!((a - b * dt).abs() <= 1e-15, "{a} {}", b * dt);
        }
        // Without the gyro correction the gyro values stay.
        let c = SampleCorrector::new(&e, false).unwrap();
        let mut z = [w.x, w.y, w.z, f.x, f.y, f.z];
        c.rates(&mut z);
        assert_eq!(&z[..3], w.as_slice());
        assert!(!c.gyro_needs_accel());
    }
}
