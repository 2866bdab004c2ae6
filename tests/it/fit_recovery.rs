//! The fit recovers known errors from synthetic step averages (exact
//! expected means from the model + Gaussian noise of the stated SEM; no
//! time series — fast and independent of the simulator), and its σ are
//! honest.

use crate::calibrate_support::*;
use strapcal::calibrate::model::{ModelKind, ModelOptions};
use strapcal::calibrate::{calibrate, CalibrationOptions};

fn opts(kind: ModelKind) -> CalibrationOptions {
    CalibrationOptions {
        model: ModelOptions {
            kind,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn bias_scale_within_three_sigma_and_converged() {
    let p = tumble24_rate_turns();
    let truth = mems_truth(false);
    let avgs = synth(&p, kyiv(), &truth, MEMS_SEMS, 7);
    let cal = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::BiasScale)).unwrap();
    assert!(
        cal.statistics.status.starts_with("converged"),
        "{}",
        cal.statistics.status
    );
    assert_eq!(cal.observability.rank, cal.observability.n_params);
    let t = cal.model.encode(&truth);
    for (j, e) in cal.parameters.iter().enumerate() {
        assert!(e.observable, "{}", e.name);
        let s = e.sigma.unwrap();
        assert!(
            (e.value - t[j]).abs() <= 3.0 * s,
            "{}: {} vs truth {} (σ {s})",
            e.name,
            e.value,
            t[j]
        );
    }
}

#[test]
fn full_model_recovers_cross_axis_terms_within_three_sigma() {
    let p = tumble24_rate_turns();
    let truth = mems_truth(true);
    let avgs = synth(&p, kyiv(), &truth, MEMS_SEMS, 11);
    let cal = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::Full)).unwrap();
    let t = cal.model.encode(&truth);
    let mut checked = 0;
    for (j, e) in cal.parameters.iter().enumerate() {
        let s = e.sigma.unwrap();
        assert!(
            (e.value - t[j]).abs() <= 3.0 * s,
            "{}: {} vs truth {} (σ {s})",
            e.name,
            e.value,
            t[j]
        );
        if e.name.contains(".cross.") {
            checked += 1;
        }
    }
    assert_eq!(checked, 12);
}

#[test]
fn sigmas_are_honest_over_200_seeds() {
    // Fraction of |estimate − truth| ≤ 1σ over 200 seeds × 17 parameters:
    // 68.3 % expected; acceptance 68 % ± 7 %.
    let p = tumble24_rate_turns();
    let truth = mems_truth(false);
    let (mut inside, mut total) = (0usize, 0usize);
    for seed in 0..200 {
        let avgs = synth(&p, kyiv(), &truth, MEMS_SEMS, 1000 + seed);
        let cal = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::BiasScale)).unwrap();
        let t = cal.model.encode(&truth);
        for (j, e) in cal.parameters.iter().enumerate() {
            total += 1;
            if (e.value - t[j]).abs() <= e.sigma.unwrap() {
                inside += 1;
            }
        }
    }
    let frac = inside as f64 / total as f64;
    assert!((frac - 0.68).abs() <= 0.07, "fraction within 1σ: {frac}");
}

#[test]
fn large_errors_converge_from_the_closed_form_start() {
    // Raw-count-like scale (×200 accel, ×50 gyro) and a 0.6 deg/s gyro bias.
    let p = tumble24_rate_turns();
    let mut truth = mems_truth(false);
    truth.errors.gyro.bias[0] = 0.6f64.to_radians();
    for i in 0..3 {
        truth.errors.accel.m[(i, i)] = 200.0 + i as f64;
        truth.errors.gyro.m[(i, i)] = 50.0 - i as f64;
        truth.errors.accel.bias[i] = 30.0 * (i as f64 - 1.0);
    }
    let avgs = synth(&p, kyiv(), &truth, MEMS_SEMS, 3);
    let cal = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::BiasScale)).unwrap();
    assert!(
        cal.statistics.status.starts_with("converged"),
        "{}",
        cal.statistics.status
    );
    let t = cal.model.encode(&truth);
    for (j, e) in cal.parameters.iter().enumerate() {
        let s = e.sigma.unwrap();
        assert!(
            (e.value - t[j]).abs() <= 4.0 * s,
            "{}: {} vs {} (σ {s})",
            e.name,
            e.value,
            t[j]
        );
    }
}

#[test]
fn a_fit_that_cannot_converge_is_an_error_with_the_status() {
    let p = tumble24();
    let truth = mems_truth(false);
    let avgs = synth(&p, kyiv(), &truth, MEMS_SEMS, 5);
    let o = CalibrationOptions {
        max_iters: 1,
        ..opts(ModelKind::BiasScale)
    };
    let e = calibrate(&p, kyiv(), &avgs, &o).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("did not converge") && msg.contains("Maximum number of iterations"),
        "{msg}"
    );
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn single_position_dataset_is_rejected() {
    let p = procedure("one", vec![stat("a", "+z", 0.0)]);
    let avgs = synth(&p, kyiv(), &mems_truth(false), MEMS_SEMS, 5);
    let e = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::BiasScale)).unwrap_err();
    assert!(e.to_string().contains("at least two"), "{e}");
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn procedure_dataset_mismatch_is_rejected() {
    let p = tumble24();
    let mut avgs = synth(&p, kyiv(), &mems_truth(false), MEMS_SEMS, 5);
    avgs[3].label = "no such step".into();
    let e = calibrate(&p, kyiv(), &avgs, &opts(ModelKind::BiasScale)).unwrap_err();
    assert!(e.to_string().contains("does not define"), "{e}");
    assert_eq!(e.exit_code(), 2);
}
