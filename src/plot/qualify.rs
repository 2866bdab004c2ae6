//! The qualification figure: latitude 1σ (arc-minutes) versus dwell per
//! position (s), log–log, one line per estimator × flip variant (the
//! procedure's mean over its positions), the target as a labelled
//! horizontal line, the planned dwell as a dashed vertical line, and the
//! first-order model's limit ([`LINEAR_LIMIT_RAD`]) where a curve reaches
//! it: σ above it are not drawn, they mean nothing.

use crate::error::Result;
use crate::io::number_format::fixed;
use crate::plot::{log_ticks, tick_label, Figure, FONT};
use crate::qualify::{Qualification, LINEAR_LIMIT_RAD};
use plotters::coord::combinators::BindKeyPoints;
use plotters::coord::Shift;
use plotters::prelude::*;

const ARCMIN_PER_RAD: f64 = 1.0 / crate::geo::units::RAD_PER_ARCMIN;

/// σ versus dwell of one qualification, with its title.
pub struct QualifyFigure<'a> {
    /// The prediction.
    pub q: &'a Qualification,
    /// Title (IMU, procedure, latitude).
    pub title: String,
}

impl<'a> QualifyFigure<'a> {
    /// The figure with the standard title.
    pub fn new(q: &'a Qualification, imu: &str, procedure: &str) -> Self {
        QualifyFigure {
            q,
            title: format!(
                "Latitude 1σ vs dwell — {imu}, {procedure}, φ = {}°",
                fixed(q.latitude_deg, 2)
            ),
        }
    }
}

impl Figure for QualifyFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 650)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let q = self.q;
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let limit = LINEAR_LIMIT_RAD * ARCMIN_PER_RAD;
        let drawn = |v: f64| v.is_finite() && v > 0.0 && v <= limit;
        let all = q
            .variants
            .iter()
            .flat_map(|v| v.sigma_mean_arcmin.iter().copied())
            .chain([q.target_arcmin])
            .filter(|v| drawn(*v));
        let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
        let beyond = q
            .variants
            .iter()
            .flat_map(|v| v.sigma_mean_arcmin.iter())
            .any(|v| *v > limit);
        let (lo, hi) = (lo / 2.0, if beyond { limit * 1.5 } else { hi * 2.0 });
        let x0 = q.dwell_grid_s.first().copied().unwrap_or(1.0);
        let x1 = q.dwell_grid_s.last().copied().unwrap_or(1e6).max(x0 * 10.0);
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FONT, 20))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
                (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)),
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("dwell per position (s)")
            .y_desc("latitude 1σ (arc-minutes)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_label_formatter(&|v| tick_label(*v))
            .y_label_formatter(&|v| tick_label(*v))
            .draw()
            .map_err(e)?;
        let colours = [BLUE, RED, GREEN, MAGENTA];
        for (i, v) in q.variants.iter().enumerate() {
            let c = colours[i % colours.len()];
            let style = if v.flipped {
                c.stroke_width(3)
            } else {
                c.stroke_width(2)
            };
            let pts: Vec<(f64, f64)> = q
                .dwell_grid_s
                .iter()
                .copied()
                .zip(v.sigma_mean_arcmin.iter().copied())
                .filter(|(_, s)| drawn(*s))
                .collect();
            let label = if drawn(v.best_sigma_arcmin) {
                format!(
                    "{}{} — best {}′ at {} s",
                    v.estimator,
                    if v.flipped { ", with flips" } else { "" },
                    tick_label(v.best_sigma_arcmin),
                    tick_label(v.best_dwell_s.round())
                )
            } else {
                format!(
                    "{}{} — beyond the first-order model at every dwell",
                    v.estimator,
                    if v.flipped { ", with flips" } else { "" }
                )
            };
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 25, y)], c.stroke_width(2))
                });
        }
        let t = q.target_arcmin;
        chart
            .draw_series(LineSeries::new(
                vec![(x0, t), (x1, t)],
                BLACK.stroke_width(1),
            ))
            .map_err(e)?
            .label(format!("target {}′", tick_label(t)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 25, y)], BLACK));
        chart
            .draw_series(std::iter::once(Text::new(
                format!("target {}′", tick_label(t)),
                (x0 * 1.15, t * 1.04),
                (FONT, 13)
                    .into_font()
                    .color(&BLACK)
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Left,
                        plotters::style::text_anchor::VPos::Bottom,
                    )),
            )))
            .map_err(e)?;
        if beyond {
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, limit), (x1, limit)],
                    3,
                    3,
                    grey.stroke_width(1),
                ))
                .map_err(e)?
                .label(format!(
                    "first-order model limit {}′ ({}°): larger σ not drawn",
                    tick_label(limit),
                    tick_label(LINEAR_LIMIT_RAD.to_degrees())
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], grey));
        }
        let d = q.dwell_s;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(d, lo), (d, hi)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(e)?
            .label(format!("planned dwell {} s", tick_label(d.round())))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], BLACK));
        crate::plot::draw_legend(&mut chart, 13, BLACK.into())?;
        root.present().map_err(e)?;
        Ok(())
    }
}

/// The figure as SVG or PNG bytes for `path`'s extension.
///
/// # Errors
/// An extension other than .svg/.png (field `plot`); a drawing failure.
pub fn render(
    q: &Qualification,
    imu: &str,
    procedure: &str,
    path: &std::path::Path,
) -> Result<Vec<u8>> {
    crate::plot::render(
        &QualifyFigure::new(q, imu, procedure),
        crate::plot::format_of(path, "plot")?,
    )
}
