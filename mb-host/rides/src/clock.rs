//! Absolute time of measurement-box records.
//!
//! The box stamps every record with its monotonic microsecond clock. Each split header pairs one
//! monotonic reading with the RTC (UTC), and RTC-sync records add more such pairs during the
//! ride. Together they are the *anchors* of one session (one power-up, one monotonic domain).
//!
//! Mapping (documented in mb-host/rides/README.md):
//! - Before the first anchor and after the last: `utc = anchor.utc + (mono - anchor.mono)`
//!   (slope 1: the monotonic clock's own rate).
//! - Between two anchors: piecewise-linear interpolation, so the RTC's correction of the
//!   crystal drift is spread evenly and time never jumps back at a sync.
//! - A *step*: when two consecutive anchors disagree with slope 1 by more than
//!   [`MAX_DRIFT_PPM`] (plus [`STEP_SLACK_NS`] for the RTC's resolution), the RTC was set (for
//!   example by `HMI_RtcSet` after the box started with an unset clock) rather than drifting.
//!   Then the *later* anchor is trusted and every earlier anchor is replaced by it
//!   (slope 1 back to the start), and the step is reported.
//!
//! Monotonic wrap: the monotonic counter may be narrower than 64 bits ([`Unwrapper`]).

/// Crystal drift we accept as drift, not as a clock set: 500 ppm is ten times a poor crystal.
pub const MAX_DRIFT_PPM: i128 = 500;
/// RTC resolution slack (the RTC counts seconds or milliseconds).
pub const STEP_SLACK_NS: i128 = 2_000_000_000;

/// One (monotonic, UTC) pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Anchor {
    /// Unwrapped monotonic time in microseconds.
    pub mono_us: u64,
    /// UTC in nanoseconds since the Unix epoch.
    pub utc_ns: i128,
}

/// A detected clock set, reported as an issue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockStep {
    pub mono_us: u64,
    /// How far the RTC jumped relative to the monotonic clock.
    pub step_ns: i128,
}

#[derive(Debug, Clone, Default)]
pub struct ClockModel {
    anchors: Vec<Anchor>,
    steps: Vec<ClockStep>,
}

impl ClockModel {
    /// Builds the model from anchors in any order.
    pub fn new(mut anchors: Vec<Anchor>) -> Self {
        anchors.sort_by_key(|a| a.mono_us);
        anchors.dedup_by_key(|a| a.mono_us);
        let mut kept: Vec<Anchor> = Vec::with_capacity(anchors.len());
        let mut steps = Vec::new();
        for anchor in anchors {
            if let Some(prev) = kept.last() {
                let dt_mono_ns = i128::from(anchor.mono_us - prev.mono_us) * 1000;
                let predicted = prev.utc_ns + dt_mono_ns;
                let error = anchor.utc_ns - predicted;
                let allowed = dt_mono_ns * MAX_DRIFT_PPM / 1_000_000 + STEP_SLACK_NS;
                if error.abs() > allowed {
                    steps.push(ClockStep {
                        mono_us: anchor.mono_us,
                        step_ns: error,
                    });
                    kept.clear();
                }
            }
            kept.push(anchor);
        }
        Self {
            anchors: kept,
            steps,
        }
    }

    pub fn anchors(&self) -> &[Anchor] {
        &self.anchors
    }

    pub fn steps(&self) -> &[ClockStep] {
        &self.steps
    }

    /// UTC nanoseconds for an unwrapped monotonic time. Saturates at 0 and `u64::MAX`
    /// (year 2554) rather than wrapping on absurd RTC values. Without anchors, the monotonic
    /// time itself is returned (time since power-up, starting at the epoch).
    pub fn utc_ns(&self, mono_us: u64) -> u64 {
        let idx = self.anchors.partition_point(|a| a.mono_us <= mono_us);
        self.utc_ns_at(idx, mono_us)
    }

    /// As [`ClockModel::utc_ns`], for a stream of nearby times: `cursor` keeps the anchor
    /// interval of the previous call, which is checked first (records come nearly in time
    /// order, so the binary search over the anchors is rarely needed). Same result.
    pub fn utc_ns_near(&self, mono_us: u64, cursor: &mut usize) -> u64 {
        let idx = *cursor;
        let after_prev = idx
            .checked_sub(1)
            .and_then(|i| self.anchors.get(i))
            .is_none_or(|a| a.mono_us <= mono_us);
        let before_next = self.anchors.get(idx).is_none_or(|a| a.mono_us > mono_us);
        if !(idx <= self.anchors.len() && after_prev && before_next) {
            *cursor = self.anchors.partition_point(|a| a.mono_us <= mono_us);
        }
        self.utc_ns_at(*cursor, mono_us)
    }

    /// `idx`: the number of anchors at or before `mono_us`.
    fn utc_ns_at(&self, idx: usize, mono_us: u64) -> u64 {
        let utc = match (
            idx.checked_sub(1).and_then(|i| self.anchors.get(i)),
            self.anchors.get(idx),
        ) {
            (None, None) => i128::from(mono_us) * 1000,
            (Some(a), None) | (None, Some(a)) => {
                a.utc_ns + (i128::from(mono_us) - i128::from(a.mono_us)) * 1000
            }
            (Some(a), Some(b)) => {
                a.utc_ns
                    + interpolate(
                        b.utc_ns - a.utc_ns,
                        mono_us - a.mono_us,
                        b.mono_us - a.mono_us,
                    )
            }
        };
        u64::try_from(utc.max(0)).unwrap_or(u64::MAX)
    }
}

/// `rise * into / span` (span at least 1), truncated toward zero as in i128. In 64 bits when
/// nothing overflows there (anchors seconds apart: always), which is several times faster than
/// the 128-bit division; both round alike, so the result is the same.
fn interpolate(rise: i128, into: u64, span: u64) -> i128 {
    let span = span.max(1);
    let fast = (|| {
        let product = i64::try_from(rise)
            .ok()?
            .checked_mul(i64::try_from(into).ok()?)?;
        Some(product / i64::try_from(span).ok()?)
    })();
    match fast {
        Some(q) => i128::from(q),
        None => rise * i128::from(into) / i128::from(span),
    }
}

/// Extends a `bits`-wide wrapping counter to 64 bits, assuming consecutive readings are less
/// than half the range apart (for a 32-bit microsecond counter: 35 minutes).
#[derive(Debug, Clone, Copy)]
pub struct Unwrapper {
    bits: u32,
    last: Option<u64>,
}

impl Unwrapper {
    pub fn new(bits: u32) -> Self {
        Self {
            bits: bits.clamp(1, 64),
            last: None,
        }
    }

    /// Unwraps `raw`; readings slightly older than the previous one (reordered records) stay
    /// older rather than being pushed a whole wrap ahead.
    pub fn unwrap(&mut self, raw: u64) -> u64 {
        if self.bits >= 64 {
            self.last = Some(raw);
            return raw;
        }
        let range = 1u64 << self.bits;
        let raw = raw & (range - 1);
        let Some(last) = self.last else {
            self.last = Some(raw);
            return raw;
        };
        let last_low = last & (range - 1);
        let forward = raw.wrapping_sub(last_low) & (range - 1);
        let value = if forward < range / 2 {
            // Ahead of the last reading (possibly across a wrap).
            last.saturating_add(forward)
        } else {
            // Behind the last reading (a reordered record), possibly across a wrap back.
            let back = range - forward;
            last.saturating_sub(back)
        };
        if value > last {
            self.last = Some(value);
        }
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T0: i128 = 1_700_000_000_000_000_000;

    /// A clock model from (mono_us, utc_ns) anchors.
    fn model(anchors: &[(u64, i128)]) -> ClockModel {
        ClockModel::new(
            anchors
                .iter()
                .map(|&(mono_us, utc_ns)| Anchor { mono_us, utc_ns })
                .collect(),
        )
    }

    #[test]
    fn single_anchor_is_slope_one() {
        let m = model(&[(1_000_000, T0)]);
        assert_eq!(m.utc_ns(1_000_000), T0 as u64);
        assert_eq!(m.utc_ns(3_500_000), (T0 + 2_500_000_000) as u64);
        assert_eq!(m.utc_ns(0), (T0 - 1_000_000_000) as u64);
    }

    #[test]
    fn drift_is_interpolated_between_syncs() {
        // RTC says 100 s passed while the monotonic clock counted 100.01 s (100 ppm fast).
        let m = model(&[(0, T0), (100_010_000, T0 + 100_000_000_000)]);
        assert!(m.steps().is_empty());
        let mid = m.utc_ns(50_005_000) as i128 - T0;
        assert_eq!(mid, 50_000_000_000);
        // Monotone across the sync.
        assert!(m.utc_ns(100_009_999) <= m.utc_ns(100_010_000));
        assert!(m.utc_ns(100_010_000) < m.utc_ns(100_010_001));
    }

    #[test]
    fn a_clock_set_replaces_earlier_anchors() {
        // The box booted with an unset RTC (epoch 0); 10 s later the HMI set it.
        let m = model(&[(0, 0), (10_000_000, T0)]);
        assert_eq!(m.steps().len(), 1);
        assert_eq!(m.utc_ns(0) as i128, T0 - 10_000_000_000);
    }

    #[test]
    fn the_cursor_and_the_64_bit_path_give_the_same_times() {
        // Drift both ways, a clock set, and anchors 12 days apart (the 128-bit path).
        let m = model(&[
            (0, 0),
            (10_000_000, T0),
            (20_001_000, T0 + 10_000_000_000),
            (29_999_000, T0 + 20_000_000_000),
            (1 << 40, T0 + (1i128 << 40) * 1000),
        ]);
        let slow = |mono_us: u64| {
            let idx = m.anchors().partition_point(|a| a.mono_us <= mono_us);
            let (Some(a), Some(b)) = (
                idx.checked_sub(1).map(|i| m.anchors()[i]),
                m.anchors().get(idx),
            ) else {
                return m.utc_ns(mono_us);
            };
            let span = i128::from(b.mono_us - a.mono_us);
            let into = i128::from(mono_us - a.mono_us);
            u64::try_from((a.utc_ns + (b.utc_ns - a.utc_ns) * into / span).max(0))
                .unwrap_or(u64::MAX)
        };
        let mut cursor = 0;
        let mut x = 12345u64;
        for i in 0..20_000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // Mostly forward, sometimes back, now and then far away.
            let t = match i % 100 {
                0 => x >> 23,
                1 => u64::MAX - (x % 1000),
                _ => (i * 1_700 + x % 3_000).saturating_sub(1_500),
            };
            assert_eq!(m.utc_ns_near(t, &mut cursor), m.utc_ns(t), "t = {t}");
            assert_eq!(m.utc_ns(t), slow(t), "t = {t}");
        }
        let mut stale = 99;
        assert_eq!(m.utc_ns_near(15_000_000, &mut stale), m.utc_ns(15_000_000));
    }

    #[test]
    fn unwraps_32_bit_microseconds() {
        let mut u = Unwrapper::new(32);
        assert_eq!(u.unwrap(0xFFFF_FFF0), 0xFFFF_FFF0);
        assert_eq!(u.unwrap(0x0000_0010), 0x1_0000_0010);
        // A reordered record from just before the wrap stays before it.
        assert_eq!(u.unwrap(0xFFFF_FFFF), 0xFFFF_FFFF);
        assert_eq!(u.unwrap(0x0000_0020), 0x1_0000_0020);
        let mut wide = Unwrapper::new(64);
        assert_eq!(wide.unwrap(u64::MAX), u64::MAX);
    }
}
