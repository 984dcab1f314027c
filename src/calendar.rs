//! Civil UTC dates from Unix seconds (Howard Hinnant's days-from-civil inverse), the one
//! definition the manifest timestamps and the bench header share. Pure: the caller reads the
//! clock.

/// (year, month 1–12, day 1–31) of the day `unix_s` seconds after 1970-01-01T00:00:00Z.
fn civil(unix_s: i64) -> (i64, i64, i64) {
    let z = unix_s.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(month <= 2), month, day)
}

/// `YYYY-MM-DD` of Unix time `unix_s` (UTC).
pub fn date_utc(unix_s: i64) -> String {
    let (y, m, d) = civil(unix_s);
    format!("{y:04}-{m:02}-{d:02}")
}

/// RFC 3339 in whole seconds, `YYYY-MM-DDThh:mm:ssZ`, of Unix time `unix_s`.
pub fn rfc3339_utc(unix_s: i64) -> String {
    let rem = unix_s.rem_euclid(86_400);
    format!(
        "{}T{:02}:{:02}:{:02}Z",
        date_utc(unix_s),
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_797_318_245), "2026-12-15T07:04:05Z");
        assert_eq!(date_utc(-1), "1969-12-31");
    }
}
