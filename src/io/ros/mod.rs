//! ROS recordings: ROS 1 bags ([`bag1`]), ROS 2 bags in sqlite3 storage
//! ([`db3`]) and MCAP files ([`mcap_file`]), read for one
//! `sensor_msgs/Imu` topic ([`imu`]). The container is recognised by its
//! magic bytes ([`detect`]); a rosbag2 folder (with `metadata.yaml`) stands
//! for its one storage file.
//!
//! [`for_each_block`] streams the topic's messages as
//! [`crate::io::text::Block`]s of seven values per message — time (s),
//! `angular_velocity` x y z (rad/s), `linear_acceleration` x y z (m/s²) —
//! the values exactly as stored; "line" `k` of a block is message `k`
//! (1-based) of the topic. Time is `header.stamp` or the recording's
//! receive (log) time ([`TimeSource`]), as the `f64` nearest the exact
//! decimal value of the integer stamp ([`imu::stamp_seconds`]).

pub mod bag1;
pub mod db3;
pub mod imu;
pub mod mcap_file;
pub mod rewrite;

use crate::error::{Error, Location, Result};
use crate::io::text::Block;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Messages per block of [`for_each_block`].
pub const BLOCK_MESSAGES: usize = 4096;

/// Values per message in a block: t, ωx, ωy, ωz, fx, fy, fz.
pub const STRIDE: usize = 7;

/// Names of the seven values of a block, in order (after the time).
pub const VALUE_NAMES: [&str; 6] = [
    "angular_velocity.x",
    "angular_velocity.y",
    "angular_velocity.z",
    "linear_acceleration.x",
    "linear_acceleration.y",
    "linear_acceleration.z",
];

/// The container formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RosFormat {
    /// ROS 1 bag, format 2.0.
    Ros1,
    /// ROS 2 bag, sqlite3 storage.
    Ros2,
    /// MCAP.
    Mcap,
}

impl RosFormat {
    /// The manifest's name of the format.
    pub fn name(self) -> &'static str {
        match self {
            RosFormat::Ros1 => "ros1",
            RosFormat::Ros2 => "ros2",
            RosFormat::Mcap => "mcap",
        }
    }
}

/// Which time stamp is the sample time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeSource {
    /// `header.stamp`.
    #[default]
    Header,
    /// The recorder's receive time (bag `time`, rosbag2 `timestamp`, MCAP
    /// `log_time`).
    Receive,
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// Message type (`sensor_msgs/Imu`, `sensor_msgs/msg/Imu`, …).
    #[serde(rename = "type")]
    pub msg_type: String,
    /// Messages on it.
    pub messages: u64,
}

/// `(name, type, count)` rows to topics, rows of one name summed, sorted
/// by name.
pub(crate) fn merge_topics(rows: Vec<(String, String, u64)>) -> Vec<TopicInfo> {
    let mut out: Vec<TopicInfo> = Vec::new();
    for (name, ty, n) in rows {
        match out.iter_mut().find(|t| t.name == name) {
            Some(t) => t.messages += n,
            None => out.push(TopicInfo {
                name,
                msg_type: ty,
                messages: n,
            }),
        }
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// An error of a container reader: where (byte offset, when known) and
/// what, or an I/O failure.
#[derive(Debug)]
pub struct RosError {
    offset: u64,
    message: String,
    io: Option<std::io::Error>,
    /// A failure writing an output ([`rewrite`]), not the input's.
    write: Option<Box<mcap::McapError>>,
}

impl RosError {
    pub(crate) fn at(offset: u64, message: impl Into<String>) -> Self {
        RosError {
            offset,
            message: message.into(),
            io: None,
            write: None,
        }
    }

    pub(crate) fn write(e: mcap::McapError) -> Self {
        RosError {
            offset: 0,
            message: String::new(),
            io: None,
            write: Some(Box::new(e)),
        }
    }

    pub(crate) fn is_write(&self) -> bool {
        self.write.is_some()
    }

    pub(crate) fn into_write(self) -> mcap::McapError {
        match self.write {
            Some(e) => *e,
            None => mcap::McapError::UnexpectedEof,
        }
    }

    pub(crate) fn io(offset: u64, e: std::io::Error) -> Self {
        RosError {
            offset,
            message: String::new(),
            io: Some(e),
            write: None,
        }
    }

    /// As an [`Error`] about `path`: I/O (exit 1) or bad input (exit 2)
    /// naming the byte offset.
    pub fn into_error(self, path: &Path) -> Error {
        match self.io {
            Some(e) if e.kind() != std::io::ErrorKind::UnexpectedEof => Error::io(path, e),
            Some(e) => Error::input(
                Location::file(path),
                format!(
                    "at byte {}: {e}: expected a complete recording",
                    self.offset
                ),
            ),
            None if self.offset > 0 => Error::input(
                Location::file(path),
                format!("at byte {}: {}", self.offset, self.message),
            ),
            None => Error::input(Location::file(path), self.message),
        }
    }
}

/// The container of `path` by its first bytes (`None`: not a ROS
/// recording). A folder is a rosbag2 bag: its one `.db3` or `.mcap` file.
///
/// # Errors
/// An unreadable file; a folder without exactly one storage file.
pub fn detect(path: &Path) -> Result<Option<(RosFormat, PathBuf)>> {
    let file = storage_file(path)?;
    // A ROS recording is a regular file (or a bag folder's): a pipe, FIFO
    // or device is never one, and reading its first bytes here would take
    // them from the reader that follows.
    if !std::fs::metadata(&file).is_ok_and(|m| m.is_file()) {
        return Ok(None);
    }
    let mut head = [0u8; 16];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(&file).map_err(|e| Error::io(&file, e))?;
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&file, e)),
            }
        }
        n
    };
    let head = &head[..n];
    let f = if head.starts_with(&bag1::MAGIC[..12]) {
        RosFormat::Ros1
    } else if head.starts_with(mcap_file::MAGIC) {
        RosFormat::Mcap
    } else if head.starts_with(db3::MAGIC) {
        RosFormat::Ros2
    } else {
        return Ok(None);
    };
    Ok(Some((f, file)))
}

/// A rosbag2 folder's storage file; any other path as is.
///
/// # Errors
/// A folder without exactly one `.db3` or `.mcap` file.
pub fn storage_file(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mut found = Vec::new();
    for e in rd {
        let p = e.map_err(|e| Error::io(path, e))?.path();
        if matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("db3") | Some("mcap")
        ) {
            found.push(p);
        }
    }
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(Error::input(
            Location::file(path),
            format!("is a folder with {n} .db3/.mcap files: expected a rosbag2 folder with one storage file (or the file itself)"),
        )),
    }
}

/// What a recording holds: its topics.
///
/// # Errors
/// A corrupt or unreadable recording.
pub fn topics(path: &Path, format: RosFormat) -> Result<Vec<TopicInfo>> {
    let r = match format {
        RosFormat::Ros1 => bag1::topics(path),
        RosFormat::Ros2 => db3::topics(path),
        RosFormat::Mcap => mcap_file::topics_of_file(path),
    };
    r.map_err(|e| e.into_error(path))
}

/// The chosen topic, checked against the recording's topics: present and
/// of type `sensor_msgs/Imu`. `loc` is where the topic was given.
///
/// # Errors
/// No topic given, or one that is absent or of another type (the error
/// lists the topics and types present).
pub fn check_topic<'t>(
    topics: &'t [TopicInfo],
    topic: Option<&str>,
    path: &Path,
    loc: Location,
) -> Result<&'t TopicInfo> {
    let list = || {
        let v: Vec<String> = topics
            .iter()
            .map(|t| format!("{} ({}, {} messages)", t.name, t.msg_type, t.messages))
            .collect();
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let imu: Vec<&TopicInfo> = topics
        .iter()
        .filter(|t| imu::is_imu_type(&t.msg_type))
        .collect();
    let Some(topic) = topic else {
        if let [only] = imu.as_slice() {
            return Ok(only);
        }
        return Err(Error::input(
            loc,
            format!(
                "missing: expected the sensor_msgs/Imu topic to read; {} has {}",
                path.display(),
                list()
            ),
        ));
    };
    match topics.iter().find(|t| t.name == topic) {
        Some(t) if imu::is_imu_type(&t.msg_type) => Ok(t),
        Some(t) => Err(Error::input(
            loc,
            format!(
                "topic '{topic}' has type {}: expected sensor_msgs/Imu; {} has {}",
                t.msg_type,
                path.display(),
                list()
            ),
        )),
        None => Err(Error::input(
            loc,
            format!(
                "no topic '{topic}' in {}: it has {}",
                path.display(),
                list()
            ),
        )),
    }
}

/// What streaming a topic found besides its samples.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct ImuSummary {
    /// Messages read.
    pub messages: u64,
    /// The distinct `header.frame_id`s, in order of first appearance.
    pub frame_ids: Vec<String>,
}

/// Stream the `sensor_msgs/Imu` messages of `topic` in `path` (a file
/// of `format`) as blocks of [`STRIDE`] values. `on_raw` sees the raw
/// bytes read (ROS 1, MCAP: the file's bytes; sqlite3: the file's bytes,
/// read once more for it).
///
/// # Errors
/// A corrupt recording or message (at its 1-based message number); any
/// error of `consume`.
pub fn for_each_block(
    path: &Path,
    format: RosFormat,
    topic: &str,
    time: TimeSource,
    mut on_raw: impl FnMut(&[u8]),
    mut consume: impl FnMut(&Block) -> Result<()>,
) -> Result<ImuSummary> {
    let mut summary = ImuSummary::default();
    let mut values: Vec<f64> = Vec::with_capacity(BLOCK_MESSAGES * STRIDE);
    let mut first_row = 0u64;
    let mut failure: Option<Error> = None;
    let cdr = format != RosFormat::Ros1;
    let mut last_frame: Option<Vec<u8>> = None;
    let mut each = |receive_ns: u64, data: &[u8]| -> std::result::Result<(), RosError> {
        let n = summary.messages + 1;
        let w = if cdr {
            imu::wire_cdr(data)
        } else {
            imu::wire_ros1(data)
        };
        let w = match w {
            Ok(w) => w,
            Err(e) => {
                failure = Some(Error::input(
                    Location::file(path).line(n).with_field(topic),
                    format!("message {n} of '{topic}': {e}"),
                ));
                return Err(RosError::at(0, "stopped"));
            }
        };
        // A new frame id allocates; the usual one frame id is compared in
        // place.
        if last_frame.as_deref() != Some(w.frame_id) {
            let id = String::from_utf8_lossy(w.frame_id).into_owned();
            if !summary.frame_ids.contains(&id) {
                summary.frame_ids.push(id);
            }
            last_frame = Some(w.frame_id.to_vec());
        }
        let t = match time {
            TimeSource::Header => imu::stamp_seconds(w.stamp.0, w.stamp.1),
            TimeSource::Receive => imu::nanos_seconds(receive_ns),
        };
        let gyro = w.vector(data, w.angular_velocity_at);
        let accel = w.vector(data, w.linear_acceleration_at);
        let vals = gyro.iter().chain(&accel);
        if let Some((i, v)) = vals.enumerate().find(|(_, v)| !v.is_finite()) {
            failure = Some(Error::input(
                Location::file(path)
                    .at(n, i as u64 + 2)
                    .with_field(VALUE_NAMES[i]),
                format!("message {n} of '{topic}': value {v} is not a finite number"),
            ));
            return Err(RosError::at(0, "stopped"));
        }
        values.push(t);
        values.extend_from_slice(&gyro);
        values.extend_from_slice(&accel);
        summary.messages = n;
        if values.len() >= BLOCK_MESSAGES * STRIDE {
            let block = Block::from_values(std::mem::take(&mut values), STRIDE, first_row);
            first_row += block.rows() as u64;
            if let Err(e) = consume(&block) {
                failure = Some(e);
                return Err(RosError::at(0, "stopped"));
            }
            values = block.values;
            values.clear();
        }
        Ok(())
    };
    let r = match format {
        RosFormat::Ros1 => bag1::messages(path, topic, &mut on_raw, &mut each),
        RosFormat::Ros2 => {
            let fp = crate::io::open::file_fingerprint_with(path, &mut on_raw);
            match fp {
                Ok(()) => db3::messages(path, topic, &mut each),
                Err(e) => return Err(e),
            }
        }
        RosFormat::Mcap => mcap_file::read(path, &mut on_raw)
            .and_then(|b| mcap_file::messages(&b, topic, &mut each)),
    };
    if let Some(e) = failure {
        return Err(e);
    }
    r.map_err(|e| e.into_error(path))?;
    if !values.is_empty() {
        let block = Block::from_values(values, STRIDE, first_row);
        consume(&block)?;
    }
    Ok(summary)
}
