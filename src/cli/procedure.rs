//! `strapcal procedure list` and `strapcal procedure show NAME`: the shipped
//! rotation-table procedures, and what an error-free IMU on a level table
//! would read at each step (true ω in deg/h, f in m/s²) at a latitude.

use crate::cli::output::{emit, KeyOrder};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use strapcal::dataset::procedure::{resolve, Step, BUILTIN};
use strapcal::error::{Error, Location, Result};
use strapcal::geo::earth::normal_gravity_m_s2;
use strapcal::geo::frames::Face;
use strapcal::geo::units::RAD_S_PER_DEG_H;
use strapcal::io::number_format::fixed;

/// Arguments of `strapcal procedure`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub action: Action,
}

/// `procedure` sub-commands.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// List the shipped procedures.
    List {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Show a procedure's steps and the expected true outputs per step.
    Show {
        /// A shipped name or a path to a procedure TOML file.
        name: String,
        /// Site latitude (degrees or D:M:S); default Kyiv, 50:27:00.
        #[arg(long, allow_hyphen_values = true, default_value_t = strapcal::geo::latitude::KYIV_DEG, value_parser = crate::cli::args::latitude_deg)]
        latitude_deg: f64,
        /// Height above the ellipsoid, m (for normal gravity).
        #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
        height_m: f64,
        /// Re-orient a one-axis procedure (the sweeps) to this up face.
        #[arg(long, allow_hyphen_values = true)]
        up: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// One listed procedure.
#[derive(Debug, Serialize)]
struct Listed {
    name: String,
    description: String,
    steps: usize,
    static_steps: usize,
    rate_steps: usize,
    turn_steps: usize,
}

/// The document of `procedure list --json` (keys in alphabetical order).
#[derive(Debug, Serialize)]
struct ListDoc {
    /// The shipped procedures.
    procedures: Vec<Listed>,
}

/// The document of `procedure show --json` (keys in alphabetical order).
#[derive(Debug, Serialize)]
struct ShowDoc<'a> {
    /// Procedure name.
    name: String,
    /// Its description.
    description: String,
    /// Site latitude, degrees.
    latitude_deg: f64,
    /// Site height, m.
    height_m: f64,
    /// Normal gravity there, m/s².
    gravity_m_s2: f64,
    /// What the expected outputs assume.
    note: &'static str,
    /// The expected outputs per step.
    steps: &'a [ShownStep],
}

/// One step of `procedure show --json`.
#[derive(Debug, Serialize)]
pub struct ShownStep {
    /// Step label.
    pub label: String,
    /// `static`, `rate` or `turn`.
    pub kind: String,
    /// Face up (`+x` … `-z`).
    pub face: String,
    /// Table angle at the start, degrees (clockwise from above).
    pub table_deg: f64,
    /// Rate segments: table rate, deg/s (positive counter-clockwise from above).
    pub rate_deg_s: Option<f64>,
    /// Turns: body axis.
    pub axis: Option<String>,
    /// Turns: angle, degrees.
    pub angle_deg: Option<f64>,
    /// Suggested dwell or duration, s.
    pub duration_s: Option<f64>,
    /// Mean true body rate over the step, deg/h (Earth rate + table rate).
    pub omega_deg_h: [f64; 3],
    /// Mean true specific force, m/s².
    pub f_m_s2: [f64; 3],
    /// Turns: true body-frame integrated angle, degrees (turn + Earth rate).
    pub true_angle_deg: Option<[f64; 3]>,
}

/// Run `strapcal procedure`.
pub fn run(a: &Args) -> Result<()> {
    match &a.action {
        Action::List { json } => list(*json),
        Action::Show {
            name,
            latitude_deg,
            height_m,
            up,
            json,
        } => show(name, *latitude_deg, *height_m, up.as_deref(), *json),
    }
}

fn list(json: bool) -> Result<()> {
    let mut rows = Vec::new();
    for (name, _) in BUILTIN {
        let p = resolve(name, Path::new("."))?;
        let count = |f: fn(&Step) -> bool| p.steps.iter().filter(|s| f(s)).count();
        rows.push(Listed {
            name: p.name.clone(),
            description: p.description.clone(),
            steps: p.steps.len(),
            static_steps: count(|s| matches!(s, Step::Static { .. })),
            rate_steps: count(|s| matches!(s, Step::Rate { .. })),
            turn_steps: count(|s| matches!(s, Step::Turn { .. })),
        });
    }
    emit(
        &ListDoc { procedures: rows },
        json,
        KeyOrder::Sorted,
        list_text,
    )
}

/// The text of `procedure list`: one line per procedure.
fn list_text(doc: &ListDoc) -> String {
    let mut s = format!("{:<22} {:>5}  description\n", "name", "steps");
    for r in &doc.procedures {
        let _ = writeln!(s, "{:<22} {:>5}  {}", r.name, r.steps, r.description);
    }
    s
}

fn show(name: &str, lat_deg: f64, height_m: f64, up: Option<&str>, json: bool) -> Result<()> {
    if !height_m.is_finite() || height_m.abs() > 1e5 {
        return Err(Error::input(
            Location::argument("height_m"),
            "expected a height within +-100 km",
        ));
    }
    let mut p = resolve(name, Path::new("."))?;
    if let Some(u) = up {
        let face: Face = u
            .parse()
            .map_err(|m: String| Error::input(Location::argument("up"), m))?;
        p = p.reoriented(face)?;
    }
    let lat = lat_deg.to_radians();
    let g = normal_gravity_m_s2(lat, height_m);
    let truth = strapcal::simulate::expected_true_outputs(&p, lat, g)?;
    let mut steps = Vec::new();
    for (s, t) in p.steps.iter().zip(&truth) {
        let (rate, axis, angle, dur) = match s {
            Step::Static { dwell_s, .. } => (None, None, None, *dwell_s),
            Step::Rate {
                rate_deg_s,
                duration_s,
                ..
            } => (Some(*rate_deg_s), None, None, *duration_s),
            Step::Turn {
                axis,
                angle_deg,
                duration_s,
                ..
            } => (
                None,
                Some(axis.name().to_string()),
                Some(*angle_deg),
                *duration_s,
            ),
        };
        let w = t.true_omega_mean_rad_s;
        steps.push(ShownStep {
            label: s.label().to_string(),
            kind: t.kind.clone(),
            face: t.face.clone(),
            table_deg: t.table_deg,
            rate_deg_s: rate,
            axis,
            angle_deg: angle,
            duration_s: dur,
            omega_deg_h: w.map(|v| v / RAD_S_PER_DEG_H),
            f_m_s2: t.true_f_mean_m_s2,
            true_angle_deg: t.true_angle_rad.map(|a| a.map(f64::to_degrees)),
        });
    }
    let doc = ShowDoc {
        name: p.name.clone(),
        description: p.description.clone(),
        latitude_deg: lat_deg,
        height_m,
        gravity_m_s2: g,
        note: "error-free IMU on a level table with no mounting error; rate and turn means are over the step's duration",
        steps: &steps,
    };
    emit(&doc, json, KeyOrder::Sorted, show_text)
}

/// The text of `procedure show`: one row per step, a second row with the
/// integrated true angle of a turn.
fn show_text(doc: &ShowDoc) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{} — {}", doc.name, doc.description);
    let _ = writeln!(
        out,
        "latitude {}°, γ = {} m/s²; error-free IMU, level table; ω in deg/h, f in m/s² (means over the step)",
        doc.latitude_deg,
        strapcal::io::number_format::fixed(doc.gravity_m_s2, 6)
    );
    let _ = writeln!(
        out,
        "{:<10} {:<6} {:>4} {:>8} {:>14} {:>8} | {:>10} {:>10} {:>10} | {:>9} {:>9} {:>9}",
        "label", "kind", "face", "table°", "motion", "dur s", "ωx", "ωy", "ωz", "fx", "fy", "fz"
    );
    for s in doc.steps {
        let motion = match (s.rate_deg_s, &s.axis, s.angle_deg) {
            (Some(r), _, _) => format!("{r:+} deg/s"),
            (_, Some(ax), Some(an)) => format!("{an:+}° about {ax}"),
            _ => "—".into(),
        };
        let _ = writeln!(
            out,
            "{:<10} {:<6} {:>4} {:>8} {:>14} {:>8} | {:>10} {:>10} {:>10} | {:>9} {:>9} {:>9}",
            s.label,
            s.kind,
            s.face,
            fixed(s.table_deg, 1),
            motion,
            s.duration_s.map_or("—".into(), |d| fixed(d, 0)),
            fixed(s.omega_deg_h[0], 4),
            fixed(s.omega_deg_h[1], 4),
            fixed(s.omega_deg_h[2], 4),
            fixed(s.f_m_s2[0], 5),
            fixed(s.f_m_s2[1], 5),
            fixed(s.f_m_s2[2], 5),
        );
        if let Some(a) = s.true_angle_deg {
            let _ = writeln!(
                out,
                "{:<10} integrated true angle, deg: {} {} {}",
                "",
                fixed(a[0], 6),
                fixed(a[1], 6),
                fixed(a[2], 6)
            );
        }
    }
    out
}
