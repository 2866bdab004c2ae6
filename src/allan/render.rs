//! Text renderings of an Allan analysis: the table `strapcal allan`
//! prints and the CSV of its curves (`--csv`). Gyro deviations in deg/h,
//! accelerometer in µg for reading; the CSV carries SI (rad/s, m/s²) with
//! its unit column. Field names: `docs/allan.md`.

use super::analysis::Analysis;
use super::identify::TermKind;
use super::report::{dev_units, AllanDoc, AxisDoc};
use super::InputKind;
use crate::io::number_format::{compact, fixed};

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
                "{},{},{},{:e},{:e},{:e},{:e},{},{},{}\n",
                x.axis.as_str(),
                si,
                p.m,
                p.tau_s,
                p.adev,
                p.ci_low,
                p.ci_high,
                p.n_terms,
                fixed(p.edf, 3),
                nt
            ));
        }
    }
    s
}

/// The human-readable report, rendered from the command's document (the
/// same [`AllanDoc`] `--json` writes): the curves in display units, then
/// each axis's noise terms with their intervals and τ ranges.
pub fn analysis_text(d: &AllanDoc) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{}: {} samples per channel, τ₀ = {} s ({} Hz), {} h of {}\n",
        d.file,
        d.samples,
        compact(d.tau0_s),
        compact(d.rate_hz),
        compact(d.duration_s / 3600.0),
        match d.input {
            InputKind::Rate => "rates",
            InputKind::Increment => "increments",
        }
    ));
    for w in &d.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    curves_text(&mut s, d);
    s.push_str("\nNoise terms (value [interval] over the supporting τ range):\n");
    for x in &d.axes {
        terms_text(&mut s, x);
    }
    s
}

/// The table of the non-constant axes' curves (gyro deg/h, accelerometer
/// µg), one row per τ of the first.
fn curves_text(s: &mut String, d: &AllanDoc) {
    let live: Vec<&AxisDoc> = d.axes.iter().filter(|x| !x.points.is_empty()).collect();
    let Some(first) = live.first() else {
        return;
    };
    s.push_str("\nOverlapping Allan deviation (gyro deg/h, accelerometer µg):\n");
    s.push_str(&format!("{:>12} {:>10}", "tau_s", "n_terms"));
    for x in &live {
        s.push_str(&format!(" {:>11}", x.name));
    }
    s.push('\n');
    for (j, p) in first.points.iter().enumerate() {
        s.push_str(&format!("{:>12} {:>10}", compact(p.tau_s), p.n_terms));
        for x in &live {
            let (_, _, f) = dev_units(x.sensor);
            match x.points.get(j) {
                Some(q) => s.push_str(&format!(" {:>11}", compact(q.adev * f))),
                None => s.push_str(&format!(" {:>11}", "—")),
            }
        }
        s.push('\n');
    }
}

/// One axis's noise terms (in [`TermKind::ALL`] order) and its Allan
/// minimum.
fn terms_text(s: &mut String, x: &AxisDoc) {
    s.push_str(&format!("  {} ({}, {}):\n", x.name, x.column, x.input_unit));
    if x.constant {
        s.push_str("    constant channel: nothing to identify\n");
        return;
    }
    for k in TermKind::ALL {
        let Some(t) = x.terms.get(k.key()) else {
            continue;
        };
        let label = &t.name;
        match (&t.values, t.tau_min_s, t.tau_max_s) {
            (Some(values), Some(lo), Some(hi)) if t.identified => {
                let vals: Vec<String> = values
                    .iter()
                    .map(|v| {
                        format!(
                            "{} [{} … {}] {}",
                            compact(v.value),
                            compact(v.ci_low),
                            compact(v.ci_high),
                            v.unit
                        )
                    })
                    .collect();
                let read = match t.read_at_tau_s.flatten() {
                    Some(tau) => format!(", read at τ = {} s", compact(tau)),
                    None => ", = Allan minimum / 0.664".into(),
                };
                s.push_str(&format!(
                    "    {label}: {} (τ {} … {} s{read})\n",
                    vals.join(" = "),
                    compact(lo),
                    compact(hi)
                ));
            }
            _ => {
                let reason = t.reason.as_deref().unwrap_or("");
                s.push_str(&format!("    {label}: not identified — {reason}\n"));
            }
        }
    }
    if let Some(m) = &x.allan_minimum {
        s.push_str(&format!(
            "    Allan minimum: {} [{} … {}] {} = {} {} at τ = {} s{}\n",
            compact(m.adev_display),
            compact(m.ci_low_display),
            compact(m.ci_high_display),
            m.display_unit,
            compact(m.adev),
            m.unit,
            compact(m.tau_s),
            if m.at_longest_tau {
                " (last point: still falling)"
            } else {
                ""
            }
        ));
    }
}
