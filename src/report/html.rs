//! `report.html`: one self-contained file — inline CSS and inline SVG, no
//! scripts, no network references — that prints cleanly to A4 and Letter
//! (`@page` margins, one section per page, tables with fixed layout that
//! wrap instead of clipping, rows that do not split across pages). Every
//! user string is HTML-escaped.

use super::layout::{Block, Section};
use super::Report;
use std::fmt::Write;

/// Escape text for HTML content and attribute values.
pub fn escape(s: &str) -> String {
    crate::plot::calibration::xml_escape(s)
}

const CSS: &str = r#"
:root { color-scheme: light; }
body { font-family: "DejaVu Sans", sans-serif; font-size: 10pt; line-height: 1.35; color: #111; background: #fff; max-width: 190mm; margin: 12mm auto; padding: 0 6mm; }
h1 { font-size: 17pt; margin: 0 0 2mm 0; }
h2 { font-size: 13.5pt; border-bottom: 1.5pt solid #333; padding-bottom: 1mm; margin-top: 8mm; }
h3 { font-size: 11pt; margin: 5mm 0 2mm 0; }
p.sub { color: #444; margin: 0 0 4mm 0; }
table { border-collapse: collapse; width: 100%; table-layout: fixed; margin: 2mm 0 4mm 0; font-size: 8.5pt; }
th, td { border: 0.5pt solid #999; padding: 1.2mm 1.5mm; vertical-align: top; text-align: left; overflow-wrap: anywhere; word-break: break-word; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
div.attention { border: 1.5pt solid #333; padding: 1mm 3mm; margin: 2mm 0 4mm 0; break-inside: auto; }
div.attention h3 { margin: 1mm 0; }
div.attention ul { margin: 1mm 0; padding-left: 5mm; }
div.attention li { overflow-wrap: anywhere; }
table.kv th { width: 34%; background: #f4f4f4; font-weight: normal; }
tr, figure, img, svg { break-inside: avoid; page-break-inside: avoid; }
thead { display: table-header-group; }
figure { margin: 3mm 0; }
figure svg { width: 100%; height: auto; display: block; }
section#summary figure svg { width: SUMMARY_FIGURE; margin: 0 auto; }
figcaption { font-size: 8.5pt; color: #333; margin-top: 1mm; }
code { font-family: "DejaVu Sans Mono", monospace; font-size: 8.5pt; }
section.page { break-before: page; page-break-before: always; }
@page { size: PAPER; margin: MARGINS; }
@media print {
  body { max-width: none; margin: 0; padding: 0; font-size: 9.5pt; }
  h2 { margin-top: 0; }
}
"#;

/// Remove the SVG namespace declaration (not needed inline in HTML5), so
/// the page holds no `http://` text at all.
fn inline_svg(svg: &str) -> String {
    let s = svg
        .replace(r#" xmlns="http://www.w3.org/2000/svg""#, "")
        .replace(r#" xmlns:xlink="http://www.w3.org/1999/xlink""#, "");
    match s.find("<svg") {
        Some(i) => s[i..].trim_end().to_string(),
        None => s,
    }
}

fn block(out: &mut String, b: &Block) {
    match b {
        Block::Heading(t) => {
            let _ = writeln!(out, "<h3>{}</h3>", escape(t));
        }
        Block::Para(t) => {
            let _ = writeln!(out, "<p>{}</p>", escape(t));
        }
        Block::List(items) => {
            out.push_str("<ul>\n");
            for i in items {
                let _ = writeln!(out, "<li>{}</li>", escape(i));
            }
            out.push_str("</ul>\n");
        }
        Block::KeyValues(kv) => {
            out.push_str("<table class=\"kv\">\n<tbody>\n");
            for (k, v) in kv {
                let _ = writeln!(
                    out,
                    "<tr><th scope=\"row\">{}</th><td>{}</td></tr>",
                    escape(k),
                    escape(v)
                );
            }
            out.push_str("</tbody>\n</table>\n");
        }
        Block::Table(t) => {
            out.push_str("<table>\n<thead><tr>");
            for h in &t.headers {
                let _ = write!(out, "<th>{}</th>", escape(h));
            }
            out.push_str("</tr></thead>\n<tbody>\n");
            for r in &t.rows {
                out.push_str("<tr>");
                for (i, c) in r.iter().enumerate() {
                    if t.numeric.get(i).copied().unwrap_or(false) {
                        let _ = write!(out, "<td class=\"num\">{}</td>", escape(c));
                    } else {
                        let _ = write!(out, "<td>{}</td>", escape(c));
                    }
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</tbody>\n</table>\n");
        }
        Block::Callout { title, items } => {
            let _ = writeln!(
                out,
                "<div class=\"attention\" role=\"note\">\n<h3>{}</h3>\n<ul>",
                escape(title)
            );
            for i in items {
                let _ = writeln!(out, "<li>{}</li>", escape(i));
            }
            out.push_str("</ul>\n</div>\n");
        }
        Block::Figure { svg, caption, .. } => {
            let _ = writeln!(
                out,
                "<figure>\n{}\n<figcaption>{}</figcaption>\n</figure>",
                inline_svg(svg),
                escape(caption)
            );
        }
    }
}

/// The style sheet, its `@page` rule for `paper` (margins
/// [`super::paper::MARGIN_Y_MM`] × [`super::paper::MARGIN_X_MM`]).
fn css(paper: super::Paper) -> String {
    // Fig. 3 on the first page under the Attention block and the summary:
    // narrower on the shorter Letter page so that it still fits there.
    let summary_figure = match paper {
        super::Paper::A4 => "75%",
        super::Paper::Letter => "60%",
    };
    CSS.replace("size: PAPER;", &format!("size: {};", paper.css()))
        .replace("SUMMARY_FIGURE", summary_figure)
        .replace(
            "margin: MARGINS;",
            &format!(
                "margin: {}mm {}mm;",
                super::paper::MARGIN_Y_MM,
                super::paper::MARGIN_X_MM
            ),
        )
}

/// Render the report as one HTML document.
pub fn render(r: &Report, sections: &[Section]) -> String {
    render_page(
        &r.title,
        &format!(
            "strapcal {} · created {} · {}",
            r.provenance.strapcal_version, r.provenance.created_utc, r.provenance.imu
        ),
        r.provenance.strapcal_version,
        r.paper,
        sections,
    )
}

/// One self-contained HTML page of `sections` under the heading `title`
/// and the line `subtitle` (both escaped here), printed on `paper`: the
/// report's page, also used by other documents laid out as sections (the
/// lot report, `strapcal::records::lot_document`). `version` is the
/// generator's version.
pub fn render_page(
    title: &str,
    subtitle: &str,
    version: &str,
    paper: super::Paper,
    sections: &[Section],
) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<meta name=\"generator\" content=\"strapcal {}\">\n<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n",
        escape(version),
        escape(title),
        css(paper)
    );
    let _ = writeln!(out, "<header>\n<h1>{}</h1>", escape(title));
    let _ = writeln!(out, "<p class=\"sub\">{}</p>\n</header>", escape(subtitle));
    for (i, s) in sections.iter().enumerate() {
        let class = if i == 0 { "" } else { " class=\"page\"" };
        let _ = writeln!(
            out,
            "<section id=\"{}\"{class}>\n<h2>{}</h2>",
            s.id,
            escape(&s.title)
        );
        for b in &s.blocks {
            block(&mut out, b);
        }
        out.push_str("</section>\n");
    }
    out.push_str("</body>\n</html>\n");
    out
}
