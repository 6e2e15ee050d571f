//! `mb-host replay`: recorded frames back onto a SocketCAN bus with their original timing.
//!
//! Input is anything `mb-rides` loads (box log files, session folders, card images, candump
//! logs). Timing is drift-free: frame `i` is due at `start + (t_i - t_0) / speed` on the
//! monotonic clock, computed from the start instant every time (never by adding up sleeps), so
//! a late frame makes only itself late. The worst lateness (send time minus due time) is
//! reported at the end.
//!
//! `--rewrite-e2e` gives every E2E-protected message (per `scooter_bus::meta`) a fresh alive
//! counter sequence (+1 per sent frame of that id, continuing across `--loop` restarts and
//! filter gaps) and recomputes its CRC-8, so a receiving ECU's `AliveCounterMonitor` accepts
//! the replay as a live sender.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mb_log::CanFrame;
use mb_rides::{Record, Session, Timed};
use scooter_bus::{e2e, meta};

use crate::filter::IdFilter;
use crate::socket::Sender;

/// A frame to send and its log time (µs; the box's monotonic clock, or candump time). The
/// frame keeps its logged direction; on the bus it is sent either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayFrame {
    pub t_us: u64,
    pub frame: CanFrame,
}

/// Why a recorded frame is not sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// Error frames are controller reports, not sendable frames.
    ErrorFrame,
    /// CAN FD frames need an FD interface (not supported by replay).
    CanFd,
}

/// One item of a session's replay stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Item {
    Frame(ReplayFrame),
    Skipped(Skip),
}

/// A log record as a replay item (None for non-CAN records).
pub fn item(timed: &Timed) -> Option<Item> {
    let Record::Can(f) = &timed.record else {
        return None;
    };
    if f.error {
        return Some(Item::Skipped(Skip::ErrorFrame));
    }
    let Ok(frame) = CanFrame::try_from(f) else {
        return Some(Item::Skipped(Skip::CanFd));
    };
    let t_us = timed.mono_us.unwrap_or(timed.time_ns / 1000);
    Some(Item::Frame(ReplayFrame { t_us, frame }))
}

/// Replay items of a session in log order.
pub fn items(session: &Session) -> impl Iterator<Item = Item> + '_ {
    session.records().filter_map(|t| item(&t))
}

/// Due times relative to the start instant, drift-free, across loops.
#[derive(Debug, Clone)]
pub struct Scheduler {
    speed: f64,
    first_t_us: Option<u64>,
    /// Latest log time seen in this loop (times never step back).
    last_t_us: u64,
    frames_in_loop: u64,
    /// Log time (µs) of the loops already played, at speed 1.
    loop_offset_us: u64,
}

impl Scheduler {
    /// `speed` > 0 (2 = twice as fast).
    pub fn new(speed: f64) -> Self {
        Self {
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                1.0
            },
            first_t_us: None,
            last_t_us: 0,
            frames_in_loop: 0,
            loop_offset_us: 0,
        }
    }

    /// Due time of a frame logged at `t_us`, as ns after the start instant. A frame logged
    /// earlier than its predecessor (reordering, clock step) is due with it, never before.
    pub fn due_ns(&mut self, t_us: u64) -> u64 {
        let first = *self.first_t_us.get_or_insert(t_us);
        let t = t_us.max(self.last_t_us).max(first);
        self.last_t_us = t;
        self.frames_in_loop += 1;
        let log_us = self.loop_offset_us + (t - first);
        (log_us as f64 * 1000.0 / self.speed).round() as u64
    }

    /// The log starts again: the next loop begins one mean frame interval after this one's
    /// last frame (1 s for a single-frame log), so a periodic bus stays periodic.
    pub fn restart(&mut self) {
        let Some(first) = self.first_t_us else {
            return;
        };
        let span = self.last_t_us - first;
        let gap = if self.frames_in_loop > 1 {
            (span / (self.frames_in_loop - 1)).max(1)
        } else {
            1_000_000
        };
        self.loop_offset_us += span + gap;
        self.first_t_us = None;
        self.last_t_us = 0;
        self.frames_in_loop = 0;
    }
}

/// Lateness of sends against their due times.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Lateness {
    pub count: u64,
    pub sum_ns: u128,
    pub worst_ns: u64,
    /// Index (0-based, across loops) and CAN id of the worst frame.
    pub worst_frame: Option<(u64, u32)>,
    pub over_100us: u64,
    pub over_1ms: u64,
    pub over_10ms: u64,
}

impl Lateness {
    pub fn add(&mut self, late_ns: u64, index: u64, can_id: u32) {
        self.count += 1;
        self.sum_ns += u128::from(late_ns);
        if late_ns > self.worst_ns || self.worst_frame.is_none() {
            self.worst_ns = late_ns;
            self.worst_frame = Some((index, can_id));
        }
        self.over_100us += u64::from(late_ns > 100_000);
        self.over_1ms += u64::from(late_ns > 1_000_000);
        self.over_10ms += u64::from(late_ns > 10_000_000);
    }

    pub fn mean_ns(&self) -> u64 {
        if self.count == 0 {
            0
        } else {
            (self.sum_ns / u128::from(self.count)) as u64
        }
    }
}

/// Alive counter + CRC rewriting for E2E messages.
#[derive(Debug, Clone)]
pub struct E2eRewriter {
    /// Next counter per entry of `meta::MESSAGES`.
    next: Vec<Option<u8>>,
}

impl Default for E2eRewriter {
    fn default() -> Self {
        Self::new()
    }
}

impl E2eRewriter {
    pub fn new() -> Self {
        Self {
            next: vec![None; meta::MESSAGES.len()],
        }
    }

    /// Rewrite the frame if it is an E2E-protected message of the DBC (standard id, at least
    /// the counter and CRC bytes). The first frame of an id keeps its recorded counter; each
    /// later one gets the previous + 1 (mod 16). Returns whether the frame was changed.
    pub fn apply(&mut self, frame: &mut CanFrame) -> bool {
        if frame.extended || frame.rtr || frame.error {
            return false;
        }
        let id = frame.id;
        let Some(index) = meta::MESSAGES
            .iter()
            .position(|m| u32::from(m.id) == id && m.e2e)
        else {
            return false;
        };
        let len = frame.data_len();
        if len < 2 {
            return false;
        }
        let data = &mut frame.data[..len];
        let Some(slot) = self.next.get_mut(index) else {
            return false;
        };
        let counter = slot.unwrap_or_else(|| e2e::counter(data));
        *slot = Some((counter + 1) % e2e::COUNTER_MODULO);
        let before = [data[0], data[1]];
        e2e::set_counter(data, counter);
        e2e::fill_checksum(id as u16, data);
        before != [data[0], data[1]]
    }
}

/// Options of [`run`].
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub iface: String,
    pub speed: f64,
    pub looped: bool,
    pub filters: Vec<IdFilter>,
    pub rewrite_e2e: bool,
    /// Busy-wait this long before each due time instead of sleeping (sharper timing, burns
    /// CPU); 0 = sleep only.
    pub spin: Duration,
}

/// What a replay did.
#[derive(Debug, Clone, Default)]
pub struct ReplaySummary {
    pub sent: u64,
    pub filtered: u64,
    pub skipped_error_frames: u64,
    pub skipped_fd: u64,
    pub rewritten: u64,
    pub loops: u64,
    pub elapsed: Duration,
    pub lateness: Lateness,
    pub interrupted: bool,
}

impl std::fmt::Display for ReplaySummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let l = &self.lateness;
        writeln!(
            f,
            "replay: sent {} frames in {:.3} s ({} loop(s){}); filtered {}, skipped {} error \
             frame(s) and {} CAN FD frame(s); E2E rewritten {}",
            self.sent,
            self.elapsed.as_secs_f64(),
            self.loops,
            if self.interrupted {
                ", interrupted"
            } else {
                ""
            },
            self.filtered,
            self.skipped_error_frames,
            self.skipped_fd,
            self.rewritten
        )?;
        let worst = l
            .worst_frame
            .map(|(i, id)| format!(" (frame {i}, id {id:#x})"))
            .unwrap_or_default();
        writeln!(
            f,
            "replay: lateness worst {:.1} us{worst}, mean {:.1} us; {} over 100 us, {} over 1 ms, {} over 10 ms",
            l.worst_ns as f64 / 1e3,
            l.mean_ns() as f64 / 1e3,
            l.over_100us,
            l.over_1ms,
            l.over_10ms
        )?;
        write!(
            f,
            "replay-summary sent={} worst_late_us={} mean_late_us={} over_1ms={}",
            self.sent,
            l.worst_ns / 1000,
            l.mean_ns() / 1000,
            l.over_1ms
        )
    }
}

fn wait_until(deadline: Instant, spin: Duration) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left <= spin {
            std::hint::spin_loop();
        } else {
            std::thread::sleep(left - spin);
        }
    }
}

/// Send the session's frames; stops early when `stop` is set.
pub fn run(
    session: &Session,
    opts: &ReplayOptions,
    stop: &Arc<AtomicBool>,
) -> std::io::Result<ReplaySummary> {
    let sender = Sender::open(&opts.iface)?;
    // Sleep wake-ups within ~1 µs instead of the default 50 µs timer slack.
    let _ = nix::sys::prctl::set_timerslack(1);
    let mut summary = ReplaySummary::default();
    let mut sched = Scheduler::new(opts.speed);
    let mut rewriter = E2eRewriter::new();
    // The clock starts when the first frame is ready to go (loading the log and filling the
    // reorder window take time that is not the log's).
    let mut start: Option<Instant> = None;
    let mut index = 0u64;
    'outer: loop {
        summary.loops += 1;
        for it in items(session) {
            if stop.load(Ordering::Relaxed) {
                summary.interrupted = true;
                break 'outer;
            }
            let mut rf = match it {
                Item::Frame(f) => f,
                Item::Skipped(Skip::ErrorFrame) => {
                    summary.skipped_error_frames += 1;
                    continue;
                }
                Item::Skipped(Skip::CanFd) => {
                    summary.skipped_fd += 1;
                    continue;
                }
            };
            let (id, ext) = (rf.frame.id, rf.frame.extended);
            if !opts.filters.is_empty() && !opts.filters.iter().any(|f| f.matches(id, ext)) {
                summary.filtered += 1;
                continue;
            }
            if opts.rewrite_e2e && rewriter.apply(&mut rf.frame) {
                summary.rewritten += 1;
            }
            let start = *start.get_or_insert_with(Instant::now);
            let due = start + Duration::from_nanos(sched.due_ns(rf.t_us));
            wait_until(due, opts.spin);
            let late = Instant::now().saturating_duration_since(due);
            sender
                .send(&rf.frame, Duration::from_secs(1))
                .map_err(|e| {
                    std::io::Error::new(e.kind(), format!("sending on `{}`: {e}", opts.iface))
                })?;
            summary.lateness.add(
                u64::try_from(late.as_nanos()).unwrap_or(u64::MAX),
                index,
                id,
            );
            summary.sent += 1;
            index += 1;
        }
        if !opts.looped || summary.sent == 0 {
            break;
        }
        sched.restart();
    }
    summary.elapsed = start.map(|s| s.elapsed()).unwrap_or_default();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb_log::Direction;
    use scooter_bus::messages::{HmiCommand, TpsPosition};

    #[test]
    fn due_times_are_relative_to_the_start_and_scale_with_speed() {
        let mut s = Scheduler::new(1.0);
        let times = [1_000_000u64, 1_000_100, 1_250_000, 61_000_000];
        let due: Vec<u64> = times.iter().map(|&t| s.due_ns(t)).collect();
        assert_eq!(due, vec![0, 100_000, 250_000_000, 60_000_000_000]);
        let mut fast = Scheduler::new(4.0);
        let due: Vec<u64> = times.iter().map(|&t| fast.due_ns(t)).collect();
        assert_eq!(due, vec![0, 25_000, 62_500_000, 15_000_000_000]);
        // Invalid speeds fall back to real time.
        assert_eq!(Scheduler::new(0.0).speed, 1.0);
        assert_eq!(Scheduler::new(f64::NAN).speed, 1.0);
    }

    #[test]
    fn no_drift_over_a_long_log() {
        // 10 h of frames every 137 µs: due time equals the log offset exactly, every time
        // (a sleep-accumulating loop would drift by its per-frame overhead).
        let mut s = Scheduler::new(1.0);
        let t0 = 123_456u64;
        let step = 137u64;
        let n = 10 * 3600 * 1_000_000 / step;
        let mut worst = 0i128;
        for i in (0..n).step_by(9973) {
            let due = s.due_ns(t0 + i * step);
            worst = worst.max((i128::from(due) - i128::from(i * step * 1000)).abs());
        }
        assert_eq!(worst, 0);
    }

    #[test]
    fn out_of_order_frames_are_due_with_their_predecessor() {
        let mut s = Scheduler::new(1.0);
        assert_eq!(s.due_ns(500), 0);
        assert_eq!(s.due_ns(800), 300_000);
        assert_eq!(s.due_ns(700), 300_000);
        assert_eq!(s.due_ns(900), 400_000);
    }

    #[test]
    fn loops_continue_the_cadence() {
        let mut s = Scheduler::new(1.0);
        for t in [10_000u64, 20_000, 30_000] {
            s.due_ns(t);
        }
        s.restart();
        // span 20 ms + mean interval 10 ms: the second loop starts at 30 ms.
        assert_eq!(s.due_ns(10_000), 30_000_000);
        assert_eq!(s.due_ns(30_000), 50_000_000);
        s.restart();
        // Second loop: 2 frames, span 20 ms, mean interval 20 ms: the third starts at 70 ms.
        assert_eq!(s.due_ns(10_000), 70_000_000);
    }

    #[test]
    fn lateness_tracks_worst_and_thresholds() {
        let mut l = Lateness::default();
        for (i, late) in [0u64, 50_000, 2_000_000, 150_000, 20_000_000]
            .iter()
            .enumerate()
        {
            l.add(*late, i as u64, 0x100 + i as u32);
        }
        assert_eq!(l.worst_ns, 20_000_000);
        assert_eq!(l.worst_frame, Some((4, 0x104)));
        assert_eq!((l.over_100us, l.over_1ms, l.over_10ms), (3, 2, 1));
        assert_eq!(l.mean_ns(), 22_200_000 / 5);
    }

    fn raw(id: u16, payload: &[u8]) -> CanFrame {
        CanFrame::new(u32::from(id), false, payload, Direction::Rx).unwrap()
    }

    /// A log whose counters restart (a loop), jump (filtered frames) and whose CRCs are stale:
    /// after rewriting, a receiver's monitor accepts every frame as a live sequence.
    #[test]
    fn rewritten_frames_pass_the_receivers_e2e_monitor() {
        let tps = TpsPosition {
            counter: 0,
            grip_position_pct: 12.5,
            ..Default::default()
        }
        .encode();
        let spec = TpsPosition::SPEC;
        let mut monitor = e2e::AliveCounterMonitor::for_message(spec);
        let mut rw = E2eRewriter::new();
        // Recorded counters 0..9, then again 0..9 (looped), then 3, 7 (gaps); CRC zeroed.
        let recorded: Vec<u8> = (0..10).chain(0..10).chain([3, 7]).collect();
        let mut statuses = vec![];
        for (i, c) in recorded.iter().enumerate() {
            let mut f = raw(spec.id, tps.payload());
            e2e::set_counter(&mut f.data[..spec.len as usize], *c);
            f.data[0] = 0;
            rw.apply(&mut f);
            let data = &f.data[..spec.len as usize];
            assert!(e2e::verify(spec.id, data), "frame {i}: CRC");
            assert_eq!(e2e::counter(data), (i % 16) as u8, "frame {i}: counter");
            statuses.push(monitor.check(i as u32 * 10, data));
        }
        assert!(statuses.iter().all(|s| s.is_accepted()), "{statuses:?}");
        assert!(
            statuses[1..].iter().all(|s| *s == e2e::E2eStatus::Ok),
            "{statuses:?}"
        );
        // The signal bytes are untouched.
        let mut f = raw(spec.id, tps.payload());
        rw.apply(&mut f);
        assert_eq!(&f.data[2..8], &tps.payload()[2..8]);
    }

    #[test]
    fn rewriting_leaves_other_frames_alone() {
        let mut rw = E2eRewriter::new();
        // Not an E2E message id / extended id with the same number / too short / RTR.
        let hmi_id = HmiCommand::SPEC.id;
        let mut frames = [
            raw(0x7FE, &[1, 2, 3]),
            CanFrame::new(u32::from(hmi_id), true, &[5; 8], Direction::Rx).unwrap(),
            raw(hmi_id, &[9]),
            CanFrame {
                rtr: true,
                ..raw(hmi_id, &[0; 8])
            },
        ];
        let before = frames;
        for f in frames.iter_mut() {
            assert!(!rw.apply(f));
        }
        assert_eq!(frames, before);
        // Counters are per id: HMI's sequence is independent of TPS's.
        let mut a = raw(hmi_id, HmiCommand::default().encode().payload());
        let mut b = raw(
            TpsPosition::SPEC.id,
            TpsPosition::default().encode().payload(),
        );
        for i in 0..20u8 {
            rw.apply(&mut a);
            if i % 2 == 0 {
                rw.apply(&mut b);
            }
            assert_eq!(e2e::counter(&a.data), i % 16);
        }
        assert_eq!(e2e::counter(&b.data), 9);
    }
}
