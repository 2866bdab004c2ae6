//! Shared plotting set-up: the embedded DejaVu Sans font (so PNG text renders
//! on machines without system fonts), choosing SVG or PNG by extension,
//! the one render path ([`Figure`] → [`render`] → bytes, published by the
//! caller with [`crate::io::atomic`]) and the tick rules of the log axes.
//!
//! Every figure is drawn by plotters into memory: SVG into a string, PNG
//! into an RGB buffer encoded by the `png` crate. Nothing here writes a file.

pub mod allan;
pub mod calibration;
pub mod histogram;
pub mod history;
pub mod qualify;
pub mod sweep;

use crate::error::{Error, Location, Result};
use crate::io::number_format::{exponent, fixed};
use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, SVGBackend};
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans (Bitstream Vera derivative, permissive licence:
/// `assets/fonts/DejaVuSans-LICENSE.txt`).
pub const DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Font family name to use in plotters text styles.
pub const FONT: &str = "sans-serif";

/// Register the embedded font with plotters (idempotent).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
            plotters::style::FontStyle::Italic,
            plotters::style::FontStyle::Oblique,
        ] {
            let _ = plotters::style::register_font(FONT, style, DEJAVU_SANS);
        }
    });
}

/// Output format of a plot, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotFormat {
    /// `.svg`
    Svg,
    /// `.png`
    Png,
}

/// Pick the format from `path`'s extension (`--plot` is the flag named in errors).
pub fn format_of(path: &Path, option: &str) -> Result<PlotFormat> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("svg") => Ok(PlotFormat::Svg),
        Some("png") => Ok(PlotFormat::Png),
        _ => Err(Error::input(
            Location::argument(option),
            format!(
                "'{}': expected a file name ending in .svg or .png",
                path.display()
            ),
        )),
    }
}

/// Encode an RGB8 buffer (as filled by plotters' `BitMapBackend::with_buffer`)
/// as PNG bytes.
pub fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // The default filter is adaptive (per-row heuristics).
        enc.set_compression(png::Compression::High);
        let fail = |e: png::EncodingError| Error::Computation(format!("cannot encode PNG: {e}"));
        let mut w = enc.write_header().map_err(fail)?;
        w.write_image_data(rgb).map_err(fail)?;
    }
    Ok(out)
}

/// A figure that plotters can draw on any backend.
pub trait Figure {
    /// Size in pixels (width, height).
    fn size(&self) -> (u32, u32);
    /// Draw the whole figure onto `root` (filling the background too).
    ///
    /// # Errors
    /// A drawing failure, in words.
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static;
}

fn draw_error(m: String) -> Error {
    Error::Computation(format!("cannot draw the plot: {m}"))
}

/// The figure as an SVG document.
///
/// # Errors
/// A drawing failure.
pub fn render_svg<F: Figure>(fig: &F) -> Result<String> {
    register_fonts();
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, fig.size()).into_drawing_area();
        fig.draw(root).map_err(draw_error)?;
    }
    Ok(s)
}

/// The figure as the bytes of an SVG or PNG file (the caller publishes them).
///
/// # Errors
/// A drawing or encoding failure.
pub fn render<F: Figure>(fig: &F, format: PlotFormat) -> Result<Vec<u8>> {
    match format {
        PlotFormat::Svg => render_svg(fig).map(String::into_bytes),
        PlotFormat::Png => {
            register_fonts();
            let (w, h) = fig.size();
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                fig.draw(root).map_err(draw_error)?;
            }
            encode_png(&rgb, w, h)
        }
    }
}

/// Tick values for a logarithmic axis over `[lo, hi]` (`0 < lo < hi`): the
/// coarsest of the mantissa sets 1; 1, 3; 1, 2, 5; 1, 1.5, 2, 3, 4, 5, 7
/// (× 10^k) that puts at least four ticks inside the range, so that a range
/// within one decade (220–440 µg) is labelled too. With more than twelve
/// powers of ten, every n-th one.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        return Vec::new();
    }
    let (e0, e1) = (lo.log10().floor() as i32 - 1, hi.log10().ceil() as i32 + 1);
    let sets: [&[f64]; 4] = [
        &[1.0],
        &[1.0, 3.0],
        &[1.0, 2.0, 5.0],
        &[1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0],
    ];
    let within = |m: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for e in e0..=e1 {
            for &k in m {
                let x = k * 10f64.powi(e);
                if x >= lo * (1.0 - 1e-9) && x <= hi * (1.0 + 1e-9) {
                    v.push(x);
                }
            }
        }
        v
    };
    let mut best = Vec::new();
    for m in sets {
        best = within(m);
        if best.len() >= 4 {
            break;
        }
    }
    if best.len() > 12 {
        let step = best.len().div_ceil(10);
        best = best.into_iter().step_by(step).collect();
    }
    best
}

/// A tick label: up to four significant digits, no trailing zeros, no
/// exponent between 10⁻⁴ and 10⁶ (`0.0003`, `250`, `1500`, `2e+06`).
pub fn tick_label(v: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-4..1e6).contains(&a) {
        return exponent(v, 3)
            .replace(".000e", "e")
            .replace("00e", "e")
            .replace("0e", "e");
    }
    let decimals = if a == 0.0 {
        0
    } else {
        (3 - a.log10().floor() as i32).max(0) as usize
    };
    let s = fixed(v, decimals);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The legend every figure draws: the upper right corner, a white box at
/// 85 % opacity with a `border`, labels in the embedded font at `font_px`.
///
/// # Errors
/// A drawing failure, as text.
pub fn draw_legend<'a, DB, CT>(
    chart: &mut plotters::chart::ChartContext<'a, DB, CT>,
    font_px: u32,
    border: plotters::style::ShapeStyle,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
{
    use plotters::prelude::{Color, SeriesLabelPosition, WHITE};
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(border)
        .label_font((FONT, f64::from(font_px)))
        .draw()
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_label_a_range_within_one_decade() {
        // The ADIS16405 accelerometer minima (220–440 µg) in a 150–700 range.
        let t = log_ticks(150.0, 700.0);
        assert!(t.len() >= 4, "{t:?}");
        assert!(t.iter().any(|v| (220.0..=440.0).contains(v)), "{t:?}");
        // Many decades: powers of ten, at most twelve.
        let t = log_ticks(1e-3, 1e9);
        assert!(t.len() <= 12 && t.len() >= 4, "{t:?}");
        assert!(log_ticks(0.0, 1.0).is_empty());
        assert!(log_ticks(f64::NAN, 1.0).is_empty());
    }

    #[test]
    fn tick_labels_have_no_trailing_zeros() {
        assert_eq!(tick_label(1000.0), "1000");
        assert_eq!(tick_label(0.3), "0.3");
        assert_eq!(tick_label(1.5), "1.5");
        assert_eq!(tick_label(250.0), "250");
        assert_eq!(tick_label(2e6), "2e6");
        assert_eq!(tick_label(f64::INFINITY), "");
    }
}
