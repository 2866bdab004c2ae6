//! The calibration model: analytic Jacobian against finite differences,
//! and the observability table of the method (`docs/method.md`).

use crate::calibrate_support::*;
use nalgebra::DVector;
use strapcal::calibrate::model::{LatitudeMode, Model, ModelKind, ModelOptions};
use strapcal::calibrate::observability::structure;
use strapcal::dataset::procedure::Procedure;

fn model_for(
    p: &Procedure,
    opts: ModelOptions,
) -> (Model, Vec<strapcal::calibrate::model::Observation>) {
    let truth = mems_truth(true);
    let avgs = synth(p, kyiv(), &truth, MEMS_SEMS, 1);
    Model::from_averages(opts, p, kyiv(), &avgs, &Default::default()).unwrap()
}

#[test]
fn analytic_jacobian_matches_finite_differences() {
    // Every parameter kind, every step kind (static, rate, turn), at a
    // state with non-zero errors and attitudes (central differences, step
    // 1e-6 of a typical magnitude; tolerance 1e-6 relative to the column).
    let p = tumble24_rate_turns();
    let opts = ModelOptions {
        kind: ModelKind::Full,
        g_sensitivity: true,
        latitude: LatitudeMode::Free,
    };
    let (model, obs) = model_for(&p, opts);
    let mut theta = model.encode(&mems_truth(true));
    // Exaggerate the nuisance angles so that their second-order effects show.
    for (j, name) in model.names().iter().enumerate() {
        if name.starts_with("table.") || name.starts_with("mount.") {
            theta[j] = 0.01 * (j as f64 + 1.0);
        }
        if name.starts_with("gyro.g_sensitivity") {
            theta[j] = 1e-6 * (j as f64 - 30.0);
        }
    }
    let (_, jac) = model.predict(&theta, &obs);
    for j in 0..model.n_params() {
        // Steps balance truncation (h²) against round-off on outputs as large
        // as a turn's 2π rad.
        let h = if model.names()[j] == "site.latitude" {
            1e-4
        } else if model.names()[j].starts_with("table") || model.names()[j].starts_with("mount") {
            1e-6
        } else {
            1e-7
        };
        let mut tp = theta.clone();
        let mut tm = theta.clone();
        tp[j] += h;
        tm[j] -= h;
        let (pp, _) = model.predict(&tp, &obs);
        let (pm, _) = model.predict(&tm, &obs);
        let fd: DVector<f64> = (pp - pm) / (2.0 * h);
        let col = jac.column(j);
        let scale = col.amax().max(fd.amax()).max(1e-30);
        let diff = (&fd - col).amax();
        if diff > 1e-6 * scale {
            let r = (&fd - col).iamax();
            eprintln!("row {r} obs {:?} fd {} an {}", obs[r], fd[r], col[r]);
        }
        assert!(
            diff <= 1e-6 * scale,
            "{}: |fd − analytic| = {diff:e}, scale {scale:e}",
            model.names()[j]
        );
    }
}

fn rank_of(p: &Procedure, kind: ModelKind) -> (usize, usize) {
    let opts = ModelOptions {
        kind,
        ..Default::default()
    };
    let (model, obs) = model_for(p, opts);
    let s = structure(&model, &obs, &model.prior());
    (s.rank, model.n_params())
}

#[test]
fn observability_table_of_the_method_notes() {
    // `docs/method.md`, "What a procedure can observe",
    // reproduced independently by tests/reference/observability_ranks.py
    // (output in observability_ranks.txt).
    let sweep1 = procedure("sweep", sweep("+y"));
    let mut flip = sweep("+y");
    flip.extend(sweep("-y"));
    let flip = procedure("sweep-flip", flip);
    let cases = [
        (sweep1, (13, 17), (14, 29)),
        (flip, (15, 17), (22, 29)),
        (six_position(), (15, 17), (27, 29)),
        (tumble24(), (17, 17), (29, 29)),
    ];
    for (p, bs, full) in cases {
        assert_eq!(
            rank_of(&p, ModelKind::BiasScale),
            bs,
            "{} bias-scale",
            p.name
        );
        assert_eq!(rank_of(&p, ModelKind::Full), full, "{} full", p.name);
    }
}

fn one_face_structure(flip: bool) -> (Model, strapcal::calibrate::observability::Structure) {
    let mut steps = sweep("+y");
    if flip {
        steps.extend(sweep("-y"));
    }
    let p = procedure("sweep", steps);
    let (model, obs) = model_for(&p, ModelOptions::default());
    let s = structure(&model, &obs, &model.prior());
    (model, s)
}

fn partners(s: &strapcal::calibrate::observability::Structure, held: &str) -> Vec<String> {
    s.combinations
        .iter()
        .find(|c| c.held == held)
        .map(|c| c.partners.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_else(|| panic!("{held} is not held; combinations: {:?}", s.combinations))
}

#[test]
fn one_face_sweep_vertical_gyro_bias_and_scale_are_one_combination() {
    // Method notes: on a one-face heading sweep the vertical gyro bias and
    // scale are indistinguishable (+y up: body y is vertical). A change δ
    // of the scale looks like a bias change Ω sin φ · δ.
    let (model, s) = one_face_structure(false);
    assert_eq!(
        partners(&s, "gyro.scale.y"),
        vec!["gyro.bias.y".to_string()]
    );
    let c = s
        .combinations
        .iter()
        .find(|c| c.held == "gyro.scale.y")
        .unwrap();
    let expect = strapcal::geo::earth::EARTH_RATE_RAD_S * model.site.latitude_rad.sin();
    assert!(
        (c.partners[0].1 - expect).abs() < 1e-6 * expect,
        "{} vs {expect}",
        c.partners[0].1
    );
}

#[test]
fn one_face_sweep_vertical_accel_bias_and_scale_are_one_combination() {
    let (model, s) = one_face_structure(false);
    assert_eq!(
        partners(&s, "accel.scale.y"),
        vec!["accel.bias.y".to_string()]
    );
    let c = s
        .combinations
        .iter()
        .find(|c| c.held == "accel.scale.y")
        .unwrap();
    // δs looks like a bias change γ δs.
    assert!((c.partners[0].1 - model.site.gravity_m_s2).abs() < 1e-6);
}

#[test]
fn one_face_sweep_horizontal_accel_scales_are_not_excited() {
    let (_, s) = one_face_structure(false);
    for n in ["accel.scale.x", "accel.scale.z"] {
        assert!(partners(&s, n).is_empty(), "{n}");
    }
    assert_eq!(s.held.len(), 4);
}

#[test]
fn flipping_the_sweep_makes_the_vertical_biases_observable() {
    // Method notes: sweep + inverted sweep, rank 15, only the horizontal
    // accel scales stay unobservable.
    let (model, s) = one_face_structure(true);
    let held: Vec<String> = s.held.iter().map(|&j| model.params[j].name()).collect();
    assert_eq!(
        held,
        vec!["accel.scale.x".to_string(), "accel.scale.z".to_string()]
    );
    assert!(s.absorbing.is_empty());
}

#[test]
fn residuals_match_the_weighted_residuals() {
    let p = tumble24_rate_turns();
    let (model, obs) = model_for(
        &p,
        ModelOptions {
            kind: ModelKind::Full,
            ..Default::default()
        },
    );
    let theta = model.encode(&mems_truth(true)) * 1.5;
    let (r, _) = model.weighted(&theta, &obs);
    assert!((model.residuals(&theta, &obs) - r).amax() == 0.0);
}
