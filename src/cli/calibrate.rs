//! `strapcal calibrate DATASET`: fit the sensor errors to a rotation-table
//! session and write a calibration file. Prints the parameters with their
//! σ (display units: deg/h, mg, ppm, arcsec), what the procedure could not
//! determine, and the fit statistics; `--json` prints the calibration file
//! document plus the correlation matrix (SI units, see
//! `docs/calibration.md`).

use crate::cli::args;
use crate::cli::args::FixtureArg;
use crate::cli::output::{emit, warn_line, KeyOrder, LazyBar};
use std::fmt::Write as _;
use std::path::PathBuf;
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::misfit::{assess, Misfit, Supported};
use strapcal::calibrate::model::ParamKind;
use strapcal::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use strapcal::calibrate::session::{combine_sessions, site_for};
use strapcal::calibrate::{calibrate, CalibrationOptions, CalibrationResult};
use strapcal::calibrate::{choose_after_table_fit, choose_fixture, FirstFit};
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::error::Result;
use strapcal::geo::units::DisplayUnits;
use strapcal::io::atomic::{ensure_not_input, ensure_replaceable, write_atomic};
use strapcal::io::number_format::{self, fixed};
use strapcal::report::documents::{CalibrateDoc, FixtureChoice};

mod free;

/// Arguments of `strapcal calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The calibration session(s): a `dataset.toml` or the folder holding it.
    /// Several sessions of the same IMU at the same site and on the same
    /// table set-up (e.g. a tumble and a rate-table run) are fitted together:
    /// one set of sensor errors and table nuisance angles for all of them.
    #[arg(required = true, num_args = 1..)]
    pub dataset: Vec<PathBuf>,
    /// Sensor-error model: bias-scale or full (+ all cross-axis terms).
    #[arg(long, default_value = "bias-scale")]
    pub model: ModelKind,
    /// Also fit the gyro g-sensitivity (9 terms).
    #[arg(long)]
    pub g_sensitivity: bool,
    /// Site latitude: known (from the dataset or --latitude-deg) or free (estimated too).
    #[arg(long, default_value = "known")]
    pub latitude: LatitudeMode,
    /// Site latitude (degrees or D:M:S) when the dataset gives none, or to override it.
    #[arg(long, allow_hyphen_values = true, value_parser = args::latitude_deg)]
    pub latitude_deg: Option<f64>,
    /// Write the calibration file here (JSON).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace output files that already exist (without it an existing
    /// output is refused).
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// An Allan analysis of this IMU (`strapcal allan --json`): the misfit
    /// check compares the fit's noise floors with its Allan deviation at
    /// each step's duration instead of the steps' own sub-window scatter.
    #[arg(long)]
    pub noise: Option<PathBuf>,
    /// Display units of the text output: auto (by magnitude), nav (°/h, ppm)
    /// or mems (°/s, %). JSON stays SI.
    #[arg(long, default_value = "auto")]
    pub units: crate::cli::args::UnitsArg,
    /// Iteration limit of the solver (a fit that reaches it is an error).
    #[arg(long, default_value_t = 200)]
    pub max_iters: u64,
    /// Fixture model: table (declared faces on a rotation table), free
    /// (unknown static attitudes and the motions between them: hand-held,
    /// box, cube) or auto (the table, then free when its misfit check
    /// flags it or the procedure declares no faces).
    #[arg(long, value_enum, default_value = "table")]
    pub fixture: args::FixtureArg,
    /// Free fixture: fit on the even static positions and motions, and
    /// report |f_calibrated| − g and the gravity-direction error on the
    /// others.
    #[arg(long)]
    pub holdout: bool,
    /// Record the run in the records database (--db or STRAPCAL_DB).
    #[arg(long)]
    pub record: bool,
    #[command(flatten)]
    pub db: args::DbArgs,
}

/// Run `strapcal calibrate`: read the sessions ([`load_sessions`]),
/// check the fixture flags ([`check_fixture`]), combine them
/// ([`one_dataset`]), fit the fixture [`choose_fixture`] picks (the table
/// here, [`free::run`] for the free fixture), then record, write and
/// print ([`publish_table`]).
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let mopts = ModelOptions {
        kind: a.model,
        g_sensitivity: a.g_sensitivity,
        latitude: a.latitude,
    };
    let sessions = load_sessions(a, quiet)?;
    let mut warnings: Vec<String> = sessions
        .iter()
        .flat_map(crate::cli::output::dataset_warnings)
        .collect();
    if let Some(out) = &a.out {
        let inputs: Vec<&std::path::Path> =
            sessions.iter().map(|d| d.manifest_path.as_path()).collect();
        ensure_not_input(out, &inputs, "out")?;
        ensure_replaceable(out, a.force, "out")?;
    }
    check_fixture(a, &sessions)?;
    let ds = one_dataset(a, sessions)?;
    let supported = supported_for(a, &ds)?;
    if let FirstFit::Free(choice) = choose_fixture(a.fixture.into(), &ds.procedure) {
        return free::run(a, &ds, warnings, choice, &supported, quiet);
    }
    // Without a gyro the latitude is not part of the model.
    let need_known = mopts.latitude == LatitudeMode::Known && ds.gyro_present;
    args::require_site_latitude(&ds, a.latitude_deg.is_some(), need_known)?;
    let site = site_for(&ds, a.latitude_deg, need_known)?;
    let grade = crate::cli::output::declared_grade(&ds, a.checks.grade);
    let opts = CalibrationOptions {
        model: mopts,
        max_iters: a.max_iters,
        gyro_absent: !ds.gyro_present,
        tolerances: strapcal::calibrate::determined::Tolerances::with_spec(
            grade,
            ds.manifest.tolerances.as_ref(),
        ),
        ..CalibrationOptions::default()
    };
    let cal = calibrate(&ds.procedure, site, &ds.averages(), &opts)
        .map_err(|e| e.in_file(&ds.manifest_path))?;
    let misfit = assess(&cal, &supported);
    let mut choice = None;
    if a.fixture == FixtureArg::Auto {
        let c = choose_after_table_fit(&misfit, a.model);
        if c.chosen == "free" {
            return free::run(a, &ds, warnings, Some(c), &supported, quiet);
        }
        choice = Some(c);
    }
    if let Some(w) = misfit.warning() {
        if a.checks.strict {
            return Err(strapcal::error::Error::input(
                strapcal::error::Location::file(&ds.manifest_path),
                format!("{w} (an error in strict mode)"),
            ));
        }
        warn_line(&format!("warning: {}", strapcal::error::one_line(&w)));
        warnings.push(w);
    }
    publish_table(a, &ds, &cal, misfit, choice, warnings, grade)
}

/// Read every session named on the command line (a progress bar each).
fn load_sessions(a: &Args, quiet: bool) -> Result<Vec<Dataset>> {
    let mut sessions: Vec<Dataset> = Vec::with_capacity(a.dataset.len());
    for path in &a.dataset {
        let bar = LazyBar::new("reading samples", quiet);
        let ds = load(
            path,
            &LoadOptions {
                strict: a.checks.strict,
                grade: a.checks.grade,
                progress: Some(&|done, total| bar.report(done, total)),
            },
        );
        bar.finish();
        sessions.push(ds?);
    }
    Ok(sessions)
}

/// Refuse what the fixture flag cannot do: `--holdout` with the table, a
/// procedure without faces on the table, several sessions on the free
/// fixture.
fn check_fixture(a: &Args, sessions: &[Dataset]) -> Result<()> {
    if a.fixture == FixtureArg::Table && a.holdout {
        return Err(strapcal::error::Error::input(
            strapcal::error::Location::argument("holdout"),
            "--holdout checks a free-fixture calibration: use it with --fixture free or auto",
        ));
    }
    if a.fixture == FixtureArg::Table {
        if let Some(ds) = sessions.iter().find(|d| !d.procedure.declares_faces()) {
            return Err(strapcal::error::Error::input(
                strapcal::error::Location::file(&ds.manifest_path).with_field("procedure"),
                format!(
                    "procedure '{}' has free positions without declared faces: the table fixture needs a face per step; calibrate such a session with --fixture free (or --fixture auto)",
                    ds.procedure.name
                ),
            ));
        }
    }
    if a.fixture != FixtureArg::Table && sessions.len() > 1 {
        return Err(strapcal::error::Error::input(
            strapcal::error::Location::argument("fixture"),
            "the free fixture takes one session (its attitudes and motions are per recording); \
             --fixture table fits several together",
        ));
    }
    Ok(())
}

/// The one dataset fitted: the sessions combined for the table, the one
/// session as read for the free fixture.
fn one_dataset(a: &Args, mut sessions: Vec<Dataset>) -> Result<Dataset> {
    if a.fixture == FixtureArg::Table || sessions.len() != 1 {
        return combine_sessions(sessions);
    }
    // One session; the table's face checks of `combine_sessions` are
    // not for the free fixture (auto runs them before the table fit).
    let ds = sessions.remove(0);
    if a.fixture == FixtureArg::Auto && ds.procedure.declares_faces() {
        combine_sessions(vec![ds])
    } else {
        Ok(ds)
    }
}

/// Record (`--record`), write (`--out`) and print a table calibration.
fn publish_table(
    a: &Args,
    ds: &Dataset,
    cal: &CalibrationResult,
    misfit: Misfit,
    choice: Option<FixtureChoice>,
    warnings: Vec<String>,
    grade: Option<strapcal::latitude::estimate::Grade>,
) -> Result<()> {
    let mut file =
        CalibrationFile::from_result(cal, &ds.manifest.imu, &ds.procedure.name, &ds.fingerprint);
    file.recording = ds
        .recording
        .as_ref()
        .map(strapcal::calibrate::file::FileRecording::of);
    let json = file.to_json()?;
    let mut doc = CalibrateDoc::new(file, cal, warnings)
        .with_misfit(misfit)
        .with_unit(&ds.manifest);
    if a.record {
        let key = strapcal::records::batch::unit_key(&strapcal::records::batch::UnitOptions {
            model: ModelOptions {
                kind: a.model,
                g_sensitivity: a.g_sensitivity,
                latitude: a.latitude,
            },
            latitude_deg: a.latitude_deg,
            max_iters: a.max_iters,
            strict: a.checks.strict,
        });
        let r = strapcal::records::record_calibration(
            &a.db.target()?,
            &doc,
            &ds.manifest,
            key,
            crate::cli::output::command_line(),
        )?;
        warn_line(&args::recorded_line(r));
    }
    if let Some(out) = &a.out {
        write_atomic(out, json.as_bytes(), "out", a.force)?;
    }
    doc.fixture_choice = choice;
    let units = display_units(cal, grade, a.units);
    emit(&doc, a.json, KeyOrder::Declared, |d| {
        text(
            d.fixture_choice.as_ref(),
            &table(cal, ds, None, units),
            d.misfit.as_ref(),
            a.out.as_ref(),
        )
    })
}

/// The text of `strapcal calibrate` (both fixtures): the fixture auto
/// chose, the fixture's `report`, the misfit check, the file written.
fn text(
    choice: Option<&FixtureChoice>,
    report: &str,
    misfit: Option<&Misfit>,
    out: Option<&PathBuf>,
) -> String {
    let mut s = String::new();
    if let Some(c) = choice {
        let _ = writeln!(s, "fixture       {} (auto: {})", c.chosen, c.reason);
    }
    s.push_str(report);
    if let Some(m) = misfit {
        s.push_str(&misfit_table(m));
    }
    if let Some(out) = out {
        let _ = writeln!(s, "\nwrote {}", out.display());
    }
    s
}

/// What the data support for the misfit check: `--noise` (an Allan
/// analysis: its deviation at each step's duration) or the steps' own
/// static checks.
fn supported_for(a: &Args, ds: &Dataset) -> Result<Supported> {
    Ok(match &a.noise {
        Some(p) => {
            let text = strapcal::io::open::read_text(p)?;
            let doc = strapcal::allan::report::AllanDoc::from_json_str(&text, p)?;
            Supported::from_adev(ds, "allan", |axis, tau| doc.adev_at(axis, tau))
        }
        None => Supported::from_dataset(ds),
    })
}

/// The text units of a calibration: `--units`, `auto` deciding from the
/// grade or from the largest gyro bias and scale or cross-axis term
/// estimated ([`ParamKind::display_magnitudes`]).
fn display_units(
    cal: &CalibrationResult,
    grade: Option<strapcal::latitude::estimate::Grade>,
    units: crate::cli::args::UnitsArg,
) -> DisplayUnits {
    let (rate, ratio) = ParamKind::display_magnitudes(
        cal.model
            .params
            .iter()
            .zip(cal.parameters.iter().map(|p| p.value)),
    );
    units.resolve(grade, rate, ratio)
}

/// The human-readable calibration report, parameters in `units`.
fn table(
    cal: &CalibrationResult,
    ds: &Dataset,
    out: Option<&PathBuf>,
    units: DisplayUnits,
) -> String {
    let mut s = String::new();
    let o = cal.model.options;
    let st = &cal.statistics;
    let _ = writeln!(
        s,
        "calibration   model {}{}, latitude {}, procedure {} ({} steps), IMU {}",
        o.kind,
        if o.g_sensitivity {
            " + g-sensitivity"
        } else {
            ""
        },
        match o.latitude {
            LatitudeMode::Known => "known",
            LatitudeMode::Free => "free",
        },
        ds.procedure.name,
        cal.model.steps.len(),
        ds.manifest.imu
    );
    let _ = writeln!(
        s,
        "site          latitude {}, gravity {} m/s², dataset fingerprint {}",
        if cal.model.gyro_absent {
            "not used (accelerometer only)".to_string()
        } else {
            format!("{}°", fixed(cal.model.site.latitude_rad.to_degrees(), 6))
        },
        fixed(cal.model.site.gravity_m_s2, 6),
        ds.fingerprint
    );
    if cal.model.gyro_absent {
        let _ = writeln!(
            s,
            "triads        accelerometer only: the session has no gyro, so no gyro term, heading offset or latitude is fitted or written"
        );
    }
    let _ = writeln!(
        s,
        "fit           {} after {} iterations; χ² = {} for {} dof; σ scaled by √(χ²/dof) = {}; largest |residual| {} σ at '{}'",
        st.status,
        st.iterations,
        fixed(st.chi2, 2),
        st.dof,
        fixed(st.sigma_scale, 3),
        fixed(cal.max_abs_residual, 2),
        cal.max_residual_step
    );
    // The extra floors the fit needed (in-run drift and anything the
    // model does not describe), printed and not only in the JSON.
    let nf = &st.noise_floor;
    let _ = writeln!(
        s,
        "noise floors  added in quadrature to the steps' standard errors (in-run drift, unmodelled errors): gyro {} deg/h, accel {} mg, turn angle {} arcsec",
        fixed(nf.gyro_rad_s / strapcal::geo::units::RAD_S_PER_DEG_H, 4),
        fixed(nf.accel_m_s2 * 1000.0 / strapcal::geo::units::STANDARD_GRAVITY_M_S2, 4),
        fixed(nf.angle_rad / strapcal::geo::units::RAD_PER_ARCSEC, 3)
    );
    if st.default_sems_used {
        let _ = writeln!(
            s,
            "              some steps carry no standard errors: default weights used (gyro 1e-7 rad/s, accel 1e-4 m/s², angle 1e-5 rad); σ rest on the residual scatter"
        );
    }
    let _ = writeln!(
        s,
        "observability rank {} of {} parameters; condition number {}",
        cal.observability.rank,
        cal.observability.n_params,
        fixed(cal.observability.condition, 1)
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "{:<26} {:>16} {:>14}  unit", "parameter", "value", "1σ");
    for (kind, p) in cal.model.params.iter().zip(&cal.parameters) {
        if p.observable {
            let (unit, k) = kind.display_in(units);
            let _ = writeln!(
                s,
                "{:<26} {:>16} {:>14}  {}",
                p.name,
                number_format::signed(p.value * k),
                p.sigma.map_or("—".into(), |v| number_format::sigma(v * k)),
                unit
            );
        } else if !p.determined {
            let _ = writeln!(
                s,
                "{:<26} {:>31}  (held at prior 0, not applied)",
                p.name, "NOT DETERMINED"
            );
        } else if p.held_at_prior {
            let _ = writeln!(
                s,
                "{:<26} {:>31}  (held at prior 0)",
                p.name, "not observable"
            );
        } else {
            let _ = writeln!(
                s,
                "{:<26} {:>31}  (absorbs a combination, see below)",
                p.name, "combination only"
            );
        }
    }
    if !cal.observability.combinations.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(s, "not determined by procedure '{}':", ds.procedure.name);
        for c in &cal.observability.combinations {
            let _ = writeln!(s, "  - {}", c.description);
        }
    }
    if let Some(out) = out {
        let _ = writeln!(s);
        let _ = writeln!(s, "wrote {}", out.display());
    }
    s
}

/// The misfit check in words: per residual group the σ the fit needed,
/// what the data support, their ratio; the worst steps; outliers.
fn misfit_table(m: &Misfit) -> String {
    let mut s = String::new();
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "misfit check  σ the fit needed (SEM ⊕ noise floor) against the scatter the data support ({}); above {}× the model does not describe the data",
        m.source,
        fixed(m.ratio_max, 1)
    );
    for g in &m.groups {
        let (unit, k) = g.group.display();
        let _ = writeln!(
            s,
            "  {:<6} needed {} {unit}, supported {}, ratio {}",
            g.group,
            fixed(g.needed * k, 4),
            g.supported
                .map_or("— (no figure for this group)".into(), |v| format!(
                    "{} {unit}",
                    fixed(v * k, 4)
                )),
            g.ratio.map_or("—".into(), |r| format!(
                "{}{}",
                fixed(r, 2),
                if r > m.ratio_max { "  MISFIT" } else { "" }
            ))
        );
    }
    let _ = writeln!(
        s,
        "  worst steps {}",
        m.worst_steps
            .iter()
            .map(|w| format!("'{}' {} σ", w.step, fixed(w.standardized_residual, 2)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !m.outliers.is_empty() {
        let _ = writeln!(
            s,
            "  outliers {}",
            m.outliers
                .iter()
                .map(|w| format!("'{}' {} σ", w.step, fixed(w.standardized_residual, 2)))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(w) = m.warning() {
        let _ = writeln!(s, "  {w}");
    }
    s
}
