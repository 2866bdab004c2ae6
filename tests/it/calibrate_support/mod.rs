//! Shared helpers of the calibration tests: procedures built in code and
//! step averages generated from the model with known errors plus Gaussian
//! noise of the stated SEM (exact expected means + noise, no time series).

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use strapcal::calibrate::model::{Model, ModelOptions, ModelState, ModelStep};
use strapcal::dataset::procedure::{Procedure, Step};
use strapcal::geo::earth::Site;
use strapcal::geo::frames::{Axis, Face};
use strapcal::sensor::average::StepAverage;
use strapcal::sensor::errors::{SensorErrors, TriadErrors};

pub fn face(s: &str) -> Face {
    s.parse().unwrap()
}

pub fn stat(label: &str, f: &str, table_deg: f64) -> Step {
    Step::Static {
        label: label.into(),
        face: face(f),
        table_deg,
        dwell_s: None,
    }
}

pub fn procedure(name: &str, steps: Vec<Step>) -> Procedure {
    Procedure {
        name: name.into(),
        description: String::new(),
        steps,
        free: None,
    }
}

/// 12 × 30° heading sweep with `f` up.
pub fn sweep(f: &str) -> Vec<Step> {
    (0..12)
        .map(|k| stat(&format!("{f} {:03}", 30 * k), f, 30.0 * k as f64))
        .collect()
}

pub fn six_position() -> Procedure {
    procedure(
        "six-position",
        ["+x", "-x", "+y", "-y", "+z", "-z"]
            .iter()
            .map(|f| stat(f, f, 0.0))
            .collect(),
    )
}

pub fn tumble24() -> Procedure {
    let mut steps = Vec::new();
    for f in ["+x", "-x", "+y", "-y", "+z", "-z"] {
        for h in [0.0, 90.0, 180.0, 270.0] {
            steps.push(stat(&format!("{f} {h:03}"), f, h));
        }
    }
    procedure("tumble-24", steps)
}

/// Tumble-24 plus ±rate segments about each axis and ±360° turns.
pub fn tumble24_rate_turns() -> Procedure {
    let mut p = tumble24();
    for f in ["+x", "+y", "+z"] {
        for r in [100.0, -100.0] {
            p.steps.push(Step::Rate {
                label: format!("rate {f} {r}"),
                face: face(f),
                rate_deg_s: r,
                duration_s: Some(36.0),
            });
        }
    }
    // Horizontal-axis turns (a two-axis table or hand turns) and turns
    // about the vertical face axis (table rotations).
    for (f, a) in [("+z", Axis::X), ("-y", Axis::Z)] {
        p.steps.push(Step::Turn {
            label: format!("turn {f} about {}", a.name()),
            face: face(f),
            table_deg: 30.0,
            axis: a,
            angle_deg: 270.0,
            duration_s: Some(10.0),
        });
    }
    for (f, a) in [("+x", Axis::X), ("+y", Axis::Y), ("+z", Axis::Z)] {
        p.steps.push(Step::Turn {
            label: format!("turn {f}"),
            face: face(f),
            table_deg: 0.0,
            axis: a,
            angle_deg: -360.0,
            duration_s: Some(10.0),
        });
    }
    p
}

pub fn kyiv() -> Site {
    Site::with_normal_gravity(50.45f64.to_radians(), 0.0)
}

/// Industrial-MEMS-like errors (biases ~0.5 deg/h and ~1 mg, scales ~500 ppm).
pub fn mems_truth(cross: bool) -> ModelState {
    let dh = strapcal::geo::units::RAD_S_PER_DEG_H;
    let mut g = Matrix3::from_diagonal(&Vector3::new(5e-4, -3e-4, 4e-4));
    let mut a = Matrix3::from_diagonal(&Vector3::new(-2e-4, 6e-4, 3e-4));
    if cross {
        g += Matrix3::new(0.0, 2e-4, -1e-4, 1.5e-4, 0.0, 3e-4, -2e-4, 1e-4, 0.0);
        a += Matrix3::new(0.0, 1e-4, -2e-4, 2e-4, 0.0, 1.5e-4, -1e-4, 2.5e-4, 0.0);
    }
    ModelState {
        errors: SensorErrors {
            gyro: TriadErrors {
                bias: Vector3::new(0.5, -0.7, 0.3) * dh,
                m: g,
            },
            accel: TriadErrors {
                bias: Vector3::new(0.01, -0.02, 0.015),
                m: a,
            },
            gyro_g_sensitivity: Matrix3::zeros(),
        },
        tilt_rad: [2e-4, -1e-4],
        heading_offset_rad: 3e-3,
        mount_rad: [1e-4, 2e-4],
        latitude_rad: kyiv().latitude_rad,
    }
}

#[derive(Clone, Copy)]
pub struct Sems {
    pub gyro: f64,
    pub accel: f64,
    pub angle: f64,
}

/// MEMS-like SEMs: 100 s dwell of 0.1 deg/√h ARW → ~1.7e-7 rad/s; accel
/// 0.05 mg/√Hz over 100 s → ~5e-5 m/s².
pub const MEMS_SEMS: Sems = Sems {
    gyro: 1.7e-7,
    accel: 5e-5,
    angle: 2e-5,
};

/// Step averages of `procedure` for an IMU with `truth`, plus Gaussian
/// noise of the given SEMs (seeded); turns last 10 s.
pub fn synth(
    procedure: &Procedure,
    site: Site,
    truth: &ModelState,
    sems: Sems,
    seed: u64,
) -> Vec<StepAverage> {
    let steps: Vec<ModelStep> = procedure
        .steps
        .iter()
        .map(|s| ModelStep::from_step(s, 10.0))
        .collect();
    let labels = procedure
        .steps
        .iter()
        .map(|s| s.label().to_string())
        .collect();
    let model = Model::new(ModelOptions::default(), steps, labels, site);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(0.0, 1.0).unwrap();
    let mut out = model.synthesize(truth);
    for a in &mut out {
        if let Some(th) = a.integrated_angle_rad.as_mut() {
            for i in 0..3 {
                th[i] += sems.angle * n.sample(&mut rng);
            }
            a.integrated_angle_sem_rad = Some(Vector3::repeat(sems.angle));
            a.omega_sem_rad_s = Some(Vector3::repeat(sems.gyro));
            a.f_sem_m_s2 = Some(Vector3::repeat(sems.accel));
        } else {
            for i in 0..3 {
                a.omega_rad_s[i] += sems.gyro * n.sample(&mut rng);
                a.f_m_s2[i] += sems.accel * n.sample(&mut rng);
            }
            a.omega_sem_rad_s = Some(Vector3::repeat(sems.gyro));
            a.f_sem_m_s2 = Some(Vector3::repeat(sems.accel));
            a.duration_s = 100.0;
        }
    }
    out
}
