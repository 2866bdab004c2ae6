//! A unit's calibration history: one panel per parameter group (gyro
//! bias, gyro scale, accelerometer bias, …), stacked, each with one
//! series per axis — the value against the calibration date with its
//! expanded uncertainty U (k = 2) as an error bar — and every flagged
//! change marked by a ring around its later point. Dates are Unix seconds
//! on the axis, labelled as calendar dates (UTC); values in the display
//! unit the caller gives in the panel's `y_label` (converted once by the
//! caller, `records::history`).

use crate::plot::{tick_label, Figure, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One point of a series.
#[derive(Debug, Clone, Copy)]
pub struct Point {
    /// Calibration date, Unix s.
    pub time_unix_s: f64,
    /// Value.
    pub value: f64,
    /// U (k = 2), when determined.
    pub expanded_uncertainty: Option<f64>,
    /// The change into this point was flagged.
    pub flagged: bool,
}

/// One parameter (an axis of a group).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend (`x`, `y`, `xy`, …).
    pub name: String,
    /// Points, oldest first.
    pub points: Vec<Point>,
}

/// One parameter group.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title (group and flag count).
    pub title: String,
    /// The y axis' description with its unit.
    pub y_label: String,
    /// Its parameters.
    pub series: Vec<Series>,
}

/// The history figure.
#[derive(Debug, Clone)]
pub struct HistoryFigure {
    /// Title (the serial).
    pub title: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
}

const PANEL_HEIGHT: u32 = 300;

fn colour(i: usize) -> RGBColor {
    [
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(31, 119, 180),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ][i % 6]
}

fn date_label(unix_s: f64) -> String {
    let t = crate::dataset::conditions::Timestamp::format_utc(unix_s.round() as i64);
    t.get(..10).unwrap_or(&t).to_string()
}

impl Figure for HistoryFigure {
    fn size(&self) -> (u32, u32) {
        (900, 40 + PANEL_HEIGHT * self.panels.len().max(1) as u32)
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
        let root = root.titled(&self.title, (FONT, 20)).map_err(e)?;
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        let times = self
            .panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| s.points.iter().map(|p| p.time_unix_s));
        let (t0, t1) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
        if !(t0.is_finite() && t1.is_finite()) {
            return Ok(());
        }
        // A single date gets a ±30-day window; otherwise 8 % either side.
        let pad = if t1 > t0 {
            0.08 * (t1 - t0)
        } else {
            30.0 * 86_400.0
        };
        let (t0, t1) = (t0 - pad, t1 + pad);
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for p in panel.series.iter().flat_map(|s| s.points.iter()) {
                let u = p.expanded_uncertainty.unwrap_or(0.0);
                lo = lo.min(p.value - u);
                hi = hi.max(p.value + u);
            }
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            let span = (hi - lo).max(hi.abs().max(lo.abs()) * 1e-3).max(1e-12);
            let (lo, hi) = (lo - 0.12 * span, hi + 0.25 * span);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(80)
                .build_cartesian_2d(t0..t1, lo..hi)
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_labels(5)
                .y_desc(panel.y_label.as_str())
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 13))
                .x_label_formatter(&|t| date_label(*t))
                .y_label_formatter(&|v| tick_label(*v))
                .draw()
                .map_err(e)?;
            for (i, s) in panel.series.iter().enumerate() {
                let c = colour(i);
                // ± U: a vertical bar with short caps (a cap spans 0.6 %
                // of the date axis).
                let cap = 0.006 * (t1 - t0);
                for p in &s.points {
                    let Some(u) = p.expanded_uncertainty else {
                        continue;
                    };
                    let (t, lo, hi) = (p.time_unix_s, p.value - u, p.value + u);
                    chart
                        .draw_series([
                            PathElement::new(vec![(t, lo), (t, hi)], c.stroke_width(1)),
                            PathElement::new(vec![(t - cap, lo), (t + cap, lo)], c.stroke_width(1)),
                            PathElement::new(vec![(t - cap, hi), (t + cap, hi)], c.stroke_width(1)),
                        ])
                        .map_err(e)?;
                }
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().map(|p| (p.time_unix_s, p.value)),
                        c.stroke_width(1),
                    ))
                    .map_err(e)?;
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .map(|p| Circle::new((p.time_unix_s, p.value), 3, c.filled())),
                    )
                    .map_err(e)?
                    .label(s.name.clone())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 3, c.filled()));
                chart
                    .draw_series(
                        s.points.iter().filter(|p| p.flagged).map(|p| {
                            Circle::new((p.time_unix_s, p.value), 8, BLACK.stroke_width(2))
                        }),
                    )
                    .map_err(e)?;
            }
            if panel
                .series
                .iter()
                .any(|s| s.points.iter().any(|p| p.flagged))
            {
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                    .map_err(e)?
                    .label("flagged change")
                    .legend(|(x, y)| Circle::new((x + 8, y), 6, BLACK.stroke_width(2)));
            }
            crate::plot::draw_legend(&mut chart, 12, BLACK.into())?;
        }
        root.present().map_err(e)?;
        Ok(())
    }
}
