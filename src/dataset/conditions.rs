//! Who and what a dataset is of, and under which conditions it was taken:
//! the unit's identity (`serial`, `model`, `lot` at the manifest's top
//! level) and the `[conditions]` table (`date` the data were taken,
//! `temperature_c`, `operator`, `station` — the table or fixture used).
//! All optional; recorded when present, shown in the calibrate and report
//! documents and stored with every record (`crate::records`).
//!
//! Dates are RFC 3339 (Klyne & Newman 2002, §5.6): a `full-date`
//! (`2024-03-01`, taken as 00:00 UTC) or a `date-time` with its offset
//! (`2024-03-01T09:30:00Z`, `2024-03-01T09:30:00.5+02:00`). In TOML a date
//! may be a string or a TOML date/offset date-time; a local date-time
//! without an offset is refused (its instant is unknown). Time inside is
//! Unix seconds (UTC, leap seconds not counted, as POSIX).
//!
//! ```toml
//! serial = "SN-0042"
//! model = "ADIS16405"
//! lot = "L2024-07"
//!
//! [conditions]
//! date = "2024-03-01T09:30:00Z"
//! temperature_c = 23.1
//! operator = "A. Kovalenko"
//! station = "table T-2"
//! ```

use serde::{Deserialize, Serialize};

/// An instant given as RFC 3339 text: the text as written and its Unix
/// time, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Timestamp {
    text: String,
    unix_s: f64,
}

impl Timestamp {
    /// Parse RFC 3339 (`full-date` or `date-time` with offset).
    ///
    /// # Errors
    /// What is wrong with the text, in words (the caller adds the place).
    pub fn parse(text: &str) -> std::result::Result<Timestamp, String> {
        let unix_s = parse_rfc3339(text.trim())?;
        Ok(Timestamp {
            text: text.trim().to_string(),
            unix_s,
        })
    }

    /// The text as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Unix time, s (UTC).
    pub fn unix_s(&self) -> f64 {
        self.unix_s
    }

    /// The instant `unix_s` as RFC 3339 UTC text, whole seconds
    /// (`2024-03-01T09:30:00Z`).
    pub fn format_utc(unix_s: i64) -> String {
        let days = unix_s.div_euclid(86_400);
        let secs = unix_s.rem_euclid(86_400);
        let (y, m, d) = civil_from_days(days);
        format!(
            "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
            secs / 3600,
            (secs / 60) % 60,
            secs % 60
        )
    }
}

impl Serialize for Timestamp {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&self.text)
    }
}

impl<'de> Deserialize<'de> for Timestamp {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Timestamp;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an RFC 3339 date or date-time with offset")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Timestamp, E> {
                Timestamp::parse(v).map_err(E::custom)
            }
            // A TOML date-time arrives as a one-entry map holding its text.
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<Timestamp, A::Error> {
                let Some((_, text)) = map.next_entry::<String, String>()? else {
                    return Err(serde::de::Error::custom("expected a date"));
                };
                Timestamp::parse(&text).map_err(serde::de::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// The `[conditions]` table of a manifest.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conditions {
    /// When the data were taken (RFC 3339).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub date: Option<Timestamp>,
    /// Ambient (or chamber) temperature during the recording, °C (finite,
    /// −273.15 to 1000).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "temperature"
    )]
    pub temperature_c: Option<f64>,
    /// Who took the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operator: Option<String>,
    /// The table or fixture used (its identification; the lab file gives
    /// its certificate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station: Option<String>,
}

/// A temperature, °C, checked where the parser stands (so the error has
/// its line and column).
fn temperature<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<f64>, D::Error> {
    let t = f64::deserialize(d)?;
    if !t.is_finite() || !(-273.15..=1000.0).contains(&t) {
        return Err(serde::de::Error::custom(format!(
            "temperature {t} °C is not a temperature: expected a finite value from -273.15 to 1000"
        )));
    }
    Ok(Some(t))
}

/// The identity and conditions of one dataset, as the documents and the
/// records carry them (every field optional; `None` fields are omitted).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct UnitIdentity {
    /// Serial number.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub serial: Option<String>,
    /// Model (part number).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Production or qualification lot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lot: Option<String>,
    /// The `[conditions]` table.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conditions: Option<Conditions>,
}

impl UnitIdentity {
    /// The identity a manifest declares (`None` when it declares none).
    pub fn of(m: &crate::dataset::manifest::Manifest) -> Option<UnitIdentity> {
        let id = UnitIdentity {
            serial: m.serial.clone(),
            model: m.model.clone(),
            lot: m.lot.clone(),
            conditions: m.conditions.clone(),
        };
        (id != UnitIdentity::default()).then_some(id)
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (Hinnant 2013,
/// "chrono-compatible low-level date algorithms", `days_from_civil`).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The inverse of [`days_from_civil`] (Hinnant 2013, `civil_from_days`).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

fn digits(s: &str, what: &str) -> std::result::Result<u32, String> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("'{s}' is not a {what}"));
    }
    s.parse().map_err(|_| format!("'{s}' is not a {what}"))
}

/// RFC 3339 §5.6 to Unix seconds.
fn parse_rfc3339(t: &str) -> std::result::Result<f64, String> {
    let bad = |why: &str| -> String {
        format!(
            "date '{t}' is not RFC 3339 ({why}): expected YYYY-MM-DD or YYYY-MM-DDThh:mm:ss[.frac](Z|±hh:mm)"
        )
    };
    if t.len() < 10 || !t.is_char_boundary(10) {
        return Err(bad("too short"));
    }
    let (date, rest) = t.split_at(10);
    let b = date.as_bytes();
    if b[4] != b'-' || b[7] != b'-' {
        return Err(bad("the date is not YYYY-MM-DD"));
    }
    let y = digits(&date[0..4], "year").map_err(|e| bad(&e))? as i64;
    let m = digits(&date[5..7], "month").map_err(|e| bad(&e))?;
    let d = digits(&date[8..10], "day").map_err(|e| bad(&e))?;
    if !(1..=12).contains(&m) {
        return Err(bad("month out of 01–12"));
    }
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let mdays = [
        31,
        if leap { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if d < 1 || d > mdays[m as usize - 1] {
        return Err(bad("no such day in that month"));
    }
    let day_s = days_from_civil(y, m, d) as f64 * 86_400.0;
    if rest.is_empty() {
        return Ok(day_s);
    }
    let sep = rest.as_bytes()[0];
    if !matches!(sep, b'T' | b't' | b' ') {
        return Err(bad("the time must follow a 'T'"));
    }
    let time = &rest[1..];
    let (clock, offset_s) = if let Some(c) = time.strip_suffix(['Z', 'z']) {
        (c, 0i64)
    } else if let Some(i) = time.rfind(['+', '-']) {
        let (c, off) = time.split_at(i);
        let sign = if off.starts_with('-') { -1 } else { 1 };
        let off = &off[1..];
        if off.len() != 5 || off.as_bytes()[2] != b':' {
            return Err(bad("the offset is not ±hh:mm"));
        }
        let oh = digits(&off[0..2], "offset hour").map_err(|e| bad(&e))?;
        let om = digits(&off[3..5], "offset minute").map_err(|e| bad(&e))?;
        if oh > 23 || om > 59 {
            return Err(bad("offset out of range"));
        }
        (c, sign * (oh as i64 * 3600 + om as i64 * 60))
    } else {
        return Err(bad("a date-time needs its UTC offset, Z or ±hh:mm"));
    };
    if clock.len() < 8 || !clock.is_char_boundary(8) {
        return Err(bad("the time is not hh:mm:ss"));
    }
    let cb = clock.as_bytes();
    if cb[2] != b':' || cb[5] != b':' {
        return Err(bad("the time is not hh:mm:ss"));
    }
    let hh = digits(&clock[0..2], "hour").map_err(|e| bad(&e))?;
    let mm = digits(&clock[3..5], "minute").map_err(|e| bad(&e))?;
    let ss = digits(&clock[6..8], "second").map_err(|e| bad(&e))?;
    if hh > 23 || mm > 59 || ss > 60 {
        return Err(bad("time out of range"));
    }
    let frac = &clock[8..];
    let frac_s = if frac.is_empty() {
        0.0
    } else {
        let Some(f) = frac.strip_prefix('.') else {
            return Err(bad("unexpected text after the seconds"));
        };
        if f.is_empty() || !f.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad("the fraction of a second is not digits"));
        }
        format!("0.{f}").parse::<f64>().unwrap_or(0.0)
    };
    Ok(day_s + (hh as i64 * 3600 + mm as i64 * 60 + ss as i64 - offset_s) as f64 + frac_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_examples() {
        // RFC 3339 §5.8 examples; Unix times from `date -u -d … +%s`.
        assert_eq!(
            Timestamp::parse("1985-04-12T23:20:50.52Z")
                .unwrap()
                .unix_s(),
            482_196_050.52
        );
        assert_eq!(
            Timestamp::parse("1996-12-19T16:39:57-08:00")
                .unwrap()
                .unix_s(),
            851_042_397.0
        );
        assert_eq!(
            Timestamp::parse("2024-03-01").unwrap().unix_s(),
            1_709_251_200.0
        );
        for bad in [
            "2024-02-30",
            "2024-13-01",
            "2024-03-01T10:00:00",
            "01/03/2024",
            "2024-03-01T25:00:00Z",
            "2024-03-01T10:00:00+0200",
            "yesterday",
        ] {
            assert!(Timestamp::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn civil_round_trip() {
        for z in [-719_468, -1, 0, 19_782, 2_932_896] {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
        }
        assert_eq!(Timestamp::format_utc(482_196_050), "1985-04-12T23:20:50Z");
    }
}
