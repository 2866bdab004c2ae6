//! Fixed-size binary records: a file (gzip by magic bytes, [`super::open`])
//! of an optional fixed header of `skip_bytes`, then records of the same
//! fields in the same order (`u8` … `u64`, `i8` … `i64`, `f32`, `f64`),
//! packed without padding, all in one byte order. Fields are numbered from
//! 0; a block holds the selected fields of consecutive records as `f64`
//! (integers convert exactly up to 2^53), like the text reader's
//! [`Block`]; "line" `k` is record `k` (1-based) and column `j` field
//! `j - 1`.
//!
//! A trailing partial record is an error naming its byte offset; a NaN or
//! infinite float is an error at its record and field.

use super::open;
use super::text::Block;
use crate::error::{Error, Location, Result};
use std::io::Read;
use std::path::Path;

/// One field's storage type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    /// Unsigned integers of 1, 2, 4, 8 bytes.
    U8,
    /// `u16`
    U16,
    /// `u32`
    U32,
    /// `u64`
    U64,
    /// Signed integers of 1, 2, 4, 8 bytes.
    I8,
    /// `i16`
    I16,
    /// `i32`
    I32,
    /// `i64`
    I64,
    /// IEEE 754 binary32.
    F32,
    /// IEEE 754 binary64.
    F64,
}

impl FieldType {
    /// Parse a type name (`u8` … `f64`).
    ///
    /// # Errors
    /// An unknown name, with the accepted ones.
    pub fn from_name(name: &str) -> std::result::Result<FieldType, String> {
        Ok(match name.trim() {
            "u8" => FieldType::U8,
            "u16" => FieldType::U16,
            "u32" => FieldType::U32,
            "u64" => FieldType::U64,
            "i8" => FieldType::I8,
            "i16" => FieldType::I16,
            "i32" => FieldType::I32,
            "i64" => FieldType::I64,
            "f32" => FieldType::F32,
            "f64" => FieldType::F64,
            other => {
                return Err(format!(
                    "unknown field type '{other}': expected u8, u16, u32, u64, i8, i16, i32, i64, f32 or f64"
                ))
            }
        })
    }

    /// Bytes of the field.
    pub fn size(self) -> usize {
        match self {
            FieldType::U8 | FieldType::I8 => 1,
            FieldType::U16 | FieldType::I16 => 2,
            FieldType::U32 | FieldType::I32 | FieldType::F32 => 4,
            FieldType::U64 | FieldType::I64 | FieldType::F64 => 8,
        }
    }

    #[inline]
    fn read(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            FieldType::U8 => f64::from(b[0]),
            FieldType::I8 => f64::from(b[0] as i8),
            FieldType::U16 => f64::from(get!(u16, 2)),
            FieldType::I16 => f64::from(get!(i16, 2)),
            FieldType::U32 => f64::from(get!(u32, 4)),
            FieldType::I32 => f64::from(get!(i32, 4)),
            FieldType::U64 => get!(u64, 8) as f64,
            FieldType::I64 => get!(i64, 8) as f64,
            FieldType::F32 => f64::from(get!(f32, 4)),
            FieldType::F64 => get!(f64, 8),
        }
    }
}

/// The layout of a binary record file.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordLayout {
    /// The fields of one record, in order.
    pub fields: Vec<FieldType>,
    /// Big-endian (`true`) or little-endian.
    pub big_endian: bool,
    /// Bytes of a fixed file header before the first record.
    pub skip_bytes: u64,
}

impl RecordLayout {
    /// Bytes per record.
    pub fn record_len(&self) -> usize {
        self.fields.iter().map(|f| f.size()).sum()
    }

    fn offsets(&self) -> Vec<usize> {
        let mut at = 0;
        self.fields
            .iter()
            .map(|f| {
                let o = at;
                at += f.size();
                o
            })
            .collect()
    }
}

/// Records per block.
pub const BLOCK_RECORDS: usize = 1 << 14;

/// Stream the `columns` (0-based field indices, in output order) of every
/// record of `path` block by block, in file order. `on_raw` sees the raw
/// (on-disk) bytes.
///
/// # Errors
/// A file shorter than `skip_bytes`; a trailing partial record (its byte
/// offset); a NaN or infinite value (record and field); corrupt gzip; I/O;
/// any error of `consume`.
pub fn for_each_block(
    path: &Path,
    layout: &RecordLayout,
    columns: &[usize],
    on_raw: impl FnMut(&[u8]) + Send,
    mut consume: impl FnMut(&Block) -> Result<()>,
) -> Result<()> {
    let len = layout.record_len();
    if len == 0 {
        return Err(Error::input(
            Location::file(path),
            "a record of no fields: expected at least one field type",
        ));
    }
    let offsets = layout.offsets();
    let mut input = open::open_with(path, on_raw)?;
    let mut head = Vec::new();
    let got = (&mut input)
        .take(layout.skip_bytes)
        .read_to_end(&mut head)
        .map_err(|e| input.error(e))?;
    if (got as u64) < layout.skip_bytes {
        return Err(Error::input(
            Location::file(path),
            format!(
                "the file has {got} bytes, fewer than skip_bytes = {}: expected a header of that size and records after it",
                layout.skip_bytes
            ),
        ));
    }
    let mut buf = vec![0u8; len * BLOCK_RECORDS];
    let mut row = 0u64;
    let mut values = Vec::with_capacity(BLOCK_RECORDS * columns.len());
    loop {
        let mut filled = 0usize;
        while filled < buf.len() {
            match input.read(&mut buf[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(input.error(e)),
            }
        }
        let whole = filled / len;
        values.clear();
        for r in 0..whole {
            let rec = &buf[r * len..(r + 1) * len];
            for &c in columns {
                let v = layout.fields[c].read(&rec[offsets[c]..], layout.big_endian);
                if !v.is_finite() {
                    return Err(Error::input(
                        Location::file(path)
                            .at(row + r as u64 + 1, c as u64 + 1)
                            .with_field(format!("field {c}")),
                        format!(
                            "record {} (byte offset {}): value {v} is not a finite number",
                            row + r as u64 + 1,
                            layout.skip_bytes + (row + r as u64) * len as u64 + offsets[c] as u64
                        ),
                    ));
                }
                values.push(v);
            }
        }
        if whole > 0 {
            let block = Block::from_values(std::mem::take(&mut values), columns.len(), row);
            consume(&block)?;
            values = block.values;
            row += whole as u64;
        }
        if filled % len != 0 {
            let offset = layout.skip_bytes + row * len as u64;
            return Err(Error::input(
                Location::file(path),
                format!(
                    "a partial record of {} bytes at byte offset {offset}: expected records of {len} bytes",
                    filled % len
                ),
            ));
        }
        if filled < buf.len() {
            return Ok(());
        }
    }
}
