//! Writing datasets: the averages CSV of an averages-layout dataset (the
//! format [`crate::dataset::averages_csv`] reads back; `docs/dataset.md`).
//! Used by `apply`; `simulate` writes per-step sample logs itself
//! ([`crate::simulate`]). SI columns with unit-suffixed names, `{:.12e}`.

use crate::error::{Error, Location, Result};
use crate::io::number_format::exponent;
use crate::sensor::average::StepAverage;
use std::fmt::Write;

/// The header of the averages CSV written here.
pub const AVERAGES_HEADER: &str = "label,omega_x_rad_s,omega_y_rad_s,omega_z_rad_s,f_x_m_s2,f_y_m_s2,f_z_m_s2,omega_x_sem_rad_s,omega_y_sem_rad_s,omega_z_sem_rad_s,f_x_sem_m_s2,f_y_sem_m_s2,f_z_sem_m_s2";

/// Check that a step label survives the averages CSV unchanged: no comma,
/// quote or control character, no leading `#` (a comment) and no leading
/// or trailing space (trimmed on reading).
///
/// # Errors
/// Such a label, as bad input naming the step.
pub fn check_label(label: &str) -> Result<()> {
    let bad = if label.is_empty() {
        Some("is empty")
    } else if label.contains([',', '"']) || label.chars().any(char::is_control) {
        Some("contains a comma, a quote or a control character")
    } else if label.starts_with('#') {
        Some("starts with '#' (read back as a comment)")
    } else if label.trim() != label {
        Some("has leading or trailing spaces (trimmed when read back)")
    } else {
        None
    };
    match bad {
        Some(why) => Err(Error::input(
            Location::field(format!("step '{}'", label.escape_debug())),
            format!("the label {why}: it cannot be written to an averages CSV"),
        )),
        None => Ok(()),
    }
}

/// The averages CSV of `rows` (header and one line per step; SEM columns
/// empty where unknown).
///
/// # Errors
/// A label [`check_label`] refuses.
pub fn averages_csv(rows: &[&StepAverage]) -> Result<String> {
    let cell = |v: f64| exponent(v, 12);
    let mut csv = String::from(AVERAGES_HEADER);
    csv.push('\n');
    for a in rows {
        check_label(&a.label)?;
        let sem =
            |v: Option<nalgebra::Vector3<f64>>, i: usize| v.map_or(String::new(), |s| cell(s[i]));
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            a.label,
            cell(a.omega_rad_s[0]),
            cell(a.omega_rad_s[1]),
            cell(a.omega_rad_s[2]),
            cell(a.f_m_s2[0]),
            cell(a.f_m_s2[1]),
            cell(a.f_m_s2[2]),
            sem(a.omega_sem_rad_s, 0),
            sem(a.omega_sem_rad_s, 1),
            sem(a.omega_sem_rad_s, 2),
            sem(a.f_sem_m_s2, 0),
            sem(a.f_sem_m_s2, 1),
            sem(a.f_sem_m_s2, 2),
        );
    }
    Ok(csv)
}

/// The first line of every `dataset.toml` that `strapcal apply` writes:
/// the stamp by which a later `apply --out` into the same folder knows the
/// folder is strapcal's own output and may be replaced without `--force`.
pub const APPLY_STAMP: &str =
    "# Written by `strapcal apply` (a later `apply --out` may replace this folder).\n";

/// The names `apply` writes at the top level of its output folder.
pub const APPLY_NAMES: &[&str] = &["dataset.toml", "averages.csv", "procedure.toml", "samples"];

/// Whether `dir` is missing, empty, or an earlier `apply`'s output: a
/// `dataset.toml` starting with [`APPLY_STAMP`] and nothing at the top
/// level but [`APPLY_NAMES`]. A hand-made dataset (no stamp) is not.
pub fn is_replaceable_apply_output(dir: &std::path::Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return !dir.exists();
    };
    let names: Vec<_> = entries.flatten().map(|e| e.file_name()).collect();
    if names.is_empty() {
        return true;
    }
    if !names.iter().all(|n| APPLY_NAMES.iter().any(|k| n == *k)) {
        return false;
    }
    let mut head = [0u8; 128];
    let stamp = APPLY_STAMP.as_bytes();
    std::fs::File::open(dir.join("dataset.toml"))
        .and_then(|mut f| {
            use std::io::Read;
            let mut n = 0;
            while n < stamp.len() {
                let k = f.read(&mut head[n..stamp.len()])?;
                if k == 0 {
                    break;
                }
                n += k;
            }
            Ok(n)
        })
        .is_ok_and(|n| &head[..n] == stamp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_that_do_not_survive_are_refused() {
        for bad in ["#up", " down ", "a,b", "q\"", "x\ny", ""] {
            assert!(check_label(bad).is_err(), "{bad:?}");
        }
        assert!(check_label("+x 030").is_ok());
    }
}
