//! The `sensor_msgs/Imu` message in its two wire forms: ROS 1
//! serialization (little-endian, packed, `uint32`-prefixed strings; the
//! message of a `.bag`) and ROS 2 CDR (an encapsulation header, then XCDR1
//! with every primitive aligned to its size from the end of that header;
//! the message of a `.db3` or an MCAP file with `message_encoding = cdr`).
//!
//! Layout of the message (ROS `sensor_msgs/msg/Imu.msg`, identical in ROS 1
//! and ROS 2 apart from the header's `seq`):
//! `std_msgs/Header header` (ROS 1: `uint32 seq`, `time stamp` as two
//! `uint32`; ROS 2: `int32 sec`, `uint32 nanosec`; then `string frame_id`),
//! `geometry_msgs/Quaternion orientation` (4 × `float64`),
//! `float64[9] orientation_covariance`, `geometry_msgs/Vector3
//! angular_velocity` (rad/s), `float64[9] angular_velocity_covariance`,
//! `geometry_msgs/Vector3 linear_acceleration` (m/s²), `float64[9]
//! linear_acceleration_covariance`. Values are taken exactly as stored.
//!
//! References: ROS 1 wiki, "roslib/Serialization"; OMG, "Common Object
//! Request Broker Architecture (CORBA) 3.3", part 2, §9.3 (CDR); ROS 2
//! REP 2003 / `rmw` CDR encapsulation (`00 01` little endian, `00 00` big).

/// One decoded `sensor_msgs/Imu` message.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuMessage {
    /// `header.stamp`: seconds and nanoseconds.
    pub stamp: (i64, u32),
    /// `header.frame_id`.
    pub frame_id: String,
    /// `angular_velocity` x, y, z, rad/s.
    pub angular_velocity_rad_s: [f64; 3],
    /// `linear_acceleration` x, y, z, m/s².
    pub linear_acceleration_m_s2: [f64; 3],
}

/// The type names of `sensor_msgs/Imu` in ROS 1 and ROS 2.
pub const IMU_TYPES: [&str; 2] = ["sensor_msgs/Imu", "sensor_msgs/msg/Imu"];

/// Whether `type_name` is `sensor_msgs/Imu` (either spelling).
pub fn is_imu_type(type_name: &str) -> bool {
    IMU_TYPES.contains(&type_name)
}

/// Where the fields of one serialized `sensor_msgs/Imu` are, found
/// without copying: the stamp, the `frame_id` bytes and the byte offsets
/// of `angular_velocity.x` and `linear_acceleration.x` (each followed by
/// `y`, `z`: three consecutive `float64` in the message's byte order).
/// What the reader decodes in place and what `apply` rewrites in place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Wire<'a> {
    /// `header.stamp`: seconds and nanoseconds.
    pub stamp: (i64, u32),
    /// `header.frame_id` as stored (without a CDR terminating NUL).
    pub frame_id: &'a [u8],
    /// Big-endian values (a CDR message with encapsulation `00 00`).
    pub big: bool,
    /// Byte offset of `angular_velocity.x`.
    pub angular_velocity_at: usize,
    /// Byte offset of `linear_acceleration.x`.
    pub linear_acceleration_at: usize,
}

impl Wire<'_> {
    /// The three `float64` at `at` of `bytes` (the message this was found
    /// in; the offsets were checked against its length).
    #[inline]
    pub fn vector(&self, bytes: &[u8], at: usize) -> [f64; 3] {
        let mut v = [0.0; 3];
        for (k, x) in v.iter_mut().enumerate() {
            let b: [u8; 8] = bytes[at + 8 * k..at + 8 * k + 8]
                .try_into()
                .unwrap_or_default();
            *x = if self.big {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            };
        }
        v
    }

    /// Overwrite the three `float64` at `at` of `bytes` in the message's
    /// byte order.
    pub fn set_vector(&self, bytes: &mut [u8], at: usize, v: [f64; 3]) {
        for (k, x) in v.iter().enumerate() {
            let b = if self.big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            };
            bytes[at + 8 * k..at + 8 * k + 8].copy_from_slice(&b);
        }
    }
}

/// Bytes of the message body after `frame_id` (before CDR alignment):
/// orientation (4), its covariance (9), angular velocity (3), its
/// covariance (9), linear acceleration (3), its covariance (9) `float64`.
const BODY_BYTES: usize = 8 * (4 + 9 + 3 + 9 + 3 + 9);

fn short(len: usize) -> String {
    format!(
        "the message ends after {len} bytes, inside a field: expected a complete sensor_msgs/Imu"
    )
}

/// The offsets of the body that starts at `body` in a message of `len`
/// bytes.
fn body_at(body: usize, len: usize) -> Result<(usize, usize), String> {
    match body.checked_add(BODY_BYTES) {
        Some(end) if end <= len => Ok((body + 8 * 13, body + 8 * (13 + 3 + 9))),
        _ => Err(short(len)),
    }
}

fn u32_at(bytes: &[u8], at: usize, big: bool) -> Result<u32, String> {
    let b: [u8; 4] = bytes
        .get(at..at + 4)
        .ok_or_else(|| short(bytes.len()))?
        .try_into()
        .unwrap_or_default();
    Ok(if big {
        u32::from_be_bytes(b)
    } else {
        u32::from_le_bytes(b)
    })
}

/// The fields of a ROS 1 serialized `sensor_msgs/Imu`: `uint32 seq`,
/// `uint32 sec`, `uint32 nsec`, `uint32` length and the `frame_id` bytes,
/// then the body packed.
///
/// # Errors
/// The bytes end inside a field.
pub fn wire_ros1(bytes: &[u8]) -> Result<Wire<'_>, String> {
    let sec = u32_at(bytes, 4, false)?;
    let nsec = u32_at(bytes, 8, false)?;
    let n = u32_at(bytes, 12, false)? as usize;
    let frame_id = bytes
        .get(16..16usize.saturating_add(n))
        .filter(|_| n <= bytes.len())
        .ok_or_else(|| short(bytes.len()))?;
    let (w, a) = body_at(16 + n, bytes.len())?;
    Ok(Wire {
        stamp: (i64::from(sec), nsec),
        frame_id,
        big: false,
        angular_velocity_at: w,
        linear_acceleration_at: a,
    })
}

/// The fields of a ROS 2 CDR `sensor_msgs/msg/Imu` (with its 4-byte
/// encapsulation header; alignment counts from the end of it):
/// `int32 sec`, `uint32 nanosec`, the `frame_id` string (a `uint32`
/// length counting its terminating NUL), padding to 8, then the body.
///
/// # Errors
/// An unknown encapsulation; the bytes end inside a field.
pub fn wire_cdr(bytes: &[u8]) -> Result<Wire<'_>, String> {
    let big = match bytes.get(..2) {
        Some([0, 1]) => false,
        Some([0, 0]) => true,
        Some(h) => {
            return Err(format!(
                "CDR encapsulation {:02x} {:02x} is not plain CDR: expected 00 01 (little endian) or 00 00 (big endian)",
                h[0], h[1]
            ))
        }
        None => return Err("the message is shorter than its CDR encapsulation header".into()),
    };
    if bytes.len() < 4 {
        return Err("the message is shorter than its CDR encapsulation header".into());
    }
    let sec = u32_at(bytes, 4, big)? as i32;
    let nsec = u32_at(bytes, 8, big)?;
    let n = u32_at(bytes, 12, big)? as usize;
    let raw = bytes
        .get(16..16usize.saturating_add(n))
        .filter(|_| n <= bytes.len())
        .ok_or_else(|| short(bytes.len()))?;
    // CDR strings count and carry their terminating NUL.
    let frame_id = raw.strip_suffix(&[0]).unwrap_or(raw);
    let rel = 16 + n - 4;
    let body = 16 + n + (8 - rel % 8) % 8;
    let (w, a) = body_at(body, bytes.len())?;
    Ok(Wire {
        stamp: (i64::from(sec), nsec),
        frame_id,
        big,
        angular_velocity_at: w,
        linear_acceleration_at: a,
    })
}

fn message(bytes: &[u8], w: Wire<'_>) -> ImuMessage {
    ImuMessage {
        stamp: w.stamp,
        frame_id: String::from_utf8_lossy(w.frame_id).into_owned(),
        angular_velocity_rad_s: w.vector(bytes, w.angular_velocity_at),
        linear_acceleration_m_s2: w.vector(bytes, w.linear_acceleration_at),
    }
}

/// Decode a ROS 1 serialized `sensor_msgs/Imu`.
///
/// # Errors
/// The bytes end inside a field (the message as a one-line reason).
pub fn decode_ros1(bytes: &[u8]) -> Result<ImuMessage, String> {
    wire_ros1(bytes).map(|w| message(bytes, w))
}

/// Decode a ROS 2 CDR `sensor_msgs/msg/Imu` (with its 4-byte
/// encapsulation header).
///
/// # Errors
/// An unknown encapsulation; the bytes end inside a field.
pub fn decode_cdr(bytes: &[u8]) -> Result<ImuMessage, String> {
    wire_cdr(bytes).map(|w| message(bytes, w))
}

/// The ROS 2 CDR form (little endian) of a ROS 1 serialized
/// `sensor_msgs/Imu`: the same stamp, `frame_id` and 37 `float64`, the
/// ROS 1 header's `seq` dropped (ROS 2's header has none).
///
/// # Errors
/// As [`wire_ros1`].
pub fn ros1_to_cdr(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let w = wire_ros1(bytes)?;
    let n = w.frame_id.len() + 1;
    let mut out = Vec::with_capacity(24 + n + BODY_BYTES);
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&(w.stamp.0 as i32).to_le_bytes());
    out.extend_from_slice(&w.stamp.1.to_le_bytes());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(w.frame_id);
    out.push(0);
    while (out.len() - 4) % 8 != 0 {
        out.push(0);
    }
    let body = 16 + w.frame_id.len();
    out.extend_from_slice(&bytes[body..body + BODY_BYTES]);
    Ok(out)
}

/// The `ros2msg` schema of `sensor_msgs/msg/Imu` for an MCAP channel: the
/// message definition followed by those of the types it uses, each after a
/// line of 80 `=` and `MSG: package/Type` (the form rosbag2 and the MCAP
/// registry's "ros2msg" encoding use). Comments are left out.
pub fn imu_ros2msg_schema() -> String {
    let sep = "=".repeat(80);
    [
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance".to_string(),
        format!("{sep}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"),
        format!("{sep}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"),
        format!("{sep}\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"),
        format!("{sep}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"),
    ]
    .join("\n")
}

/// A time of seconds and nanoseconds as the `f64` nearest to its exact
/// decimal value `sec.nnnnnnnnn` (correctly rounded, so a lossless decimal
/// extract of the same stamps parses to the same bits).
pub fn stamp_seconds(sec: i64, nsec: u32) -> f64 {
    if nsec == 0 {
        return sec as f64;
    }
    // Whole nanoseconds below 2^53 convert exactly; one division is then
    // correctly rounded.
    let total = i128::from(sec) * 1_000_000_000 + i128::from(nsec);
    if total.unsigned_abs() < (1u128 << 53) {
        return total as f64 / 1e9;
    }
    let s = if sec < 0 && nsec > 0 {
        // -1 s + 0.5e9 ns = -0.5 s
        let t = total;
        let (w, f) = (t / 1_000_000_000, (t % 1_000_000_000).unsigned_abs());
        if w == 0 {
            format!("-0.{f:09}")
        } else {
            format!("{w}.{f:09}")
        }
    } else {
        format!("{sec}.{nsec:09}")
    };
    s.parse().unwrap_or(sec as f64)
}

/// Nanoseconds since the epoch (a bag's or MCAP's log time) as seconds,
/// correctly rounded ([`stamp_seconds`]).
pub fn nanos_seconds(ns: u64) -> f64 {
    stamp_seconds((ns / 1_000_000_000) as i64, (ns % 1_000_000_000) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_round_like_their_decimal() {
        for (s, n) in [
            (47i64, 580_000_000u32),
            (1_700_000_000, 123_456_789),
            (0, 1),
            (5, 0),
        ] {
            let want: f64 = format!("{s}.{n:09}").parse().unwrap();
            assert_eq!(stamp_seconds(s, n).to_bits(), want.to_bits());
        }
    }

    #[test]
    fn truncated_messages_are_errors() {
        assert!(decode_ros1(&[0; 20]).is_err());
        assert!(decode_cdr(&[0, 1, 0, 0, 1]).is_err());
        assert!(decode_cdr(&[]).is_err());
    }
}
