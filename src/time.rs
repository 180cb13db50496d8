//! Time stamps: ISO 8601 / RFC 3339 stamps of the tracker and axis logs, and the
//! dates in nightly session names, read and written through chrono, so that an
//! impossible date (`2026-02-31`) or zone (`+01:99`) is refused instead of wrapped.
//!
//! Inside meta a time is milliseconds since the epoch, UTC.

use chrono::{DateTime, FixedOffset, NaiveDate, NaiveDateTime, NaiveTime};

/// `YYYY-MM-DDTHH:MM:SS[.fff][Z|+HH:MM|-HHMM]` (a space for the `T` too) to ms since
/// the epoch (UTC). A stamp without a zone is read as UTC.
pub fn parse_stamp(s: &str) -> Option<i64> {
    let s = s.trim();
    // The common case, RFC 3339 (`Z`, `+01:00`), has chrono's dedicated parser.
    if let Ok(t) = DateTime::parse_from_rfc3339(s) {
        return Some(t.timestamp_millis());
    }
    // the other forms are ASCII too (and byte offsets below are then char boundaries)
    let b = s.as_bytes();
    if !s.is_ascii() || b.len() < 19 || !(b[10] == b'T' || b[10] == b' ') {
        return None;
    }
    let (date_time, zone) = s.split_at(19 + fraction_len(&s[19..]));
    let naive = parse_naive(date_time)?;
    let offset = match zone {
        "" | "Z" | "z" => 0,
        z => offset_seconds(z)?,
    };
    let local = naive.and_utc().timestamp_millis();
    Some(local - offset * 1000)
}

/// Length of a `.fff` fraction at the start of `s` (0 when none).
fn fraction_len(s: &str) -> usize {
    match s.strip_prefix('.') {
        Some(rest) => 1 + rest.bytes().take_while(u8::is_ascii_digit).count(),
        None => 0,
    }
}

fn parse_naive(s: &str) -> Option<NaiveDateTime> {
    let (date, time) = (s.get(..10)?, s.get(11..)?);
    let date = NaiveDate::parse_from_str(date, "%Y-%m-%d").ok()?;
    if time.ends_with('.') {
        return None;
    }
    let time = NaiveTime::parse_from_str(time, "%H:%M:%S%.f").ok()?;
    Some(date.and_time(time))
}

/// `+HH:MM`, `+HHMM` or `-HHMM` to seconds east of UTC; `None` for an impossible one.
fn offset_seconds(z: &str) -> Option<i64> {
    let sign = match z.as_bytes().first()? {
        b'+' => 1,
        b'-' => -1,
        _ => return None,
    };
    let digits: String = z[1..].chars().filter(|c| *c != ':').collect();
    if digits.len() != 4 || !digits.bytes().all(|c| c.is_ascii_digit()) || z[1..].matches(':').count() > 1 {
        return None;
    }
    let (h, m): (i32, i32) = (digits[..2].parse().ok()?, digits[2..].parse().ok()?);
    if h > 23 || m > 59 {
        return None;
    }
    FixedOffset::east_opt(sign * (h * 3600 + m * 60)).map(|o| o.local_minus_utc() as i64)
}

/// A stamp for the logs: `ms` since the epoch, written in the zone `offset_min` east
/// of UTC (`Z` for UTC), with milliseconds.
pub fn format_stamp(ms: i64, offset_min: i64) -> String {
    let zone = i32::try_from(offset_min * 60).ok().and_then(FixedOffset::east_opt);
    match (DateTime::from_timestamp_millis(ms), zone) {
        (Some(t), Some(z)) => {
            let local = t.with_timezone(&z);
            let suffix = if offset_min == 0 { "Z".to_string() } else { local.format("%:z").to_string() };
            format!("{}{suffix}", local.format("%Y-%m-%dT%H:%M:%S%.3f"))
        }
        _ => format!("invalid time {ms} ms"),
    }
}

/// A civil date and time of day (UTC) to ms since the epoch; `None` when the date or
/// time does not exist.
pub fn civil_ms(year: i32, month: u32, day: u32, hour: u32, minute: u32, second: u32) -> Option<i64> {
    let date = NaiveDate::from_ymd_opt(year, month, day)?;
    let time = NaiveTime::from_hms_opt(hour, minute, second)?;
    Some(date.and_time(time).and_utc().timestamp_millis())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_with_zones_are_read_as_utc() {
        let z = parse_stamp("2026-12-13T22:01:15.120Z").unwrap();
        assert_eq!(parse_stamp("2026-12-13T23:01:15.120+01:00"), Some(z));
        assert_eq!(parse_stamp("2026-12-13T17:01:15.12-0500"), Some(z));
        assert_eq!(parse_stamp("2026-12-13T22:01:15.120"), Some(z));
        assert_eq!(parse_stamp("2026-12-13 22:01:15.120"), Some(z));
        assert_eq!(parse_stamp("1970-01-01T00:00:01Z"), Some(1000));
        for (ms, tz) in [(z, 0), (z, 60), (z, -330), (0, 0), (1_797_215_400_123, 120)] {
            assert_eq!(parse_stamp(&format_stamp(ms, tz)), Some(ms), "{}", format_stamp(ms, tz));
        }
        assert_eq!(format_stamp(z, 60), "2026-12-13T23:01:15.120+01:00");
    }

    #[test]
    fn impossible_dates_and_zones_are_refused() {
        for bad in [
            "",
            "2026-12-13",
            "2026-13-13T00:00:00Z",
            "2026-02-31T00:00:00Z",
            "2026-02-31T00:00:00",
            "2025-02-29T12:00:00+01:00",
            "2026-12-13T24:00:00Z",
            "2026-12-13T22:61:15Z",
            "2026-12-13T22:01:15.Z",
            "2026-12-13T22:01:15+1",
            "2026-12-13T22:01:15+01:99",
            "2026-12-13T22:01:15+0199",
            "2026-12-13T22:01:15+25:00",
            "2026-12-13T22:01:15 garbage",
        ] {
            assert_eq!(parse_stamp(bad), None, "{bad}");
        }
        assert!(parse_stamp("2024-02-29T12:00:00Z").is_some(), "a leap day exists");
        assert_eq!(civil_ms(2026, 2, 31, 0, 0, 0), None);
        assert_eq!(civil_ms(1970, 1, 2, 0, 0, 0), Some(86_400_000));
    }
}
