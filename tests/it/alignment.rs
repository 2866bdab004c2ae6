//! Coarse alignment recovers the attitude that generated error-free vectors
//! (eqs. 2.1–2.5), for every mounting face.

use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::PI;
use strapcal::geo::earth::EARTH_RATE_RAD_S;
use strapcal::geo::frames::{paper_c, Face};
use strapcal::latitude::alignment::align;

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]
    #[test]
    fn recovers_heading_pitch_roll(
        face_i in 0usize..6,
        heading in 0.0f64..(2.0 * PI),
        pitch in -1.3f64..1.3,
        roll in -1.3f64..1.3,
        lat_deg in -80.0f64..80.0,
    ) {
        let face = Face::ALL[face_i];
        let lat = lat_deg.to_radians();
        // Platform attitude from the paper's C with ψ = −heading; body = face.
        let c_pn = paper_c(-heading, pitch, roll);
        let c_bn = face.r_pb().transpose() * c_pn;
        let w = c_bn * Vector3::new(0.0, EARTH_RATE_RAD_S * lat.cos(), EARTH_RATE_RAD_S * lat.sin());
        let f = c_bn * Vector3::new(0.0, 0.0, 9.81);
        let a = align(&w, &f, Some(face)).unwrap();
        prop_assert!((a.c_bn - c_bn).norm() < 1e-9);
        prop_assert!(wrap(a.heading_rad - heading).abs() < 1e-8, "heading {} vs {}", a.heading_rad, heading);
        prop_assert!((a.pitch_rad - pitch).abs() < 1e-8);
        prop_assert!(wrap(a.roll_rad - roll).abs() < 1e-8);
        // With small tilts the automatic face is the true one.
        if pitch.abs() < 0.6 && roll.abs() < 0.6 {
            prop_assert_eq!(align(&w, &f, None).unwrap().face, face);
        }
    }
}

#[test]
fn paper_imu_is_gimbal_locked_in_body_angles() {
    // The paper's IMU has +y up: θ ≈ 90° in eq. (2.1), so the body-frame
    // ψ and γ are not separately defined; the +y face's angles are.
    let d = PI / 180.0 / 3600.0;
    let w = Vector3::new(9.426, 11.663, -1.055) * d;
    let f = Vector3::new(-0.0437, 9.8117, -0.0070);
    let a = align(&w, &f, None).unwrap();
    assert_eq!(a.face.to_string(), "+y");
    assert!(a.paper_psi_theta_gamma_rad[1].to_degrees() > 89.0);
    // Level to within the accelerometer components: pitch ≈ atan(f_z… ) small.
    assert!(a.pitch_rad.abs() < 0.01 && a.roll_rad.abs() < 0.01);
}

#[test]
fn parallel_vectors_are_an_error_not_nan() {
    let f = Vector3::new(0.0, 0.0, 9.81);
    let w = Vector3::new(0.0, 0.0, 7e-5);
    assert!(align(&w, &f, None).is_err());
}
