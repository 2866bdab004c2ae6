//! Figures of a calibration fit for the report, written directly as SVG
//! text (deterministic, font-family sans-serif, no scripts): the
//! correlation matrix of the fitted parameters as a heat map (blue −1,
//! white 0, red +1; each cell carries its value as a tooltip `<title>`),
//! and the standardized residuals per step as a horizontal bar chart with
//! reference lines at 1 and 3.

use crate::io::number_format::{fixed, fixed_signed};
use std::fmt::Write;

/// Escape text for SVG/XML content and attributes.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// Diverging colour for a correlation in [−1, 1] (ColorBrewer RdBu ends).
fn colour(r: f64) -> String {
    let r = if r.is_finite() {
        r.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let (end, t) = if r < 0.0 {
        ((33.0, 102.0, 172.0), -r)
    } else {
        ((178.0, 24.0, 43.0), r)
    };
    let mix = |e: f64| (255.0 + (e - 255.0) * t).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(end.0), mix(end.1), mix(end.2))
}

const CHAR_W: f64 = 6.6;

/// The correlation matrix as an SVG heat map.
pub fn correlation_svg(names: &[String], corr: &[Vec<f64>]) -> String {
    let n = names.len().max(1);
    let cell = (560.0 / n as f64).clamp(10.0, 28.0);
    let label_w = names.iter().map(|s| s.chars().count()).max().unwrap_or(4) as f64 * CHAR_W + 10.0;
    let left = label_w;
    let top = label_w;
    let grid = cell * n as f64;
    let legend_w = 90.0;
    let w = left + grid + legend_w;
    let h = top + grid + 20.0;
    let mut s = String::new();
    svg_open(&mut s, w, h, "correlation matrix of the fitted parameters");
    for (i, name) in names.iter().enumerate() {
        let y = top + cell * (i as f64 + 0.5);
        let _ = write!(
            s,
            r#"<text x="{}" y="{y}" text-anchor="end" dominant-baseline="middle">{}</text>"#,
            fixed(left - 4.0, 1),
            xml_escape(name),
            y = fixed(y, 1)
        );
        let x = left + cell * (i as f64 + 0.5);
        let _ = write!(
            s,
            r#"<text transform="translate({x},{}) rotate(-90)" text-anchor="start" dominant-baseline="middle">{}</text>"#,
            fixed(top - 4.0, 1),
            xml_escape(name),
            x = fixed(x, 1)
        );
    }
    for (i, row) in corr.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let _ = write!(
                s,
                r##"<rect x="{}" y="{}" width="{cell}" height="{cell}" fill="{}" stroke="#ffffff" stroke-width="0.5"><title>{} / {}: {}</title></rect>"##,
                fixed(left + cell * j as f64, 1),
                fixed(top + cell * i as f64, 1),
                colour(v),
                xml_escape(&names[i]),
                xml_escape(names.get(j).map_or("", |s| s.as_str())),
                fixed_signed(v, 3),
                cell = fixed(cell, 1)
            );
        }
    }
    let _ = write!(
        s,
        r##"<rect x="{left}" y="{top}" width="{grid}" height="{grid}" fill="none" stroke="#555555"/>"##,
        left = fixed(left, 1),
        top = fixed(top, 1),
        grid = fixed(grid, 1)
    );
    // Colour scale.
    let lx = left + grid + 20.0;
    let steps = 20;
    let sh = grid.min(240.0) / steps as f64;
    for k in 0..steps {
        let v = 1.0 - 2.0 * (k as f64 + 0.5) / steps as f64;
        let _ = write!(
            s,
            r#"<rect x="{lx}" y="{}" width="16" height="{}" fill="{}"/>"#,
            fixed(top + sh * k as f64, 1),
            fixed(sh + 0.3, 2),
            colour(v),
            lx = fixed(lx, 1)
        );
    }
    for (v, frac) in [("+1", 0.0), ("0", 0.5), ("−1", 1.0)] {
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" dominant-baseline="middle">{v}</text>"#,
            fixed(lx + 20.0, 1),
            fixed(top + sh * steps as f64 * frac, 1)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Standardized residuals per step as a horizontal bar chart: the RMS of
/// the step's residuals as a bar, its largest |residual| as a tick.
pub fn residuals_svg(rows: &[(String, f64, f64)]) -> String {
    let label_w =
        rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(4) as f64 * CHAR_W + 10.0;
    let row_h = 15.0;
    let plot_w = 460.0;
    let top = 30.0;
    let vmax = rows
        .iter()
        .map(|r| r.2)
        .filter(|v| v.is_finite())
        .fold(3.5f64, f64::max)
        .ceil();
    let w = label_w + plot_w + 30.0;
    let h = top + row_h * rows.len() as f64 + 40.0;
    let sx = |v: f64| label_w + plot_w * (v.clamp(0.0, vmax) / vmax);
    let mut s = String::new();
    svg_open(&mut s, w, h, "standardized residuals per step");
    let _ = write!(
        s,
        r##"<rect x="{label_w}" y="8" width="14" height="10" fill="#4a7ab5"/><text x="{}" y="17">RMS of the step's standardized residuals</text><line x1="{}" y1="13" x2="{}" y2="13" stroke="#b22222" stroke-width="2"/><text x="{}" y="17">largest |residual|</text>"##,
        fixed(label_w + 18.0, 1),
        fixed(label_w + 280.0, 1),
        fixed(label_w + 292.0, 1),
        fixed(label_w + 296.0, 1),
        label_w = fixed(label_w, 1)
    );
    for (i, (label, rms, max)) in rows.iter().enumerate() {
        let y = top + row_h * i as f64;
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" text-anchor="end" dominant-baseline="middle">{}</text><rect x="{label_w}" y="{}" width="{}" height="{}" fill="#4a7ab5"><title>{}: RMS {}, max {}</title></rect><line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#b22222" stroke-width="2"/>"##,
            fixed(label_w - 4.0, 1),
            fixed(y + row_h / 2.0, 1),
            xml_escape(label),
            fixed(y + 2.0, 1),
            fixed(sx(*rms) - label_w, 1),
            fixed(row_h - 4.0, 1),
            xml_escape(label),
            fixed(*rms, 2),
            fixed(*max, 2),
            fixed(sx(*max), 1),
            fixed(y + 1.0, 1),
            fixed(sx(*max), 1),
            fixed(y + row_h - 1.0, 1),
            label_w = fixed(label_w, 1)
        );
    }
    let bottom = top + row_h * rows.len() as f64;
    let _ = write!(
        s,
        r##"<line x1="{label_w}" y1="{top}" x2="{label_w}" y2="{bottom}" stroke="#555555"/><line x1="{label_w}" y1="{bottom}" x2="{}" y2="{bottom}" stroke="#555555"/>"##,
        fixed(label_w + plot_w, 1),
        label_w = fixed(label_w, 1),
        top = fixed(top, 1),
        bottom = fixed(bottom, 1)
    );
    let mut k = 0.0;
    while k <= vmax + 1e-9 {
        let x = sx(k);
        let dash = if k == 1.0 || k == 3.0 {
            r##" stroke="#888888" stroke-dasharray="3,3""##
        } else {
            r##" stroke="#dddddd""##
        };
        let _ = write!(
            s,
            r#"<line x1="{x}" y1="{top}" x2="{x}" y2="{bottom}"{dash}/><text x="{x}" y="{}" text-anchor="middle">{}</text>"#,
            fixed(bottom + 14.0, 1),
            k as i64,
            x = fixed(x, 1),
            top = fixed(top, 1),
            bottom = fixed(bottom, 1)
        );
        k += 1.0;
    }
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">standardized residual (predicted − measured)/σ</text>"#,
        fixed(label_w + plot_w / 2.0, 1),
        fixed(bottom + 32.0, 1)
    );
    s.push_str("</svg>\n");
    s
}

/// The opening `<svg>` element of a `w` × `h` px figure (the embedded
/// font family, 11 px, `role="img"` with `label`) and its white background.
fn svg_open(s: &mut String, w: f64, h: f64, label: &str) {
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11" role="img" aria-label="{label}">"#,
        w = fixed(w, 0),
        h = fixed(h, 0)
    );
    let _ = write!(
        s,
        r#"<rect width="{w}" height="{h}" fill="white"/>"#,
        w = fixed(w, 0),
        h = fixed(h, 0)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_at_ends() {
        assert_eq!(colour(0.0), "#ffffff");
        assert_eq!(colour(1.0), "#b2182b");
        assert_eq!(colour(-1.0), "#2166ac");
        assert_eq!(colour(f64::NAN), "#ffffff");
    }

    #[test]
    fn labels_are_escaped() {
        let s = residuals_svg(&[("<a&b>".into(), 1.0, 2.0)]);
        assert!(s.contains("&lt;a&amp;b&gt;"));
        assert!(!s.contains("<a&b>"));
    }
}
