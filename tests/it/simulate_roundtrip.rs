//! Simulate → write → `dataset::load`: the ingest of a simulated dataset
//! gives back the simulator's in-memory averages (to the 10 printed digits),
//! for rate and increment output, static, rate and turn steps.

use std::path::Path;
use strapcal::dataset::manifest::OutputKind;
use strapcal::dataset::procedure::resolve;
use strapcal::dataset::{load, LoadOptions};
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::{write_dataset, SimConfig};

#[test]
fn ingest_returns_the_simulated_averages() {
    let tmp = tempfile::tempdir().unwrap();
    for (proc_name, output, gzip) in [
        ("ferraris", OutputKind::Rate, false),
        ("ferraris", OutputKind::Increment, true),
        ("rate-table", OutputKind::Increment, false),
    ] {
        let p = resolve(proc_name, Path::new(".")).unwrap();
        let imu = ImuPreset::builtin("industrial-mems")
            .unwrap()
            .draw_instance(5);
        let mut cfg = SimConfig::new(p, imu, 50.45f64.to_radians(), 3);
        cfg.dwell_s = Some(5.0);
        cfg.rate_hz = 50.0;
        cfg.output = output;
        cfg.gzip = gzip;
        cfg.table.tilt_rad = [1e-4, -5e-5];
        let out = tmp.path().join(format!("{proc_name}-{output:?}-{gzip}"));
        let (session, _) = write_dataset(&cfg, &out, false, &[], &[], &mut |_| {}).unwrap();
        let ds = load(
            &out.join("dataset.toml"),
            &LoadOptions {
                strict: false,
                ..Default::default()
            },
        )
        .unwrap();
        let got = ds.averages();
        assert_eq!(got.len(), session.averages.len());
        for (g, s) in got.iter().zip(&session.averages) {
            assert_eq!(g.label, s.label);
            assert_eq!(g.count, s.count, "{}", s.label);
            // 10 significant digits per sample: relative 5e-10 of the largest value.
            let tol_w = 1e-9 * (1.0 + s.omega_rad_s.amax());
            let tol_f = 1e-9 * (1.0 + s.f_m_s2.amax());
            assert!(
                (g.omega_rad_s - s.omega_rad_s).amax() < tol_w,
                "{} {:?} vs {:?}",
                s.label,
                g.omega_rad_s,
                s.omega_rad_s
            );
            assert!((g.f_m_s2 - s.f_m_s2).amax() < tol_f, "{}", s.label);
            if let Some(a) = s.integrated_angle_rad {
                let b = g
                    .integrated_angle_rad
                    .expect("turn without an integrated angle");
                assert!((a - b).amax() < 1e-8, "{}: {a:?} vs {b:?}", s.label);
            }
        }
    }
}
