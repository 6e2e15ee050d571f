//! Exact decimal time fields and calendar dates (UTC), shared by the text formats and BLF.

/// A decimal number of `unit_ns` units (`"12.345678"` seconds, `"17535.4"` ms) as integer
/// nanoseconds, exactly (digits below 1 ns are dropped). Negative or malformed: `None`.
pub(crate) fn parse_decimal_ns(text: &str, unit_ns: u64) -> Option<u64> {
    let (int, frac) = text.split_once('.').unwrap_or((text, ""));
    if int.is_empty() && frac.is_empty() {
        return None;
    }
    if !int.bytes().all(|b| b.is_ascii_digit()) || !frac.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let whole: u64 = if int.is_empty() { 0 } else { int.parse().ok()? };
    let mut ns = whole.checked_mul(unit_ns)?;
    // Each fractional digit is worth unit_ns / 10^k; accumulate in u128 to stay exact.
    let mut scale: u128 = 1;
    let mut acc: u128 = 0;
    for d in frac.bytes().take(24) {
        scale *= 10;
        acc = acc * 10 + u128::from(d - b'0');
    }
    if scale > 1 {
        ns = ns.checked_add(u64::try_from(acc * u128::from(unit_ns) / scale).ok()?)?;
    }
    Some(ns)
}

/// Days since 1970-01-01 of a civil date (proleptic Gregorian; H. Hinnant's algorithm).
pub(crate) fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The civil date of days since 1970-01-01: (year, month 1..=12, day 1..=31).
pub(crate) fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// A broken-down UTC time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Civil {
    pub year: i64,
    pub month: u32,
    pub day: u32,
    pub hour: u32,
    pub minute: u32,
    pub second: u32,
    pub nanos: u32,
    /// 0 = Sunday.
    pub weekday: u32,
}

pub(crate) const NS_PER_SEC: u64 = 1_000_000_000;
pub(crate) const NS_PER_DAY: u64 = 86_400 * NS_PER_SEC;

impl Civil {
    pub fn from_unix_ns(ns: u64) -> Self {
        let days = (ns / NS_PER_DAY) as i64;
        let in_day = ns % NS_PER_DAY;
        let (year, month, day) = civil_from_days(days);
        let secs = in_day / NS_PER_SEC;
        Civil {
            year,
            month,
            day,
            hour: (secs / 3600) as u32,
            minute: (secs / 60 % 60) as u32,
            second: (secs % 60) as u32,
            nanos: (in_day % NS_PER_SEC) as u32,
            // 1970-01-01 was a Thursday.
            weekday: ((days + 4).rem_euclid(7)) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch; `None` before 1970 or for an impossible date.
    pub fn to_unix_ns(self) -> Option<u64> {
        if !(1..=12).contains(&self.month)
            || !(1..=31).contains(&self.day)
            || self.hour > 23
            || self.minute > 59
            || self.second > 60
        {
            return None;
        }
        let days = u64::try_from(days_from_civil(self.year, self.month, self.day)).ok()?;
        let secs = u64::from(self.hour * 3600 + self.minute * 60 + self.second);
        days.checked_mul(NS_PER_DAY)?
            .checked_add(secs * NS_PER_SEC)?
            .checked_add(u64::from(self.nanos))
    }
}

pub(crate) const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];
pub(crate) const WEEKDAYS: [&str; 7] = ["Sun", "Mon", "Tue", "Wed", "Thu", "Fri", "Sat"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_are_exact() {
        assert_eq!(
            parse_decimal_ns("12.345678", NS_PER_SEC),
            Some(12_345_678_000)
        );
        assert_eq!(parse_decimal_ns("17535.4", 1_000_000), Some(17_535_400_000));
        assert_eq!(parse_decimal_ns("0.000000001", NS_PER_SEC), Some(1));
        assert_eq!(parse_decimal_ns("3", NS_PER_SEC), Some(3_000_000_000));
        for bad in ["", ".", "-1.0", "1e3", "1.2.3", "x"] {
            assert_eq!(parse_decimal_ns(bad, NS_PER_SEC), None, "{bad}");
        }
    }

    #[test]
    fn calendar_round_trips() {
        // 2017-09-30 was a Saturday.
        let c = Civil {
            year: 2017,
            month: 9,
            day: 30,
            hour: 15,
            minute: 6,
            second: 13,
            nanos: 191_000_000,
            weekday: 6,
        };
        let ns = c.to_unix_ns().unwrap();
        assert_eq!(ns, 1_506_783_973_191_000_000);
        assert_eq!(Civil::from_unix_ns(ns), c);
        for days in [-1, 0, 59, 365 * 30 + 7, 20_000, 60_000] {
            let (y, m, d) = civil_from_days(days);
            assert_eq!(days_from_civil(y, m, d), days);
        }
    }
}
