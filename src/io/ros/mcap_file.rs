//! MCAP files (`.mcap`, rosbag2's default storage since Iron) through the
//! `mcap` crate (Foxglove's reference implementation): chunks uncompressed
//! or compressed with zstd or lz4, channels with their schemas
//! (`ros2msg` schema name = the message type) and messages in file order.
//!
//! The file is read whole into memory; a recording larger than memory is
//! not supported. Messages are streamed through the crate's sans-io
//! `MessageReader` with a record length limit ([`RECORD_LIMIT_BYTES`]): a
//! corrupt record or chunk length is an error instead of an allocation of
//! the length it claims (the crate's `MessageStream` has no limit, and a
//! fuzzed chunk made it reserve 2.4·10¹⁸ bytes).

use super::{RosError, TopicInfo};
use std::collections::BTreeMap;
use std::path::Path;

/// The first 8 bytes of every MCAP file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The longest record (and the longest decompressed chunk content read at
/// once) accepted: 256 MiB, ten times a raw 4K RGB image, far above any
/// `sensor_msgs/Imu` message. A longer one is reported as corrupt.
pub const RECORD_LIMIT_BYTES: usize = 256 << 20;

/// Every message of the MCAP bytes in file order, with its channel, read
/// with [`RECORD_LIMIT_BYTES`].
fn each_message(
    bytes: &[u8],
    mut each: impl FnMut(&mcap::Message<'static>) -> Result<(), RosError>,
) -> Result<(), RosError> {
    use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
    check_uncompressed_chunks(bytes)?;
    let mut r = MessageReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT_BYTES),
    );
    let mut rest = bytes;
    while let Some(event) = r.next_event() {
        match event.map_err(mcap_error)? {
            MessageReadEvent::ReadRequest(n) => {
                let k = n.min(rest.len());
                r.insert(k).copy_from_slice(&rest[..k]);
                r.notify_read(k);
                rest = &rest[k..];
            }
            MessageReadEvent::Message(m) => each(&m)?,
        }
    }
    Ok(())
}

/// Every record inside an uncompressed chunk must fit in the chunk: the
/// `mcap` crate (0.26) subtracts a record's length from what is left of
/// its chunk without checking (`sans_io::linear_reader`, uncompressed
/// chunk path), which overflows on a corrupt length (a panic where
/// overflow checks are on, a wrapped count otherwise). The file's
/// top-level records are walked here first (MCAP specification: opcode
/// u8, length u64, body; a chunk's body holds message start and end time
/// u64, uncompressed size u64, CRC u32, compression string u32 + bytes and
/// the records u64 + bytes) and such a chunk is reported as corrupt. A
/// walk that meets anything else it cannot follow stops and leaves the
/// error to the crate's reader.
fn check_uncompressed_chunks(bytes: &[u8]) -> Result<(), RosError> {
    fn u64_at(b: &[u8], at: usize) -> Option<usize> {
        let v = u64::from_le_bytes(b.get(at..at.checked_add(8)?)?.try_into().ok()?);
        usize::try_from(v).ok()
    }
    fn u32_at(b: &[u8], at: usize) -> Option<usize> {
        let v = u32::from_le_bytes(b.get(at..at.checked_add(4)?)?.try_into().ok()?);
        usize::try_from(v).ok()
    }
    const CHUNK: u8 = 0x06;
    let corrupt = |at: usize| {
        RosError::at(
            0,
            format!(
                "cannot read it as MCAP: a record inside the uncompressed chunk at byte {at} runs past the chunk's end (corrupt length)"
            ),
        )
    };
    let mut at = MAGIC.len();
    // Top-level records: opcode, length, body (possibly cut by the end of
    // the file: the crate streams, so a chunk is checked as far as it goes).
    while let (Some(&opcode), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) {
        let start = at + 9;
        let end = start.saturating_add(len).min(bytes.len());
        let body = bytes.get(start..end).unwrap_or_default();
        // An uncompressed chunk (compression string of length 0): its
        // records byte array's declared length bounds every inner record.
        if opcode == CHUNK && u32_at(body, 28) == Some(0) {
            if let Some(declared) = u64_at(body, 32) {
                let records = body.get(40..).unwrap_or_default();
                let mut inner = 0usize;
                while inner < declared {
                    let Some(n) = u64_at(records, inner + 1) else {
                        break;
                    };
                    let need = n.checked_add(9).ok_or_else(|| corrupt(at))?;
                    if need > declared - inner {
                        return Err(corrupt(at));
                    }
                    inner += need;
                }
            }
        }
        if start.saturating_add(len) > bytes.len() {
            break;
        }
        at = end;
    }
    Ok(())
}

fn mcap_error(e: mcap::McapError) -> RosError {
    RosError::at(0, format!("cannot read it as MCAP: {e}"))
}

/// The whole file, shown to `on_raw`.
pub fn read(path: &Path, on_raw: impl FnOnce(&[u8])) -> Result<Vec<u8>, RosError> {
    crate::io::open::record_input(path);
    let bytes = std::fs::read(path).map_err(|e| RosError::io(0, e))?;
    if !bytes.starts_with(MAGIC) {
        return Err(RosError::at(
            0,
            "not an MCAP file: expected its magic bytes at the start",
        ));
    }
    on_raw(&bytes);
    Ok(bytes)
}

/// The topics of the MCAP file `path`: from its summary section read
/// through the file (a few kilobytes at its end), without reading the
/// messages; a file without summary statistics is read whole and counted
/// ([`topics`]).
///
/// # Errors
/// As [`topics`]; I/O.
pub fn topics_of_file(path: &Path) -> Result<Vec<TopicInfo>, RosError> {
    use std::io::{Read, Seek};
    crate::io::open::record_input(path);
    let mut f = std::fs::File::open(path).map_err(|e| RosError::io(0, e))?;
    let mut head = [0u8; 8];
    let n = f.read(&mut head).map_err(|e| RosError::io(0, e))?;
    if head[..n] != *MAGIC {
        return Err(RosError::at(
            0,
            "not an MCAP file: expected its magic bytes at the start",
        ));
    }
    let size = f.metadata().map_err(|e| RosError::io(0, e))?.len();
    // A summary that cannot be read (absent, corrupt) falls back to
    // counting the messages.
    let summary = (|| -> Option<mcap::Summary> {
        let mut r = mcap::sans_io::SummaryReader::new_with_options(
            mcap::sans_io::SummaryReaderOptions::default().with_file_size(size),
        );
        while let Some(event) = r.next_event() {
            match event.ok()? {
                mcap::sans_io::SummaryReadEvent::ReadRequest(n) => {
                    let got = f.read(r.insert(n)).ok()?;
                    r.notify_read(got);
                }
                mcap::sans_io::SummaryReadEvent::SeekRequest(to) => {
                    let pos = f.seek(to).ok()?;
                    r.notify_seeked(pos);
                }
            }
        }
        r.finish()
    })();
    match summary {
        Some(summary) if summary.stats.is_some() => Ok(summary_topics(&summary)),
        _ => {
            let bytes = read(path, |_| {})?;
            topics(&bytes)
        }
    }
}

/// The topics of a summary with statistics.
fn summary_topics(summary: &mcap::Summary) -> Vec<TopicInfo> {
    let counts = summary
        .stats
        .as_ref()
        .map(|s| s.channel_message_counts.clone())
        .unwrap_or_default();
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    let rows = channels
        .into_iter()
        .map(|c| {
            (
                c.topic.clone(),
                c.schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                counts.get(&c.id).copied().unwrap_or(0),
            )
        })
        .collect();
    super::merge_topics(rows)
}

/// The topics of an MCAP file with their types and message counts (from
/// the summary section's statistics, else one pass over the messages; a
/// channel without schema has an empty type).
///
/// # Errors
/// Not MCAP; a corrupt record or chunk.
pub fn topics(bytes: &[u8]) -> Result<Vec<TopicInfo>, RosError> {
    // The summary section's statistics count the messages per channel
    // without decompressing a chunk; a file without them is counted.
    if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
        if summary.stats.is_some() {
            return Ok(summary_topics(&summary));
        }
    }
    let mut counts: BTreeMap<u16, (String, String, u64)> = BTreeMap::new();
    each_message(bytes, |m| {
        let e = counts.entry(m.channel.id).or_insert_with(|| {
            (
                m.channel.topic.clone(),
                m.channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                0,
            )
        });
        e.2 += 1;
        Ok(())
    })?;
    Ok(super::merge_topics(counts.into_values().collect()))
}

/// Every message of `topic` in file order: `(log time in ns, data)`.
///
/// # Errors
/// As [`topics`]; a channel of the topic whose encoding is not `cdr`; any
/// error of `each`.
pub fn messages(
    bytes: &[u8],
    topic: &str,
    mut each: impl FnMut(u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    each_message(bytes, |m| {
        if m.channel.topic != topic {
            return Ok(());
        }
        if m.channel.message_encoding != "cdr" {
            return Err(RosError::at(
                0,
                format!(
                    "topic '{topic}' has message encoding '{}': expected cdr (ROS 2)",
                    m.channel.message_encoding
                ),
            ));
        }
        each(m.log_time, &m.data)
    })
}

/// Every message of every channel in file order, with its channel.
///
/// # Errors
/// As [`topics`]; any error of `each`.
pub fn all_messages(
    bytes: &[u8],
    each: impl FnMut(&mcap::Message<'_>) -> Result<(), RosError>,
) -> Result<(), RosError> {
    each_message(bytes, each)
}
