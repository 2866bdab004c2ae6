//! The qualification prediction against Monte Carlo with the simulator:
//! the predicted latitude σ (one position, and the mean over a heading
//! sweep) must be within 20 % of the spread of 200 simulated sessions, for
//! a navigation-grade and an industrial-MEMS preset. The simulator is an
//! independent implementation of the noise processes (sample by sample);
//! the prediction is closed-form covariance algebra.

use std::path::Path;
use strapcal::dataset::procedure::resolve;
use strapcal::latitude::estimate::{estimate, Estimator, Gravity, LatitudeOptions};
use strapcal::qualify::{latitude_sigma, positions};
use strapcal::sensor::errors::SensorErrors;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::{simulate_session, SimConfig};

const RUNS: u64 = 200;

fn spread(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

fn check(preset: &str, dwell_s: f64, rate_hz: f64) {
    let sweep = resolve("heading-sweep-30", Path::new(".")).unwrap();
    let mut imu = ImuPreset::builtin(preset).unwrap().draw_instance(1);
    // Constant errors are the same in every session and do not spread the
    // latitude; zero them so the prediction is linearised at the truth.
    imu.errors = SensorErrors::zero();
    let lat = 45f64.to_radians();
    for est in [Estimator::Nominal, Estimator::Normalized] {
        let mut single = Vec::new();
        let mut mean = Vec::new();
        let mut g = 0.0;
        for seed in 0..RUNS {
            let mut cfg = SimConfig::new(sweep.clone(), imu.clone(), lat, 1000 + seed);
            cfg.dwell_s = Some(dwell_s);
            cfg.rate_hz = rate_hz;
            g = cfg.gravity();
            let s = simulate_session(&cfg).unwrap();
            let opts = LatitudeOptions {
                estimator: est,
                gravity: Gravity::Fixed(g),
                ..LatitudeOptions::paper()
            };
            let lats: Vec<f64> = s
                .averages
                .iter()
                .map(|a| {
                    estimate(&a.omega_rad_s, &a.f_m_s2, &opts)
                        .unwrap()
                        .latitude_rad
                })
                .collect();
            single.push(lats[0]);
            mean.push(lats.iter().sum::<f64>() / lats.len() as f64);
        }
        let _ = g;
        // Steps follow each other without a gap in the simulator.
        let (pm, ps) = latitude_sigma(
            &imu.noise,
            &positions(&sweep, false),
            lat,
            est,
            dwell_s,
            0.0,
        )
        .unwrap();
        let (ms, mm) = (spread(&single), spread(&mean));
        assert!(
            (ps.total_rad / ms - 1.0).abs() < 0.2,
            "{preset} {est:?} one position: predicted {:.4}′, Monte Carlo {:.4}′",
            ps.total_rad.to_degrees() * 60.0,
            ms.to_degrees() * 60.0
        );
        assert!(
            (pm.total_rad / mm - 1.0).abs() < 0.2,
            "{preset} {est:?} sweep mean: predicted {:.4}′, Monte Carlo {:.4}′",
            pm.total_rad.to_degrees() * 60.0,
            mm.to_degrees() * 60.0
        );
        eprintln!(
            "{preset} {est:?}: one position predicted {:.4}′ / MC {:.4}′; sweep mean predicted {:.4}′ / MC {:.4}′",
            ps.total_rad.to_degrees() * 60.0,
            ms.to_degrees() * 60.0,
            pm.total_rad.to_degrees() * 60.0,
            mm.to_degrees() * 60.0
        );
    }
}

#[test]
fn navigation_grade_prediction_matches_monte_carlo() {
    check("nav-rlg", 120.0, 5.0);
}

#[test]
fn industrial_mems_prediction_matches_monte_carlo() {
    check("industrial-mems", 300.0, 5.0);
}
