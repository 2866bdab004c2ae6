//! The layer table of `docs/architecture.md` as a rule the build keeps:
//! every `crate::…` path in the library's sources (`src/` without
//! `src/cli/` and `src/main.rs`, which are the binary) must point to a
//! folder in a lower layer of the table, or stay in its own folder; no
//! `cli` module imports another command's module except the shared helpers
//! `cli/args.rs` and `cli/output.rs`; clap and indicatif appear only in the
//! binary.
//!
//! The table is parsed from the document itself (its `| layer | folder |
//! owns |` rows), so the document and the rule cannot drift apart. No
//! units here.

use crate::support::root;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The shared `cli` helpers every command may import (named in
/// docs/architecture.md's rule "No `cli` module imports another").
const CLI_HELPERS: [&str; 2] = ["args", "output"];

/// A layer: its number and its letter (`8b` sits above `8`).
type Layer = (u32, String);

/// The folder → layer map of docs/architecture.md's table.
fn layer_table() -> BTreeMap<String, Layer> {
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let section = doc
        .split("## Layers")
        .nth(1)
        .expect("docs/architecture.md has a '## Layers' section");
    let mut table = BTreeMap::new();
    for line in section.lines() {
        if line.starts_with("## ") {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // `| 6 | `calibrate/`, … | owns |` → ["", "6", "`calibrate/`, …", …]
        if cells.len() < 4 || !cells[1].starts_with(|c: char| c.is_ascii_digit()) {
            continue;
        }
        let digits: String = cells[1].chars().take_while(char::is_ascii_digit).collect();
        let layer: Layer = (
            digits.parse().unwrap(),
            cells[1][digits.len()..].to_string(),
        );
        for (k, name) in cells[2].split('`').enumerate() {
            if k % 2 == 1 {
                let folder = name.trim_end_matches('/').trim_end_matches(".rs");
                table.insert(folder.to_string(), layer.clone());
            }
        }
    }
    assert!(
        table.len() >= 10,
        "docs/architecture.md's layer table parsed to {table:?}: expected its rows"
    );
    table
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a line: nothing of a `//` comment (doc links are not
/// dependencies).
fn code(line: &str) -> &str {
    let t = line.trim_start();
    if t.starts_with("//") {
        return "";
    }
    match t.find("// ") {
        Some(k) => &t[..k],
        None => t,
    }
}

/// The first segments of every path that starts with `prefix` on `line`:
/// `crate::io::toml` → `io`, `crate::{io, dataset::Dataset}` → `io`,
/// `dataset`.
fn first_segments(line: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(k) = rest.find(prefix) {
        let before = rest[..k].chars().next_back();
        rest = &rest[k + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `mycrate::`, not `crate::`
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let seg: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !seg.is_empty() {
                    out.push(seg);
                }
            }
        } else {
            let seg: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !seg.is_empty() {
                out.push(seg);
            }
        }
    }
    out
}

/// The folder of a library source file: its first component under `src/`
/// (`src/calibrate/free/fixture.rs` → `calibrate`, `src/error.rs` →
/// `error`).
fn folder_of(rel: &Path) -> String {
    let first = rel.components().next().unwrap().as_os_str();
    first.to_string_lossy().trim_end_matches(".rs").to_string()
}

#[test]
fn library_edges_point_down_the_layer_table() {
    let table = layer_table();
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut forbidden = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(&src).unwrap();
        let folder = folder_of(rel);
        if folder == "cli" || folder == "main" || folder == "lib" {
            continue;
        }
        let Some(own) = table.get(&folder) else {
            forbidden.push(format!(
                "src/{}: folder '{folder}' is not in docs/architecture.md's layer table",
                rel.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(path).unwrap();
        for (n, line) in text.lines().enumerate() {
            for target in first_segments(code(line), "crate::") {
                if target == folder {
                    continue;
                }
                match table.get(&target) {
                    Some(t) if t < own => {}
                    Some(t) => forbidden.push(format!(
                        "src/{}:{}: {folder} (layer {}{}) uses crate::{target} (layer {}{}): \
                         dependencies point down the table only",
                        rel.display(),
                        n + 1,
                        own.0,
                        own.1,
                        t.0,
                        t.1
                    )),
                    None if target.chars().next().is_some_and(char::is_uppercase) => {}
                    None => forbidden.push(format!(
                        "src/{}:{}: crate::{target} is not a folder of the layer table",
                        rel.display(),
                        n + 1
                    )),
                }
            }
        }
    }
    assert!(
        forbidden.is_empty(),
        "edges docs/architecture.md forbids:\n{}",
        forbidden.join("\n")
    );
}

#[test]
fn cli_modules_import_only_the_shared_helpers() {
    let cli = root().join("src/cli");
    let mut files = Vec::new();
    rust_files(&cli, &mut files);
    files.sort();
    let mut bad = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(&cli).unwrap();
        // `mod.rs` declares the commands and dispatches to them.
        if rel == Path::new("mod.rs") {
            continue;
        }
        let command = folder_of(rel);
        let top_level = rel.components().count() == 1;
        let text = std::fs::read_to_string(path).unwrap();
        for (n, line) in text.lines().enumerate() {
            let line = code(line);
            let mut used = first_segments(line, "crate::cli::");
            if top_level {
                // In `cli/<command>.rs`, `super::` is `cli`; in a command's
                // own submodule (`cli/calibrate/free.rs`) it is the command.
                used.extend(first_segments(line, "super::"));
            }
            for m in used {
                if m != command && !CLI_HELPERS.contains(&m.as_str()) && m != "tests" {
                    bad.push(format!(
                        "src/cli/{}:{}: imports cli::{m}",
                        rel.display(),
                        n + 1
                    ));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "a cli module imports another command (only {CLI_HELPERS:?} are shared):\n{}",
        bad.join("\n")
    );
}

#[test]
fn clap_and_indicatif_only_in_the_binary() {
    let src = root().join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    assert!(
        !lib.lines().any(|l| code(l).contains("mod cli")),
        "src/lib.rs declares the cli module: it belongs to the binary"
    );
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut bad = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(&src).unwrap();
        if matches!(folder_of(rel).as_str(), "cli" | "main") {
            continue;
        }
        let text = std::fs::read_to_string(path).unwrap();
        for (n, line) in text.lines().enumerate() {
            let line = code(line);
            if line.contains("clap::") || line.contains("indicatif") {
                bad.push(format!("src/{}:{}: {line}", rel.display(), n + 1));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "terminal crates in the library:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_layer_table_parses() {
    // The parser itself, on the rows the document has today: a folder of
    // each end of the table and one lettered layer.
    let t = layer_table();
    assert_eq!(t.get("error"), Some(&(0, String::new())));
    assert!(t.get("geo") > t.get("error"));
    assert!(t.get("cli") > t.get("records"));
    assert!(t.get("records") > t.get("report"));
    assert_eq!(
        first_segments("use crate::{io, dataset::Dataset};", "crate::"),
        ["io", "dataset"]
    );
    assert!(first_segments("use mycrate::io;", "crate::").is_empty());
}
