//! Where the records come from: recorded logs played at their own timing, or a SocketCAN
//! interface as frames arrive.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mb_rides::semantic::Extractor;
use mb_rides::{HostFrame, Record};

use crate::publish::Publisher;
use crate::LiveError;

/// What a source did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SourceSummary {
    pub records: u64,
    /// Passes over the replayed logs (a live interface: 0).
    pub passes: u64,
}

/// Recorded logs played back at their timing.
#[derive(Debug, Clone)]
pub struct Replay {
    pub inputs: Vec<PathBuf>,
    /// Playback speed (2 = twice as fast as recorded).
    pub speed: f64,
    /// Start over at the end, until stopped.
    pub looped: bool,
    /// Wait for a client's subscriptions before the first message (none is missed).
    pub wait_for_client: bool,
}

/// How long subscriptions must have been quiet before a waiting replay starts: a client
/// subscribes to its channels in one burst.
const SUBSCRIPTIONS_SETTLED: Duration = Duration::from_millis(300);

impl Replay {
    /// Plays every session of the inputs in turn (each at its own timing), then again with
    /// `looped`, until `stop` is set.
    pub fn run(
        &self,
        publisher: &mut Publisher,
        stop: &AtomicBool,
    ) -> Result<SourceSummary, LiveError> {
        let rides = mb_rides::discover(&self.inputs)?;
        if self.wait_for_client {
            wait_for_subscriptions(publisher, stop);
        }
        let speed = if self.speed.is_finite() && self.speed > 0.0 {
            self.speed
        } else {
            1.0
        };
        let mut summary = SourceSummary::default();
        while !stop.load(Ordering::Relaxed) {
            for session in &rides.sessions {
                let mut extractor = Extractor::for_session(session);
                let mut clock: Option<(u64, Instant)> = None;
                for timed in session.records() {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(summary);
                    }
                    let (t0, start) = *clock.get_or_insert((timed.time_ns, Instant::now()));
                    let offset = timed.time_ns.saturating_sub(t0) as f64 / speed;
                    let due = start + Duration::from_nanos(offset as u64);
                    let now = Instant::now();
                    if due > now {
                        std::thread::sleep(due - now);
                    }
                    publisher.record(&mut extractor, timed.time_ns, &timed.record);
                    summary.records += 1;
                }
            }
            summary.passes += 1;
            if !self.looped {
                break;
            }
        }
        Ok(summary)
    }
}

fn wait_for_subscriptions(publisher: &Publisher, stop: &AtomicBool) {
    let mut seen = 0;
    let mut quiet_since = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let now = publisher.server.subscriptions();
        if now != seen {
            seen = now;
            quiet_since = Instant::now();
        } else if seen > 0 && quiet_since.elapsed() >= SUBSCRIPTIONS_SETTLED {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A SocketCAN interface: every frame published as it arrives, stamped with its kernel
/// receive time.
#[derive(Debug, Clone)]
pub struct Interface {
    pub iface: String,
}

impl Interface {
    pub fn run(
        &self,
        publisher: &mut Publisher,
        stop: &AtomicBool,
    ) -> Result<SourceSummary, LiveError> {
        use mb_capture::socket::{Receiver, TimestampMode};
        let error = |error| LiveError::Interface {
            iface: self.iface.clone(),
            error,
        };
        let mut receiver = Receiver::open(
            &self.iface,
            &[],
            TimestampMode::Software,
            1 << 20,
            Duration::from_millis(100),
        )
        .map_err(error)?;
        // No log header: no fuel calibration; mode and fail-safe transitions seen on the bus
        // become /events, as for a candump log.
        let mut extractor = Extractor::new(None, true);
        let mut summary = SourceSummary::default();
        while !stop.load(Ordering::Relaxed) {
            let Some(rx) = receiver.recv().map_err(error)? else {
                continue;
            };
            let time_ns = rx
                .software_ns
                .and_then(|ns| u64::try_from(ns).ok())
                .unwrap_or_else(|| {
                    u64::try_from(mb_capture::clock::realtime_us()).unwrap_or(0) * 1000
                });
            let mut frame = HostFrame::from(&rx.frame);
            if let Some(name) = mb_rides::Interface::new(&self.iface) {
                frame.interface = name;
            }
            publisher.record(&mut extractor, time_ns, &Record::Can(frame));
            summary.records += 1;
        }
        Ok(summary)
    }
}
