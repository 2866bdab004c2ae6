//! Text renderings of an Allan analysis: the table `strapcal allan`
//! prints and the CSV of its curves (`--csv`). Gyro deviations in deg/h,
//! accelerometer in µg for reading; the CSV carries SI (rad/s, m/s²) with
//! its unit column. Field names: `docs/allan.md`.

use super::analysis::{Analysis, AxisResult};
use super::identify::{TermKind, TermResult};
use super::report::dev_units;
use super::InputKind;
use crate::io::number_format::compact;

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
        compact(a.tau0_s),
        compact(1.0 / a.tau0_s),
        compact(a.duration_s / 3600.0),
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
            s.push_str(&format!("{:>12} {:>10}", compact(p.tau_s), p.n_terms));
            for x in &live {
                let (_, _, f) = dev_units(x.sensor);
                match x.curve.points.get(j) {
                    Some(q) => s.push_str(&format!(" {:>11}", compact(q.adev * f))),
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
                                compact(i.value * f),
                                compact(i.ci_low * f),
                                compact(i.ci_high * f)
                            )
                        })
                        .collect();
                    let read = match k.read_at_tau_s() {
                        Some(t) => format!(", read at τ = {} s", compact(t)),
                        None => ", = Allan minimum / 0.664".into(),
                    };
                    s.push_str(&format!(
                        "    {label}: {} (τ {} … {} s{read})\n",
                        vals.join(" = "),
                        compact(i.tau_min_s),
                        compact(i.tau_max_s)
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
                compact(m.adev * f),
                compact(m.ci_low * f),
                compact(m.ci_high * f),
                compact(m.adev),
                compact(m.tau_s),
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
