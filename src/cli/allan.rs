//! `strapcal allan`: overlapping Allan deviation of an IMU log, with χ²
//! intervals, identified noise terms, and optional CSV, plot and Kalibr
//! `imu.yaml` outputs. Field names and units: `docs/allan.md`.

use crate::allan::analysis::{analyse_dataset, analyse_log, Analysis, AxisResult};
use crate::allan::identify::{fmt_g, TermKind, TermResult};
use crate::allan::report::{dev_units, AllanDoc};
use crate::allan::{kalibr, InputKind};
use crate::cli::args::LogArgs;
use crate::cli::output::progress_bar;
use crate::error::Result;
use crate::io::atomic::{ensure_not_input, Publication};
use crate::io::json::to_json;
use crate::plot::allan as plot;
use std::path::PathBuf;

/// Arguments of `strapcal allan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The log: one sample per line, comma/semicolon/tab/whitespace
    /// separated, optional header, optionally gzip-compressed.
    #[arg(required_unless_present = "manifest")]
    pub log: Option<PathBuf>,
    /// Read the samples through a dataset manifest (`dataset.toml` or its
    /// folder) instead: its columns, units, counts scale and offset, and
    /// its files (one continuous log, or a file per triad); SI values.
    #[arg(long, conflicts_with_all = ["log", "columns", "time_column", "gyro_unit", "accel_unit", "input"])]
    pub manifest: Option<PathBuf>,
    /// How to read and analyse the log.
    #[command(flatten)]
    pub log_options: LogArgs,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write the curves as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a log–log plot (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write Kalibr's imu.yaml.
    #[arg(long)]
    pub kalibr: Option<PathBuf>,
    /// `rostopic` written into the Kalibr file.
    #[arg(long, default_value = "/imu0")]
    pub rostopic: String,
}

/// The curves as CSV: one row per (axis, τ).
pub fn analysis_csv(a: &Analysis) -> String {
    let mut s = String::from("axis,unit,m,tau_s,adev,ci_low,ci_high,n_terms,edf,noise_type\n");
    for x in &a.axes {
        let (si, _, _) = dev_units(x.sensor);
        for p in &x.curve.points {
            let nt = serde_json::to_value(p.noise)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default();
            s.push_str(&format!(
                "{},{},{},{:e},{:e},{:e},{:e},{},{:.3},{}\n",
                x.axis.as_str(),
                si,
                p.m,
                p.tau_s,
                p.adev,
                p.ci_low,
                p.ci_high,
                p.n_terms,
                p.edf,
                nt
            ));
        }
    }
    s
}

/// The human-readable report.
pub fn analysis_text(a: &Analysis) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{}: {} samples per channel, τ₀ = {} s ({} Hz), {} h of {}\n",
        a.path.display(),
        a.samples,
        fmt_g(a.tau0_s),
        fmt_g(1.0 / a.tau0_s),
        fmt_g(a.duration_s / 3600.0),
        match a.input {
            InputKind::Rate => "rates",
            InputKind::Increment => "increments",
        }
    ));
    for w in &a.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    let live: Vec<&AxisResult> = a
        .axes
        .iter()
        .filter(|x| !x.curve.points.is_empty())
        .collect();
    if let Some(first) = live.first() {
        s.push_str("\nOverlapping Allan deviation (gyro deg/h, accelerometer µg):\n");
        s.push_str(&format!("{:>12} {:>10}", "tau_s", "n_terms"));
        for x in &live {
            s.push_str(&format!(" {:>11}", x.axis.as_str()));
        }
        s.push('\n');
        for (j, p) in first.curve.points.iter().enumerate() {
            s.push_str(&format!("{:>12} {:>10}", fmt_g(p.tau_s), p.n_terms));
            for x in &live {
                let (_, _, f) = dev_units(x.sensor);
                match x.curve.points.get(j) {
                    Some(q) => s.push_str(&format!(" {:>11}", fmt_g(q.adev * f))),
                    None => s.push_str(&format!(" {:>11}", "—")),
                }
            }
            s.push('\n');
        }
    }
    s.push_str("\nNoise terms (value [interval] over the supporting τ range):\n");
    for x in &a.axes {
        s.push_str(&format!(
            "  {} ({}, {}):\n",
            x.axis.as_str(),
            x.column,
            x.input_unit
        ));
        if x.constant {
            s.push_str("    constant channel: nothing to identify\n");
            continue;
        }
        for k in TermKind::ALL {
            let label = k.name(x.sensor);
            match x.terms.get(k) {
                TermResult::Identified(i) => {
                    let vals: Vec<String> = k
                        .units(x.sensor)
                        .iter()
                        .map(|(u, f)| {
                            format!(
                                "{} [{} … {}] {u}",
                                fmt_g(i.value * f),
                                fmt_g(i.ci_low * f),
                                fmt_g(i.ci_high * f)
                            )
                        })
                        .collect();
                    let read = match k.read_at_tau_s() {
                        Some(t) => format!(", read at τ = {} s", fmt_g(t)),
                        None => ", = Allan minimum / 0.664".into(),
                    };
                    s.push_str(&format!(
                        "    {label}: {} (τ {} … {} s{read})\n",
                        vals.join(" = "),
                        fmt_g(i.tau_min_s),
                        fmt_g(i.tau_max_s)
                    ));
                }
                TermResult::NotIdentified(r) => {
                    s.push_str(&format!("    {label}: not identified — {r}\n"));
                }
            }
        }
        if let Some(m) = x.terms.minimum {
            let (si, disp, f) = dev_units(x.sensor);
            s.push_str(&format!(
                "    Allan minimum: {} [{} … {}] {disp} = {} {si} at τ = {} s{}\n",
                fmt_g(m.adev * f),
                fmt_g(m.ci_low * f),
                fmt_g(m.ci_high * f),
                fmt_g(m.adev),
                fmt_g(m.tau_s),
                if m.at_longest_tau {
                    " (last point: still falling)"
                } else {
                    ""
                }
            ));
        }
    }
    s
}

/// Run `strapcal allan`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let opts = a.log_options.options()?;
    let input = match (&a.manifest, &a.log) {
        (Some(m), _) => m.clone(),
        (None, Some(l)) => l.clone(),
        (None, None) => {
            return Err(crate::error::Error::input(
                crate::error::Location::argument("log"),
                "expected a log file or --manifest",
            ))
        }
    };
    for (out, flag) in [(&a.csv, "csv"), (&a.plot, "plot"), (&a.kalibr, "kalibr")] {
        if let Some(p) = out {
            ensure_not_input(p, &[input.as_path()], flag)?;
        }
    }
    if let Some(p) = &a.plot {
        plot::check_path(p)?;
    }
    let len = std::fs::metadata(&input).map(|m| m.len()).unwrap_or(0);
    let read_bar = progress_bar(len, "reading", quiet);
    let calc_bar = std::sync::Mutex::new(None::<indicatif::ProgressBar>);
    let report = |stage: u8, done: u64, total: u64| match stage {
        0 => {
            if a.manifest.is_some() {
                read_bar.set_length(total);
            }
            read_bar.set_position(done)
        }
        _ => {
            if let Ok(mut g) = calc_bar.lock() {
                let pb = g.get_or_insert_with(|| {
                    read_bar.finish_and_clear();
                    progress_bar(total, "allan", quiet)
                });
                pb.set_position(done);
            }
        }
    };
    let analysis = match &a.manifest {
        Some(m) => analyse_dataset(m, &opts, &report),
        None => analyse_log(&input, &opts, &report),
    };
    read_bar.finish_and_clear();
    if let Ok(mut g) = calc_bar.lock() {
        if let Some(pb) = g.take() {
            pb.finish_and_clear();
        }
    }
    let analysis = analysis?;
    // Build every output before writing any, so a failure writes nothing.
    let kalibr_text = match &a.kalibr {
        Some(_) => Some(kalibr::imu_yaml(&analysis, &a.rostopic)?),
        None => None,
    };
    let doc = AllanDoc::new(&analysis, a.log_options.confidence);
    let plot_bytes = match &a.plot {
        Some(p) => Some(plot::render(&doc, p)?),
        None => None,
    };
    let csv_text = a.csv.as_ref().map(|_| analysis_csv(&analysis));
    // The CSV, plot and Kalibr file are published together or not at all.
    let mut outputs = Publication::default();
    if let (Some(p), Some(t)) = (&a.csv, csv_text) {
        outputs.add(p, t.into_bytes(), "csv");
    }
    if let (Some(p), Some(b)) = (&a.plot, plot_bytes) {
        outputs.add(p, b, "plot");
    }
    if let (Some(p), Some(t)) = (&a.kalibr, kalibr_text) {
        outputs.add(p, t.into_bytes(), "kalibr");
    }
    outputs.publish()?;
    if a.json {
        print!("{}", to_json(&doc)?);
    } else {
        print!("{}", analysis_text(&analysis));
        if !analysis.warnings.is_empty() {
            for w in &analysis.warnings {
                eprintln!("strapcal: warning: {w}");
            }
        }
    }
    if a.json {
        for w in &analysis.warnings {
            eprintln!("strapcal: warning: {w}");
        }
    }
    Ok(())
}
