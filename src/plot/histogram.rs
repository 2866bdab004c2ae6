//! A histogram of one parameter over a lot of units, with the
//! specification's limits drawn as vertical lines (LSL, USL) and the lot's
//! mean dashed: the figure of each parameter in the lot report
//! (`strapcal lot --out`). The bins are given (edges and counts, computed
//! by the caller, `records::lot`); values, edges and limits are in the
//! display unit named by `x_label` (the caller converts once).

use crate::plot::{tick_label, Figure, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One parameter's histogram.
#[derive(Debug, Clone)]
pub struct Histogram {
    /// Title (parameter and lot).
    pub title: String,
    /// The x axis' description with its unit.
    pub x_label: String,
    /// Bin edges, ascending (`counts.len() + 1` of them).
    pub edges: Vec<f64>,
    /// Units per bin.
    pub counts: Vec<usize>,
    /// Lower and upper specification limits, when specified.
    pub limits: Option<(f64, f64)>,
    /// The lot's mean.
    pub mean: f64,
}

const LIMIT_COLOUR: RGBColor = RGBColor(200, 0, 0);
const BAR_COLOUR: RGBColor = RGBColor(70, 120, 180);

impl Figure for Histogram {
    fn size(&self) -> (u32, u32) {
        (800, 420)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
        root.fill(&WHITE).map_err(e)?;
        let (Some(&first), Some(&last)) = (self.edges.first(), self.edges.last()) else {
            return Err("a histogram without bins".into());
        };
        let (mut x0, mut x1) = (first, last);
        if let Some((lo, hi)) = self.limits {
            x0 = x0.min(lo);
            x1 = x1.max(hi);
        }
        let pad = 0.05 * (x1 - x0).max(f64::MIN_POSITIVE);
        let (x0, x1) = (x0 - pad, x1 + pad);
        let top = self.counts.iter().copied().max().unwrap_or(0) + 1;
        let y1 = top as f64 * 1.15;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FONT, 18))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc("units")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_label_formatter(&|v| tick_label(*v))
            // Counts are whole: no label between integers.
            .y_label_formatter(&|v| {
                if v.fract() == 0.0 {
                    tick_label(*v)
                } else {
                    String::new()
                }
            })
            .draw()
            .map_err(e)?;
        chart
            .draw_series(
                self.edges
                    .windows(2)
                    .zip(&self.counts)
                    .filter(|(_, c)| **c > 0)
                    .map(|(w, c)| {
                        Rectangle::new([(w[0], 0.0), (w[1], *c as f64)], BAR_COLOUR.filled())
                    }),
            )
            .map_err(e)?;
        chart
            .draw_series(self.edges.windows(2).zip(&self.counts).map(|(w, c)| {
                Rectangle::new([(w[0], 0.0), (w[1], *c as f64)], BLACK.stroke_width(1))
            }))
            .map_err(e)?;
        let label = |text: String, x: f64| {
            Text::new(
                text,
                (x, y1 * 0.97),
                (FONT, 13).into_font().color(&LIMIT_COLOUR).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Top,
                    ),
                ),
            )
        };
        if let Some((lo, hi)) = self.limits {
            for (name, x) in [("LSL", lo), ("USL", hi)] {
                chart
                    .draw_series(LineSeries::new(
                        vec![(x, 0.0), (x, y1 * 0.9)],
                        LIMIT_COLOUR.stroke_width(2),
                    ))
                    .map_err(e)?;
                chart
                    .draw_series(std::iter::once(label(
                        format!("{name} {}", tick_label(x)),
                        x,
                    )))
                    .map_err(e)?;
            }
        }
        chart
            .draw_series(DashedLineSeries::new(
                vec![(self.mean, 0.0), (self.mean, y1 * 0.85)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("mean {}", tick_label(self.mean)),
                (self.mean, y1 * 0.86),
                (FONT, 12)
                    .into_font()
                    .color(&BLACK)
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Left,
                        plotters::style::text_anchor::VPos::Bottom,
                    )),
            )))
            .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
}
