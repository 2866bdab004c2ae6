//! One number formatter (issue 24, item 4), in the library and the binary:
//! no placeholder anywhere under `src/` (`src/cli` and `main.rs` included)
//! rounds a number itself (`{:.3}`,
//! `{:>12.4}`, `{:+.2e}`, `{:.digits$}`); every rounded number goes through
//! `io::number_format` (`fixed`, `fixed_signed`, `exponent`, …), which
//! prints `—` for a non-finite value instead of `NaN`/`inf`. The
//! exceptions are `src/io/number_format.rs`, where the rounding lives, and
//! the two layers below `io` (docs/architecture.md's table: `error.rs`
//! and `geo/`), which may not use it: `error::short_number` echoes a
//! rejected input (`inf` as typed) and `geo::units::format_dms` writes
//! D:M:S of a latitude already checked finite.
//! Comment lines and everything from a file's `#[cfg(test)]` `mod` on (its
//! unit tests) are not scanned. No units here.

use crate::cli_render::{is_precision_spec, rust_files};
use crate::support::root;

/// A precision given by a variable or an argument (`.decimals$`, `.*`),
/// which `is_precision_spec` (digits only) does not see.
fn is_variable_precision(spec: &str) -> bool {
    let Some((head, prec)) = spec.rsplit_once('.') else {
        return false;
    };
    let prec = prec.strip_suffix('e').unwrap_or(prec);
    let variable = prec == "*"
        || prec.strip_suffix('$').is_some_and(|n| {
            !n.is_empty() && n.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
        });
    variable
        && head
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"<>^+-#_$".contains(&b))
}

/// `file:line: code` of every placeholder in `text` that rounds a number.
fn offending_lines(name: &str, text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let next = lines.get(i + 1).map_or("", |l| l.trim_start());
        if line.trim() == "#[cfg(test)]" && next.starts_with("mod ") {
            break;
        }
        if line.trim_start().starts_with("//") {
            continue;
        }
        for piece in line.split('{').skip(1) {
            let Some(inner) = piece.split('}').next() else {
                continue;
            };
            if let Some((_, spec)) = inner.split_once(':') {
                if is_precision_spec(spec) || is_variable_precision(spec) {
                    out.push(format!("{name}:{}: {}", i + 1, line.trim()));
                    break;
                }
            }
        }
    }
    out
}

#[test]
fn the_scanner_sees_every_precision_spec() {
    for spec in [
        ".3",
        ">12.4",
        "+.4e",
        ".decimals$",
        "0width$.decimals$",
        ".*",
    ] {
        assert!(
            is_precision_spec(spec) || is_variable_precision(spec),
            "{spec}"
        );
    }
    for spec in ["", ">12", "e", "?", "#?", "0>2", "width$"] {
        assert!(
            !is_precision_spec(spec) && !is_variable_precision(spec),
            "{spec}"
        );
    }
    let sample = "let a = format!(\"{x:.3}\");\n// {y:.2} in a comment\nlet b = format!(\"{}\", fixed(x, 3));\n#[cfg(test)]\nmod tests {\nlet c = format!(\"{z:.1}\");\n";
    assert_eq!(
        offending_lines("s.rs", sample),
        vec!["s.rs:1: let a = format!(\"{x:.3}\");".to_string()]
    );
}

#[test]
fn the_library_rounds_numbers_only_through_number_format() {
    let r = root();
    let mut files = Vec::new();
    rust_files(&r.join("src"), &mut files);
    assert!(
        files.len() > 50,
        "found only {} files under src/",
        files.len()
    );
    let mut offending = Vec::new();
    for p in files {
        let name = p
            .strip_prefix(&r)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        // The formatter itself, and the layers below `io` that cannot
        // use it without an upward edge (tests/it/layers.rs).
        if name == "src/io/number_format.rs"
            || name == "src/error.rs"
            || name.starts_with("src/geo/")
        {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        offending.extend(offending_lines(&name, &text));
    }
    assert!(
        offending.is_empty(),
        "numbers rounded by a format spec instead of io::number_format:\n{}",
        offending.join("\n")
    );
}
