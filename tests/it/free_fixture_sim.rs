//! The free fixture on simulated hand-held sessions
//! (`strapcal::simulate::handheld`: random attitudes, smooth motions
//! between them, consumer and industrial MEMS presets): every determined
//! parameter within 3σ of the truth and 68 ± 7 % within 1σ over 200
//! sessions per preset.
//!
//! The truth and the session builder are in `tests/it/handheld_support`.

use crate::handheld_support::{cfg, expected, input_of};
use strapcal::calibrate::free::fixture::{calibrate_free, FreeOptions};

/// z-scores of every determined parameter of one session.
fn z_scores(preset: &str, seed: u64, g_sensitivity: bool) -> Vec<(String, f64)> {
    let n = 20 + (seed as usize * 7) % 21; // 20 … 40 positions
    let c = cfg(preset, seed, n);
    let (input, truth) = input_of(&c);
    let opts = FreeOptions {
        latitude_rad: Some(c.latitude_rad),
        g_sensitivity,
        ..FreeOptions::default()
    };
    let cal = calibrate_free(&input, &opts).unwrap();
    let exp = expected(&truth);
    cal.estimates
        .iter()
        .enumerate()
        .filter(|(_, e)| e.observable)
        .map(|(i, e)| (i, (&e.name, e.value)))
        .map(|(i, (name, v))| {
            let want = exp
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("no truth for {name}"))
                .1;
            let s = cal.covariance[(i, i)].sqrt();
            (name.clone(), (v - want) / s)
        })
        .collect()
}

fn coverage(preset: &str, g_sensitivity: bool) {
    let mut all = Vec::new();
    let want = if g_sensitivity { 30 } else { 21 };
    for seed in 0..200 {
        let z = z_scores(preset, seed, g_sensitivity);
        assert_eq!(
            z.len(),
            want,
            "{preset} seed {seed}: {} determined",
            z.len()
        );
        all.extend(z.into_iter().map(|(n, z)| (seed, n, z)));
    }
    let within1 = all.iter().filter(|(_, _, z)| z.abs() <= 1.0).count() as f64 / all.len() as f64;
    let beyond3: Vec<_> = all.iter().filter(|(_, _, z)| z.abs() > 3.0).collect();
    // Per parameter family, for the message.
    let mut fam = std::collections::BTreeMap::<String, (usize, usize)>::new();
    for (_, n, z) in &all {
        let k = n.rsplit_once('.').unwrap().0.to_string();
        let e = fam.entry(k).or_default();
        e.0 += usize::from(z.abs() <= 1.0);
        e.1 += 1;
    }
    eprintln!(
        "{preset}: {:.1} % within 1σ; {} beyond 3σ of {}; by family {:?}",
        100.0 * within1,
        beyond3.len(),
        all.len(),
        fam.iter()
            .map(|(k, (a, b))| format!("{k} {:.0}%", 100.0 * *a as f64 / *b as f64))
            .collect::<Vec<_>>()
    );
    assert!((0.61..=0.75).contains(&within1), "{preset}: {within1}");
    // 3σ: two-sided 0.27 % of the values (11 of 4200) expected; allow twice
    // that plus 5 for the Poisson spread.
    let allowed = (all.len() as f64 * 0.0027 * 2.0).ceil() as usize + 5;
    assert!(
        beyond3.len() <= allowed,
        "{preset}: {} beyond 3σ: {:?}",
        beyond3.len(),
        &beyond3[..beyond3.len().min(10)]
    );
}

/// Consumer MEMS gyros have a g-sensitivity of 0.1 °/s/g (the preset's
/// 1σ): during a 3 s motion it turns the predicted direction by up to
/// 5 mrad, ten times the noise, so the fit needs `--g-sensitivity` here.
#[test]
fn consumer_mems_sessions_are_covered_honestly() {
    coverage("consumer-mems", true);
}

/// The industrial preset's 1 °/h/g is below its noise: fitted without it.
#[test]
fn industrial_mems_sessions_are_covered_honestly() {
    coverage("industrial-mems", false);
}
