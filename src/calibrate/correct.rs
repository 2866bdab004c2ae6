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
        site: SiteSpec {
            name: m.site.name.clone(),
            latitude: ds
                .reference_latitude_rad
                .map(|l| format!("{:.12}", l.to_degrees())),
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
            absent: false,
            saturation: None,
        },
        samples: SamplesSpec {
            rate_hz: None,
            time_column: None,
            header: None,
            label_column: None,
            delimiter: None,
            layout: Layout::Averages,
            file: Some("averages.csv".into()),
            segmentation: None,
        },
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
