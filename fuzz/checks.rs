//! The checks of every fuzz target, one public function per target, shared
//! by the libFuzzer targets (`fuzz/fuzz_targets/*.rs`, nightly) and by the
//! stable replay of the corpus in the main crate's test suite
//! (`tests/it/fuzz_replay.rs`, `#[path = "../../fuzz/checks.rs"] mod checks;`).
//!
//! Each function takes arbitrary bytes, calls the library's public parsing
//! entry points, and panics (a libFuzzer crash) when
//! * the library panics, hangs or runs out of memory (libFuzzer sees these
//!   itself);
//! * an error's `Display` is not exactly one line (contains `'\n'`);
//! * an accepted value is NaN or infinite where the API promises finite
//!   values;
//! * a documented contract is broken (the number parser disagrees with
//!   `str::parse::<f64>`, a corrupt gzip stream reads as data, the text
//!   reader loses or changes rows, a file the library writes does not read
//!   back).
//!
//! Every violation has an identifier (`[procedure-error-newline]`, …).
//! Violations listed in [`KNOWN`] are findings already written up in
//! `docs/reliability.md` ("Findings") and not fixed yet: they are counted
//! (the replay prints the counts) instead of panicking, so fuzzing can go
//! on past them. `STRAPCAL_FUZZ_STRICT=1` makes them panic again (or
//! `STRAPCAL_FUZZ_STRICT=id,id`: only those). When a finding is fixed,
//! remove its identifier from [`KNOWN`].
//!
//! Inputs that need a file are written to one scratch file per thread in a
//! per-process folder under the system temporary folder, overwritten on
//! every call.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use strapcal::allan::analysis::{self, Axis as AllanAxis, Options as AllanOptions};
use strapcal::allan::{InputKind, TauGrid};
use strapcal::calibrate::file::CalibrationFile;
use strapcal::dataset::averages_csv;
use strapcal::dataset::manifest::Manifest;
use strapcal::dataset::procedure::Procedure;
use strapcal::geo::frames::Face;
use strapcal::geo::units::{AccelUnit, RateUnit};
use strapcal::io::number;
use strapcal::io::open;
use strapcal::io::text::{self, ColumnSpec, Delimiter, Selection, TimeColumn};
use strapcal::sensor::imu::{ImuInstance, ImuPreset};
use strapcal::Error;

// ---------------------------------------------------------------------------
// Violations and known findings

/// Findings recorded in `docs/reliability.md` ("Findings") that are not
/// fixed yet. A violation with one of these identifiers is counted, not
/// raised (unless `STRAPCAL_FUZZ_STRICT` names it, or is `1`).
pub const KNOWN: &[&str] = &[
    // Findings 1–4 of docs/reliability.md are fixed on main (one-line
    // errors, io::toml, serde_json float_roundtrip, averages range checks);
    // list a new finding here only while it is being fixed.
];

thread_local! {
    /// Known findings seen on this thread (the checks run on the caller's
    /// thread, so the replay's per-target counts are exact).
    static TOLERATED: std::cell::RefCell<BTreeMap<&'static str, u64>> =
        const { std::cell::RefCell::new(BTreeMap::new()) };
}

/// Whether the known finding `id` is to be raised anyway:
/// `STRAPCAL_FUZZ_STRICT=1` (all of them) or a comma-separated list of
/// identifiers (to check a fix of one finding).
fn strict(id: &str) -> bool {
    static STRICT: OnceLock<Vec<String>> = OnceLock::new();
    let ids = STRICT.get_or_init(|| {
        std::env::var("STRAPCAL_FUZZ_STRICT")
            .unwrap_or_default()
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect()
    });
    ids.iter().any(|s| s == "1" || s == id)
}

/// Report a violation: panic, or count it when it is a known finding.
#[track_caller]
fn violation(id: &'static str, message: impl FnOnce() -> String) {
    if KNOWN.contains(&id) && !strict(id) {
        TOLERATED.with(|t| *t.borrow_mut().entry(id).or_default() += 1);
        return;
    }
    panic!("[{id}] {}", message());
}

/// How many times each known finding was seen (and tolerated) on this
/// thread since the last call; resets the counts.
pub fn take_tolerated() -> BTreeMap<&'static str, u64> {
    TOLERATED.with(|t| std::mem::take(&mut *t.borrow_mut()))
}

/// The library's error promise: one line.
#[track_caller]
fn one_line(id: &'static str, e: &Error) {
    let s = e.to_string();
    if s.contains('\n') {
        violation(id, || format!("error is not one line: {s:?}"));
    }
}

/// Errors of the TOML readers: [`one_line`], but when `text` is not TOML
/// at all (a syntax error, worded by the `toml` crate) the violation has
/// its own identifier: one cause for every TOML reader.
#[track_caller]
fn toml_one_line(id: &'static str, text: &str, e: &Error) {
    if toml::from_str::<toml::Table>(text).is_err() {
        one_line("toml-syntax-newline", e);
    } else {
        one_line(id, e);
    }
}

/// Errors of the text reader: one line, and never a panicking worker
/// thread turned into an error.
#[track_caller]
fn text_error(e: &Error) {
    one_line("text-error-newline", e);
    if let Error::Computation(m) = e {
        if m.contains("panicked") {
            violation("text-thread-panic", || {
                format!("a reader thread panicked: {m}")
            });
        }
    }
}

fn lossy(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(b);
    if s.len() > 300 {
        format!("{}…", s.chars().take(300).collect::<String>())
    } else {
        s.into_owned()
    }
}

// ---------------------------------------------------------------------------
// Scratch files

/// This process's scratch folder.
fn scratch_dir() -> PathBuf {
    std::env::temp_dir().join(format!("strapcal-fuzz-{}", std::process::id()))
}

/// A scratch file for the calling thread, in the per-process folder.
fn scratch(name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    thread_local!(static THREAD: u64 = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
    THREAD.with(|t| scratch_dir().join(format!("t{t}-{name}")))
}

/// Names of the scratch files.
const SCRATCH: [&str; 8] = [
    "averages.csv",
    "samples.csv",
    "input.gz",
    "allan.csv",
    "input.bag",
    "input.db3",
    "input.mcap",
    "input.bin",
];

fn write_scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let p = scratch(name);
    if std::fs::write(&p, bytes).is_err() {
        std::fs::create_dir_all(scratch_dir()).expect("create the scratch folder");
        std::fs::write(&p, bytes).expect("write the scratch file");
    }
    p
}

/// Remove the calling thread's scratch files, and the folder once empty
/// (the replay calls it at the end of each target).
pub fn remove_scratch() {
    for name in SCRATCH {
        let _ = std::fs::remove_file(scratch(name));
    }
    let _ = std::fs::remove_dir(scratch_dir());
}

fn gzip_bytes(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).expect("gzip to memory");
    e.finish().expect("gzip to memory")
}

// ---------------------------------------------------------------------------
// Finite values: a serde walker that names the first NaN or infinity.

mod finite {
    use serde::ser::{self, Serialize};
    use std::fmt;

    #[derive(Debug)]
    pub struct Found(pub String);
    impl fmt::Display for Found {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(&self.0)
        }
    }
    impl std::error::Error for Found {}
    impl ser::Error for Found {
        fn custom<T: fmt::Display>(m: T) -> Self {
            Found(format!("(serialize error: {m})"))
        }
    }

    #[derive(Default)]
    pub struct Walker {
        path: Vec<String>,
    }

    type R = Result<(), Found>;

    impl Walker {
        fn float(&self, v: f64) -> R {
            if v.is_finite() {
                Ok(())
            } else {
                Err(Found(format!("{} = {v}", self.path.join("."))))
            }
        }
        fn nested<T: Serialize + ?Sized>(&mut self, key: &str, v: &T) -> R {
            self.path.push(key.to_string());
            let r = v.serialize(&mut *self);
            self.path.pop();
            r
        }
    }

    /// The path of the first non-finite float in `v`, if any.
    pub fn first_non_finite<T: Serialize + ?Sized>(v: &T) -> Option<String> {
        v.serialize(&mut Walker::default()).err().map(|f| f.0)
    }

    impl ser::Serializer for &mut Walker {
        type Ok = ();
        type Error = Found;
        type SerializeSeq = Self;
        type SerializeTuple = Self;
        type SerializeTupleStruct = Self;
        type SerializeTupleVariant = Self;
        type SerializeMap = Self;
        type SerializeStruct = Self;
        type SerializeStructVariant = Self;

        fn serialize_bool(self, _: bool) -> R {
            Ok(())
        }
        fn serialize_i8(self, _: i8) -> R {
            Ok(())
        }
        fn serialize_i16(self, _: i16) -> R {
            Ok(())
        }
        fn serialize_i32(self, _: i32) -> R {
            Ok(())
        }
        fn serialize_i64(self, _: i64) -> R {
            Ok(())
        }
        fn serialize_u8(self, _: u8) -> R {
            Ok(())
        }
        fn serialize_u16(self, _: u16) -> R {
            Ok(())
        }
        fn serialize_u32(self, _: u32) -> R {
            Ok(())
        }
        fn serialize_u64(self, _: u64) -> R {
            Ok(())
        }
        fn serialize_f32(self, v: f32) -> R {
            self.float(f64::from(v))
        }
        fn serialize_f64(self, v: f64) -> R {
            self.float(v)
        }
        fn serialize_char(self, _: char) -> R {
            Ok(())
        }
        fn serialize_str(self, _: &str) -> R {
            Ok(())
        }
        fn serialize_bytes(self, _: &[u8]) -> R {
            Ok(())
        }
        fn serialize_none(self) -> R {
            Ok(())
        }
        fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> R {
            v.serialize(self)
        }
        fn serialize_unit(self) -> R {
            Ok(())
        }
        fn serialize_unit_struct(self, _: &'static str) -> R {
            Ok(())
        }
        fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> R {
            Ok(())
        }
        fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _: &'static str, v: &T) -> R {
            v.serialize(self)
        }
        fn serialize_newtype_variant<T: Serialize + ?Sized>(
            self,
            _: &'static str,
            _: u32,
            variant: &'static str,
            v: &T,
        ) -> R {
            self.nested(variant, v)
        }
        fn serialize_seq(self, _: Option<usize>) -> Result<Self, Found> {
            Ok(self)
        }
        fn serialize_tuple(self, _: usize) -> Result<Self, Found> {
            Ok(self)
        }
        fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self, Found> {
            Ok(self)
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            variant: &'static str,
            _: usize,
        ) -> Result<Self, Found> {
            self.path.push(variant.to_string());
            Ok(self)
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self, Found> {
            Ok(self)
        }
        fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, Found> {
            Ok(self)
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            variant: &'static str,
            _: usize,
        ) -> Result<Self, Found> {
            self.path.push(variant.to_string());
            Ok(self)
        }
    }

    impl ser::SerializeSeq for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> R {
            self.nested("[]", v)
        }
        fn end(self) -> R {
            Ok(())
        }
    }
    impl ser::SerializeTuple for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> R {
            self.nested("()", v)
        }
        fn end(self) -> R {
            Ok(())
        }
    }
    impl ser::SerializeTupleStruct for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> R {
            self.nested("()", v)
        }
        fn end(self) -> R {
            Ok(())
        }
    }
    impl ser::SerializeTupleVariant for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> R {
            self.nested("()", v)
        }
        fn end(self) -> R {
            self.path.pop();
            Ok(())
        }
    }
    impl ser::SerializeMap for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_key<T: Serialize + ?Sized>(&mut self, _: &T) -> R {
            Ok(())
        }
        fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> R {
            self.nested("{}", v)
        }
        fn end(self) -> R {
            Ok(())
        }
    }
    impl ser::SerializeStruct for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> R {
            self.nested(key, v)
        }
        fn end(self) -> R {
            Ok(())
        }
    }
    impl ser::SerializeStructVariant for &mut Walker {
        type Ok = ();
        type Error = Found;
        fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> R {
            self.nested(key, v)
        }
        fn end(self) -> R {
            self.path.pop();
            Ok(())
        }
    }
}

#[track_caller]
fn all_finite<T: serde::Serialize + ?Sized>(id: &'static str, what: &str, v: &T) {
    if let Some(at) = finite::first_non_finite(v) {
        violation(id, || format!("{what}: accepted a non-finite value: {at}"));
    }
}

// ---------------------------------------------------------------------------
// number

/// `str::parse::<f64>` on bytes (the reference).
fn std_parse(s: &[u8]) -> Option<f64> {
    std::str::from_utf8(s)
        .ok()
        .and_then(|t| t.parse::<f64>().ok())
}

/// Same acceptance and the same bits (NaN's sign included, as promised).
fn same(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => x.to_bits() == y.to_bits() && x.is_nan() == y.is_nan(),
        _ => false,
    }
}

/// The longest prefix of `s` that `str::parse::<f64>` accepts, by brute
/// force (only bytes that can occur in a number are tried).
fn longest_std_prefix(s: &[u8]) -> Option<(f64, usize)> {
    let limit = s
        .iter()
        .position(|b| !b"0123456789+-.eEiInNfFtTyYaA".contains(b))
        .unwrap_or(s.len());
    (1..=limit)
        .rev()
        .find_map(|k| std_parse(&s[..k]).map(|v| (v, k)))
}

fn check_prefix(s: &[u8]) {
    let want = longest_std_prefix(s);
    let got = number::parse_number(s);
    let agree = match (want, got) {
        (None, None) => true,
        (Some((w, k)), Some((g, l))) => k == l && same(Some(w), Some(g)),
        _ => false,
    };
    if !agree {
        violation("number-parse-number", || {
            format!(
                "parse_number({:?}) = {got:?}, longest std prefix {want:?}",
                lossy(s)
            )
        });
    }
    let split = number::parse_split(s);
    let ok = match (got, split) {
        (None, None) => true,
        (Some((v, l)), Some((n, d, l2))) => {
            // The divisor is 1, or an exact power of ten with an exact
            // integer numerator (the negative-exponent fast path).
            let pow10 = (1..=22).any(|k| d == 10f64.powi(k));
            let exact = n.fract() == 0.0 && n.abs() <= 9_007_199_254_740_992.0;
            l == l2 && (n / d).to_bits() == v.to_bits() && (d == 1.0 || (pow10 && exact))
        }
        _ => false,
    };
    if !ok {
        violation("number-parse-split", || {
            format!(
                "parse_split({:?}) = {split:?}, parse_number {got:?}",
                lossy(s)
            )
        });
    }
}

/// What may follow a number in a line (delimiters, more digits that are
/// not part of it, an exponent without digits…), also to give the SWAR
/// path its 17 readable bytes.
const TAILS: [&[u8]; 6] = [
    b",0.5,1.25,2.5,3.75\n",
    b"\n12345678901234567890",
    b" ",
    b"e,,,,,,,,,,,,,,,,,,,,",
    b";1e5;-2;+3;.4;5.;",
    b"\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t\t",
];

/// `number`: `parse_f64`, `parse_finite`, `parse_number` and `parse_split`
/// against `str::parse::<f64>` (acceptance and bits), alone and followed
/// by typical delimiters.
pub fn number(data: &[u8]) {
    let want = std_parse(data);
    let got = number::parse_f64(data);
    if !same(want, got) {
        violation("number-parse-f64", || {
            format!("parse_f64({:?}) = {got:?}, std {want:?}", lossy(data))
        });
    }
    let fin = number::parse_finite(data);
    let want_fin = want.filter(|v| v.is_finite());
    if !same(want_fin, fin) {
        violation("number-parse-finite", || {
            format!(
                "parse_finite({:?}) = {fin:?}, std {want_fin:?}",
                lossy(data)
            )
        });
    }
    check_prefix(data);
    for tail in TAILS {
        let mut padded = data.to_vec();
        padded.extend_from_slice(tail);
        check_prefix(&padded);
    }
}

// ---------------------------------------------------------------------------
// TOML and JSON files

const ORIGIN: &str = "fuzz.toml";

/// `manifest`: `Manifest::from_toml_str` on lossy UTF-8; an accepted
/// manifest is written (`to_toml_string`) and read back to the same text.
pub fn manifest(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let origin = Path::new(ORIGIN);
    let m = match Manifest::from_toml_str(&text, origin) {
        Err(e) => return toml_one_line("manifest-error-newline", &text, &e),
        Ok(m) => m,
    };
    let t = match m.to_toml_string() {
        Ok(t) => t,
        Err(e) => {
            return violation("manifest-roundtrip", || {
                format!("an accepted manifest cannot be written: {e}")
            })
        }
    };
    match Manifest::from_toml_str(&t, origin) {
        Err(e) => violation("manifest-roundtrip", || {
            format!("the written manifest does not read back: {e}\n{t}")
        }),
        Ok(m2) => {
            if m2.to_toml_string().ok().as_deref() != Some(t.as_str()) {
                violation("manifest-roundtrip", || {
                    format!("the written manifest reads back different: {t}")
                });
            }
        }
    }
}

/// `procedure`: `Procedure::from_toml_str`, then `validate` (numbers
/// finite, labels unique), nominal attitudes finite, and every
/// re-orientation valid too.
pub fn procedure(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let origin = Path::new(ORIGIN);
    let p = match Procedure::from_toml_str(&text, origin) {
        Err(e) => return toml_one_line("procedure-error-newline", &text, &e),
        Ok(p) => p,
    };
    check_procedure(&p, "procedure");
    for face in Face::ALL {
        match p.reoriented(face) {
            Err(e) => one_line("procedure-error-newline", &e),
            Ok(q) => {
                check_procedure(&q, "re-oriented procedure");
                if q.steps.len() != p.steps.len() {
                    violation("procedure-reoriented", || {
                        format!(
                            "re-oriented to {face}: {} steps, not {}",
                            q.steps.len(),
                            p.steps.len()
                        )
                    });
                }
            }
        }
    }
}

fn check_procedure(p: &Procedure, what: &str) {
    if let Err(e) = p.validate(Path::new(ORIGIN)) {
        violation("procedure-validate", || {
            format!("{what} accepted by from_toml_str fails validate: {e}")
        });
    }
    all_finite("procedure-non-finite", what, p);
    for s in &p.steps {
        let r = s.nominal_r_nb();
        if r.iter().any(|v| !v.is_finite()) {
            violation("procedure-non-finite", || {
                format!(
                    "{what}: step '{}' has a non-finite nominal attitude",
                    s.label()
                )
            });
        }
    }
}

/// `imu`: `ImuPreset::from_toml_str` and `ImuInstance::from_toml_str`;
/// accepted values finite; a preset's drawn instance, and an accepted
/// instance, are written and read back to the same text.
pub fn imu(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let origin = Path::new(ORIGIN);
    match ImuPreset::from_toml_str(&text, origin) {
        Err(e) => toml_one_line("imu-error-newline", &text, &e),
        Ok(p) => {
            all_finite("imu-non-finite", "preset", &p);
            all_finite("imu-non-finite", "preset noise model", &p.noise());
            let drawn = p.draw_instance(1);
            if let Some(at) = finite::first_non_finite(&drawn) {
                violation("imu-draw-non-finite", || {
                    format!("a valid preset draws a non-finite instance: {at}")
                });
            } else {
                instance_roundtrip(&drawn, "drawn instance");
            }
        }
    }
    match ImuInstance::from_toml_str(&text, origin) {
        Err(e) => toml_one_line("imu-error-newline", &text, &e),
        Ok(i) => {
            all_finite("imu-non-finite", "instance", &i);
            instance_roundtrip(&i, "instance");
        }
    }
}

fn instance_roundtrip(i: &ImuInstance, what: &str) {
    let origin = Path::new(ORIGIN);
    let t = match i.to_toml_string() {
        Ok(t) => t,
        Err(e) => {
            return violation("imu-roundtrip", || format!("{what} cannot be written: {e}"));
        }
    };
    match ImuInstance::from_toml_str(&t, origin) {
        Err(e) => violation("imu-roundtrip", || {
            format!("written {what} does not read back: {e}\n{t}")
        }),
        Ok(j) => {
            if j.to_toml_string().ok().as_deref() != Some(t.as_str()) {
                violation("imu-roundtrip", || {
                    format!("written {what} reads back different:\n{t}")
                });
            }
        }
    }
}

/// `calibration`: `CalibrationFile::from_json_str` on lossy UTF-8;
/// accepted values finite; applying it does not panic; the file written
/// by `to_json` reads back equal (bit for bit).
pub fn calibration(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let origin = Path::new("fuzz.json");
    let f = match CalibrationFile::from_json_str(&text, origin) {
        Err(e) => return one_line("calibration-error-newline", &e),
        Ok(f) => f,
    };
    all_finite("calibration-non-finite", "calibration file", &f);
    let _ = f.sensor_errors();
    let _ = f.has_unobservable_sensor_terms();
    let t = match f.to_json() {
        Ok(t) => t,
        Err(e) => {
            return violation("calibration-roundtrip", || {
                format!("an accepted calibration file cannot be written: {e}")
            })
        }
    };
    match CalibrationFile::from_json_str(&t, origin) {
        Err(e) => violation("calibration-roundtrip", || {
            format!("the written calibration file does not read back: {e}")
        }),
        Ok(g) => {
            let t2 = g.to_json().unwrap_or_default();
            if g != f || t2 != t {
                // Numbers a few units in the last place apart (and nothing
                // else different) are their own finding.
                let id = if ulp_apart(&t, &t2) {
                    "calibration-roundtrip-ulp"
                } else {
                    "calibration-roundtrip"
                };
                violation(id, || {
                    format!(
                        "the written calibration file reads back different: {}",
                        first_difference(&format!("{f:?}"), &format!("{g:?}"))
                    )
                });
            }
        }
    }
}

/// Whether two texts differ only in numbers that are at most a few (8)
/// units in the last place apart.
fn ulp_apart(a: &str, b: &str) -> bool {
    let split = |s: &str| -> Vec<String> {
        s.split(|c: char| c.is_whitespace() || ",:[]{}".contains(c))
            .filter(|t| !t.is_empty())
            .map(str::to_string)
            .collect()
    };
    let (ta, tb) = (split(a), split(b));
    ta.len() == tb.len()
        && ta.iter().zip(&tb).all(|(x, y)| {
            x == y
                || matches!(
                    (x.parse::<f64>(), y.parse::<f64>()),
                    (Ok(p), Ok(q)) if p.is_sign_negative() == q.is_sign_negative()
                        && p.to_bits().abs_diff(q.to_bits()) <= 8
                )
        })
}

fn first_difference(a: &str, b: &str) -> String {
    let i = a
        .char_indices()
        .zip(b.chars())
        .find(|((_, x), y)| x != y)
        .map_or(a.len().min(b.len()), |((i, _), _)| i);
    let from = a[..i].char_indices().rev().nth(60).map_or(0, |(j, _)| j);
    let end_a = a[i..]
        .char_indices()
        .nth(60)
        .map_or(a.len(), |(j, _)| i + j);
    let end_b = b[i..]
        .char_indices()
        .nth(60)
        .map_or(b.len(), |(j, _)| i + j);
    format!("written {:?} / read {:?}", &a[from..end_a], &b[from..end_b])
}

// ---------------------------------------------------------------------------
// The averages CSV

/// `averages_csv`: first byte = options (bits 0–1 gyro unit none/deg-h/
/// deg-s/rad-s, bits 2–3 accel unit none/m-s2/g/mg, bit 4 gzip), the rest
/// the file. `read_averages_path` on a scratch file: accepted values
/// finite, lines increasing, labels non-empty; the in-memory
/// `read_averages` gives the same result for UTF-8 text.
pub fn averages_csv(data: &[u8]) {
    let Some((&flags, payload)) = data.split_first() else {
        return;
    };
    let gyro = [
        None,
        Some(RateUnit::ALL[0]),
        Some(RateUnit::ALL[1]),
        Some(RateUnit::ALL[2]),
    ][usize::from(flags & 3)];
    let accel = [
        None,
        Some(AccelUnit::ALL[0]),
        Some(AccelUnit::ALL[1]),
        Some(AccelUnit::ALL[2]),
    ][usize::from((flags >> 2) & 3)];
    let gz = flags & 0x10 != 0;
    let bytes = if gz {
        gzip_bytes(payload)
    } else {
        payload.to_vec()
    };
    let path = write_scratch("averages.csv", &bytes);
    let got = averages_csv::read_averages_path(&path, gyro, accel);
    match &got {
        Err(e) => one_line("averages-error-newline", e),
        Ok(rows) => {
            if rows.is_empty() {
                violation("averages-rows", || "Ok with no rows".into());
            }
            if let Some(at) = finite::first_non_finite(rows) {
                // Two known causes, told apart by where the value is.
                let id = if at.contains("rounding_half_units") {
                    "averages-half-unit-non-finite"
                } else if at.contains("f_m_s2") || at.contains("norm_f") || at.contains("f_sem") {
                    "averages-unit-overflow"
                } else {
                    "averages-non-finite"
                };
                violation(id, || {
                    format!("averages CSV: accepted a non-finite value: {at}")
                });
            }
            for w in rows.windows(2) {
                if w[1].line <= w[0].line {
                    violation("averages-rows", || {
                        format!("lines not increasing: {} then {}", w[0].line, w[1].line)
                    });
                }
            }
            if rows.iter().any(|r| r.step.label.is_empty()) {
                violation("averages-rows", || "an empty label was accepted".into());
            }
        }
    }
    if let Ok(text) = std::str::from_utf8(payload) {
        let mem = averages_csv::read_averages(text, &path, gyro, accel);
        let a = format!("{:?}", got.as_ref().map_err(|e| e.to_string()));
        let b = format!("{:?}", mem.as_ref().map_err(|e| e.to_string()));
        if a != b {
            violation("averages-path-vs-memory", || {
                format!("read_averages_path {a} but read_averages {b}")
            });
        }
    }
}

/// Whether a cell of the text makes the averages reader's rounding
/// half-unit overflow `i32` (exponent − decimals), i.e. panic in a debug
/// build: the library's own arithmetic, restated with `checked_sub`.
fn half_unit_overflows(text: &[u8]) -> bool {
    let text = String::from_utf8_lossy(text);
    text.split(['\n', ',']).any(|cell| {
        let t = cell.trim().trim_matches('"').trim();
        let mantissa = t.split(['e', 'E']).next().unwrap_or(t);
        let Some(exp) = t
            .split(['e', 'E'])
            .nth(1)
            .and_then(|e| e.parse::<i32>().ok())
        else {
            return false;
        };
        let decimals = mantissa.split('.').nth(1).map_or(0, |d| d.len()) as i32;
        exp.checked_sub(decimals).is_none()
    })
}

// ---------------------------------------------------------------------------
// The sample reader (io::text)

/// Rows as `(1-based line, values)`.
type Rows = Vec<(u64, Vec<f64>)>;

/// Stream a selection with `for_each_block` (the dataset reader's entry
/// point), checking the block bookkeeping.
fn collect_blocks(sel: &Selection) -> strapcal::Result<Rows> {
    let mut out: Rows = Vec::new();
    let mut next_row = 0u64;
    text::for_each_block(
        sel,
        |_| {},
        |b| {
            if b.first_row != next_row {
                violation("text-blocks", || {
                    format!("block starts at row {}, expected {next_row}", b.first_row)
                });
            }
            if b.stride != sel.columns.len() {
                violation("text-blocks", || {
                    format!("stride {} for {} columns", b.stride, sel.columns.len())
                });
            }
            let lines: Vec<u64> = b.lines().collect();
            if lines.len() != b.rows() {
                violation("text-blocks", || {
                    format!("{} lines for {} rows", lines.len(), b.rows())
                });
            }
            let n = lines.len();
            for r in (0..n.min(3)).chain(n.saturating_sub(3)..n) {
                if b.line_of(r) != lines[r] {
                    violation("text-blocks", || {
                        format!("line_of({r}) = {}, lines() says {}", b.line_of(r), lines[r])
                    });
                }
            }
            for (r, &line) in lines.iter().enumerate() {
                out.push((line, b.row(r).to_vec()));
            }
            next_row += b.rows() as u64;
            Ok(())
        },
    )?;
    Ok(out)
}

/// Values finite, lines strictly increasing and after `after`.
fn check_rows(rows: &Rows, after: u64, width: usize, what: &str) {
    let mut prev = after;
    for (line, v) in rows {
        if *line <= prev {
            violation("text-lines", || {
                format!("{what}: line {line} after line {prev}")
            });
        }
        prev = *line;
        if v.len() != width {
            violation("text-blocks", || {
                format!("{what}: {} values in a row of {width} columns", v.len())
            });
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            violation("text-non-finite", || {
                format!("{what}: line {line}: accepted the non-finite value {x}")
            });
        }
    }
}

fn error_line(e: &Error) -> Option<(Option<u64>, Option<u64>, String)> {
    match e {
        Error::Input { location, message } => {
            Some((location.line, location.column, message.clone()))
        }
        _ => None,
    }
}

/// The result of reading a "simple" file, restated from the format rules
/// of `io::text` without the library's code: rows, or the line of the
/// first error (`None`: no header line).
#[derive(Debug, PartialEq)]
enum Expect {
    Rows(Rows),
    ErrorAt(Option<u64>),
}

/// The reference reader, for files whose non-comment lines contain only
/// ASCII letters, digits, `+-.` and the delimiter byte (no padding, no
/// quotes, no stray `\r`): a BOM at the start is dropped; lines end at
/// `\n` (one `\r` before it dropped); blank lines and `#`, `%`, `//`
/// comments are skipped; with `header`, the first other line names the
/// columns (non-empty, unique); every other line has exactly `nfields`
/// cells and every selected cell is a finite number by
/// `str::parse::<f64>`. `None` when the file is not simple.
fn reference(
    file: &[u8],
    delim: Delimiter,
    header: bool,
    nfields: usize,
    cols: &[usize],
) -> Option<Expect> {
    let d = delim.byte()?;
    let body = file.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(file);
    let mut lines: Vec<&[u8]> = body.split(|&b| b == b'\n').collect();
    if body.ends_with(b"\n") || body.is_empty() {
        lines.pop();
    }
    let mut rows = Vec::new();
    let mut nfields = nfields;
    let mut need_header = header;
    for (i, line) in lines.into_iter().enumerate() {
        let n = i as u64 + 1;
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        if line.contains(&b'\r') {
            return None;
        }
        if text::is_comment(line) {
            continue;
        }
        if !line
            .iter()
            .all(|&b| b == d || b.is_ascii_alphanumeric() || b"+-.".contains(&b))
        {
            return None;
        }
        let cells: Vec<&[u8]> = line.split(|&b| b == d).collect();
        if need_header {
            need_header = false;
            nfields = cells.len();
            for (k, c) in cells.iter().enumerate() {
                if c.is_empty() || cells[..k].contains(c) {
                    return Some(Expect::ErrorAt(Some(n)));
                }
            }
            continue;
        }
        if cells.len() != nfields {
            return Some(Expect::ErrorAt(Some(n)));
        }
        let mut values = Vec::new();
        for &c in cols {
            match std_parse(cells[c]) {
                Some(v) if v.is_finite() => values.push(v),
                _ => return Some(Expect::ErrorAt(Some(n))),
            }
        }
        rows.push((n, values));
    }
    if need_header {
        return Some(Expect::ErrorAt(None));
    }
    Some(Expect::Rows(rows))
}

fn compare_reference(got: &strapcal::Result<Rows>, expect: Expect, what: &str, file: &[u8]) {
    let agree = match (got, &expect) {
        (Ok(rows), Expect::Rows(want)) => {
            rows.len() == want.len()
                && rows.iter().zip(want).all(|(a, b)| {
                    a.0 == b.0
                        && a.1.len() == b.1.len()
                        && a.1
                            .iter()
                            .zip(&b.1)
                            .all(|(x, y)| x.to_bits() == y.to_bits())
                })
        }
        (Err(e), Expect::ErrorAt(line)) => match error_line(e) {
            Some((l, _, _)) => l == *line,
            None => false,
        },
        _ => false,
    };
    if !agree {
        violation("text-reference", || {
            let got = match got {
                Ok(r) => format!(
                    "{} rows: {:?}",
                    r.len(),
                    r.iter().take(4).collect::<Vec<_>>()
                ),
                Err(e) => format!("error {e}"),
            };
            let want = match &expect {
                Expect::Rows(r) => format!(
                    "{} rows: {:?}",
                    r.len(),
                    r.iter().take(4).collect::<Vec<_>>()
                ),
                e => format!("{e:?}"),
            };
            format!(
                "{what}: library {got}; format rules {want}; file {:?}",
                lossy(file)
            )
        });
    }
}

/// Columns to select from `n` fields.
fn choose(n: usize, how: u8) -> Vec<usize> {
    match how & 3 {
        0 => (0..n).collect(),
        1 => (0..n).rev().collect(),
        2 => (0..n).step_by(2).collect(),
        _ => (0..n.min(1)).collect(),
    }
}

/// Comment lines of exactly `len` bytes in all (`len` ≥ 2).
fn filler(len: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(len);
    while out.len() < len {
        let left = len - out.len();
        let line = if left > 1200 { 1000 } else { left };
        out.push(b'#');
        out.extend(std::iter::repeat_n(b'x', line - 2));
        out.push(b'\n');
    }
    out
}

fn delimiter_of(code: u8, first_line: Option<&[u8]>) -> Delimiter {
    match code % 8 {
        1 => Delimiter::Comma,
        2 => Delimiter::Semicolon,
        3 => Delimiter::Tab,
        4 => Delimiter::Pipe,
        5 => Delimiter::Whitespace,
        _ => first_line.map_or(Delimiter::Comma, Delimiter::detect),
    }
}

/// The first line that is not a comment, without its line end and (at
/// the start) the BOM.
fn first_data_line(file: &[u8]) -> Option<&[u8]> {
    let body = file.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(file);
    body.split(|&b| b == b'\n')
        .map(|l| {
            let mut l = l;
            while let [rest @ .., b'\r'] = l {
                l = rest;
            }
            l
        })
        .find(|l| !text::is_comment(l))
}

/// The dataset reader's path: `read_header` + `Selection::new` +
/// `for_each_block`; checked rows, and the reference on simple files.
fn read_with_header(path: &Path, file: &[u8], delim: Delimiter, how: u8) {
    match text::read_header(path, delim) {
        Err(e) => {
            text_error(&e);
            if let Some(x) = reference(file, delim, true, 0, &[]) {
                compare_reference(&Err(e), x, "read_header", file);
            }
        }
        Ok(h) => {
            let cols = choose(h.names.len(), how);
            let header_line = h.line;
            let nfields = h.names.len();
            let sel = Selection::new(path, delim, h, cols.clone());
            let got = collect_blocks(&sel);
            match &got {
                Err(e) => text_error(e),
                Ok(rows) => check_rows(rows, header_line, cols.len(), "with header"),
            }
            if let Some(x) = reference(file, delim, true, nfields, &cols) {
                compare_reference(&got, x, "with header", file);
            }
        }
    }
}

/// Headerless: `for_each_block` on the file against `parse_bytes` on the
/// same bytes in memory (rows and errors identical), and (if asked) the
/// reference.
fn read_headerless(path: &Path, file: &[u8], delim: Delimiter, how: u8, with_reference: bool) {
    let Some(first) = first_data_line(file) else {
        return;
    };
    let nfields = match text::split_cells(&String::from_utf8_lossy(first), delim) {
        Ok(c) => c.len(),
        Err(_) => return,
    };
    let cols = choose(nfields, how);
    let sel = Selection::headerless(path, delim, nfields, cols.clone());
    let got = collect_blocks(&sel);
    match &got {
        Err(e) => text_error(e),
        Ok(rows) => check_rows(rows, 0, cols.len(), "headerless"),
    }
    let body = file.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(file);
    let mem = text::parse_bytes(body, delim, nfields, &cols).map(|b| {
        b.lines()
            .enumerate()
            .map(|(r, l)| (l, b.row(r).to_vec()))
            .collect::<Rows>()
    });
    let same_result = match (&got, &mem) {
        (Ok(a), Ok(b)) => {
            a.len() == b.len()
                && a.iter().zip(b).all(|(x, y)| {
                    x.0 == y.0
                        && x.1.len() == y.1.len()
                        && x.1
                            .iter()
                            .zip(&y.1)
                            .all(|(p, q)| p.to_bits() == q.to_bits())
                })
        }
        (Err(a), Err(b)) => error_line(a) == error_line(b) && error_line(a).is_some(),
        _ => false,
    };
    if !same_result {
        violation("text-file-vs-memory", || {
            let show = |r: &strapcal::Result<Rows>| match r {
                Ok(r) => format!("{} rows", r.len()),
                Err(e) => format!("error {e}"),
            };
            format!(
                "for_each_block {} but parse_bytes {} ({} bytes, {nfields} fields, columns {cols:?})",
                show(&got),
                show(&mem),
                file.len()
            )
        });
    }
    if !with_reference {
        return;
    }
    if let Some(x) = reference(file, delim, false, nfields, &cols) {
        compare_reference(&got, x, "headerless", file);
    }
}

/// The `allan` reader's path: `read_log` with a column spec.
fn read_with_log(path: &Path, how: u8) {
    let columns = match how & 3 {
        0 => None,
        1 => Some(vec!["1".to_string()]),
        2 => Some(vec!["2".to_string(), "1".to_string()]),
        _ => Some(vec!["gx".to_string(), "3".to_string()]),
    };
    let time = match (how >> 2) & 3 {
        1 => TimeColumn::Absent,
        2 => TimeColumn::Named("1".into()),
        3 => TimeColumn::Named("t".into()),
        _ => TimeColumn::Auto,
    };
    let spec = ColumnSpec {
        columns,
        time,
        max_values: 6,
    };
    let mut seen = 0u64;
    let mut last = 0u64;
    let r = text::read_log(
        path,
        &spec,
        |layout, line, t, values| {
            if line <= last {
                violation("text-lines", || {
                    format!("read_log: line {line} after {last}")
                });
            }
            last = line;
            if values.len() != layout.values.len() || t.is_some() != layout.time.is_some() {
                violation("text-blocks", || {
                    format!("read_log: {} values, layout {:?}", values.len(), layout)
                });
            }
            if t.is_some_and(|t| !t.is_finite()) || values.iter().any(|v| !v.is_finite()) {
                violation("text-non-finite", || {
                    format!("read_log: line {line}: time {t:?}, values {values:?}")
                });
            }
            seen += 1;
            Ok(())
        },
        |_| {},
    );
    match r {
        Err(e) => text_error(&e),
        Ok((_, rows)) => {
            if rows != seen {
                violation("text-blocks", || {
                    format!("read_log returned {rows} rows but called back {seen} times")
                });
            }
        }
    }
}

/// `sample_csv`: byte 0 = options (bits 0–2 delimiter: detect, `,`, `;`,
/// tab, `|`, whitespace; bits 3–4 column choice; bits 5–7 all set: "big"),
/// byte 1 = more options (`read_log` columns and time column; the
/// boundary offset when big), the rest the file. Read three ways: with
/// header, headerless against the in-memory parser, `read_log`. A big
/// input is preceded by comment lines so that its data straddles the
/// reader's 1 MiB block boundary, and only read headerless against the
/// in-memory parser (1 MiB per run is slow under coverage
/// instrumentation, hence one input in eight).
pub fn sample_csv(data: &[u8]) {
    let [flags, more, payload @ ..] = data else {
        return;
    };
    let delim = delimiter_of(*flags, first_data_line(payload));
    let how = flags >> 3;
    if flags & 0xE0 == 0xE0 {
        let k = (usize::from(*more) * 17) % (payload.len() + 1);
        let mut file = filler(text::BLOCK_BYTES - k);
        file.extend_from_slice(payload);
        let path = write_scratch("samples.csv", &file);
        read_headerless(&path, &file, delim, how, false);
        return;
    }
    let path = write_scratch("samples.csv", payload);
    read_with_header(&path, payload, delim, how);
    read_headerless(&path, payload, delim, how, true);
    read_with_log(&path, *more);
}

// ---------------------------------------------------------------------------
// gzip

/// What reading a (possibly damaged) file must give.
enum Want {
    /// Exactly these bytes.
    Exact(Vec<u8>),
    /// An error (a truncated gzip stream).
    Error,
    /// An error or exactly these bytes (damaged gzip: never other data).
    ErrorOr(Vec<u8>),
    /// An error, or data starting with these bytes (trailing garbage).
    ErrorOrPrefix(Vec<u8>),
    /// Anything but a panic (raw bytes that start with the gzip magic).
    Any,
}

/// `gzip`: byte 0 = mode (raw, gzip, truncated gzip, one flipped bit, two
/// members, gzip + trailing bytes), byte 1 = where (cut, bit, split), the
/// rest the payload. `open::read_all` must give the payload, or an error
/// for a damaged stream, never other data; the streaming text reader must
/// fail when `read_all` fails and otherwise agree with the in-memory
/// parser on the decompressed bytes.
pub fn gzip(data: &[u8]) {
    let [mode, arg, payload @ ..] = data else {
        return;
    };
    let arg = usize::from(*arg);
    let full = gzip_bytes(payload);
    let starts_gzip = |b: &[u8]| b.starts_with(&open::GZIP_MAGIC);
    let (file, want) = match mode % 6 {
        0 => (
            payload.to_vec(),
            if starts_gzip(payload) {
                Want::Any
            } else {
                Want::Exact(payload.to_vec())
            },
        ),
        1 => (full.clone(), Want::Exact(payload.to_vec())),
        2 => {
            let cut = arg * full.len() / 256;
            let f = full[..cut].to_vec();
            let w = if cut >= 2 {
                Want::Error
            } else {
                Want::Exact(f.clone())
            };
            (f, w)
        }
        3 => {
            let mut f = full.clone();
            let pos = (arg * 131 + payload.len()) % f.len();
            f[pos] ^= 1 << (arg % 8);
            let w = if starts_gzip(&f) {
                Want::ErrorOr(payload.to_vec())
            } else {
                Want::Exact(f.clone())
            };
            (f, w)
        }
        4 => {
            let k = arg % (payload.len() + 1);
            let mut f = gzip_bytes(&payload[..k]);
            f.extend_from_slice(&gzip_bytes(&payload[k..]));
            (f, Want::Exact(payload.to_vec()))
        }
        _ => {
            let mut f = full.clone();
            f.extend_from_slice(&payload[..arg.min(payload.len())]);
            (f, Want::ErrorOrPrefix(payload.to_vec()))
        }
    };
    let path = write_scratch("input.gz", &file);
    let got = open::read_all(&path);
    if let Err(e) = &got {
        one_line("gzip-error-newline", e);
    }
    let ok = match (&want, &got) {
        (Want::Exact(w), Ok(g)) => w == g,
        (Want::Exact(_), Err(_)) => false,
        (Want::Error, g) => g.is_err(),
        (Want::ErrorOr(w), g) => g.as_ref().ok().is_none_or(|g| g == w),
        (Want::ErrorOrPrefix(w), g) => g.as_ref().ok().is_none_or(|g| g.starts_with(w)),
        (Want::Any, _) => true,
    };
    if !ok {
        violation("gzip-read", || {
            let g = match &got {
                Ok(g) => format!("{} bytes {:?}", g.len(), lossy(g)),
                Err(e) => format!("error {e}"),
            };
            let w = match &want {
                Want::Exact(w) => format!("exactly {} bytes", w.len()),
                Want::Error => "an error".into(),
                Want::ErrorOr(w) => format!("an error or exactly {} bytes", w.len()),
                Want::ErrorOrPrefix(w) => format!("an error or {} bytes and more", w.len()),
                Want::Any => "anything".into(),
            };
            format!("mode {}: read_all gave {g}, expected {w}", mode % 6)
        });
    }
    // The streaming reader on the same file.
    let content = got.as_ref().ok();
    let first = content.and_then(|c| first_data_line(c));
    let delim = first.map_or(Delimiter::Comma, Delimiter::detect);
    let nfields = first
        .and_then(|l| text::split_cells(&String::from_utf8_lossy(l), delim).ok())
        .map_or(1, |c| c.len());
    let cols: Vec<usize> = (0..nfields).collect();
    let sel = Selection::headerless(&path, delim, nfields, cols.clone());
    let streamed = collect_blocks(&sel);
    if let Err(e) = &streamed {
        text_error(e);
    }
    match content {
        None => {
            if streamed.is_ok() {
                violation("gzip-stream", || {
                    "read_all fails on this file but for_each_block reads it without error".into()
                });
            }
        }
        Some(c) => {
            let body = c.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(c);
            let mem = text::parse_bytes(body, delim, nfields, &cols);
            let agree = match (&streamed, &mem) {
                (Ok(a), Ok(b)) => a.len() == b.rows(),
                (Err(a), Err(b)) => error_line(a) == error_line(b),
                _ => false,
            };
            if !agree {
                violation("gzip-stream", || {
                    let s = match &streamed {
                        Ok(r) => format!("{} rows", r.len()),
                        Err(e) => format!("error {e}"),
                    };
                    let m = match &mem {
                        Ok(b) => format!("{} rows", b.rows()),
                        Err(e) => format!("error {e}"),
                    };
                    format!("for_each_block {s} but parse_bytes on read_all's bytes {m}")
                });
            }
        }
    }
    if let Err(e) = text::preview(&path, 50) {
        text_error(&e);
    }
}

// ---------------------------------------------------------------------------
// allan

/// `allan_log`: bytes 0–1 = options (columns, time column, rate or
/// increments, sample rate, axes, τ grid), the rest the log. The whole
/// `analyse_log` on a scratch file (one worker thread); accepted values
/// finite; the Kalibr file and the text, CSV and JSON renderings do not
/// panic.
pub fn allan_log(data: &[u8]) {
    let [f1, f2, payload @ ..] = data else {
        return;
    };
    let path = write_scratch("allan.csv", payload);
    let opts = AllanOptions {
        columns: match f1 & 3 {
            0 => None,
            1 => Some(vec!["1".into(), "2".into(), "3".into()]),
            2 => Some(vec!["gx".into(), "gy".into()]),
            _ => Some(vec!["3".into(), "1".into()]),
        },
        time: match (f1 >> 2) & 3 {
            1 => TimeColumn::Absent,
            2 => TimeColumn::Named("1".into()),
            3 => TimeColumn::Named("t".into()),
            _ => TimeColumn::Auto,
        },
        gyro_unit: (1.0, "rad/s".into()),
        accel_unit: (1.0, "m/s2".into()),
        kind: if f1 & 0x10 != 0 {
            InputKind::Increment
        } else {
            InputKind::Rate
        },
        rate_hz: match f2 & 3 {
            0 => None,
            1 => Some(100.0),
            2 => Some(1.0),
            _ => Some(f64::from(f2 >> 2) + 0.5),
        },
        axes: match (f1 >> 5) & 3 {
            0 => Vec::new(),
            1 => vec![AllanAxis::Gx],
            2 => vec![AllanAxis::Az],
            _ => vec![AllanAxis::Gx, AllanAxis::Gy, AllanAxis::Gz],
        },
        grid: if f1 & 0x80 != 0 {
            TauGrid::Decade
        } else {
            TauGrid::Octave
        },
        confidence: 0.683,
        threads: 1,
        topic: None,
        ros_time: Default::default(),
        memory_budget_bytes: strapcal::allan::phase::DEFAULT_MEMORY_BUDGET_BYTES,
    };
    let a = match analysis::analyse_log(&path, &opts, &|_, _, _| {}) {
        Err(e) => return one_line("allan-error-newline", &e),
        Ok(a) => a,
    };
    if let Some(at) = finite::first_non_finite(&a) {
        // Told apart by where the value is: the deviations (and what is
        // identified from them), or the time base.
        let id = if at.starts_with("axes") {
            "allan-curve-non-finite"
        } else {
            "allan-non-finite"
        };
        violation(id, || {
            format!("Allan analysis: accepted a non-finite value: {at}")
        });
    }
    if a.samples < 3 || a.tau0_s.is_nan() || a.tau0_s <= 0.0 {
        violation("allan-analysis", || {
            format!("{} samples, tau0 {} s accepted", a.samples, a.tau0_s)
        });
    }
    if let Err(e) = strapcal::allan::kalibr::imu_yaml(&a, "/imu0") {
        one_line("allan-error-newline", &e);
    }
    let doc = strapcal::allan::report::AllanDoc::new(&a, opts.confidence);
    let _ = strapcal::allan::render::analysis_text(&doc);
    let _ = strapcal::allan::render::analysis_csv(&a);
}

// ---------------------------------------------------------------------------
// ROS recordings and binary records (issue 20)

/// A ROS container of `format` in a scratch file: listing its topics and
/// streaming `/imu/data` either fail with a one-line error or give blocks
/// of seven finite values per message, as many as the messages counted.
fn ros_container(data: &[u8], name: &str, format: strapcal::io::ros::RosFormat) {
    use strapcal::io::ros;
    let path = write_scratch(name, data);
    if let Err(e) = ros::topics(&path, format) {
        one_line("ros-topics-error-newline", &e);
    }
    let mut rows = 0u64;
    let r = ros::for_each_block(
        &path,
        format,
        "/imu/data",
        ros::TimeSource::Header,
        |_| {},
        |b| {
            if b.stride != ros::STRIDE || b.values.len() % ros::STRIDE != 0 {
                violation("ros-block-shape", || {
                    format!("stride {}, {} values", b.stride, b.values.len())
                });
            }
            if b.first_row != rows {
                violation("ros-block-order", || {
                    format!("block at row {} after {rows} rows", b.first_row)
                });
            }
            for v in &b.values {
                if !v.is_finite() {
                    violation("ros-value-not-finite", || format!("{v}"));
                }
            }
            rows += b.rows() as u64;
            Ok(())
        },
    );
    match r {
        Err(e) => one_line("ros-read-error-newline", &e),
        Ok(s) if s.messages != rows => violation("ros-count", || {
            format!("{} messages but {rows} rows", s.messages)
        }),
        Ok(_) => {}
    }
}

/// Fuzz target `ros1`: arbitrary bytes as a ROS 1 bag.
pub fn ros1(data: &[u8]) {
    ros_container(data, "input.bag", strapcal::io::ros::RosFormat::Ros1);
}

/// Fuzz target `ros2_sqlite`: arbitrary bytes as a rosbag2 sqlite3 file.
pub fn ros2_sqlite(data: &[u8]) {
    ros_container(data, "input.db3", strapcal::io::ros::RosFormat::Ros2);
}

/// Fuzz target `mcap`: arbitrary bytes as an MCAP file.
pub fn mcap(data: &[u8]) {
    ros_container(data, "input.mcap", strapcal::io::ros::RosFormat::Mcap);
}

/// Fuzz target `binary`: the first bytes choose a record layout (field
/// count, types, byte order, header size), the rest is the file. The
/// reader must give exactly the whole records, every value equal to a
/// direct decoding, finite, or a one-line error — a partial record
/// always an error.
pub fn binary(data: &[u8]) {
    use strapcal::io::binary::{self, FieldType, RecordLayout};
    const TYPES: [FieldType; 10] = [
        FieldType::U8,
        FieldType::U16,
        FieldType::U32,
        FieldType::U64,
        FieldType::I8,
        FieldType::I16,
        FieldType::I32,
        FieldType::I64,
        FieldType::F32,
        FieldType::F64,
    ];
    let Some((&n, rest)) = data.split_first() else {
        return;
    };
    let n = 1 + usize::from(n % 8);
    if rest.len() < n + 1 {
        return;
    }
    let fields: Vec<FieldType> = rest[..n]
        .iter()
        .map(|b| TYPES[usize::from(b % 10)])
        .collect();
    let flags = rest[n];
    let layout = RecordLayout {
        fields,
        big_endian: flags & 1 == 1,
        skip_bytes: u64::from(flags >> 4),
    };
    let body = &rest[n + 1..];
    let path = write_scratch("input.bin", body);
    let columns: Vec<usize> = (0..n).collect();
    let mut rows = 0u64;
    let r = binary::for_each_block(
        &path,
        &layout,
        &columns,
        |_| {},
        |b| {
            for v in &b.values {
                if !v.is_finite() {
                    violation("binary-value-not-finite", || format!("{v}"));
                }
            }
            rows += b.rows() as u64;
            Ok(())
        },
    );
    let len = layout.record_len() as u64;
    let payload = (body.len() as u64).saturating_sub(layout.skip_bytes);
    // A body with gzip or zstd magic is decompressed first (as every input
    // file): its record count is not the raw length's (the fuzzer's first
    // finding was a zstd frame taken for a partial record).
    let compressed = body.starts_with(&[0x1f, 0x8b]) || body.starts_with(&[0x28, 0xb5, 0x2f, 0xfd]);
    match r {
        Err(e) => one_line("binary-error-newline", &e),
        Ok(()) if compressed => {}
        Ok(()) => {
            if (body.len() as u64) < layout.skip_bytes || payload % len != 0 {
                violation("binary-partial-accepted", || {
                    format!("{} bytes, records of {len}", body.len())
                });
            }
            if rows != payload / len {
                violation("binary-rows", || {
                    format!("{rows} rows of {payload} bytes / {len}")
                });
            }
        }
    }
}
