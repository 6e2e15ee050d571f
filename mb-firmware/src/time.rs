//! Time: the monotonic microsecond clock that stamps every record, and the
//! RTC's UTC for file headers, FAT timestamps and periodic RTC-sync records.
//!
//! The board reads a free-running 32-bit 1 MHz timer; [`MonotonicExtender`]
//! extends it to 64 bits (wraps every 71.6 minutes, so it must be read at least
//! that often; the main loop reads it every millisecond). The STM32 RTC (LSE
//! crystal, backup battery) holds UTC; [`UtcClock`] relates the two so that any
//! monotonic stamp converts to UTC. Setting the RTC over CAN (the HMI sends
//! the phone's UTC) replaces the base: the board writes the RTC, the logic
//! logs an RTC-sync record so the host can place the samples before and after.

use chrono::{DateTime, Datelike, Timelike};
use core::cell::Cell;

/// Extends a wrapping 32-bit microsecond counter to 64 bits.
#[derive(Debug, Clone, Default)]
pub struct MonotonicExtender {
    last_raw: u32,
    high: u64,
}

impl MonotonicExtender {
    pub fn new() -> Self {
        Self::default()
    }

    /// Feed the current raw counter value; returns the extended microseconds.
    pub fn extend(&mut self, raw: u32) -> u64 {
        if raw < self.last_raw {
            self.high += 1 << 32;
        }
        self.last_raw = raw;
        self.high | u64::from(raw)
    }
}

/// UTC from the RTC, tied to the monotonic clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcClock {
    /// UTC (µs since the Unix epoch) at monotonic instant `base_mono_us`.
    base_unix_us: i64,
    base_mono_us: u64,
    valid: bool,
}

/// The RTC has never been set (backup battery lost): UTC is unknown.
/// The RTC's reset value is 2000-01-01; anything before this is not a real date.
pub const EARLIEST_VALID_UNIX_S: i64 = 1_704_067_200; // 2024-01-01T00:00:00Z

impl UtcClock {
    /// From an RTC reading (`unix_s` seconds plus `subsec_us`) taken at `mono_us`.
    pub fn from_rtc(unix_s: i64, subsec_us: u32, mono_us: u64) -> Self {
        UtcClock {
            base_unix_us: unix_s
                .saturating_mul(1_000_000)
                .saturating_add(i64::from(subsec_us.min(999_999))),
            base_mono_us: mono_us,
            valid: unix_s >= EARLIEST_VALID_UNIX_S,
        }
    }

    /// Whether the RTC holds a plausible date.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// UTC in microseconds since the epoch at monotonic instant `mono_us`.
    pub fn unix_us_at(&self, mono_us: u64) -> i64 {
        let delta = mono_us.wrapping_sub(self.base_mono_us) as i64;
        self.base_unix_us.saturating_add(delta)
    }

    /// FAT timestamp (embedded-sdmmc) for monotonic instant `mono_us`.
    /// Dates outside FAT's 1980..2107 clamp to its epoch.
    pub fn fat_timestamp_at(&self, mono_us: u64) -> embedded_sdmmc::Timestamp {
        fat_timestamp(self.unix_us_at(mono_us).div_euclid(1_000_000))
    }
}

/// Calendar conversion of a Unix time to a FAT timestamp.
pub fn fat_timestamp(unix_s: i64) -> embedded_sdmmc::Timestamp {
    const FAT_EPOCH: embedded_sdmmc::Timestamp = embedded_sdmmc::Timestamp {
        year_since_1970: 10,
        zero_indexed_month: 0,
        zero_indexed_day: 0,
        hours: 0,
        minutes: 0,
        seconds: 0,
    };
    let Some(dt) = DateTime::from_timestamp(unix_s, 0) else {
        return FAT_EPOCH;
    };
    let year = dt.year();
    if !(1980..=2107).contains(&year) {
        return FAT_EPOCH;
    }
    embedded_sdmmc::Timestamp {
        year_since_1970: (year - 1970) as u8,
        zero_indexed_month: dt.month0() as u8,
        zero_indexed_day: dt.day0() as u8,
        hours: dt.hour() as u8,
        minutes: dt.minute() as u8,
        seconds: dt.second() as u8,
    }
}

/// embedded-sdmmc `TimeSource` holding UTC seconds in a `Cell`: whoever owns it
/// sets the time (from [`UtcClock`]), the volume manager reads it when it stamps
/// directory entries. The board may instead implement `TimeSource` by reading
/// the RTC peripheral directly.
#[derive(Debug, Default)]
pub struct FatClock {
    unix_s: Cell<i64>,
}

impl FatClock {
    pub fn new() -> Self {
        Self::default()
    }
    pub const fn const_new() -> Self {
        FatClock {
            unix_s: Cell::new(0),
        }
    }
    pub fn set_unix_s(&self, unix_s: i64) {
        self.unix_s.set(unix_s);
    }
}

impl embedded_sdmmc::TimeSource for FatClock {
    fn get_timestamp(&self) -> embedded_sdmmc::Timestamp {
        fat_timestamp(self.unix_s.get())
    }
}

/// Shared use: the logger's volume manager holds `&FatClock` while the acquisition
/// side keeps setting it.
impl embedded_sdmmc::TimeSource for &FatClock {
    fn get_timestamp(&self) -> embedded_sdmmc::Timestamp {
        fat_timestamp(self.unix_s.get())
    }
}

/// Emits an RTC-sync record every `period_us` of monotonic time.
#[derive(Debug, Clone)]
pub struct RtcSyncSchedule {
    period_us: u64,
    next_us: u64,
}

impl RtcSyncSchedule {
    pub fn new(period_us: u64) -> Self {
        RtcSyncSchedule {
            period_us: period_us.max(1),
            next_us: 0,
        }
    }

    /// Whether a sync record is due at `now_us` (then the next is scheduled).
    pub fn due(&mut self, now_us: u64) -> bool {
        if now_us >= self.next_us {
            self.next_us = now_us + self.period_us;
            true
        } else {
            false
        }
    }

    /// Make the next call to `due` fire (after an RTC set or a new file).
    pub fn force(&mut self) {
        self.next_us = 0;
    }
}
