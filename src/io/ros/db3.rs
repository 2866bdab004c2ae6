//! ROS 2 bags in the sqlite3 storage (`.db3`, rosbag2's default before
//! Iron): the `topics` table (`id`, `name`, `type`, `serialization_format`)
//! and the `messages` table (`topic_id`, `timestamp` in ns, `data` the CDR
//! bytes), read through SQLite itself (the `rusqlite` crate with SQLite
//! bundled), opened read-only. Messages come in `timestamp` order, ties by
//! row id (rosbag2's play order).

use super::{RosError, TopicInfo};
use rusqlite::{Connection, OpenFlags};
use std::path::Path;

/// The first 16 bytes of every SQLite 3 database.
pub const MAGIC: &[u8] = b"SQLite format 3\0";

fn open(path: &Path) -> Result<Connection, RosError> {
    crate::io::open::record_input(path);
    Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(sql)
}

fn sql(e: rusqlite::Error) -> RosError {
    RosError::at(
        0,
        format!("cannot read it as a rosbag2 sqlite3 database: {e}"),
    )
}

/// The topics with their types and message counts.
///
/// # Errors
/// Not an SQLite database, or one without rosbag2's tables.
pub fn topics(path: &Path) -> Result<Vec<TopicInfo>, RosError> {
    let c = open(path)?;
    // One pass over the messages for every topic's count (a subquery per
    // topic would scan the table once per topic).
    let mut counts = std::collections::BTreeMap::<i64, i64>::new();
    {
        let mut st = c
            .prepare("SELECT topic_id, count(*) FROM messages GROUP BY topic_id")
            .map_err(sql)?;
        let mut rows = st.query([]).map_err(sql)?;
        while let Some(r) = rows.next().map_err(sql)? {
            counts.insert(r.get(0).map_err(sql)?, r.get(1).map_err(sql)?);
        }
    }
    let mut st = c
        .prepare("SELECT id, name, type FROM topics ORDER BY id")
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
            ))
        })
        .map_err(sql)?;
    let mut out = Vec::new();
    for row in rows {
        let (id, name, ty) = row.map_err(sql)?;
        let n = counts.get(&id).copied().unwrap_or(0);
        out.push((name, ty, n.max(0) as u64));
    }
    Ok(super::merge_topics(out))
}

/// Every message of `topic` in time order: `(receive time in ns, CDR data)`.
///
/// # Errors
/// As [`topics`]; any error of `each`.
pub fn messages(
    path: &Path,
    topic: &str,
    mut each: impl FnMut(u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    let c = open(path)?;
    let mut st = c
        .prepare(
            "SELECT m.timestamp, m.data FROM messages m JOIN topics t ON m.topic_id = t.id WHERE t.name = ?1 ORDER BY m.timestamp, m.id",
        )
        .map_err(sql)?;
    let mut rows = st.query([topic]).map_err(sql)?;
    while let Some(row) = rows.next().map_err(sql)? {
        let ts: i64 = row.get(0).map_err(sql)?;
        let data = row.get_ref(1).map_err(sql)?;
        let bytes = data
            .as_blob()
            .map_err(|e| RosError::at(0, format!("a message's data is not a blob: {e}")))?;
        each(ts.max(0) as u64, bytes)?;
    }
    Ok(())
}

/// A row of the `topics` table as `apply` copies it, with the topic
/// type's definition from `message_definitions` when the bag has that
/// table (rosbag2 since Iron).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicRow {
    /// `topics.id`.
    pub id: i64,
    /// The topic name.
    pub name: String,
    /// The message type (`sensor_msgs/msg/Imu`, …).
    pub msg_type: String,
    /// `serialization_format` (`cdr`).
    pub serialization_format: String,
    /// `offered_qos_profiles` (empty when the column is absent).
    pub offered_qos_profiles: String,
    /// `(encoding, encoded_message_definition)` of the type, when stored.
    pub definition: Option<(String, String)>,
}

/// Every row of the `topics` table, by id.
///
/// # Errors
/// As [`topics`].
pub fn topic_rows(path: &Path) -> Result<Vec<TopicRow>, RosError> {
    let c = open(path)?;
    let has_definitions: bool = c
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'message_definitions'",
            [],
            |r| r.get::<_, i64>(0),
        )
        .map_err(sql)?
        > 0;
    let mut st = c.prepare("SELECT * FROM topics ORDER BY id").map_err(sql)?;
    let mut rows = st.query([]).map_err(sql)?;
    let mut out = Vec::new();
    while let Some(r) = rows.next().map_err(sql)? {
        out.push(TopicRow {
            id: r.get("id").map_err(sql)?,
            name: r.get("name").map_err(sql)?,
            msg_type: r.get("type").map_err(sql)?,
            serialization_format: r.get("serialization_format").map_err(sql)?,
            offered_qos_profiles: r.get("offered_qos_profiles").unwrap_or_default(),
            definition: None,
        });
    }
    drop(rows);
    if has_definitions {
        let mut st = c
            .prepare("SELECT encoding, encoded_message_definition FROM message_definitions WHERE topic_type = ?1 ORDER BY id LIMIT 1")
            .map_err(sql)?;
        for t in &mut out {
            let mut q = st.query([&t.msg_type]).map_err(sql)?;
            if let Some(r) = q.next().map_err(sql)? {
                t.definition = Some((r.get(0).map_err(sql)?, r.get(1).map_err(sql)?));
            }
        }
    }
    Ok(out)
}

/// Every message of every topic in play order (`timestamp`, ties by row
/// id): `(topic id, receive time in ns, CDR data)`.
///
/// # Errors
/// As [`topics`]; any error of `each`.
pub fn all_messages(
    path: &Path,
    mut each: impl FnMut(i64, u64, &[u8]) -> Result<(), RosError>,
) -> Result<(), RosError> {
    let c = open(path)?;
    let mut st = c
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(sql)?;
    let mut rows = st.query([]).map_err(sql)?;
    while let Some(row) = rows.next().map_err(sql)? {
        let id: i64 = row.get(0).map_err(sql)?;
        let ts: i64 = row.get(1).map_err(sql)?;
        let bytes = row
            .get_ref(2)
            .map_err(sql)?
            .as_blob()
            .map_err(|e| RosError::at(0, format!("a message's data is not a blob: {e}")))?;
        each(id, ts.max(0) as u64, bytes)?;
    }
    Ok(())
}
