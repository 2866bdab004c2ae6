//! `report.md`: the report as GitHub-flavoured Markdown, the figures
//! written beside it as SVG files and linked. Text is escaped so that user
//! strings cannot open HTML tags or break a table.

use super::layout::{Block, Section};
use super::Report;
use std::fmt::Write;

/// Escape text for a Markdown paragraph or table cell.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '|' => o.push_str("\\|"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '&' => o.push_str("&amp;"),
            '*' | '_' | '`' | '[' | ']' | '\\' => {
                o.push('\\');
                o.push(c);
            }
            '\n' | '\r' => o.push(' '),
            _ => o.push(c),
        }
    }
    o
}

fn row(out: &mut String, cells: &[String]) {
    out.push('|');
    for c in cells {
        let _ = write!(out, " {} |", escape(c));
    }
    out.push('\n');
}

/// Render the report; returns the Markdown and the figures to write
/// beside it (file name, SVG).
pub fn render(r: &Report, sections: &[Section]) -> (String, Vec<(String, String)>) {
    render_page(
        &r.title,
        &format!(
            "strapcal {} · created {} · {}",
            r.provenance.strapcal_version, r.provenance.created_utc, r.provenance.imu
        ),
        sections,
    )
}

/// `sections` as Markdown under the heading `title` and the line
/// `subtitle` (both escaped here): the report's rendering, also used by
/// other documents laid out as sections (the lot report). Returns the
/// Markdown and the figures to write beside it (file name, SVG).
pub fn render_page(
    title: &str,
    subtitle: &str,
    sections: &[Section],
) -> (String, Vec<(String, String)>) {
    let mut out = String::new();
    let mut figures = Vec::new();
    let _ = writeln!(out, "# {}\n", escape(title));
    let _ = writeln!(out, "{}\n", escape(subtitle));
    for s in sections {
        let _ = writeln!(out, "## {}\n", escape(&s.title));
        for b in &s.blocks {
            match b {
                Block::Heading(t) => {
                    let _ = writeln!(out, "### {}\n", escape(t));
                }
                Block::Para(t) => {
                    let _ = writeln!(out, "{}\n", escape(t));
                }
                Block::List(items) => {
                    for i in items {
                        let _ = writeln!(out, "- {}", escape(i));
                    }
                    out.push('\n');
                }
                Block::KeyValues(kv) => {
                    out.push_str("| | |\n|---|---|\n");
                    for (k, v) in kv {
                        row(&mut out, &[k.clone(), v.clone()]);
                    }
                    out.push('\n');
                }
                Block::Table(t) => {
                    row(&mut out, &t.headers);
                    out.push('|');
                    for i in 0..t.headers.len() {
                        out.push_str(if t.numeric.get(i).copied().unwrap_or(false) {
                            "---:|"
                        } else {
                            "---|"
                        });
                    }
                    out.push('\n');
                    for r in &t.rows {
                        row(&mut out, r);
                    }
                    out.push('\n');
                }
                Block::Callout { title, items } => {
                    let _ = writeln!(out, "> **{}**\n>", escape(title));
                    for i in items {
                        let _ = writeln!(out, "> - {}", escape(i));
                    }
                    out.push('\n');
                }
                Block::Figure { file, svg, caption } => {
                    let _ = writeln!(out, "![{}]({file})\n", escape(caption));
                    let _ = writeln!(out, "*{}*\n", escape(caption));
                    if !figures.iter().any(|(f, _)| f == file) {
                        figures.push((file.clone(), svg.clone()));
                    }
                }
            }
        }
    }
    (out, figures)
}
