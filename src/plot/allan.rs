//! The Allan-deviation figure: log–log, one curve per axis with its χ²
//! error bars, the fitted asymptote of every identified term (dashed), and
//! the identified values in the legend. Gyro axes (deg/h) and accelerometer
//! axes (µg) get separate panels side by side. SVG or PNG by extension,
//! text in the embedded DejaVu Sans font ([`crate::plot`]).

use crate::allan::identify::TermKind;
use crate::allan::report::{AllanDoc, AxisDoc};
use crate::allan::Sensor;
use crate::error::Result;
use crate::io::number_format::compact;
use crate::plot::{format_of, log_ticks, tick_label, Figure, FONT};
use plotters::coord::combinators::BindKeyPoints;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Check that `path` has a plot extension (`--plot`).
pub fn check_path(path: &Path) -> Result<()> {
    format_of(path, "plot").map(|_| ())
}

fn colour(i: usize) -> RGBColor {
    [
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(31, 119, 180),
    ][i % 3]
}

fn display(sensor: Sensor) -> (&'static str, f64) {
    match sensor {
        Sensor::Gyro => (
            "Allan deviation, °/h",
            180.0 / std::f64::consts::PI * 3600.0,
        ),
        Sensor::Accel => (
            "Allan deviation, µg",
            1.0 / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-6),
        ),
    }
}

fn perr(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    axes: &[&AxisDoc],
    sensor: Sensor,
    title: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (ylabel, f) = display(sensor);
    let pts = axes.iter().flat_map(|x| x.points.iter());
    let (mut tmin, mut tmax, mut ymin, mut ymax) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    for p in pts {
        tmin = tmin.min(p.tau_s);
        tmax = tmax.max(p.tau_s);
        if p.ci_low > 0.0 {
            ymin = ymin.min(p.ci_low * f);
        } else {
            ymin = ymin.min(p.adev * f);
        }
        ymax = ymax.max(p.ci_high.min(p.adev * 10.0) * f);
    }
    if tmax <= 0.0 || ymax <= 0.0 || tmin >= tmax {
        return Ok(());
    }
    let (x0, x1) = (tmin / 1.5, tmax * 1.5);
    let (y0, y1) = (ymin / 2.0, ymax * 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
            (y0..y1).log_scale().with_key_points(log_ticks(y0, y1)),
        )
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("τ, s")
        .y_desc(ylabel)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .draw()
        .map_err(perr)?;
    for (i, x) in axes.iter().enumerate() {
        let c = colour(i);
        let line: Vec<(f64, f64)> = x.points.iter().map(|p| (p.tau_s, p.adev * f)).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
            .map_err(perr)?
            .label(x.name.as_str())
            .legend(move |(lx, ly)| {
                PathElement::new(vec![(lx, ly), (lx + 20, ly)], c.stroke_width(2))
            });
        chart
            .draw_series(
                line.iter()
                    .map(|&(t, y)| Circle::new((t, y), 3, c.filled())),
            )
            .map_err(perr)?;
        // Error bars: vertical segments with short caps (±4 % in τ).
        chart
            .draw_series(x.points.iter().flat_map(|p| {
                let lo = (p.ci_low * f).max(y0);
                let hi = (p.ci_high * f).min(y1);
                let (ta, tb) = (p.tau_s / 1.04, p.tau_s * 1.04);
                [
                    PathElement::new(vec![(p.tau_s, lo), (p.tau_s, hi)], c.stroke_width(1)),
                    PathElement::new(vec![(ta, lo), (tb, lo)], c.stroke_width(1)),
                    PathElement::new(vec![(ta, hi), (tb, hi)], c.stroke_width(1)),
                ]
            }))
            .map_err(perr)?;
        // Fitted asymptotes of identified terms.
        for k in TermKind::ALL {
            let Some(t) = x.terms.get(k.key()).filter(|t| t.identified) else {
                continue;
            };
            let (Some(value), Some(tau_min_s), Some(tau_max_s)) =
                (t.value_si, t.tau_min_s, t.tau_max_s)
            else {
                continue;
            };
            let line_c = k.line_from_coefficient(value);
            let (u, uf) = k.units(x.sensor)[0];
            let unit = u
                .replace("sqrt(h)", "√h")
                .replace("sqrt(Hz)", "√Hz")
                .replace("deg", "°")
                .replace("ug", "µg")
                .replace("h2", "h²");
            // The bias-instability line is the flat Allan minimum
            // σ_min = 0.664 B: say both, so the label matches the line.
            let label = if k == TermKind::BiasInstability {
                format!(
                    "{} flat at {} {unit} = 0.664 B, B = {} {unit}",
                    x.name,
                    compact(line_c * uf),
                    compact(value * uf)
                )
            } else {
                format!(
                    "{} {}: {} {unit}",
                    x.name,
                    k.short(x.sensor),
                    compact(value * uf)
                )
            };
            let s = k.slope();
            let (a, b) = ((tau_min_s / 4.0).max(x0), (tau_max_s * 4.0).min(x1));
            let n = 24;
            let seg: Vec<(f64, f64)> = (0..=n)
                .map(|j| {
                    let t = a * (b / a).powf(j as f64 / n as f64);
                    (t, line_c * t.powf(s) * f)
                })
                .filter(|&(_, y)| y >= y0 && y <= y1)
                .collect();
            if seg.len() < 2 {
                continue;
            }
            let style = ShapeStyle::from(c.mix(0.9)).stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(seg, 6, 4, style))
                .map_err(perr)?
                .label(label)
                .legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 6, ly)], style));
        }
    }
    crate::plot::draw_legend(&mut chart, 13, BLACK.into())?;
    Ok(())
}

/// The Allan figure of one analysis.
pub struct AllanFigure<'a>(pub &'a AllanDoc);

impl Figure for AllanFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let n_panels = [Sensor::Gyro, Sensor::Accel]
            .iter()
            .filter(|s| {
                self.0
                    .axes
                    .iter()
                    .any(|x| x.sensor == **s && !x.points.is_empty())
            })
            .count()
            .max(1) as u32;
        (800 * n_panels, 640)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let a = self.0;
        root.fill(&WHITE).map_err(perr)?;
        let name = Path::new(&a.file)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let of = |s: Sensor| -> Vec<&AxisDoc> {
            a.axes
                .iter()
                .filter(|x| x.sensor == s && !x.points.is_empty())
                .collect()
        };
        let (gyro, acc) = (of(Sensor::Gyro), of(Sensor::Accel));
        let panels: Vec<(&[&AxisDoc], Sensor, String)> = [
            (gyro.as_slice(), Sensor::Gyro, format!("{name}: gyro")),
            (
                acc.as_slice(),
                Sensor::Accel,
                format!("{name}: accelerometer"),
            ),
        ]
        .into_iter()
        .filter(|p| !p.0.is_empty())
        .collect();
        if panels.is_empty() {
            return Err("nothing to plot: every analysed channel is constant".into());
        }
        let areas = root.split_evenly((1, panels.len()));
        for (area, (axes, sensor, title)) in areas.iter().zip(panels) {
            panel(area, axes, sensor, &title)?;
        }
        root.present().map_err(perr)?;
        Ok(())
    }
}

/// Render the figure for `path`'s format into bytes (written by the caller).
///
/// # Errors
/// An extension other than .svg/.png (field `plot`); a drawing failure.
pub fn render(a: &AllanDoc, path: &Path) -> Result<Vec<u8>> {
    crate::plot::render(&AllanFigure(a), format_of(path, "plot")?)
}

/// The figure as SVG (for the report).
///
/// # Errors
/// A drawing failure.
pub fn svg(a: &AllanDoc) -> Result<String> {
    crate::plot::render_svg(&AllanFigure(a))
}
