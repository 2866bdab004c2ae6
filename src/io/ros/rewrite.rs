//! A ROS recording copied into one MCAP file with the values of one
//! `sensor_msgs/Imu` topic passed through a per-sample map (what `apply`
//! writes for a ROS input: the corrected recording "in kind").
//!
//! Every message of every topic is copied, in the order the reader reads
//! it ([`super::for_each_block`]'s order: file order for ROS 1 and MCAP,
//! `timestamp` then row id for sqlite3), with its log time (ROS 1: the
//! bag's `time`; sqlite3: `timestamp`; MCAP: `log_time`, `publish_time`
//! and `sequence` as stored). Only the six values `angular_velocity` x y z
//! (rad/s) and `linear_acceleration` x y z (m/s²) of the chosen topic
//! change: they are overwritten in place in the serialized message, so
//! its header, orientation and the three covariances keep their bytes.
//!
//! Encodings (MCAP registry, "well-known encodings"):
//! - MCAP and ROS 2 sqlite3 input: every channel `cdr`, with its schema
//!   (MCAP: the input's schema; sqlite3: the `message_definitions` text
//!   when the bag has that table, else an empty `ros2msg` schema named by
//!   the type), and the message bytes unchanged.
//! - ROS 1 input: the Imu topic becomes `cdr` with the `ros2msg` schema
//!   `sensor_msgs/msg/Imu` (same stamp, `frame_id` and 37 `float64`; the
//!   ROS 1 header's `seq` has no place in ROS 2 and is dropped); every
//!   other topic keeps its ROS 1 serialization byte for byte as
//!   `message_encoding = "ros1"` with a `ros1msg` schema (the connection's
//!   `message_definition`) — converting arbitrary message types to CDR is
//!   not done.
//!
//! The file is written with zstd chunks, single-threaded, `library =
//! "strapcal"`: the same input gives the same bytes.

use super::{bag1, db3, imu, mcap_file, RosError, RosFormat};
use crate::error::{Error, Result};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

/// What [`rewrite_to_mcap`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Rewritten {
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages of the chosen topic (their values mapped).
    pub imu_messages: u64,
}

/// The writer with the channel of each input channel.
struct Out<W: Write + Seek> {
    w: mcap::Writer<W>,
    sequence: BTreeMap<u16, u32>,
    done: Rewritten,
}

/// A write failure, kept apart from the input's errors (it is the
/// output's, exit 1).
fn write_error(e: mcap::McapError) -> RosError {
    RosError::write(e)
}

impl<W: Write + Seek> Out<W> {
    fn channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &[u8]),
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> std::result::Result<u16, RosError> {
        let sid = self
            .w
            .add_schema(schema.0, schema.1, schema.2)
            .map_err(write_error)?;
        self.w
            .add_channel(sid, topic, message_encoding, metadata)
            .map_err(write_error)
    }

    fn message(
        &mut self,
        channel: u16,
        log_time: u64,
        publish_time: u64,
        sequence: Option<u32>,
        data: &[u8],
        imu: bool,
    ) -> std::result::Result<(), RosError> {
        let next = self.sequence.entry(channel).or_insert(0);
        let sequence = sequence.unwrap_or(*next);
        *next = next.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
            .map_err(write_error)?;
        self.done.messages += 1;
        self.done.imu_messages += u64::from(imu);
        Ok(())
    }
}

/// The output channel of a ROS 1 connection: the Imu topic as CDR with
/// the `ros2msg` schema, any other as ROS 1 with its `ros1msg` definition.
fn ros1_channel<W: Write + Seek>(
    o: &mut Out<W>,
    is_imu: bool,
    t: &str,
    ty: &str,
    def: &str,
    meta: &BTreeMap<String, String>,
    imu_schema: &str,
) -> std::result::Result<u16, RosError> {
    if is_imu {
        o.channel(
            t,
            ("sensor_msgs/msg/Imu", "ros2msg", imu_schema.as_bytes()),
            "cdr",
            &BTreeMap::new(),
        )
    } else {
        o.channel(t, (ty, "ros1msg", def.as_bytes()), "ros1", meta)
    }
}

/// Map the six values of the CDR `sensor_msgs/msg/Imu` in `buf` in place.
fn map_cdr(buf: &mut [u8], map: &mut dyn FnMut(&mut [f64; 6])) -> std::result::Result<(), String> {
    let w = imu::wire_cdr(buf)?;
    let (wa, aa) = (w.angular_velocity_at, w.linear_acceleration_at);
    let g = w.vector(buf, wa);
    let a = w.vector(buf, aa);
    let mut x = [g[0], g[1], g[2], a[0], a[1], a[2]];
    map(&mut x);
    if let Some(v) = x.iter().find(|v| !v.is_finite()) {
        return Err(format!("the corrected value {v} is not finite"));
    }
    let w = imu::Wire { frame_id: &[], ..w };
    w.set_vector(buf, wa, [x[0], x[1], x[2]]);
    w.set_vector(buf, aa, [x[3], x[4], x[5]]);
    Ok(())
}

/// Copy the recording `path` (a file of `format`) into the MCAP file
/// `out_path` (created; the caller's staging folder publishes it), the values of every message of `topic` through `map`
/// (`[ωx ωy ωz fx fy fz]`, rad/s and m/s², changed in place).
///
/// # Errors
/// A corrupt recording or Imu message (at its 1-based message number);
/// an I/O error writing.
pub fn rewrite_to_mcap(
    path: &Path,
    format: RosFormat,
    topic: &str,
    out_path: &Path,
    map: &mut dyn FnMut(&mut [f64; 6]),
) -> Result<Rewritten> {
    let out_error = |e: mcap::McapError| match e {
        mcap::McapError::Io(e) => Error::io(out_path, e),
        e => Error::io(out_path, std::io::Error::other(e.to_string())),
    };
    let file = std::fs::File::create(out_path).map_err(|e| Error::io(out_path, e))?;
    let out = std::io::BufWriter::with_capacity(1 << 16, file);
    let w = mcap::WriteOptions::new()
        .profile("ros2")
        .library("strapcal")
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(out)
        .map_err(out_error)?;
    let mut o = Out {
        w,
        sequence: BTreeMap::new(),
        done: Rewritten::default(),
    };
    let mut imu = ImuMapper {
        path,
        topic,
        map,
        n_imu: 0,
        buf: Vec::new(),
        failure: None,
        schema: imu::imu_ros2msg_schema(),
    };
    let r = match format {
        RosFormat::Mcap => copy_mcap(&mut o, &mut imu)?,
        RosFormat::Ros2 => copy_db3(&mut o, &mut imu)?,
        RosFormat::Ros1 => copy_bag1(&mut o, &mut imu),
    };
    if let Some(e) = imu.failure {
        return Err(e);
    }
    match r {
        Err(e) if e.is_write() => return Err(out_error(e.into_write())),
        r => r.map_err(|e| e.into_error(path))?,
    }
    o.w.finish().map_err(out_error)?;
    let mut inner = o.w.into_inner();
    inner.flush().map_err(|e| Error::io(out_path, e))?;
    Ok(o.done)
}

/// The MCAP file being written.
type OutFile = Out<std::io::BufWriter<std::fs::File>>;

/// The outcome of copying the messages: a reader or writer error stops
/// the copy (a bad Imu message as "stopped", its error kept in
/// [`ImuMapper::failure`]).
type Copied = std::result::Result<(), RosError>;

/// The chosen topic's messages, mapped one by one.
struct ImuMapper<'a> {
    path: &'a Path,
    topic: &'a str,
    map: &'a mut dyn FnMut(&mut [f64; 6]),
    /// Imu messages seen (the 1-based number of the last).
    n_imu: u64,
    /// The last mapped message (CDR).
    buf: Vec<u8>,
    /// A bad message: the caller's error at its message number.
    failure: Option<Error>,
    /// The `ros2msg` schema of `sensor_msgs/msg/Imu`.
    schema: String,
}

impl ImuMapper<'_> {
    /// The one Imu message `data` (CDR, or ROS 1 when `!cdr`) mapped into
    /// `self.buf`; a bad message is the caller's error at its message
    /// number.
    fn message(&mut self, data: &[u8], cdr: bool) -> Copied {
        self.n_imu += 1;
        let n_imu = self.n_imu;
        let buf = &mut self.buf;
        let r = if cdr {
            buf.clear();
            buf.extend_from_slice(data);
            Ok(())
        } else {
            imu::ros1_to_cdr(data).map(|v| *buf = v)
        };
        if let Err(e) = r.and_then(|()| map_cdr(buf, self.map)) {
            let topic = self.topic;
            self.failure = Some(Error::input(
                crate::error::Location::file(self.path)
                    .line(n_imu)
                    .with_field(topic),
                format!("message {n_imu} of '{topic}': {e}"),
            ));
            return Err(RosError::at(0, "stopped"));
        }
        Ok(())
    }
}

/// An MCAP input: every channel with its schema, every message as stored.
///
/// # Errors
/// An unreadable file (outer); a reader or writer error while copying
/// (inner).
fn copy_mcap(o: &mut OutFile, imu: &mut ImuMapper<'_>) -> Result<Copied> {
    let path = imu.path;
    let bytes = mcap_file::read(path, |_| {}).map_err(|e| e.into_error(path))?;
    let mut ids: BTreeMap<u16, u16> = BTreeMap::new();
    Ok(mcap_file::all_messages(&bytes, |m| {
        let id = match ids.get(&m.channel.id) {
            Some(&id) => id,
            None => {
                let s = m.channel.schema.as_deref();
                let id = o.channel(
                    &m.channel.topic,
                    s.map_or(("", "", &[][..]), |s| {
                        (s.name.as_str(), s.encoding.as_str(), &s.data[..])
                    }),
                    &m.channel.message_encoding,
                    &m.channel.metadata,
                )?;
                ids.insert(m.channel.id, id);
                id
            }
        };
        let is_imu = m.channel.topic == imu.topic;
        let data: &[u8] = if is_imu {
            imu.message(&m.data, true)?;
            &imu.buf
        } else {
            &m.data
        };
        o.message(
            id,
            m.log_time,
            m.publish_time,
            Some(m.sequence),
            data,
            is_imu,
        )
    }))
}

/// A ROS 2 sqlite3 input: one channel per row of the topics table (its
/// `message_definitions` schema when there is one), then the messages by
/// `timestamp` and row id.
///
/// # Errors
/// An unreadable topics table or a channel not written (outer); a reader
/// or writer error while copying (inner).
fn copy_db3(o: &mut OutFile, imu: &mut ImuMapper<'_>) -> Result<Copied> {
    let path = imu.path;
    let rows = db3::topic_rows(path).map_err(|e| e.into_error(path))?;
    let mut ids: BTreeMap<i64, (u16, bool)> = BTreeMap::new();
    for t in &rows {
        let is_imu = t.name == imu.topic;
        let mut meta = BTreeMap::new();
        if !t.offered_qos_profiles.is_empty() {
            meta.insert(
                "offered_qos_profiles".to_string(),
                t.offered_qos_profiles.clone(),
            );
        }
        let (enc, def) = match (&t.definition, is_imu) {
            (Some((e, d)), _) if !d.is_empty() => (e.as_str(), d.as_str()),
            (_, true) => ("ros2msg", imu.schema.as_str()),
            _ => ("ros2msg", ""),
        };
        let id = o
            .channel(
                &t.name,
                (&t.msg_type, enc, def.as_bytes()),
                &t.serialization_format,
                &meta,
            )
            .map_err(|e| e.into_error(path))?;
        ids.insert(t.id, (id, is_imu));
    }
    Ok(db3::all_messages(path, |tid, ns, data| {
        let Some(&(id, is_imu)) = ids.get(&tid) else {
            return Err(RosError::at(
                0,
                format!("a message of topic id {tid}, which the topics table lacks"),
            ));
        };
        let data: &[u8] = if is_imu {
            imu.message(data, true)?;
            &imu.buf
        } else {
            data
        };
        o.message(id, ns, ns, None, data, is_imu)
    }))
}

/// A ROS 1 bag: a channel per connection, written when its first message
/// comes (connections without a message at the end), the Imu topic
/// converted to CDR.
fn copy_bag1(o: &mut OutFile, imu: &mut ImuMapper<'_>) -> Copied {
    let (path, topic) = (imu.path, imu.topic);
    let schema = imu.schema.clone();
    let ros1_channel = |o: &mut OutFile, t: &str, ty: &str, def: &str, meta: &_| {
        ros1_channel(o, t == topic, t, ty, def, meta, &schema)
    };
    let mut ids: BTreeMap<u32, (u16, bool)> = BTreeMap::new();
    type Pending = (u32, String, String, String, BTreeMap<String, String>);
    let pending: RefCell<Vec<Pending>> = RefCell::new(Vec::new());
    let r = bag1::all_messages(
        path,
        |c| {
            let mut meta = BTreeMap::new();
            for k in ["md5sum", "callerid", "latching"] {
                if !c.field(k).is_empty() {
                    meta.insert(k.to_string(), c.field(k).to_string());
                }
            }
            pending.borrow_mut().push((
                c.id,
                c.topic.clone(),
                c.field("type").to_string(),
                c.field("message_definition").to_string(),
                meta,
            ));
            Ok(())
        },
        |cid, ns, data| {
            for (id, t, ty, def, meta) in pending.borrow_mut().drain(..) {
                let ch = ros1_channel(o, &t, &ty, &def, &meta)?;
                ids.insert(id, (ch, t == topic));
            }
            let Some(&(id, is_imu)) = ids.get(&cid) else {
                return Err(RosError::at(
                    0,
                    format!("a message of connection {cid} before its connection record"),
                ));
            };
            let data: &[u8] = if is_imu {
                imu.message(data, false)?;
                &imu.buf
            } else {
                data
            };
            o.message(id, ns, ns, None, data, is_imu)
        },
    );
    // Connections without a message keep their channel.
    let rest = pending.into_inner();
    r.and_then(|()| {
        for (_, t, ty, def, meta) in rest {
            ros1_channel(o, &t, &ty, &def, &meta)?;
        }
        Ok(())
    })
}
