//! The sweep figure — the source paper's Fig. 3: latitude error
//! (arc-minutes) versus table heading 0–360°, before and after calibration
//! on the same axes, each point with its ±1σ error bar (before: noise-limited; after: noise and, with a calibration covariance, the calibration part) and the
//! fitted first harmonic as a line, labelled with its formula
//! δφ = m + A cos(ψ − ψ_A). The x ticks are the sweep's headings (integers
//! without `.0`); the legend gives the RMS before/after and says that the
//! error bars are ±1σ. SVG or PNG by extension, text in the
//! embedded DejaVu Sans ([`crate::plot::register_fonts`]) so it renders on a
//! machine without system fonts. The image is written atomically
//! ([`crate::io::atomic`]).

use crate::calibrate::sweep::{Harmonic, SweepReport};
use crate::error::Result;
use crate::io::atomic::write_atomic;
use crate::io::number_format::{fixed, fixed_opt};
use crate::plot::{format_of, Figure, FONT};
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

const W: u32 = 1000;
const H: u32 = 640;

fn harmonic_curve(h: &Harmonic) -> Vec<(f64, f64)> {
    (0..=360)
        .map(|d| {
            let x = d as f64;
            let y = h.mean_arcmin + h.amplitude_arcmin * (x - h.phase_deg).to_radians().cos();
            (x, y)
        })
        .collect()
}

/// A heading tick label: an integer without `.0`, else one decimal.
fn heading_label(x: f64) -> String {
    if (x - x.round()).abs() < 1e-6 {
        format!("{}", x.round() as i64)
    } else {
        fixed(x, 1)
    }
}

/// `δφ = m + A cos(ψ − ψ_A)` with the fitted numbers.
pub fn formula(h: &Harmonic) -> String {
    let m = if h.mean_arcmin < 0.0 {
        format!("−{}", fixed(-h.mean_arcmin, 2))
    } else {
        fixed(h.mean_arcmin, 2)
    };
    format!(
        "δφ = {m}′ + {}′ cos(ψ − {}°)",
        fixed(h.amplitude_arcmin, 2),
        fixed(h.phase_deg, 1)
    )
}

/// The chart's coordinates: heading 0–360° × latitude error, arc-minutes.
type SweepChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn err<E: std::error::Error + Send + Sync>(x: DrawingAreaErrorKind<E>) -> String {
    x.to_string()
}

/// Draw the figure in four steps: the axes ([`y_range`], [`heading_ticks`],
/// [`draw_heading_ticks`]), the before points and harmonic
/// ([`draw_before`]), the after ones ([`draw_after`]), and the legend.
fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    r: &SweepReport,
    title: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (lo, hi) = y_range(r);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 22))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..360f64, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("table heading ψ, degrees (clockwise)")
        .y_desc("latitude error, arc-minutes")
        .x_labels(0)
        .y_label_formatter(&|v| crate::plot::tick_label(*v))
        .disable_x_mesh()
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(err)?;
    draw_heading_ticks(&mut chart, &heading_ticks(r), lo, hi)?;
    chart
        .draw_series(LineSeries::new([(0.0, 0.0), (360.0, 0.0)], BLACK.mix(0.4)))
        .map_err(err)?;
    draw_before(&mut chart, r)?;
    draw_after(&mut chart, r)?;
    crate::plot::draw_legend(&mut chart, 14, BLACK.mix(0.5).into())?;
    root.present().map_err(err)?;
    Ok(())
}

/// The y range: every point with its ±1σ and both harmonics' extremes,
/// always including 0, padded, with headroom above the data for the
/// legend (five lines at most).
fn y_range(r: &SweepReport) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in &r.positions {
        let s = p
            .sigma_arcmin
            .unwrap_or(0.0)
            .max(p.sigma_after_arcmin.unwrap_or(0.0));
        for v in [Some(p.error_arcmin), p.error_after_arcmin]
            .into_iter()
            .flatten()
        {
            lo = lo.min(v - s);
            hi = hi.max(v + s);
        }
    }
    for h in [&r.harmonic_before, &r.harmonic_after]
        .into_iter()
        .flatten()
    {
        lo = lo.min(h.mean_arcmin - h.amplitude_arcmin);
        hi = hi.max(h.mean_arcmin + h.amplitude_arcmin);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        lo = -1.0;
        hi = 1.0;
    }
    lo = lo.min(0.0);
    hi = hi.max(0.0);
    let pad = ((hi - lo) * 0.08).max(0.05);
    // Headroom above the data for the legend (five lines at most).
    (lo - pad, hi + pad + (hi - lo) * 0.5)
}

/// The x ticks: the sweep's headings in [0°, 360°), each once; every 30°
/// when the sweep has fewer than two.
fn heading_ticks(r: &SweepReport) -> Vec<f64> {
    let mut ticks: Vec<f64> = r
        .positions
        .iter()
        .map(|p| p.heading_deg.rem_euclid(360.0))
        .collect();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    if ticks.len() < 2 {
        ticks = (0..12).map(|k| f64::from(k) * 30.0).collect();
    }
    ticks
}

/// x ticks at the sweep's headings: a light grid line, a tick and a label.
fn draw_heading_ticks<DB: DrawingBackend>(
    chart: &mut SweepChart<'_, DB>,
    ticks: &[f64],
    lo: f64,
    hi: f64,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let grid = RGBColor(235, 235, 235);
    for &t in ticks {
        chart
            .draw_series(LineSeries::new([(t, lo), (t, hi)], grid.stroke_width(1)))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((t, lo))
                    + PathElement::new(vec![(0, 0), (0, 5)], BLACK.stroke_width(1))
                    + Text::new(
                        heading_label(t),
                        (0, 8),
                        TextStyle::from((FONT, 15).into_font()).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Center,
                                plotters::style::text_anchor::VPos::Top,
                            ),
                        ),
                    ),
            ))
            .map_err(err)?;
    }
    Ok(())
}

const BEFORE: RGBColor = RGBColor(200, 60, 40);
const AFTER: RGBColor = RGBColor(30, 90, 200);

/// ±1σ error bars of (heading, error, σ) points: a vertical segment with
/// 2° wide caps.
fn error_bars(
    vals: Vec<(f64, f64, f64)>,
    c: RGBColor,
) -> impl Iterator<Item = PathElement<(f64, f64)>> {
    vals.into_iter().flat_map(move |(x, y, s)| {
        [
            PathElement::new(vec![(x, y - s), (x, y + s)], c.stroke_width(1)),
            PathElement::new(vec![(x - 2.0, y - s), (x + 2.0, y - s)], c.stroke_width(1)),
            PathElement::new(vec![(x - 2.0, y + s), (x + 2.0, y + s)], c.stroke_width(1)),
        ]
    })
}

/// The uncalibrated points (circles) with their error bars and their
/// first harmonic.
fn draw_before<DB: DrawingBackend>(
    chart: &mut SweepChart<'_, DB>,
    r: &SweepReport,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let before = BEFORE;
    let pts_b: Vec<(f64, f64, f64)> = r
        .positions
        .iter()
        .map(|p| {
            (
                p.heading_deg.rem_euclid(360.0),
                p.error_arcmin,
                p.sigma_arcmin.unwrap_or(0.0),
            )
        })
        .collect();
    chart
        .draw_series(error_bars(pts_b.clone(), before))
        .map_err(err)?;
    chart
        .draw_series(
            pts_b
                .iter()
                .map(|&(x, y, _)| Circle::new((x, y), 5, before.filled())),
        )
        .map_err(err)?
        .label(format!(
            "before calibration, RMS {}′ (error bars ±1σ)",
            fixed(r.rms_before_arcmin, 2)
        ))
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, before.filled()));
    if let Some(h) = &r.harmonic_before {
        chart
            .draw_series(LineSeries::new(harmonic_curve(h), before.stroke_width(2)))
            .map_err(err)?
            .label(format!("first harmonic before: {}", formula(h)))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], before.stroke_width(2)));
    }
    Ok(())
}

/// The calibrated points (triangles) with their error bars and their
/// first harmonic, labelled with the kind of "after"; nothing without a
/// calibration.
fn draw_after<DB: DrawingBackend>(
    chart: &mut SweepChart<'_, DB>,
    r: &SweepReport,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let after = AFTER;
    let pts_a: Vec<(f64, f64, f64)> = r
        .positions
        .iter()
        .filter_map(|p| {
            p.error_after_arcmin.map(|v| {
                (
                    p.heading_deg.rem_euclid(360.0),
                    v,
                    p.sigma_after_arcmin.or(p.sigma_arcmin).unwrap_or(0.0),
                )
            })
        })
        .collect();
    if !pts_a.is_empty() {
        let label = match r.after {
            crate::calibrate::sweep::AfterKind::OutOfSample => {
                "after calibration (another session)"
            }
            crate::calibrate::sweep::AfterKind::InSample => {
                "after calibration (same session: in-sample)"
            }
            crate::calibrate::sweep::AfterKind::Holdout => {
                "after calibration (leave-one-position-out)"
            }
            crate::calibrate::sweep::AfterKind::None => "after",
        };
        chart
            .draw_series(error_bars(pts_a.clone(), after))
            .map_err(err)?;
        chart
            .draw_series(
                pts_a
                    .iter()
                    .map(|&(x, y, _)| TriangleMarker::new((x, y), 7, after.filled())),
            )
            .map_err(err)?
            .label(format!(
                "{label}, RMS {}′ (error bars ±1σ)",
                fixed_opt(r.rms_after_arcmin, 2)
            ))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 7, after.filled()));
        if let Some(h) = &r.harmonic_after {
            chart
                .draw_series(LineSeries::new(harmonic_curve(h), after.stroke_width(2)))
                .map_err(err)?
                .label(format!("first harmonic after: {}", formula(h)))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], after.stroke_width(2))
                });
        }
    }
    Ok(())
}

/// The sweep figure of one report, with its title.
pub struct SweepFigure<'a> {
    /// The sweep.
    pub report: &'a SweepReport,
    /// Title (site and IMU).
    pub title: &'a str,
}

impl Figure for SweepFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.report, self.title)
    }
}

/// The sweep figure as an SVG document (for embedding in a report).
///
/// # Errors
/// A drawing failure.
pub fn svg(r: &SweepReport, title: &str) -> Result<String> {
    crate::plot::render_svg(&SweepFigure { report: r, title })
}

/// Draw the sweep figure to `path` (`.svg` or `.png`); `title` names the
/// site and IMU; an existing file is replaced only with `force`.
///
/// # Errors
/// An extension other than .svg/.png; an existing file without `force`; a
/// drawing or write failure.
pub fn plot(r: &SweepReport, path: &Path, title: &str, force: bool) -> Result<()> {
    let bytes = crate::plot::render(&SweepFigure { report: r, title }, format_of(path, "plot")?)?;
    write_atomic(path, &bytes, "plot", force)
}
