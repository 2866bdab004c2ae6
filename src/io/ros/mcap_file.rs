//! MCAP files (`.mcap`, rosbag2's default storage since Iron) through the
//! `mcap` crate (Foxglove's reference implementation): chunks uncompressed
//! or compressed with zstd or lz4, channels with their schemas
//! (`ros2msg` schema name = the message type) and messages in file order.
//!
//! The file is read whole into memory (the `mcap` crate's reader works on
//! a byte slice); a recording larger than memory is not supported.

use super::{RosError, TopicInfo};
use std::collections::BTreeMap;
use std::path::Path;

/// The first 8 bytes of every MCAP file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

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

/// The topics of an MCAP file with their types and message counts (one
/// pass over the messages; a channel without schema has an empty type).
///
/// # Errors
/// Not MCAP; a corrupt record or chunk.
pub fn topics(bytes: &[u8]) -> Result<Vec<TopicInfo>, RosError> {
    let mut counts: BTreeMap<u16, (String, String, u64)> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
        let m = m.map_err(mcap_error)?;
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
    }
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
    for m in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
        let m = m.map_err(mcap_error)?;
        if m.channel.topic != topic {
            continue;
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
        each(m.log_time, &m.data)?;
    }
    Ok(())
}

/// Every message of every channel in file order, with its channel.
///
/// # Errors
/// As [`topics`]; any error of `each`.
pub fn all_messages(
    bytes: &[u8],
    mut each: impl FnMut(&mcap::Message<'_>) -> Result<(), RosError>,
) -> Result<(), RosError> {
    for m in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
        each(&m.map_err(mcap_error)?)?;
    }
    Ok(())
}
