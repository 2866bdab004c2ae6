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
    let mut st = c
        .prepare(
            "SELECT t.name, t.type, (SELECT count(*) FROM messages m WHERE m.topic_id = t.id) FROM topics t ORDER BY t.id",
        )
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| {
            Ok((
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, i64>(2)?,
            ))
        })
        .map_err(sql)?;
    let mut out = Vec::new();
    for row in rows {
        let (name, ty, n) = row.map_err(sql)?;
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
