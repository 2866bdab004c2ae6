//! The report's sections as renderer-neutral blocks (headings, paragraphs,
//! key–value lists, tables, figures), built once from a [`Report`] so that
//! the HTML and the Markdown show the same text and the same numbers.

use super::qualification_table::{self, BeyondModel};
use super::Report;
use crate::calibrate::sweep::{AfterKind, AfterSigma, Harmonic, ImpliedBasis};
use crate::error::Result;
use crate::geo::units::{
    DisplayUnits, RAD_PER_ARCSEC, RAD_PER_DEG, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2,
};
use crate::io::number_format::{fixed, fixed_opt, signed_opt, unsigned, unsigned_opt};

/// A table.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column headers.
    pub headers: Vec<String>,
    /// Which columns are numbers (right-aligned).
    pub numeric: Vec<bool>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

/// One piece of a section.
#[derive(Debug, Clone)]
pub enum Block {
    /// A sub-heading.
    Heading(String),
    /// A paragraph of plain text.
    Para(String),
    /// A bulleted list.
    List(Vec<String>),
    /// Label/value pairs.
    KeyValues(Vec<(String, String)>),
    /// A table.
    Table(Table),
    /// A highlighted box with a title and items (the first page's
    /// "Attention" block).
    Callout {
        /// Title.
        title: String,
        /// One line each.
        items: Vec<String>,
    },
    /// A figure: file name (for Markdown), SVG text, caption.
    Figure {
        /// File name beside report.md.
        file: String,
        /// The SVG document.
        svg: String,
        /// Caption.
        caption: String,
    },
}

/// A section (one printed page or more).
#[derive(Debug, Clone)]
pub struct Section {
    /// Anchor id.
    pub id: &'static str,
    /// Title with its number.
    pub title: String,
    /// Content.
    pub blocks: Vec<Block>,
}

fn kv(k: &str, v: impl Into<String>) -> (String, String) {
    (k.to_string(), v.into())
}

fn table(headers: &[&str], numeric: &[bool], rows: Vec<Vec<String>>) -> Block {
    Block::Table(Table {
        headers: headers.iter().map(|s| s.to_string()).collect(),
        numeric: numeric.to_vec(),
        rows,
    })
}

/// `m ± σ′, amplitude A ± σ′ at ψ_A ± σ°` in words, with the σ's noise
/// and calibration parts when the calibration's covariance was propagated.
fn harmonic_text(h: &Harmonic) -> String {
    let parts = h.sigma_parts.as_ref().map_or(String::new(), |p| {
        // With the biases' drift in the after σ, its part is the third.
        let drift = |v: Option<f64>, unit: &str, d: usize| {
            v.map_or(String::new(), |v| format!(" / {}{unit}", fixed(v, d)))
        };
        format!(
            "; σ parts (noise / calibration{}): mean {}′ / {}′{}, amplitude {}′ / {}′{}, phase {}° / {}°{}",
            if p.mean_drift_arcmin.is_some() { " / drift" } else { "" },
            fixed(p.mean_noise_arcmin, 3),
            fixed(p.mean_calibration_arcmin, 3),
            drift(p.mean_drift_arcmin, "′", 3),
            fixed(p.amplitude_noise_arcmin, 3),
            fixed(p.amplitude_calibration_arcmin, 3),
            drift(p.amplitude_drift_arcmin, "′", 3),
            fixed(p.phase_noise_deg, 1),
            fixed(p.phase_calibration_deg, 1),
            drift(p.phase_drift_deg, "°", 1)
        )
    });
    format!(
        "{} — mean {}′ ± {}′, amplitude {}′ ± {}′ at heading {}° ± {}°, residual RMS {}′ ({} positions){parts}",
        crate::plot::sweep::formula(h),
        fixed(h.mean_arcmin, 3),
        fixed(h.mean_sigma_arcmin, 3),
        fixed(h.amplitude_arcmin, 3),
        fixed(h.amplitude_sigma_arcmin, 3),
        fixed(h.phase_deg, 1),
        fixed(h.phase_sigma_deg, 1),
        fixed(h.residual_rms_arcmin, 3),
        h.n
    )
}

/// What a harmonic implies, labelled with its basis.
fn implied_kv(h: &Harmonic) -> (String, String) {
    let i = &h.implied;
    match i.basis {
        ImpliedBasis::FirstOrderModel => kv(
            "Implied by the harmonic (first-order model with the calibration's scale and cross-axis terms)",
            format!(
                "|b_a,horizontal| ≈ {} ± {} mg (bias-only approximation Aγ: {} mg; the calibration predicts amplitude {}′); vertical gyro bias {} deg/h",
                fixed(i.horizontal_accel_bias_mg, 4),
                fixed(i.horizontal_accel_bias_sigma_mg, 4),
                fixed(i.bias_only_horizontal_accel_bias_mg, 4),
                fixed_opt(i.calibration_predicted_amplitude_arcmin, 3),
                fixed(i.vertical_gyro_bias_equivalent_deg_h, 5)
            ),
        ),
        ImpliedBasis::BiasOnlyApproximation => kv(
            "Implied by the amplitude (bias-only approximation)",
            format!(
                "|b_a,horizontal| ≈ {} ± {} mg; vertical-gyro-bias equivalent of the mean {} deg/h",
                fixed(i.horizontal_accel_bias_mg, 4),
                fixed(i.horizontal_accel_bias_sigma_mg, 4),
                fixed(i.vertical_gyro_bias_equivalent_deg_h, 5)
            ),
        ),
    }
}

/// Display unit of a calibration-file parameter (SI) in `units` and the
/// factor SI → display (as `strapcal calibrate --units`: gyro biases °/h
/// or °/s, scale and cross-axis terms ppm or %, g-sensitivity °/h/g or
/// °/s/g; accelerometer biases mg, angles arcsec).
pub(crate) fn display_of(name: &str, unit: &str, units: DisplayUnits) -> (&'static str, f64) {
    let mems = units == DisplayUnits::Mems;
    match unit {
        "rad/s" => units.rate(),
        "m/s2" => ("mg", 1.0 / (STANDARD_GRAVITY_M_S2 * 1e-3)),
        "1" => units.ratio(),
        "rad/s per m/s2" if mems => ("deg/s/g", STANDARD_GRAVITY_M_S2 / RAD_PER_DEG),
        "rad/s per m/s2" => ("deg/h/g", STANDARD_GRAVITY_M_S2 / RAD_S_PER_DEG_H),
        "rad" if name == "site.latitude" => ("deg", 1.0 / RAD_PER_DEG),
        "rad" => ("arcsec", 1.0 / RAD_PER_ARCSEC),
        _ => ("", 1.0),
    }
}

fn status(determined: bool, held: bool) -> &'static str {
    if determined {
        "determined"
    } else if held {
        "not determined: held at prior 0"
    } else {
        "not determined: combination only (see below)"
    }
}

/// What Fig. 3's error bars are made of.
fn error_bar_parts(a: AfterSigma) -> &'static str {
    match a {
        AfterSigma::None => "the noise of each position's averages (no after curve).",
        AfterSigma::NoiseAndCalibration => "before, the noise of each position's averages; after, the root-sum-square of that noise and the calibration's σ (its covariance propagated to first order, correlated between positions).",
        AfterSigma::NoiseOnlyNoCovariance => "before and after, the noise of each position's averages only (the calibration file carries no covariance, so the calibration's σ is not included).",
        AfterSigma::NoiseOnlyHoldout => "before and after, the noise of each position's averages only (the leave-one-out calibrations are not propagated).",
        AfterSigma::NoiseOnlyModelUndefined => "before and after, the noise of each position's averages only (the first-order latitude model is undefined at some position, so the calibration's σ is not propagated).",
    }
}

/// The biases' drift in the after σ, in words (as `strapcal sweep` prints it).
fn drift_text(d: &crate::sensor::drift::BiasDrift) -> String {
    format!(
        "gyro {} °/h, accel {} mg per axis, 1σ, from the IMU's noise model; {}",
        fixed(
            d.gyro_bias_sigma_rad_s / crate::geo::units::RAD_S_PER_DEG_H,
            4
        ),
        fixed(
            d.accel_bias_sigma_m_s2 / (1e-3 * crate::geo::units::STANDARD_GRAVITY_M_S2),
            4
        ),
        d.basis.describe()
    )
}

/// The first page's "Attention" block: the misfit check, every warning,
/// every parameter not determined; says so when there is none.
fn attention_block(r: &Report) -> Block {
    let a = &r.summary.attention;
    let mut items = Vec::new();
    match (&a.misfit_flagged, &a.misfit_summary) {
        (Some(true), Some(t)) => items.push(format!("MISFIT: the misfit check flagged the calibration fit — {t}")),
        (Some(false), Some(t)) => items.push(format!("Misfit check {t}")),
        _ if r.calibration.as_ref().is_some_and(|c| c.source == "file") => items.push(
            "Misfit check: not run (the calibration was read from a file, not fitted by this report)".into(),
        ),
        _ => {}
    }
    let misfit_text = a
        .misfit_summary
        .as_deref()
        .filter(|_| a.misfit_flagged == Some(true));
    let warnings: Vec<_> = a
        .warnings
        .iter()
        .filter(|w| Some(w.text.as_str()) != misfit_text)
        .collect();
    if warnings.is_empty() {
        items.push(format!(
            "{}: none from the datasets' checks, the calibration or the analyses.",
            if misfit_text.is_some() {
                "Other warnings"
            } else {
                "Warnings"
            }
        ));
    }
    for w in warnings {
        items.push(format!("Warning ({}): {}", w.source, w.text));
    }
    if r.calibration.is_some() {
        if a.undetermined.is_empty() {
            items.push("Every parameter of the calibration is determined.".into());
        }
        for u in &a.undetermined {
            items.push(format!(
                "Not determined: {} ({} term, {}{}) — {}",
                u.name,
                u.kind,
                u.status,
                if u.kind == "sensor" {
                    "; not corrected"
                } else {
                    "; a nuisance angle, never applied to the sensor"
                },
                u.reason
            ));
        }
    }
    Block::Callout {
        title: "Attention".into(),
        items,
    }
}

/// The paper's Fig. 3 (shown in the summary and in its own section).
fn fig3(r: &Report, sr: &crate::calibrate::sweep::SweepReport) -> Result<Block> {
    Ok(Block::Figure {
        file: "fig3.svg".into(),
        svg: crate::plot::sweep::svg(
            sr,
            &format!(
                "Latitude error vs heading — {}",
                r.title.trim_start_matches("Calibration report — ")
            ),
        )?,
        caption: format!(
            "Latitude error versus table heading, before and after calibration ({}), estimator {}, site latitude {}°. Error bars ±1σ: {}{}",
            r.summary.after_description,
            sr.estimator,
            fixed(sr.site_latitude_deg, 6),
            error_bar_parts(sr.after_sigma),
            sr.bias_drift.as_ref().map_or(String::new(), |d| format!(
                " The after σ also include the biases' drift since the calibration session ({}).",
                drift_text(d)
            ))
        ),
    })
}

/// Build the sections: the eight numbered sections in order, those
/// without content (no calibration, no noise logs, no qualification, no
/// specification) left out.
///
/// # Errors
/// A figure cannot be drawn.
pub fn sections(r: &Report) -> Result<Vec<Section>> {
    let mut out = vec![
        summary_section(r)?,
        provenance_section(r),
        data_quality_section(r),
    ];
    out.extend(calibration_section(r));
    out.push(fig3_section(r)?);
    out.extend(noise_section(r)?);
    out.extend(qualification_section(r)?);
    out.extend(specification_section(r));
    Ok(out)
}

/// Section 1, Summary: the Attention block, the headline numbers, Fig. 3 and what
/// the report leaves out.
fn summary_section(r: &Report) -> Result<Section> {
    let s = &r.summary;
    let mut b = vec![attention_block(r)];
    let mut k = Vec::new();
    if s.has_sweep {
        k.push(kv(
            "RMS latitude error before calibration",
            format!("{}′", fixed_opt(s.rms_before_arcmin, 3)),
        ));
        k.push(kv(
            "RMS latitude error after calibration",
            format!("{}′", fixed_opt(s.rms_after_arcmin, 3)),
        ));
        k.push(kv("\"After\" is", s.after_description.clone()));
        k.push(kv(
            "Noise-limited σ of a position (RMS)",
            format!("{}′", fixed_opt(s.noise_sigma_rms_arcmin, 3)),
        ));
        k.push(kv(
            "First-harmonic amplitude before calibration",
            format!("{}′", fixed_opt(s.harmonic_amplitude_before_arcmin, 3)),
        ));
        k.push(kv(
            match s.implied_basis {
                Some(ImpliedBasis::FirstOrderModel) => {
                    "Horizontal accelerometer bias it implies (first-order model, the calibration's scale and cross-axis terms removed)"
                }
                _ => "Horizontal accelerometer bias it implies (bias-only approximation)",
            },
            format!("{} mg", fixed_opt(s.implied_horizontal_accel_bias_mg, 4)),
        ));
        if s.after != AfterKind::None {
            k.push(kv(
                "First-harmonic amplitude after calibration",
                format!("{}′", fixed_opt(s.harmonic_amplitude_after_arcmin, 3)),
            ));
        }
    } else {
        k.push(kv(
            "Heading sweep",
            "none: this session has no heading sweep, so there is no latitude-error curve (Fig. 3)",
        ));
    }
    if let Some(c) = &r.calibration {
        let (chi2, dof, scale) = match (&c.calibrate, &c.file) {
            (Some(d), _) => (
                d.calibration.fit.chi2,
                d.calibration.fit.dof,
                d.calibration.fit.sigma_scale,
            ),
            (None, Some(f)) => (f.fit.chi2, f.fit.dof, f.fit.sigma_scale),
            _ => (f64::NAN, 0, f64::NAN),
        };
        k.push(kv(
            "Calibration fit",
            format!(
                "χ² = {} for {dof} dof, σ scale {}",
                fixed(chi2, 2),
                fixed(scale, 3)
            ),
        ));
    } else {
        k.push(kv("Calibration", "none"));
    }
    if let Some(v) = &s.qualification_verdict {
        k.push(kv(
            &format!(
                "Qualification against {}′ (1σ)",
                fixed_opt(s.qualification_target_arcmin, 3)
            ),
            format!(
                "{v}: {}",
                s.qualification_reason.clone().unwrap_or_default()
            ),
        ));
    }
    k.push(kv(
        "Specification verdict",
        s.specification_verdict
            .clone()
            .unwrap_or_else(|| "— (no specification given)".into()),
    ));
    b.push(Block::KeyValues(k));
    if let Some(sd) = &r.sweep {
        b.push(fig3(r, &sd.report)?);
    }
    if !r.not_included.is_empty() {
        b.push(Block::Para("Not included in this report:".into()));
        b.push(Block::List(r.not_included.clone()));
    }
    Ok(Section {
        id: "summary",
        title: "1. Summary".into(),
        blocks: b,
    })
}

/// Section 2, Provenance: the program, the command line, the site, the unit and
/// every input file with its fingerprint.
fn provenance_section(r: &Report) -> Section {
    let p = &r.provenance;
    let mut k = vec![
        kv(
            "strapcal",
            format!("{} (git commit {})", p.strapcal_version, p.git_commit),
        ),
        kv("Command line", p.command_line.clone()),
        kv("Created (UTC)", p.created_utc.clone()),
        kv(
            "Site",
            format!(
                "{}latitude {}°, height {} m, gravity {} m/s²",
                if p.site_name.is_empty() {
                    String::new()
                } else {
                    format!("{}: ", p.site_name)
                },
                fixed(p.site_latitude_deg, 6),
                fixed(p.site_height_m, 1),
                fixed(p.site_gravity_m_s2, 5)
            ),
        ),
        kv("IMU", p.imu.clone()),
        kv(
            "Calibration model",
            p.model.clone().unwrap_or_else(|| "—".into()),
        ),
        kv(
            "Grade",
            match (p.grade, p.grade_source) {
                (Some(g), Some(src)) => format!("{} ({src})", super::grade_name(g)),
                (Some(g), None) => super::grade_name(g).to_string(),
                _ => "not declared (no --grade, no imu_grade in the manifests)".into(),
            },
        ),
    ];
    if let Some(u) = &p.unit {
        for (name, v) in [("Serial", &u.serial), ("Model", &u.model), ("Lot", &u.lot)] {
            if let Some(v) = v {
                k.push(kv(name, v.clone()));
            }
        }
        if let Some(c) = &u.conditions {
            if let Some(d) = &c.date {
                k.push(kv("Data taken", d.as_str().to_string()));
            }
            if let Some(t) = c.temperature_c {
                k.push(kv("Temperature", format!("{t} °C")));
            }
            if let Some(o) = &c.operator {
                k.push(kv("Operator", o.clone()));
            }
            if let Some(s) = &c.station {
                k.push(kv("Station", s.clone()));
            }
        }
    }
    if let Some(f) = &p.calibration_file {
        k.push(kv(
            "Calibration file",
            format!(
                "{} (fingerprint {}{})",
                f.path.display(),
                f.fingerprint,
                if f.written_by_report {
                    "; fitted and written by this report"
                } else {
                    ""
                }
            ),
        ));
    }
    if let Some(f) = &p.specification_file {
        k.push(kv(
            "Specification file",
            format!("{} (fingerprint {})", f.path.display(), f.fingerprint),
        ));
    }
    let mut b = vec![Block::KeyValues(k), Block::Heading("Datasets".into())];
    b.push(table(
        &["role", "path", "fingerprint", "procedure", "IMU"],
        &[false; 5],
        p.datasets
            .iter()
            .map(|d| {
                vec![
                    d.role.into(),
                    d.path.display().to_string(),
                    d.fingerprint.clone(),
                    d.procedure.clone(),
                    d.imu.clone(),
                ]
            })
            .collect(),
    ));
    Section {
        id: "provenance",
        title: "2. Provenance".into(),
        blocks: b,
    }
}

/// Section 3, Data quality: per dataset, the static check and the magnitude checks
/// of every step.
fn data_quality_section(r: &Report) -> Section {
    let mut b = vec![Block::Para(format!(
        "Per step: samples averaged, duration, the static check's largest drift ratio over the six channels (≈ 1 at rest; above {0} the step drifts, and with a large peak-to-peak it counts as moving), the magnitude checks |f| against gravity and |ω|, and the mark: ok (drift ratio at most {0}, checks passed), drift (drift ratio above {0} with a peak-to-peak below the motion floor: slow drift, not motion), warning (the step has warnings or moved) or error (a magnitude check failed).",
        crate::dataset::DRIFT_RATIO_MAX
    ))];
    for q in &r.data_quality {
        b.push(Block::Heading(format!(
            "{} dataset {}",
            q.role,
            q.path.display()
        )));
        b.push(table(
            &[
                "step",
                "kind",
                "samples",
                "duration s",
                "drift ratio",
                "|f| m/s²",
                "g m/s²",
                "|ω| deg/h",
                "check",
                "warnings",
            ],
            &[
                false, false, true, true, true, true, true, true, false, false,
            ],
            q.steps
                .iter()
                .map(|s| {
                    vec![
                        s.label.clone(),
                        s.kind.clone(),
                        s.samples.to_string(),
                        fixed(s.duration_s, 1),
                        fixed_opt(s.drift_ratio_max, 2),
                        fixed(s.norm_f_m_s2, 5),
                        fixed(s.gravity_m_s2, 5),
                        fixed_opt(s.norm_omega_deg_h, 3),
                        s.mark.to_string(),
                        if s.warnings.is_empty() {
                            "—".into()
                        } else {
                            s.warnings.join("; ")
                        },
                    ]
                })
                .collect(),
        ));
        if !q.warnings.is_empty() {
            b.push(Block::Para("Dataset warnings:".into()));
            b.push(Block::List(q.warnings.clone()));
        }
    }
    Section {
        id: "data-quality",
        title: "3. Data quality".into(),
        blocks: b,
    }
}

/// Section 4, Calibration: the fit, the parameter table, what the procedure could
/// not separate, the correlation and residual figures.
fn calibration_section(r: &Report) -> Option<Section> {
    let c = r.calibration.as_ref()?;
    let mut b = Vec::new();
    let file = c
        .calibrate
        .as_ref()
        .map(|d| &d.calibration)
        .or(c.file.as_ref());
    if let Some(f) = file {
        b.push(fit_summary(r, c, f));
        if let Some(d) = &c.calibrate {
            b.push(Block::Para(format!(
                "Largest |standardized residual|: {} at step '{}'.",
                fixed(d.max_abs_residual, 2),
                d.max_residual_step
            )));
        }
        b.extend(parameter_blocks(r, f));
    }
    if let Some(d) = &c.calibrate {
        if !d.correlation_names.is_empty() {
            b.push(Block::Figure {
                file: "correlation.svg".into(),
                svg: crate::plot::calibration::correlation_svg(&d.correlation_names, &d.correlation),
                caption: "Correlation matrix of the fitted parameters (blue −1, white 0, red +1; each cell's value is in report.json).".into(),
            });
        }
    }
    match &c.residuals {
        Some(res) if !res.is_empty() => {
            let rows: Vec<(String, f64, f64)> = res.iter().map(|x| (x.step.clone(), x.rms, x.max_abs)).collect();
            b.push(Block::Figure {
                file: "residuals.svg".into(),
                svg: crate::plot::calibration::residuals_svg(&rows),
                caption: "Standardized residuals (predicted − measured)/σ per step, σ including the estimated noise floors: RMS over the step's observations (bar) and the largest |residual| (tick); dashed lines at 1 and 3.".into(),
            });
            b.push(table(
                &["step", "observations", "RMS", "max |r|"],
                &[false, true, true, true],
                res.iter().map(|x| vec![x.step.clone(), x.n.to_string(), fixed(x.rms, 2), fixed(x.max_abs, 2)]).collect(),
            ));
        }
        _ => b.push(Block::Para(
            "The correlation matrix and the residuals per step are shown when the report fits the calibration itself (the calibration file records neither).".into(),
        )),
    }
    Some(Section {
        id: "calibration",
        title: "4. Calibration".into(),
        blocks: b,
    })
}

/// The fit of section 4: where the calibration comes from, its model, the
/// fit's statistics, the noise floors and the observability.
fn fit_summary(
    r: &Report,
    c: &super::CalibrationSection,
    f: &crate::calibrate::file::CalibrationFile,
) -> Block {
    let p = &r.provenance;
    Block::KeyValues(vec![
        kv(
            "Source",
            match c.source {
                "fitted" => "fitted by this report on the calibration dataset(s) above".to_string(),
                _ => format!(
                    "calibration file {}",
                    p.calibration_file.as_ref().map_or(String::new(), |f| f.path.display().to_string())
                ),
            },
        ),
        kv(
            "Model",
            format!(
                "{}{}, latitude {}",
                f.model,
                if f.g_sensitivity { " + g-sensitivity" } else { "" },
                match f.latitude_mode {
                    Some(crate::calibrate::model::LatitudeMode::Known) => "known",
                    Some(crate::calibrate::model::LatitudeMode::Free) => "free",
                    None => "not used",
                }
            ),
        ),
        kv("Procedure / IMU", format!("{} / {}", f.procedure, f.imu)),
        kv(
            "Fit",
            format!(
                "{} after {} iterations; χ² = {} for {} dof ({} observations, {} fitted parameters); σ scaled by √(χ²/dof) = {}",
                f.fit.status,
                f.fit.iterations,
                fixed(f.fit.chi2, 2),
                f.fit.dof,
                f.fit.n_observations,
                f.fit.n_fitted,
                fixed(f.fit.sigma_scale, 3)
            ),
        ),
        kv(
            "Noise floors added to the step SEMs",
            format!(
                "gyro {} {}, accel {} mg, angle {} arcsec",
                unsigned(f.fit.noise_floor.gyro_rad_s * r.parameter_units.rate().1),
                r.parameter_units.rate().0,
                unsigned(f.fit.noise_floor.accel_m_s2 / (STANDARD_GRAVITY_M_S2 * 1e-3)),
                unsigned(f.fit.noise_floor.angle_rad / RAD_PER_ARCSEC)
            ),
        ),
        kv(
            "Observability",
            format!(
                "rank {} of {} parameters; condition number {}",
                f.observability.rank,
                f.observability.n_params,
                fixed(f.observability.condition, 1)
            ),
        ),
    ])
}

/// The parameter table of section 4 (value and 1σ in the report's display
/// units, each parameter's status) and what the procedure could not
/// separate.
fn parameter_blocks(r: &Report, f: &crate::calibrate::file::CalibrationFile) -> Vec<Block> {
    let mut b = Vec::new();
    b.push(Block::Heading("Parameters".into()));
    let rows: Vec<Vec<String>> = f
        .parameters
        .iter()
        .map(|q| {
            let (u, k) = display_of(&q.name, &q.unit, r.parameter_units);
            let determined = super::attention::determined(q);
            vec![
                q.name.clone(),
                signed_opt(determined.then_some(q.value * k)),
                unsigned_opt(q.sigma.map(|s| s * k)),
                u.into(),
                status(determined, q.held_at_prior).into(),
            ]
        })
        .collect();
    b.push(table(
        &["parameter", "value", "1σ", "unit", "status"],
        &[false, true, true, false, false],
        rows,
    ));
    if f.observability.combinations.is_empty() {
        b.push(Block::Para(
            "The procedure determined every parameter of the model individually.".into(),
        ));
    } else {
        b.push(Block::Heading(format!(
            "What procedure '{}' could not separate",
            f.procedure
        )));
        b.push(Block::List(
            f.observability
                .combinations
                .iter()
                .map(|c| c.description.clone())
                .collect(),
        ));
    }
    b
}

/// Section 5, Latitude error versus heading (Fig. 3): the figure, its harmonics
/// and the per-position table.
fn fig3_section(r: &Report) -> Result<Section> {
    let mut b = Vec::new();
    match &r.sweep {
        Some(sd) => {
            let sr = &sd.report;
            b.push(fig3(r, sr)?);
            let mut k = Vec::new();
            if let Some(h) = &sr.harmonic_before {
                k.push(kv("First harmonic before", harmonic_text(h)));
                k.push(implied_kv(h));
            }
            if let Some(h) = &sr.harmonic_after {
                k.push(kv("First harmonic after", harmonic_text(h)));
            }
            k.push(kv(
                "σ after calibration",
                match sr.after_sigma {
                    AfterSigma::NoiseAndCalibration => format!(
                        "noise and the calibration's covariance (first order, correlated between positions); RMS of the points' calibration part {}′",
                        fixed_opt(sr.calibration_sigma_rms_arcmin, 3)
                    ),
                    AfterSigma::NoiseOnlyNoCovariance => "noise only: the calibration file carries no covariance".into(),
                    AfterSigma::NoiseOnlyHoldout => "noise only: the leave-one-out calibrations are not propagated".into(),
                    AfterSigma::NoiseOnlyModelUndefined => "noise only: the first-order latitude model is undefined at some position".into(),
                    AfterSigma::None => "no calibration applied".into(),
                },
            ));
            if let Some(d) = &sr.bias_drift {
                k.push(kv(
                    "Bias drift in the after σ",
                    format!(
                        "{}; RMS of the points' drift part {}′",
                        drift_text(d),
                        fixed_opt(sr.drift_sigma_rms_arcmin, 3)
                    ),
                ));
            }
            k.push(kv(
                "RMS error",
                format!(
                    "before {}′, after {}′; noise-limited σ (RMS of the points) {}′",
                    fixed(sr.rms_before_arcmin, 3),
                    fixed_opt(sr.rms_after_arcmin, 3),
                    fixed_opt(sr.noise_sigma_rms_arcmin, 3)
                ),
            ));
            b.push(Block::KeyValues(k));
            b.push(Block::Heading("Per position".into()));
            let with_drift = sr.bias_drift.is_some();
            b.push(table(
                &["position", "heading °", "latitude °", "error ′", "1σ ′", "latitude after °", "error after ′", "1σ after ′", if with_drift { "of which noise / calibration / drift ′" } else { "of which noise / calibration ′" }],
                &[false, true, true, true, true, true, true, true, true],
                sr.positions
                    .iter()
                    .map(|q| {
                        vec![
                            q.label.clone(),
                            fixed(q.heading_deg, 1),
                            fixed(q.latitude_deg, 6),
                            fixed(q.error_arcmin, 3),
                            fixed_opt(q.sigma_arcmin, 3),
                            fixed_opt(q.latitude_after_deg, 6),
                            fixed_opt(q.error_after_arcmin, 3),
                            fixed_opt(q.sigma_after_arcmin, 3),
                            match (q.sigma_after_noise_arcmin, q.sigma_after_calibration_arcmin) {
                                (Some(n), Some(c)) => format!("{} / {}", fixed(n, 3), fixed(c, 3)),
                                (Some(n), None) => format!("{} / —", fixed(n, 3)),
                                _ => "—".into(),
                            } + &if with_drift {
                                format!(" / {}", q.sigma_after_drift_arcmin.map_or("—".into(), |v| fixed(v, 3)))
                            } else {
                                String::new()
                            },
                        ]
                    })
                    .collect(),
            ));
        }
        None => b.push(Block::Para(
            "There is no heading sweep in this session, so there is no latitude-error curve: the paper's Fig. 3 needs a sweep of table headings at one site.".into(),
        )),
    }
    Ok(Section {
        id: "fig3",
        title: "5. Latitude error versus heading (Fig. 3)".into(),
        blocks: b,
    })
}

/// Section 6, Noise: per static log, its Allan deviation figure and the noise
/// terms identified.
fn noise_section(r: &Report) -> Result<Option<Section>> {
    if r.noise.is_empty() {
        return Ok(None);
    }
    let mut b = vec![Block::Para(
        "Overlapping Allan deviation per axis with its χ² confidence intervals (IEEE Std 952, NIST SP 1065), and the noise terms identified where the curve shows their slope over at least two octaves. The bias-instability line is drawn at the flat Allan minimum, 0.664 B.".into(),
    )];
    for (i, n) in r.noise.iter().enumerate() {
        let d = &n.allan;
        b.push(Block::Heading(format!(
            "{} ({}, fingerprint {})",
            n.path.display(),
            if n.kind == "log" {
                "analysed by this report"
            } else {
                "JSON of strapcal allan"
            },
            n.fingerprint
        )));
        b.push(Block::KeyValues(vec![
            kv("Samples per channel", d.samples.to_string()),
            kv("Sample rate", format!("{} Hz", unsigned(d.rate_hz))),
            kv("Duration", format!("{} h", fixed(d.duration_s / 3600.0, 3))),
            kv("Confidence of the intervals", fixed(d.confidence, 3)),
        ]));
        b.push(Block::Figure {
            file: format!("allan-{}.svg", i + 1),
            svg: crate::plot::allan::svg(d)?,
            caption: format!(
                "Allan deviation of {} (gyro °/h, accelerometer µg), error bars at {} confidence; dashed: the identified terms.",
                n.path.display(),
                fixed(d.confidence, 3)
            ),
        });
        let mut rows = Vec::new();
        for ax in &d.axes {
            for k in crate::allan::identify::TermKind::ALL {
                let Some(t) = ax.terms.get(k.key()) else {
                    continue;
                };
                let (value, interval, unit, range) = match (&t.values, t.identified) {
                    (Some(v), true) if !v.is_empty() => {
                        let u = &v[0];
                        (
                            unsigned(u.value),
                            format!("{} … {}", unsigned(u.ci_low), unsigned(u.ci_high)),
                            u.unit.clone(),
                            format!(
                                "{} … {} s",
                                unsigned_opt(t.tau_min_s),
                                unsigned_opt(t.tau_max_s)
                            ),
                        )
                    }
                    _ => (
                        "not identified".into(),
                        t.reason.clone().unwrap_or_default(),
                        String::new(),
                        String::new(),
                    ),
                };
                rows.push(vec![
                    ax.name.clone(),
                    t.name.clone(),
                    value,
                    interval,
                    unit,
                    range,
                ]);
            }
            if let Some(m) = &ax.allan_minimum {
                rows.push(vec![
                    ax.name.clone(),
                    "Allan minimum (not B)".into(),
                    unsigned(m.adev_display),
                    format!(
                        "{} … {}",
                        unsigned(m.ci_low_display),
                        unsigned(m.ci_high_display)
                    ),
                    m.display_unit.clone(),
                    format!(
                        "τ = {} s{}",
                        unsigned(m.tau_s),
                        if m.at_longest_tau {
                            " (last point: still falling)"
                        } else {
                            ""
                        }
                    ),
                ]);
            }
        }
        b.push(table(
            &[
                "axis",
                "term",
                "value",
                "interval / reason",
                "unit",
                "τ range",
            ],
            &[false, false, true, false, false, false],
            rows,
        ));
        if !d.warnings.is_empty() {
            b.push(Block::Para("Warnings of the analysis:".into()));
            b.push(Block::List(d.warnings.clone()));
        }
    }
    Ok(Some(Section {
        id: "noise",
        title: "6. Noise".into(),
        blocks: b,
    }))
}

/// Section 7, Qualification: the latitude σ the noise model allows versus dwell.
fn qualification_section(r: &Report) -> Result<Option<Section>> {
    let Some(qs) = &r.qualification else {
        return Ok(None);
    };
    let q = &qs.qualify.qualification;
    let mut b = vec![Block::KeyValues(vec![
        kv("Noise model", qs.noise_source.clone()),
        kv("Procedure", qs.qualify.procedure.clone()),
        kv("Site latitude", format!("{}°", fixed(q.latitude_deg, 4))),
        kv(
            "Target latitude 1σ",
            format!("{}′", fixed(q.target_arcmin, 3)),
        ),
        kv(
            "Dwell per position",
            format!(
                "{} s (+{} s between positions)",
                fixed(q.dwell_s, 0),
                fixed(q.transition_s, 0)
            ),
        ),
    ])];
    if !qs.notes.is_empty() {
        b.push(Block::List(qs.notes.clone()));
    }
    b.push(Block::Figure {
        file: "qualification.svg".into(),
        svg: crate::plot::render_svg(&crate::plot::qualify::QualifyFigure::new(
            q,
            &qs.noise_source,
            &qs.qualify.procedure,
        ))?,
        caption: "Predicted latitude 1σ of the procedure (mean over its positions) versus dwell per position, per estimator, as given and with the up axis turned over (flips); the target and the planned dwell.".into(),
    });
    b.push(table(
        &[
            "estimator",
            "flips",
            "positions",
            "σ ′",
            "gyro white ′",
            "gyro bias inst. ′",
            "gyro random walk ′",
            "accel ′",
            "best σ ′",
            "dwell needed",
            "verdict",
        ],
        &[
            false, false, true, true, true, true, true, true, true, true, false,
        ],
        qualification_table::rows(q, BeyondModel::Explained)
            .into_iter()
            .map(Vec::from)
            .collect(),
    ));
    b.push(Block::Para("σ is the root-sum-square of the gyro white-noise, bias-instability and random-walk columns and the accelerometer column (itself the root-sum-square of its three parts).".into()));
    b.push(Block::List(
        q.variants
            .iter()
            .map(|v| {
                format!(
                    "{}{}: {}",
                    v.estimator,
                    if v.flipped {
                        ", with flips"
                    } else {
                        ", as given"
                    },
                    v.reason
                )
            })
            .collect(),
    ));
    Ok(Some(Section {
        id: "qualification",
        title: "7. Qualification".into(),
        blocks: b,
    }))
}

/// Section 8, Specification: PASS/FAIL per line with its margin.
fn specification_section(r: &Report) -> Option<Section> {
    let sp = r.specification.as_ref()?;
    let b = vec![
        Block::Para(format!("Overall verdict: {}", sp.verdict)),
        table(
            &["quantity", "parameter", "|value|", "limit", "margin", "unit", "verdict"],
            &[false, false, true, true, true, false, false],
            sp.lines
                .iter()
                .map(|l| {
                    vec![
                        l.quantity.clone(),
                        l.parameter.clone(),
                        unsigned_opt(l.abs_value),
                        unsigned(l.limit),
                        signed_opt(l.margin),
                        l.unit.clone(),
                        l.verdict.clone(),
                    ]
                })
                .collect(),
        ),
        Block::Para("Margin = limit − |value|; a parameter the procedure could not determine is NOT DETERMINED, never PASS.".into()),
    ];
    Some(Section {
        id: "specification",
        title: "8. Specification".into(),
        blocks: b,
    })
}
