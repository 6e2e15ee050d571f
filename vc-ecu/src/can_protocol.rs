//! The MECU's side of the CAN protocol, exactly as `schemas/scooter.dbc` (via `scooter-bus`).
//!
//! Received (each with its DBC `RxTimeoutMs`, E2E checksum and alive counter checked):
//!
//! | message | id | period | timeout | fail-safe ID on error |
//! |---|---|---|---|---|
//! | TPS_Position | 0x102 | 10 ms | 50 ms | 5 (TPS error) |
//! | TPS_Heartbeat | 0x181 | 100 ms | 500 ms | 5 |
//! | TVA_Position | 0x103 | 10 ms | 50 ms | 6 (TVA error) |
//! | TVA_Heartbeat | 0x182 | 100 ms | 500 ms | 6 |
//! | HMI_Command | 0x120 | 50 ms | 250 ms | 3 (HMI CAN error) |
//! | HMI_Heartbeat | 0x184 | 100 ms | 500 ms | 3 |
//! | MB_Heartbeat | 0x185 | 100 ms | 500 ms | none (the MB is not part of the VC system) |
//!
//! Sent: TVA_Command (0x101), MECU_State (0x110) and MECU_Velocity (0x111) every control step
//! (20 ms), MECU_Heartbeat (0x183) every 100 ms.
//!
//! A message is in error when (a) no accepted frame arrived within its timeout (measured from
//! power-up plus [`STARTUP_GRACE_US`] until its first frame), or (b)
//! [`MAX_BAD_FRAMES_IN_ROW`] frames were rejected (checksum, repeated or out-of-sequence alive
//! counter, wrong length, out-of-range or unknown value, or arriving sooner than half its DBC
//! cycle after the last accepted one) with fewer than [`GOOD_FRAMES_TO_RECOVER`] accepted
//! frames in a row between them; (b) clears after [`GOOD_FRAMES_TO_RECOVER`] accepted frames in
//! a row. One lost frame between two received ones is tolerated (alive-counter jump of 2,
//! `scooter-bus` default).
//!
//! Why rejects are not forgiven by a single good frame: a second sender of the same id (a rogue
//! node with a valid checksum and a plausible counter) interleaves its frames with the real
//! node's, so every other frame collides with the counter sequence or arrives too early. The
//! rejects then never come three in a row, but they do come three without five good frames
//! between them: the message is in error within three of its cycles.
//!
//! | rule | detected after (worst case, plus one 20 ms control step) |
//! |---|---|
//! | timeout | the DBC `RxTimeoutMs` (50 ms TPS/TVA_Position, 250 ms HMI_Command, 500 ms heartbeats) |
//! | rejected frames | the third reject: three cycles of the message (30 ms TPS/TVA_Position) |
//! | second sender of the id | the third colliding frame: three cycles of the message |

use scooter_bus::e2e::{AliveCounterMonitor, E2eStatus};
use scooter_bus::{BusMessage, DecodeError};

use crate::params::{GOOD_FRAMES_TO_RECOVER, MAX_BAD_FRAMES_IN_ROW, STARTUP_GRACE_US};

/// Why a received frame was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxReject {
    /// Checksum, alive counter or length failed the E2E check.
    E2e(E2eStatus),
    /// The payload passed E2E but did not decode (range, value table); names the signal.
    Decode(DecodeError),
    /// Sooner than half the message's DBC cycle after the last accepted frame: a second
    /// sender of the id, a replay or a flood of it.
    TooEarly,
    /// A frame with an id only the MECU sends: another node impersonates the MECU
    /// (see [`crate::intrusion`]).
    OwnId,
}

/// What [`crate::Mecu::on_frame`] did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxOutcome {
    /// Accepted and used.
    Accepted,
    /// Not a message the MECU consumes (its own, or another node's for someone else).
    Ignored,
    /// Rejected; counts towards the message's error.
    Rejected(RxReject),
}

/// Reception monitor and latest value of one received message.
#[derive(Clone, Debug)]
pub struct RxMessage<M> {
    monitor: AliveCounterMonitor,
    timeout_us: u64,
    min_interval_us: u64,
    last_accepted_us: Option<u64>,
    rejects_unforgiven: u8,
    good_in_row: u8,
    faulted: bool,
    latest: Option<M>,
    last_reject: Option<RxReject>,
    rejected: u32,
}

impl<M: BusMessage + Copy> Default for RxMessage<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: BusMessage + Copy> RxMessage<M> {
    /// Monitor with the DBC timeout of `M`.
    pub fn new() -> Self {
        let timeout_ms = M::SPEC.rx_timeout_ms.unwrap_or(0);
        Self {
            monitor: AliveCounterMonitor::for_message(M::SPEC),
            timeout_us: u64::from(timeout_ms) * 1000,
            min_interval_us: cycle_time_us::<M>() / 2,
            last_accepted_us: None,
            rejects_unforgiven: 0,
            good_in_row: 0,
            faulted: false,
            latest: None,
            last_reject: None,
            rejected: 0,
        }
    }

    /// Check and decode one frame's payload received at `now_us`.
    pub fn on_frame(&mut self, now_us: u64, data: &[u8]) -> Result<M, RxReject> {
        let too_early = self
            .last_accepted_us
            .is_some_and(|last| now_us.saturating_sub(last) < self.min_interval_us);
        // A frame that comes too early is rejected before the counter check, so it does not
        // move the monitor's reference counter away from the real sender's sequence.
        let decoded = if too_early {
            Err(RxReject::TooEarly)
        } else {
            let status = self.monitor.check(ms(now_us), data);
            if status.is_accepted() {
                M::decode(data).map_err(RxReject::Decode)
            } else {
                Err(RxReject::E2e(status))
            }
        };
        match decoded {
            Ok(message) => {
                self.latest = Some(message);
                self.last_accepted_us = Some(now_us);
                self.good_in_row = self.good_in_row.saturating_add(1);
                if self.good_in_row >= GOOD_FRAMES_TO_RECOVER {
                    self.rejects_unforgiven = 0;
                    self.faulted = false;
                }
                Ok(message)
            }
            Err(reject) => {
                self.good_in_row = 0;
                self.rejects_unforgiven = self.rejects_unforgiven.saturating_add(1);
                if self.rejects_unforgiven >= MAX_BAD_FRAMES_IN_ROW {
                    self.faulted = true;
                }
                self.last_reject = Some(reject);
                self.rejected = self.rejected.saturating_add(1);
                Err(reject)
            }
        }
    }

    /// No accepted frame within the timeout (before the first frame: within the start-up
    /// grace after `boot_us`).
    pub fn timed_out(&self, now_us: u64, boot_us: u64) -> bool {
        match self.last_accepted_us {
            None => now_us.saturating_sub(boot_us) > STARTUP_GRACE_US,
            Some(last) => now_us.saturating_sub(last) > self.timeout_us,
        }
    }

    /// The message is in error (timeout or repeated rejects).
    pub fn in_error(&self, now_us: u64, boot_us: u64) -> bool {
        self.faulted || self.timed_out(now_us, boot_us)
    }

    /// The latest accepted value if it is still fresh and the message is not in error.
    pub fn fresh(&self, now_us: u64, boot_us: u64) -> Option<M> {
        match self.last_accepted_us {
            Some(_) if !self.in_error(now_us, boot_us) => self.latest,
            _ => None,
        }
    }

    /// Latest accepted value, however old.
    pub fn latest(&self) -> Option<M> {
        self.latest
    }

    /// Why the last rejected frame was rejected.
    pub fn last_reject(&self) -> Option<RxReject> {
        self.last_reject
    }

    /// Rejected frames since power-up.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }
}

/// Milliseconds for the `scooter-bus` monitor (wrapping u32, as it expects).
fn ms(now_us: u64) -> u32 {
    (now_us / 1000) as u32
}

/// Sends a message every `period_us`, starting at the first opportunity.
#[derive(Clone, Copy, Debug)]
pub struct Schedule {
    period_us: u64,
    next_us: Option<u64>,
}

impl Schedule {
    /// Every `period_us`.
    pub const fn every(period_us: u64) -> Self {
        Self {
            period_us,
            next_us: None,
        }
    }

    /// True when the message is due at `now_us` (and schedules the next one). Keeps the phase
    /// while steps arrive on time; after a gap longer than one period it restarts from now.
    pub fn due(&mut self, now_us: u64) -> bool {
        match self.next_us {
            Some(next) if now_us < next => false,
            Some(next) => {
                let behind = now_us - next;
                self.next_us = Some(if behind < self.period_us {
                    next.saturating_add(self.period_us)
                } else {
                    now_us.saturating_add(self.period_us)
                });
                true
            }
            None => {
                self.next_us = Some(now_us.saturating_add(self.period_us));
                true
            }
        }
    }
}

/// Period of a sent message from the DBC, in microseconds.
pub fn cycle_time_us<M: BusMessage>() -> u64 {
    u64::from(M::SPEC.cycle_time_ms.unwrap_or(0)) * 1000
}

#[cfg(test)]
mod tests {
    use super::*;
    use scooter_bus::{TpsPosition, TpsStatus};

    fn tps(counter: u8, grip: f32) -> scooter_bus::Frame {
        TpsPosition {
            counter,
            status: TpsStatus::Ok,
            calibration_required: false,
            grip_position_pct: grip,
            channel_a_pct: grip,
            channel_b_pct: grip,
        }
        .encode()
    }

    #[test]
    fn timeout_from_dbc_and_grace() {
        let mut rx = RxMessage::<TpsPosition>::new();
        assert!(!rx.in_error(STARTUP_GRACE_US, 0));
        assert!(rx.in_error(STARTUP_GRACE_US + 1, 0));
        let f = tps(0, 10.0);
        assert!(rx.on_frame(2_000_000, f.payload()).is_ok());
        assert!(!rx.in_error(2_050_000, 0));
        assert!(
            rx.in_error(2_051_000, 0),
            "DBC timeout of TPS_Position is 50 ms"
        );
        assert_eq!(rx.fresh(2_051_000, 0), None);
    }

    #[test]
    fn repeated_and_corrupt_frames_fault_then_recover() {
        let mut rx = RxMessage::<TpsPosition>::new();
        let good = tps(0, 10.0);
        rx.on_frame(0, good.payload()).unwrap();
        // Repetition of counter 0, three times.
        for k in 1..=3 {
            let r = rx.on_frame(k * 10_000, good.payload());
            assert_eq!(r, Err(RxReject::E2e(E2eStatus::Repeated)));
        }
        assert!(rx.in_error(40_000, 0));
        // Corruption.
        let mut bad = tps(1, 10.0);
        bad.data[3] ^= 0x10;
        assert_eq!(
            rx.on_frame(50_000, bad.payload()),
            Err(RxReject::E2e(E2eStatus::ChecksumError))
        );
        // Five good frames in sequence recover.
        for k in 1..=5u8 {
            rx.on_frame(50_000 + u64::from(k) * 10_000, tps(k, 10.0).payload())
                .unwrap();
            assert_eq!(rx.in_error(50_000 + u64::from(k) * 10_000, 0), k < 5);
        }
    }

    #[test]
    fn schedule_keeps_phase() {
        let mut s = Schedule::every(100_000);
        let sent: Vec<u64> = (0..20u64)
            .map(|k| k * 20_000)
            .filter(|&t| s.due(t))
            .collect();
        assert_eq!(sent, vec![0, 100_000, 200_000, 300_000]);
    }
}
