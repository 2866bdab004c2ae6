//! ROS 1 bags, format 2.0 (`#ROSBAG V2.0`): the records of the file, the
//! connections (topic, type) and per-connection message counts from the
//! index section, and the messages of some connections in file order,
//! through uncompressed, bz2 and lz4 chunks.
//!
//! Format: ROS wiki, "Bags/Format/2.0". Every record is a `uint32`
//! header length, a header of `uint32`-prefixed `name=value` fields (`op`
//! one byte: 0x02 message data, 0x03 bag header, 0x04 index data, 0x05
//! chunk, 0x06 chunk info, 0x07 connection), a `uint32` data length and
//! the data; all integers little endian. Chunks hold connection and
//! message records, compressed as their `compression` field says (`none`,
//! `bz2`, `lz4`: an LZ4 frame, roslz4). Time is `uint32` seconds then
//! `uint32` nanoseconds.
//!
//! The file is read sequentially (one chunk decompressed at a time), so
//! memory is bounded by the largest chunk.

use super::{RosError, TopicInfo};
use std::collections::BTreeMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// The first line of every bag of format 2.0.
pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

/// Largest record header or data accepted, bytes (a corrupt length must
/// not allocate gigabytes).
const MAX_RECORD: u32 = 1 << 30;

const OP_MSG: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;

/// A record's header fields: the header bytes, checked once by
/// [`Fields::parse`] and searched in place (no allocation per record).
struct Fields<'a>(&'a [u8]);

/// The `name=value` fields of a checked header, in order.
fn field_iter(b: &[u8]) -> impl Iterator<Item = (&[u8], &[u8])> {
    let mut i = 0usize;
    std::iter::from_fn(move || {
        let n = le_u32(b, i)? as usize;
        let f = b.get(i + 4..(i + 4).checked_add(n)?)?;
        i += 4 + n;
        let eq = f.iter().position(|&c| c == b'=')?;
        Some((&f[..eq], &f[eq + 1..]))
    })
}

impl<'a> Fields<'a> {
    fn parse(b: &'a [u8], at: u64) -> Result<Fields<'a>, RosError> {
        let mut i = 0usize;
        while i < b.len() {
            let n = le_u32(b, i)
                .ok_or_else(|| RosError::at(at, "a record header field is cut short"))?
                as usize;
            i += 4;
            let f = b
                .get(i..i.saturating_add(n))
                .filter(|_| i.checked_add(n).is_some())
                .ok_or_else(|| {
                    RosError::at(at, "a record header field is longer than its header")
                })?;
            i += n;
            if !f.contains(&b'=') {
                return Err(RosError::at(at, "a record header field has no '='"));
            }
        }
        Ok(Fields(b))
    }

    fn iter(&self) -> impl Iterator<Item = (&'a [u8], &'a [u8])> {
        field_iter(self.0)
    }

    fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.iter()
            .find(|(k, _)| *k == name.as_bytes())
            .map(|(_, v)| v)
    }

    fn op(&self, at: u64) -> Result<u8, RosError> {
        match self.get("op") {
            Some([op]) => Ok(*op),
            _ => Err(RosError::at(at, "a record has no one-byte 'op' field")),
        }
    }

    fn u32(&self, name: &str, at: u64) -> Result<u32, RosError> {
        self.get(name)
            .and_then(|v| le_u32(v, 0))
            .ok_or_else(|| RosError::at(at, format!("a record lacks its 4-byte '{name}' field")))
    }

    fn u64(&self, name: &str, at: u64) -> Result<u64, RosError> {
        self.get(name)
            .and_then(|v| v.get(..8))
            .map(|v| u64::from_le_bytes(v.try_into().unwrap_or_default()))
            .ok_or_else(|| RosError::at(at, format!("a record lacks its 8-byte '{name}' field")))
    }
}

fn le_u32(b: &[u8], i: usize) -> Option<u32> {
    b.get(i..i.checked_add(4)?)
        .map(|v| u32::from_le_bytes(v.try_into().unwrap_or_default()))
}

/// Read one record: its header bytes and its data bytes. `None` at a clean
/// end of the stream.
/// A record's header bytes and data bytes.
type RawRecord = (Vec<u8>, Vec<u8>);

fn read_record(r: &mut impl Read, at: u64) -> Result<Option<RawRecord>, RosError> {
    let mut len = [0u8; 4];
    match read_full(r, &mut len).map_err(|e| RosError::io(at, e))? {
        0 => return Ok(None),
        4 => {}
        _ => return Err(RosError::at(at, "the file ends inside a record length")),
    }
    let hlen = u32::from_le_bytes(len);
    let header = read_exact_len(r, hlen, at, "record header")?;
    let mut dl = [0u8; 4];
    if read_full(r, &mut dl).map_err(|e| RosError::io(at, e))? != 4 {
        return Err(RosError::at(
            at,
            "the file ends inside a record's data length",
        ));
    }
    let data = read_exact_len(r, u32::from_le_bytes(dl), at, "record data")?;
    Ok(Some((header, data)))
}

fn read_exact_len(r: &mut impl Read, n: u32, at: u64, what: &str) -> Result<Vec<u8>, RosError> {
    if n > MAX_RECORD {
        return Err(RosError::at(
            at,
            format!("{what} length {n} is implausible (corrupt bag?)"),
        ));
    }
    let mut v = Vec::new();
    let got = r
        .take(u64::from(n))
        .read_to_end(&mut v)
        .map_err(|e| RosError::io(at, e))?;
    if got != n as usize {
        return Err(RosError::at(
            at,
            format!("the file ends inside a {what}: {got} of {n} bytes"),
        ));
    }
    Ok(v)
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A connection: its id, topic and message type.
#[derive(Debug, Clone)]
struct Connection {
    topic: String,
    msg_type: String,
}

/// The connection record's `type` from its data (a connection header of
/// `name=value` fields).
fn connection(header: &Fields<'_>, data: &[u8], at: u64) -> Result<(u32, Connection), RosError> {
    let id = header.u32("conn", at)?;
    let topic = String::from_utf8_lossy(header.get("topic").unwrap_or_default()).into_owned();
    let inner = Fields::parse(data, at)?;
    let msg_type = String::from_utf8_lossy(inner.get("type").unwrap_or_default()).into_owned();
    Ok((id, Connection { topic, msg_type }))
}

/// Check the magic line; the reader is then at the first record.
fn check_magic(r: &mut impl Read) -> Result<(), RosError> {
    let mut m = [0u8; 13];
    let n = read_full(r, &mut m).map_err(|e| RosError::io(0, e))?;
    if n < MAGIC.len() || m != MAGIC {
        return Err(RosError::at(
            0,
            "not a ROS 1 bag: expected the line '#ROSBAG V2.0' at the start",
        ));
    }
    Ok(())
}

/// The topics of a bag with their types and message counts, from the
/// connection and chunk-info records of its index section (read by seeking
/// past the chunks).
///
/// # Errors
/// Not a bag of format 2.0; a corrupt record; I/O.
pub fn topics(path: &Path) -> Result<Vec<TopicInfo>, RosError> {
    let f = std::fs::File::open(path).map_err(|e| RosError::io(0, e))?;
    let mut r = BufReader::new(f);
    check_magic(&mut r)?;
    let mut conns: BTreeMap<u32, Connection> = BTreeMap::new();
    let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
    let mut at = MAGIC.len() as u64;
    let mut index_pos = None;
    loop {
        // Skip chunk data without reading it: read lengths and headers,
        // seek over data.
        let mut len = [0u8; 4];
        match read_full(&mut r, &mut len).map_err(|e| RosError::io(at, e))? {
            0 => break,
            4 => {}
            _ => return Err(RosError::at(at, "the file ends inside a record length")),
        }
        let header = read_exact_len(&mut r, u32::from_le_bytes(len), at, "record header")?;
        let mut dl = [0u8; 4];
        if read_full(&mut r, &mut dl).map_err(|e| RosError::io(at, e))? != 4 {
            return Err(RosError::at(
                at,
                "the file ends inside a record's data length",
            ));
        }
        let dlen = u32::from_le_bytes(dl);
        let h = Fields::parse(&header, at)?;
        let op = h.op(at)?;
        match op {
            OP_BAG_HEADER => {
                index_pos = Some(h.u64("index_pos", at)?);
                r.seek_relative(i64::from(dlen))
                    .map_err(|e| RosError::io(at, e))?;
            }
            OP_CHUNK => {
                if let Some(ip) = index_pos.filter(|&p| p > at) {
                    // Straight to the index section.
                    r.seek(SeekFrom::Start(ip))
                        .map_err(|e| RosError::io(at, e))?;
                    at = ip;
                    continue;
                }
                r.seek_relative(i64::from(dlen))
                    .map_err(|e| RosError::io(at, e))?;
            }
            OP_CONNECTION => {
                let data = read_exact_len(&mut r, dlen, at, "record data")?;
                let (id, c) = connection(&h, &data, at)?;
                conns.insert(id, c);
            }
            OP_CHUNK_INFO => {
                let data = read_exact_len(&mut r, dlen, at, "record data")?;
                for pair in data.chunks_exact(8) {
                    let id = le_u32(pair, 0).unwrap_or(0);
                    let n = le_u32(pair, 4).unwrap_or(0);
                    *counts.entry(id).or_default() += u64::from(n);
                }
            }
            _ => {
                r.seek_relative(i64::from(dlen))
                    .map_err(|e| RosError::io(at, e))?;
            }
        }
        at += 8 + header.len() as u64 + u64::from(dlen);
    }
    let list = conns
        .iter()
        .map(|(id, c)| {
            (
                c.topic.clone(),
                c.msg_type.clone(),
                counts.get(id).copied().unwrap_or(0),
            )
        })
        .collect();
    Ok(super::merge_topics(list))
}

/// A connection record as `apply` copies it: its id, topic and the
/// fields of its connection header (`type`, `md5sum`,
/// `message_definition`, `callerid`, `latching`, …).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionRecord {
    /// The connection id (`conn`).
    pub id: u32,
    /// The topic.
    pub topic: String,
    /// The connection header's fields, in their order.
    pub fields: Vec<(String, String)>,
}

impl ConnectionRecord {
    /// A field of the connection header (empty when absent).
    pub fn field(&self, name: &str) -> &str {
        self.fields
            .iter()
            .find(|(k, _)| k == name)
            .map_or("", |(_, v)| v.as_str())
    }
}

/// Every message of `topic`, in file order: `(receive time in ns, data)`.
/// `on_raw` sees every byte read from the file, in order.
///
/// # Errors
/// Not a bag; a corrupt record or chunk; an unknown chunk compression;
/// any error of `each`.
pub fn messages(
    path: &Path,
    topic: &str,
    on_raw: impl FnMut(&[u8]),
    mut each: impl FnMut(u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    let wanted: std::cell::RefCell<Vec<u32>> = std::cell::RefCell::new(Vec::new());
    scan(
        path,
        on_raw,
        |id, header, _| {
            let mut w = wanted.borrow_mut();
            if header.get("topic") == Some(topic.as_bytes()) && !w.contains(&id) {
                w.push(id);
            }
            Ok(())
        },
        |id| wanted.borrow().contains(&id),
        |_, ns, data| each(ns, data),
    )
}

/// Every message of every connection, in file order: `(connection id,
/// receive time in ns, data)`; `on_connection` sees each connection
/// record (once per id, before its first message).
///
/// # Errors
/// As [`messages`]; any error of the callbacks.
pub fn all_messages(
    path: &Path,
    mut on_connection: impl FnMut(&ConnectionRecord) -> Result<(), RosError>,
    mut each: impl FnMut(u32, u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    let mut seen: Vec<u32> = Vec::new();
    scan(
        path,
        |_| {},
        |id, header, data| {
            if seen.contains(&id) {
                return Ok(());
            }
            seen.push(id);
            let inner = Fields::parse(data, 0)?;
            let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
            let c = ConnectionRecord {
                id,
                topic: text(header.get("topic").unwrap_or_default()),
                fields: inner.iter().map(|(k, v)| (text(k), text(v))).collect(),
            };
            on_connection(&c)
        },
        |_| true,
        &mut each,
    )
}

/// The one pass over a bag: connection records to `on_connection`
/// (`(id, record header, connection header bytes)`), messages of the
/// connections `keep` accepts to `each`. Records inside a chunk are read
/// in place from the decompressed chunk (one buffer reused for every
/// chunk); messages of other connections are skipped without copying.
fn scan(
    path: &Path,
    mut on_raw: impl FnMut(&[u8]),
    mut on_connection: impl FnMut(u32, &Fields<'_>, &[u8]) -> Result<(), RosError>,
    mut keep: impl FnMut(u32) -> bool,
    mut each: impl FnMut(u32, u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    let f = std::fs::File::open(path).map_err(|e| RosError::io(0, e))?;
    crate::io::open::record_input(path);
    let mut r = Hooked {
        inner: BufReader::with_capacity(1 << 16, f),
        hook: &mut on_raw,
    };
    check_magic(&mut r)?;
    let mut at = MAGIC.len() as u64;
    let mut inner = Vec::new();
    let mut record = |h: &Fields<'_>, data: &[u8], at: u64| -> Result<(), RosError> {
        match h.op(at)? {
            OP_CONNECTION => on_connection(h.u32("conn", at)?, h, data),
            OP_MSG => {
                let id = h.u32("conn", at)?;
                if keep(id) {
                    let t = h.u64("time", at)?;
                    let ns = u64::from(t as u32) * 1_000_000_000 + (t >> 32);
                    each(id, ns, data)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    };
    while let Some((header, data)) = read_record(&mut r, at)? {
        let h = Fields::parse(&header, at)?;
        match h.op(at)? {
            OP_CHUNK => {
                let compression = h.get("compression").unwrap_or(b"none");
                let size = h.u32("size", at)?;
                if size > MAX_RECORD {
                    return Err(RosError::at(
                        at,
                        format!("chunk size {size} is implausible (corrupt bag?)"),
                    ));
                }
                inner.clear();
                let got = match compression {
                    b"none" => Ok(data.len()),
                    b"bz2" => bzip2::read::BzDecoder::new(&data[..])
                        .take(u64::from(size) + 1)
                        .read_to_end(&mut inner),
                    b"lz4" => lz4_flex::frame::FrameDecoder::new(&data[..])
                        .take(u64::from(size) + 1)
                        .read_to_end(&mut inner),
                    other => {
                        return Err(RosError::at(
                            at,
                            format!(
                            "chunk compression '{}' is not supported: expected none, bz2 or lz4",
                            String::from_utf8_lossy(other)
                        ),
                        ))
                    }
                };
                let got =
                    got.map_err(|e| RosError::at(at, format!("cannot decompress a chunk: {e}")))?;
                if got != size as usize {
                    return Err(RosError::at(
                        at,
                        format!("a chunk decompresses to {got} bytes but says {size}"),
                    ));
                }
                let chunk: &[u8] = if compression == b"none" {
                    &data
                } else {
                    &inner
                };
                let mut pos = 0usize;
                while pos < chunk.len() {
                    let (ih, idata, next) = record_in(chunk, pos, at)?;
                    let f = Fields::parse(ih, at)?;
                    record(&f, idata, at)?;
                    pos = next;
                }
            }
            _ => record(&h, &data, at)?,
        }
        at += 8 + header.len() as u64 + data.len() as u64;
    }
    Ok(())
}

/// The record at `pos` of a decompressed chunk, in place: its header, its
/// data and where the next record starts.
fn record_in(chunk: &[u8], pos: usize, at: u64) -> Result<(&[u8], &[u8], usize), RosError> {
    let cut = || RosError::at(at, "a chunk ends inside a record");
    let hlen = le_u32(chunk, pos).ok_or_else(cut)? as usize;
    let h0 = pos + 4;
    let h1 = h0
        .checked_add(hlen)
        .filter(|&e| e <= chunk.len())
        .ok_or_else(cut)?;
    let dlen = le_u32(chunk, h1).ok_or_else(cut)? as usize;
    let d0 = h1 + 4;
    let d1 = d0
        .checked_add(dlen)
        .filter(|&e| e <= chunk.len())
        .ok_or_else(cut)?;
    Ok((&chunk[h0..h1], &chunk[d0..d1], d1))
}

/// A reader that shows every byte it reads to a hook.
struct Hooked<'h, R, F> {
    inner: R,
    hook: &'h mut F,
}

impl<R: Read, F: FnMut(&[u8])> Read for Hooked<'_, R, F> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        (self.hook)(&buf[..n]);
        Ok(n)
    }
}
