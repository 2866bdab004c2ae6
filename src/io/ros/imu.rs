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

/// A little cursor over the message bytes.
struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
    /// Where CDR alignment counts from.
    origin: usize,
    big: bool,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let Some(end) = end else {
            return Err(format!(
                "the message ends after {} bytes, inside a field: expected a complete sensor_msgs/Imu",
                self.b.len()
            ));
        };
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) -> Result<(), String> {
        let rel = self.at - self.origin;
        let pad = (n - rel % n) % n;
        self.take(pad).map(|_| ())
    }

    fn u32(&mut self) -> Result<u32, String> {
        let b: [u8; 4] = self.take(4)?.try_into().unwrap_or_default();
        Ok(if self.big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn f64(&mut self) -> Result<f64, String> {
        let b: [u8; 8] = self.take(8)?.try_into().unwrap_or_default();
        Ok(if self.big {
            f64::from_be_bytes(b)
        } else {
            f64::from_le_bytes(b)
        })
    }

    fn string(&mut self, cdr: bool) -> Result<String, String> {
        let n = self.u32()? as usize;
        let raw = self.take(n)?;
        // CDR strings count and carry their terminating NUL.
        let raw = if cdr {
            raw.strip_suffix(&[0]).unwrap_or(raw)
        } else {
            raw
        };
        Ok(String::from_utf8_lossy(raw).into_owned())
    }

    /// orientation, its covariance, angular velocity, its covariance,
    /// linear acceleration (the rest is not needed).
    fn body(
        &mut self,
        cdr: bool,
        stamp: (i64, u32),
        frame_id: String,
    ) -> Result<ImuMessage, String> {
        if cdr {
            self.align(8)?;
        }
        self.take(8 * (4 + 9))?;
        let w = [self.f64()?, self.f64()?, self.f64()?];
        self.take(8 * 9)?;
        let a = [self.f64()?, self.f64()?, self.f64()?];
        self.take(8 * 9)?;
        Ok(ImuMessage {
            stamp,
            frame_id,
            angular_velocity_rad_s: w,
            linear_acceleration_m_s2: a,
        })
    }
}

/// Decode a ROS 1 serialized `sensor_msgs/Imu`.
///
/// # Errors
/// The bytes end inside a field (the message as a one-line reason).
pub fn decode_ros1(bytes: &[u8]) -> Result<ImuMessage, String> {
    let mut c = Cursor {
        b: bytes,
        at: 0,
        origin: 0,
        big: false,
    };
    let _seq = c.u32()?;
    let sec = c.u32()?;
    let nsec = c.u32()?;
    let frame = c.string(false)?;
    c.body(false, (i64::from(sec), nsec), frame)
}

/// Decode a ROS 2 CDR `sensor_msgs/msg/Imu` (with its 4-byte
/// encapsulation header).
///
/// # Errors
/// An unknown encapsulation; the bytes end inside a field.
pub fn decode_cdr(bytes: &[u8]) -> Result<ImuMessage, String> {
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
    let mut c = Cursor {
        b: bytes,
        at: 4.min(bytes.len()),
        origin: 4,
        big,
    };
    if bytes.len() < 4 {
        return Err("the message is shorter than its CDR encapsulation header".into());
    }
    let sec = c.u32()? as i32;
    let nsec = c.u32()?;
    let frame = c.string(true)?;
    c.body(true, (i64::from(sec), nsec), frame)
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
