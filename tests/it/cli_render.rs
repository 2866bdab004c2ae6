//! The binary's output rules as tests that fail (issue 24, items 4 and
//! 6): a command's result reaches stdout only through
//! `cli::output::emit` — `print!`/`println!`/`eprint!`/`eprintln!` appear
//! in `src/cli/output.rs` only (and `eprintln!` in `src/main.rs` for the
//! final error line) — and no function of the binary is longer than
//! [`MAX_FN_LINES`] lines without a comment above it saying why its length
//! is essential. A failed write to stdout is an I/O error (exit 1, one
//! line), never a panic. No units here.

use crate::support::root;
use std::path::{Path, PathBuf};

/// The longest function allowed without a comment on its length, lines
/// from the `fn` line to its closing brace (issue 24, item 6: "~150").
const MAX_FN_LINES: usize = 150;

pub(crate) fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The binary's sources: `src/main.rs` and everything under `src/cli/`.
fn binary_sources() -> Vec<(String, String)> {
    let r = root();
    let mut files = vec![r.join("src/main.rs")];
    rust_files(&r.join("src/cli"), &mut files);
    files
        .into_iter()
        .map(|p| {
            let name = p
                .strip_prefix(&r)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect()
}

/// A line's code: string and character literals blanked, a `//` comment
/// cut (good enough for brace counting and macro names in this code base).
fn code_of(line: &str) -> String {
    let mut out = String::new();
    let mut chars = line.chars().peekable();
    let mut in_str = false;
    while let Some(c) = chars.next() {
        if in_str {
            match c {
                '\\' => {
                    chars.next();
                }
                '"' => {
                    in_str = false;
                    out.push('"');
                }
                _ => {}
            }
            continue;
        }
        match c {
            '"' => {
                in_str = true;
                out.push('"');
            }
            '\'' => {
                // A char literal ('{', '\'', '\\') or a lifetime ('a).
                let rest: String = chars.clone().take(3).collect();
                if rest.starts_with('\\') {
                    chars.next();
                    chars.next();
                    if chars.peek() == Some(&'\'') {
                        chars.next();
                    }
                } else if rest.chars().nth(1) == Some('\'') {
                    chars.next();
                    chars.next();
                }
                out.push(' ');
            }
            '/' if chars.peek() == Some(&'/') => break,
            _ => out.push(c),
        }
    }
    out
}

#[test]
fn commands_print_only_through_the_output_module() {
    let mut offending = Vec::new();
    for (name, text) in binary_sources() {
        if name == "src/cli/output.rs" {
            continue;
        }
        for (i, line) in text.lines().enumerate() {
            let code = code_of(line);
            for mac in ["print!(", "println!(", "eprint!(", "eprintln!("] {
                let hit = code.match_indices(mac).any(|(at, _)| {
                    // `eprintln!(` also contains `println!(`: match whole names.
                    at == 0 || !code.as_bytes()[at - 1].is_ascii_alphanumeric()
                });
                // main.rs prints the final error line itself.
                if hit && !(name == "src/main.rs" && mac == "eprintln!(") {
                    offending.push(format!("{name}:{}: {}", i + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        offending.is_empty(),
        "print macros outside src/cli/output.rs (render into a String and call output::emit, \
         or output::warn_line for stderr):\n{}",
        offending.join("\n")
    );
}

/// `(name, first line, length)` of every function in `text`, by brace
/// matching from its `fn` line.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<String> = text.lines().map(code_of).collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let Some(at) = t.find("fn ") else { continue };
        let before = &t[..at];
        if !before.split_whitespace().all(|w| {
            [
                "pub",
                "pub(crate)",
                "pub(super)",
                "const",
                "unsafe",
                "async",
            ]
            .contains(&w)
        }) {
            continue;
        }
        let name: String = t[at + 3..]
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let (mut depth, mut opened) = (0i64, false);
        for (j, l2) in lines.iter().enumerate().skip(i) {
            for c in l2.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if !opened && l2.contains(';') {
                break; // a declaration without a body
            }
            if opened && depth == 0 {
                out.push((name.clone(), i + 1, j - i + 1));
                break;
            }
        }
    }
    out
}

#[test]
fn binary_functions_are_short_or_say_why_not() {
    let mut long = Vec::new();
    for (name, text) in binary_sources() {
        let lines: Vec<&str> = text.lines().collect();
        for (f, first, len) in functions(&text) {
            if len <= MAX_FN_LINES {
                continue;
            }
            // The comment block above the fn (attributes skipped) must say
            // why the length is essential.
            let said = lines[..first - 1]
                .iter()
                .rev()
                .take_while(|l| {
                    let t = l.trim_start();
                    t.starts_with("//") || t.starts_with("#[")
                })
                .any(|l| l.contains("length") || l.contains("long"));
            if !said {
                long.push(format!("{name}:{first}: fn {f} is {len} lines"));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines without a comment on why (split them at their seams):\n{}",
        long.join("\n")
    );
}

#[test]
fn the_length_rule_measures_a_known_function() {
    // The measure itself, on a function of known length (5 lines, braces
    // in a string and a char literal not counted).
    let text = "fn five() {\n    let s = \"{{\";\n    let c = '{';\n    let _ = (s, c);\n}\n";
    assert_eq!(functions(text), vec![("five".to_string(), 1, 5)]);
}

#[cfg(unix)]
#[test]
fn a_failed_stdout_write_is_an_io_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("skipped: no /dev/full on this system");
        return;
    };
    let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("strapcal"))
        .args(["--quiet", "budget"])
        .current_dir(root())
        .stdout(std::process::Stdio::from(full))
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("<stdout>"), "names stdout: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Whether a `format!` placeholder's spec (after the `:`) asks for a
/// precision (`.3`, `>12.6`, `+.4e`): numbers with decimals are printed
/// through `io::number_format`, which never prints NaN or inf.
pub(crate) fn is_precision_spec(spec: &str) -> bool {
    let Some((head, digits)) = spec.rsplit_once('.') else {
        return false;
    };
    let digits = digits.strip_suffix('e').unwrap_or(digits);
    !digits.is_empty()
        && digits.bytes().all(|b| b.is_ascii_digit())
        && head
            .bytes()
            .all(|b| b.is_ascii_digit() || b"<>^+-#".contains(&b))
}
