//! JSON output: pretty-printed, newline-terminated, never `NaN`.

use crate::error::{Error, Result};

/// Serialize to pretty JSON with a trailing newline. Non-finite floats
/// become `null` (serde_json's behaviour), never `NaN`.
pub fn to_json<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string_pretty(value)
        .map(|mut s| {
            s.push('\n');
            s
        })
        .map_err(|e| Error::Computation(format!("cannot serialize result to JSON: {e}")))
}

/// [`to_json`] with every object's keys in alphabetical order, at every
/// level (serde_json's map order): the key order of the commands whose
/// JSON has always been printed sorted (`apply`, `budget`, `inspect`,
/// `latitude`, `procedure`), kept byte for byte while their documents
/// became typed structs.
pub fn to_json_sorted<T: serde::Serialize>(value: &T) -> Result<String> {
    let v = serde_json::to_value(value)
        .map_err(|e| Error::Computation(format!("cannot serialize result to JSON: {e}")))?;
    to_json(&v)
}
