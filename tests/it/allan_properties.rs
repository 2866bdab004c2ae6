//! Property tests of the Allan-deviation invariants: the cache-blocked,
//! parallel kernel equals the defining sum; the deviation is unchanged by
//! a constant offset and scales with the data; intervals contain the
//! estimate; identification never yields a non-finite number.

use proptest::prelude::*;
use strapcal::allan::identify::{identify, TermResult};
use strapcal::allan::{averaging_factors, oadev_many, oadev_series, CumulativeSum, TauGrid};

fn direct(y: &[f64], m: usize) -> Option<f64> {
    let mut theta = vec![0.0];
    for v in y {
        let last = *theta.last().unwrap();
        theta.push(last + v);
    }
    let l = theta.len();
    if l <= 2 * m {
        return None;
    }
    let s: f64 = (0..l - 2 * m)
        .map(|k| (theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k]).powi(2))
        .sum();
    Some((s / (2.0 * (m * m) as f64 * (l - 2 * m) as f64)).sqrt())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn blocked_kernel_equals_definition(
        y in prop::collection::vec(-1e3f64..1e3, 3..9000),
        extra in prop::collection::vec(1usize..5000, 0..4),
        threads in 1usize..4,
    ) {
        let mut cs = CumulativeSum::new();
        y.iter().for_each(|&v| cs.push(v));
        let mut f = averaging_factors(TauGrid::Octave, y.len());
        f.extend(extra);
        let r = oadev_many(&[cs.theta()], &f, threads, &|_| {});
        for (j, &m) in f.iter().enumerate() {
            match (r[0][j], direct(&y, m)) {
                (Some((a, n)), Some(b)) => {
                    prop_assert_eq!(n, y.len() + 1 - 2 * m);
                    prop_assert!((a - b).abs() <= 1e-9 * b.max(1e-300) + 1e-12, "m={} {} vs {}", m, a, b);
                }
                (None, None) => {}
                (a, b) => prop_assert!(false, "m={}: {:?} vs {:?}", m, a, b),
            }
        }
    }

    #[test]
    fn offset_invariance_and_scaling(
        y in prop::collection::vec(-1.0f64..1.0, 30..3000),
        offset in -100.0f64..100.0,
        scale in 0.001f64..1000.0,
    ) {
        let a = oadev_series(&y, 0.01, TauGrid::Octave, 0.683).unwrap();
        let shifted: Vec<f64> = y.iter().map(|v| v + offset).collect();
        let scaled: Vec<f64> = y.iter().map(|v| v * scale).collect();
        let b = oadev_series(&shifted, 0.01, TauGrid::Octave, 0.683).unwrap();
        let c = oadev_series(&scaled, 0.01, TauGrid::Octave, 0.683).unwrap();
        for ((p, q), r) in a.points.iter().zip(&b.points).zip(&c.points) {
            let tol = 1e-9 * p.adev + 1e-12;
            prop_assert!((p.adev - q.adev).abs() <= tol + 1e-13 * offset.abs());
            prop_assert!((p.adev * scale - r.adev).abs() <= 1e-9 * r.adev + 1e-12);
            prop_assert!(p.ci_low <= p.adev && p.adev <= p.ci_high);
            prop_assert!(p.ci_low.is_finite() && p.ci_high.is_finite() && p.edf >= 1.0);
        }
    }

    #[test]
    fn identification_is_always_finite(
        y in prop::collection::vec(-1.0f64..1.0, 3..4000),
        grid in prop_oneof![Just(TauGrid::Octave), Just(TauGrid::Decade), Just(TauGrid::PerDecade(7))],
    ) {
        let c = oadev_series(&y, 0.005, grid, 0.9).unwrap();
        let t = identify(&c);
        for (_, r) in &t.terms {
            match r {
                TermResult::Identified(i) => {
                    prop_assert!(i.value.is_finite() && i.value > 0.0);
                    prop_assert!(i.ci_low.is_finite() && i.ci_high.is_finite());
                    prop_assert!(i.ci_low <= i.value && i.value <= i.ci_high);
                    prop_assert!(i.tau_max_s / i.tau_min_s >= 4.0 - 1e-9);
                }
                TermResult::NotIdentified(why) => prop_assert!(!why.is_empty()),
            }
        }
    }
}
