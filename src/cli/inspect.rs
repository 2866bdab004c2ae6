//! `strapcal inspect DATASET`: read a dataset and print, per procedure
//! step, the averaged outputs, their spread and standard errors, the
//! static and magnitude checks, and any warnings. Human-readable table by
//! default (rates in °/h, specific force in m/s²), `--json` for the full
//! report in SI units (field names in `docs/dataset.md`).

use crate::cli::output::{emit, KeyOrder, LazyBar};
use std::fmt::Write as _;
use std::path::PathBuf;
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::error::Result;
use strapcal::io::number_format::fixed;

/// Arguments of `strapcal inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset: a `dataset.toml` or the folder holding it.
    pub dataset: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// Display units of the rates in the text output: auto (by magnitude),
    /// nav (°/h) or mems (°/s). JSON stays SI.
    #[arg(long, default_value = "auto")]
    pub units: crate::cli::args::UnitsArg,
}

/// The document of `strapcal inspect --json` (keys in alphabetical order).
#[derive(serde::Serialize)]
struct InspectDoc<'a> {
    /// `strapcal-inspect`.
    format: &'static str,
    /// 1.
    format_version: u32,
    /// The manifest's IMU.
    imu: &'a str,
    /// The procedure's name.
    procedure: &'a str,
    /// The samples' layout.
    layout: strapcal::dataset::manifest::Layout,
    /// The dataset: per-step averages, checks and warnings.
    dataset: &'a strapcal::dataset::Dataset,
}

/// Run `strapcal inspect`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let bar = LazyBar::new("reading samples", quiet);
    let ds = load(
        &a.dataset,
        &LoadOptions {
            strict: a.checks.strict,
            grade: a.checks.grade,
            progress: Some(&|done, total| bar.report(done, total)),
        },
    );
    bar.finish();
    let ds = ds?;
    let doc = InspectDoc {
        format: "strapcal-inspect",
        format_version: 1,
        imu: &ds.manifest.imu,
        procedure: &ds.procedure.name,
        layout: ds.manifest.samples.layout,
        dataset: &ds,
    };
    emit(&doc, a.json, KeyOrder::Sorted, |d| {
        text(d.dataset, display_units(d.dataset, a))
    })
}

/// The display units of the text: `--units`, `auto` giving °/s when a
/// static mean rate or a sample standard deviation reaches MEMS
/// magnitudes.
fn display_units(ds: &Dataset, a: &Args) -> strapcal::geo::units::DisplayUnits {
    let max_rate = ds
        .steps
        .iter()
        .filter(|st| st.kind == "static")
        .map(|st| {
            let sd = st.std_omega_rad_s.map_or(0.0, |v| v.max());
            st.average.omega_rad_s.norm().max(sd)
        })
        .fold(0.0f64, f64::max);
    let grade = crate::cli::output::declared_grade(ds, a.checks.grade);
    a.units.resolve(grade, max_rate, 0.0)
}

/// The text of `strapcal inspect`: the dataset's identity, its recording
/// and detection, one row per step, the warnings.
fn text(ds: &Dataset, units: strapcal::geo::units::DisplayUnits) -> String {
    let mut s = String::new();
    identity_lines(&mut s, ds);
    recording_lines(&mut s, ds);
    detection_lines(&mut s, ds);
    let _ = writeln!(s);
    step_rows(&mut s, ds, units);
    let warnings = ds.all_warnings();
    if !warnings.is_empty() {
        let _ = writeln!(s);
        for w in warnings {
            let _ = writeln!(s, "warning: {w}");
        }
    }
    s
}

/// The dataset, IMU, procedure, site and fingerprint lines.
fn identity_lines(s: &mut String, ds: &Dataset) {
    let m = &ds.manifest;
    let _ = writeln!(s, "dataset     {}", ds.manifest_path.display());
    let _ = writeln!(s, "imu         {}", m.imu);
    let _ = writeln!(
        s,
        "procedure   {} ({} steps), layout {}",
        ds.procedure.name,
        ds.procedure.steps.len(),
        m.samples.layout
    );
    let lat = ds
        .reference_latitude_rad
        .map_or("not given".to_string(), |l| {
            strapcal::geo::units::format_dms(l.to_degrees(), 1)
        });
    let _ = writeln!(
        s,
        "site        {} latitude {lat}, height {} m, gravity {} m/s²",
        if m.site.name.is_empty() {
            "—"
        } else {
            &m.site.name
        },
        fixed(ds.site.height_m, 1),
        fixed(ds.site.gravity_m_s2, 6)
    );
    let _ = writeln!(s, "fingerprint {}", ds.fingerprint);
}

/// A recording's format, topic, messages and frames, and an inferred rate.
fn recording_lines(s: &mut String, ds: &Dataset) {
    if let Some(r) = &ds.recording {
        let _ = writeln!(
            s,
            "recording   {} {}: topic {} ({}), {} messages, frame {}, time {}",
            r.format.name(),
            r.file.display(),
            r.topic,
            r.message_type,
            r.messages,
            if r.frame_ids.is_empty() {
                "—".to_string()
            } else {
                r.frame_ids.join(", ")
            },
            r.time
        );
        for t in &r.topics {
            let _ = writeln!(
                s,
                "  topic     {} ({}, {} messages)",
                t.name, t.msg_type, t.messages
            );
        }
    }
    if let Some(hz) = ds.inferred_rate_hz {
        let _ = writeln!(
            s,
            "rate        {} Hz, inferred from the time stamps (median interval; no rate_hz)",
            fixed(hz, 6)
        );
    }
}

/// A continuous log's detector: the holds and motions found, its
/// thresholds and the candidate holds it rejected.
fn detection_lines(s: &mut String, ds: &Dataset) {
    if let Some(d) = &ds.detection {
        let _ = writeln!(
            s,
            "detection   {} static intervals, {} motions (block {} samples, accel floor {} m/s²)",
            d.statics.len(),
            d.motions.len(),
            d.block_len,
            fixed(d.accel_floor_m_s2, 5)
        );
        let _ = writeln!(
            s,
            "            holds of at least {} s; quiet threshold {} m/s² from {}",
            d.params.min_static_s,
            fixed(d.floor.accel_threshold_m_s2, 5),
            match d.floor.init_rest_s {
                Some(t) => format!("the initial rest ({t} s)"),
                None => format!(
                    "the {} % quantile of the block noise",
                    fixed(100.0 * d.params.floor_quantile, 0)
                ),
            }
        );
        if !d.rejected.is_empty() {
            let _ = writeln!(s, "rejected    {} candidate hold(s):", d.rejected.len());
            for h in &d.rejected {
                let _ = writeln!(
                    s,
                    "            {}",
                    h.describe(d.dt_s, d.params.min_static_s)
                );
            }
        }
    }
}

/// One row per step (means, spreads, check), its SEM, integrated angle
/// and static check below it.
fn step_rows(s: &mut String, ds: &Dataset, units: strapcal::geo::units::DisplayUnits) {
    let (rate_unit, rate_k) = units.rate();
    let rate_unit = rate_unit.replace("deg", "°");
    let _ = writeln!(
        s,
        "{:<14} {:<6} {:>9} {:>9} {:>13} {:>13} {:>13} {:>11} {:>11} {:>11} {:>10} {:>10} {:>6}",
        "step",
        "kind",
        "samples",
        "dur s",
        format!("ωx {rate_unit}"),
        format!("ωy {rate_unit}"),
        format!("ωz {rate_unit}"),
        "fx m/s²",
        "fy m/s²",
        "fz m/s²",
        format!("σω {rate_unit}"),
        "σf m/s²",
        "check"
    );
    for st in &ds.steps {
        let a = &st.average;
        let w = |v: f64| fixed(v * rate_k, 4);
        let sig_w = st
            .std_omega_rad_s
            .map_or("—".to_string(), |v| fixed(v.max() * rate_k, 2));
        let sig_f = st.std_f_m_s2.map_or("—".to_string(), |v| fixed(v.max(), 5));
        let check = if !st.warnings.is_empty() {
            "WARN"
        } else {
            "ok"
        };
        let _ = writeln!(
            s,
            "{:<14} {:<6} {:>9} {:>9} {:>13} {:>13} {:>13} {:>11} {:>11} {:>11} {:>10} {:>10} {:>6}",
            a.label,
            st.kind,
            a.count,
            fixed(a.duration_s, 2),
            w(a.omega_rad_s[0]),
            w(a.omega_rad_s[1]),
            w(a.omega_rad_s[2]),
            fixed(a.f_m_s2[0], 6),
            fixed(a.f_m_s2[1], 6),
            fixed(a.f_m_s2[2], 6),
            sig_w,
            sig_f,
            check
        );
        if let (Some(sem_w), Some(sem_f)) = (a.omega_sem_rad_s, a.f_sem_m_s2) {
            let _ = writeln!(
                s,
                "{:<14} {:<6} {:>9} {:>9} {:>13} {:>13} {:>13} {:>11} {:>11} {:>11}",
                "  ± SEM",
                "",
                "",
                "",
                w(sem_w[0]),
                w(sem_w[1]),
                w(sem_w[2]),
                fixed(sem_f[0], 6),
                fixed(sem_f[1], 6),
                fixed(sem_f[2], 6)
            );
        }
        if let Some(ang) = a.integrated_angle_rad {
            let _ = writeln!(
                s,
                "{:<14} integrated angle ({}, {}, {})°",
                "",
                fixed(ang[0].to_degrees(), 3),
                fixed(ang[1].to_degrees(), 3),
                fixed(ang[2].to_degrees(), 3)
            );
        }
        if let Some(c) = &st.static_check {
            let worst = c
                .drift_ratio_omega
                .iter()
                .flatten()
                .chain(c.drift_ratio_f.iter())
                .map(|r| r.unwrap_or(f64::INFINITY))
                .fold(0.0f64, f64::max);
            let _ = writeln!(
                s,
                "{:<14} static check: {} sub-windows of {} samples, worst drift ratio {}",
                "",
                c.windows,
                c.window_len,
                if worst.is_finite() {
                    fixed(worst, 2)
                } else {
                    "unbounded".into()
                }
            );
        }
    }
}
