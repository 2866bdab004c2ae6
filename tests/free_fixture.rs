//! `calibrate --fixture free` end to end on real recordings: imu_tk's
//! Xsens session (Tedaldi et al. 2014) and imucal's Ferraris sessions.

mod external;

use external::external;
use std::path::Path;
use strapcal::calibrate::free::fixture::{
    calibrate_free, input_from_dataset, read_motions, FreeOptions,
};
use strapcal::dataset::{load, LoadOptions};

fn xsens() -> Option<std::path::PathBuf> {
    external("imutk_xsens")?;
    Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers/imutk_xsens"))
}

#[test]
fn xsens_explore() {
    let Some(m) = xsens() else { return };
    let ds = load(&m, &LoadOptions::default()).unwrap();
    let mut input = input_from_dataset(&ds).unwrap();
    read_motions(&ds, &mut input, &|_, _| {}).unwrap();
    eprintln!(
        "positions {} motions {} turns {}",
        input.positions.len(),
        input.motions.len(),
        input.turns.len()
    );
    for h in [false, true] {
        let cal = calibrate_free(
            &input,
            &FreeOptions {
                holdout: h,
                ..FreeOptions::default()
            },
        )
        .unwrap();
        let g = cal.gyro.as_ref().unwrap();
        let rms = (g.motion_errors_rad.iter().map(|x| x * x).sum::<f64>()
            / g.motion_errors_rad.len() as f64)
            .sqrt();
        eprintln!(
            "holdout {h}: accel rms {:.4} mm/s2, motion rms {:.4} deg, chi2 {} dof {} floor {:.3e}",
            cal.accel.rms_m_s2 * 1e3,
            rms.to_degrees(),
            g.chi2,
            g.dof,
            g.motion_floor_rad
        );
        eprintln!("delta {:?}", g.delta);
        eprintln!("bias {:?}", cal.gyro_bias);
        if let Some(ho) = &cal.holdout {
            eprintln!(
                "holdout {:?} {:?} {:?}",
                ho.test_norm_rms_m_s2,
                ho.test_motion_rms_rad.map(f64::to_degrees),
                ho.train_motion_rms_rad.map(f64::to_degrees)
            );
        }
    }
}
