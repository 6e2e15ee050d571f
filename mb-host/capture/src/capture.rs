//! `mb-host capture`: SocketCAN frames into the measurement box's log format and layout.
//!
//! [`Recording`] is the socket-free core (tested in plain `cargo test`): it feeds the box's own
//! `mb_firmware::recorder::Recorder` (block packing, size/time splits, drop accounting, start/stop
//! events) and CAN selection, adds RTC-sync records from the host clock (source `HOST`), the
//! kernel's drop counter as `Dropped` records, error frames and interface gaps as events, and
//! writes through [`DirSink`]. [`run`] is the receive loop around it.
//!
//! Per frame: one `recvmsg` into stack buffers, two vDSO clock reads, one record pushed into
//! the open 512-byte block; no allocation.

use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use mb_firmware::recorder::{Recorder, SplitPolicy, StopReason};
use mb_firmware::selection::CanSelection;
use mb_firmware::time::RtcSyncSchedule;
use mb_log::{
    rtc_source, Dropped, Event, EventCode, FileHeader, FirmwareVersion, Record, RecordKind,
    RtcAnchor, RtcSync,
};

use crate::clock::{self, HwClockMapper};
use crate::filter::{self, IdFilter};
use crate::sink::{self, DirSink};
use crate::socket::{iface_error, iface_state, IfaceState, Received, Receiver, TimestampMode};

/// Event codes the host capture adds (LOG_FORMAT.md: unknown codes are kept as raw numbers).
/// 0x01xx is kept clear of the box's codes (1..=11).
pub mod host_event {
    /// A CAN error frame. arg0: error class bits (SocketCAN `can_id & CAN_ERR_MASK`),
    /// arg1: data bytes 1..=4 little-endian (controller, protocol type, location, transceiver).
    /// The frame itself is also logged as a CAN record with the error flag.
    pub const CAN_ERROR: u16 = 0x0101;
    /// The interface went away (down or removed). arg0: errno of the failing receive.
    pub const INTERFACE_LOST: u16 = 0x0102;
    /// Receiving again after a gap. arg0: gap in ms (since the loss), arg1: reopen attempts.
    pub const INTERFACE_BACK: u16 = 0x0103;
}

/// Partial blocks are sealed after 200 ms by the recorder; the loop polls it this often and
/// hands written blocks to the kernel at each poll.
pub const POLL_INTERVAL_US: u64 = 100_000;
/// `fdatasync` interval: the longest a host power cut can take.
pub const SYNC_INTERVAL_US: u64 = 1_000_000;
/// RTC-sync record period (and at every file start).
pub const RTC_SYNC_INTERVAL_US: u64 = 1_000_000;
/// Retry period while the interface is gone.
pub const RETRY_INTERVAL: Duration = Duration::from_millis(200);

/// What a capture saw.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CaptureStats {
    pub frames_received: u64,
    pub frames_logged: u64,
    pub frames_filtered: u64,
    pub error_frames: u64,
    /// Frames the kernel dropped (socket receive queue overflow, `SO_RXQ_OVFL`).
    pub kernel_drops: u64,
    /// Records the recorder dropped (only when the disk refused writes).
    pub recorder_drops: u64,
    pub interface_gaps: u32,
    pub files: Vec<PathBuf>,
    pub hardware_timestamps: bool,
}

/// Everything a recording needs to know up front.
#[derive(Debug, Clone)]
pub struct RecordingSetup {
    pub dir: PathBuf,
    pub header: FileHeader,
    pub config_text: Vec<u8>,
    pub split: SplitPolicy,
    pub filters: Vec<IdFilter>,
}

/// The socket-free capture core: frames and events in, box log files out.
pub struct Recording {
    recorder: Recorder,
    sink: DirSink,
    selection: CanSelection,
    rtc: RtcSyncSchedule,
    next_poll_us: u64,
    next_sync_us: u64,
    /// Last `SO_RXQ_OVFL` value seen on the current socket.
    drop_counter: u32,
    drops_in_file: u32,
    file: Option<(u32, u32)>,
    /// UTC - monotonic (µs) at the last poll: RTC time of records between polls.
    utc_offset_us: i64,
    stats: CaptureStats,
}

impl Recording {
    /// Start session `session` (the next free one in `setup.dir` when None) at `start`.
    pub fn start(
        setup: &RecordingSetup,
        session: Option<u32>,
        start: RtcAnchor,
    ) -> io::Result<Self> {
        let session = match session {
            Some(s) => s,
            None => sink::next_session(&setup.dir)?,
        };
        let selection = filter::selection(&setup.filters)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        let mut recorder = Recorder::new(setup.header, setup.split);
        recorder.set_config_text(&setup.config_text);
        let mut sink = DirSink::new(&setup.dir);
        recorder.start(&mut sink, session, start);
        if let Some((path, e)) = sink.error() {
            return Err(io::Error::new(e.kind(), format!("{}: {e}", path.display())));
        }
        let mut rec = Self {
            recorder,
            sink,
            selection,
            rtc: RtcSyncSchedule::new(RTC_SYNC_INTERVAL_US),
            next_poll_us: start.mono_us + POLL_INTERVAL_US,
            next_sync_us: start.mono_us + SYNC_INTERVAL_US,
            drop_counter: 0,
            drops_in_file: 0,
            file: None,
            utc_offset_us: start.unix_us.wrapping_sub(start.mono_us as i64),
            stats: CaptureStats::default(),
        };
        rec.file = rec.recorder.current_file();
        rec.rtc_sync(start.mono_us, start.unix_us);
        rec.sink.flush();
        Ok(rec)
    }

    pub fn stats(&self) -> &CaptureStats {
        &self.stats
    }

    /// The file being written.
    pub fn current_path(&self) -> Option<&std::path::Path> {
        self.sink.current_path()
    }

    /// The first write error, if the disk refused a block.
    pub fn write_error(&self) -> Option<CaptureError> {
        self.sink.error().map(|(path, e)| CaptureError::Write {
            path: path.to_path_buf(),
            source: io::Error::new(e.kind(), e.to_string()),
        })
    }

    fn emit(&mut self, t_us: u64, kind: RecordKind) {
        self.recorder.emit(&mut self.sink, Record::new(t_us, kind));
        self.after_recorder(t_us);
    }

    /// A size split may have opened a new file: reset per-file counters, log an RTC sync at
    /// its start.
    fn after_recorder(&mut self, t_us: u64) {
        let now = self.recorder.current_file();
        if now != self.file {
            self.file = now;
            self.drops_in_file = 0;
            self.rtc.force();
            if now.is_some() {
                self.rtc_sync(t_us, (t_us as i64).wrapping_add(self.utc_offset_us));
            }
        }
    }

    fn rtc_sync(&mut self, mono_us: u64, unix_us: i64) {
        if self.rtc.due(mono_us) {
            self.emit(
                mono_us,
                RecordKind::RtcSync(RtcSync {
                    unix_us,
                    source: rtc_source::HOST,
                }),
            );
        }
    }

    /// One received frame at monotonic `t_us`, with the socket's drop counter.
    pub fn on_frame(&mut self, t_us: u64, rx: &Received) {
        self.stats.frames_received += 1;
        self.on_drop_counter(t_us, rx.kernel_drops);
        let f = rx.frame;
        if f.error {
            self.stats.error_frames += 1;
            let d = &f.data;
            self.emit(
                t_us,
                RecordKind::Event(Event {
                    code: EventCode::Other(host_event::CAN_ERROR),
                    arg0: f.id,
                    arg1: u32::from_le_bytes([d[1], d[2], d[3], d[4]]),
                }),
            );
        } else if !filter::keep(&mut self.selection, f.id, f.extended, t_us) {
            self.stats.frames_filtered += 1;
            return;
        }
        self.emit(t_us, RecordKind::Can(f));
        self.stats.frames_logged += 1;
    }

    /// `SO_RXQ_OVFL` counter (cumulative per socket): log any increase as a `Dropped` record.
    pub fn on_drop_counter(&mut self, t_us: u64, counter: u32) {
        let new = counter.wrapping_sub(self.drop_counter);
        if new == 0 {
            return;
        }
        self.drop_counter = counter;
        self.stats.kernel_drops += u64::from(new);
        self.drops_in_file = self.drops_in_file.saturating_add(new);
        let total = self.drops_in_file;
        self.emit(
            t_us,
            RecordKind::Dropped(Dropped {
                since_last: new,
                total,
            }),
        );
    }

    /// The interface failed with `errno` (ENETDOWN: down, the socket stays; ENODEV: removed).
    pub fn on_interface_lost(&mut self, t_us: u64, errno: i32) {
        self.stats.interface_gaps += 1;
        self.emit(
            t_us,
            RecordKind::Event(Event {
                code: EventCode::Other(host_event::INTERFACE_LOST),
                arg0: u32::try_from(errno).unwrap_or(0),
                arg1: 0,
            }),
        );
    }

    /// A new socket replaced the lost one: its drop counter starts at 0.
    pub fn on_socket_reopened(&mut self) {
        self.drop_counter = 0;
    }

    pub fn on_interface_back(&mut self, t_us: u64, gap_us: u64, attempts: u32) {
        self.emit(
            t_us,
            RecordKind::Event(Event {
                code: EventCode::Other(host_event::INTERFACE_BACK),
                arg0: u32::try_from(gap_us / 1000).unwrap_or(u32::MAX),
                arg1: attempts,
            }),
        );
    }

    /// Periodic work (call often; it acts every [`POLL_INTERVAL_US`]): seal old partial
    /// blocks, time splits, RTC sync, hand blocks to the kernel, fdatasync once a second.
    pub fn poll(&mut self, now_us: u64, unix_us: i64) {
        if now_us < self.next_poll_us {
            return;
        }
        self.next_poll_us = now_us + POLL_INTERVAL_US;
        self.utc_offset_us = unix_us.wrapping_sub(now_us as i64);
        let anchor = RtcAnchor {
            unix_us,
            mono_us: now_us,
            valid: clock::anchor_now().valid,
        };
        self.recorder.poll(&mut self.sink, now_us, Some(anchor));
        self.after_recorder(now_us);
        self.rtc_sync(now_us, unix_us);
        if now_us >= self.next_sync_us {
            self.next_sync_us = now_us + SYNC_INTERVAL_US;
            self.sink.sync();
        } else {
            self.sink.flush();
        }
    }

    /// Stop event, last block, close (fdatasync) the file.
    pub fn stop(mut self, now_us: u64) -> CaptureStats {
        self.recorder.stop(&mut self.sink, now_us, StopReason::Hmi);
        self.sink.sync();
        self.stats.recorder_drops = self.recorder.dropped_total();
        self.stats.files = self.sink.files().to_vec();
        self.stats.clone()
    }
}

/// Device id of host captures: CRC-32 of `/etc/machine-id` (high half) and of the interface
/// name (low half), so each host+interface is its own "box" for session grouping.
pub fn host_device_id(iface: &str) -> u64 {
    let machine = std::fs::read("/etc/machine-id").unwrap_or_default();
    (u64::from(mb_log::CRC32.checksum(&machine)) << 32)
        | u64::from(mb_log::CRC32.checksum(iface.as_bytes()))
}

/// The file header of a host capture.
pub fn host_header(iface: &str, bitrate: u32) -> FileHeader {
    let mut version = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|p| p.parse().unwrap_or(0));
    let mut header = FileHeader {
        device_id: host_device_id(iface),
        firmware: FirmwareVersion {
            major: version.next().unwrap_or(0),
            minor: version.next().unwrap_or(0),
            patch: version.next().unwrap_or(0),
            build: 0,
        },
        ..FileHeader::default()
    };
    header.calibration.can_bitrate = bitrate;
    header
}

/// The config text stored in the header: how this capture was made.
pub fn host_config_text(iface: &str, filters: &str, timestamps: &str) -> Vec<u8> {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    format!(
        "# mb-host capture {} (host SocketCAN capture, not a box config file)\n\
         iface = {iface}\nfilter = {filters}\ntimestamps = {timestamps}\nhost = {}\n",
        env!("CARGO_PKG_VERSION"),
        host.trim()
    )
    .into_bytes()
}

/// Options of [`run`].
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub iface: String,
    pub setup: RecordingSetup,
    pub duration: Option<Duration>,
    pub timestamps: TimestampMode,
    pub rcvbuf: usize,
}

/// Why a capture or replay could not start or had to stop. Every variant names the interface
/// or file; the OS error is the `source()`.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Interface missing, down or not CAN at start (the message says which, and what to do).
    #[error("{0}")]
    Interface(String),
    /// The CAN socket could not be opened.
    #[error("opening CAN interface `{iface}`")]
    Open {
        iface: String,
        #[source]
        source: io::Error,
    },
    /// The recording could not be started in the output folder.
    #[error("starting a recording in {}", dir.display())]
    Start {
        dir: PathBuf,
        #[source]
        source: io::Error,
    },
    /// Writing the recording failed (the card-layout file is named).
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// Receiving from, or sending to, the interface failed.
    #[error("{action} `{iface}`")]
    Socket {
        /// `receiving on` or `sending on`.
        action: &'static str,
        iface: String,
        #[source]
        source: io::Error,
    },
    /// The filter entries do not fit the measurement box's CAN selection.
    #[error(transparent)]
    Filter(#[from] crate::filter::SelectionError),
    /// The replay input could not be loaded.
    #[error(transparent)]
    Discover(#[from] mb_rides::DiscoverError),
    /// The replay input holds no session, or several and none (or an unknown one) was chosen.
    #[error("{0}")]
    Session(String),
    /// SIGINT/SIGTERM handlers could not be installed.
    #[error("installing the signal handler")]
    Signal(#[source] io::Error),
}

fn is_interface_gone(e: &io::Error) -> bool {
    matches!(
        e.raw_os_error(),
        Some(nix::libc::ENETDOWN | nix::libc::ENODEV | nix::libc::ENXIO | nix::libc::ENETUNREACH)
    )
}

/// Capture until `stop` is set (SIGINT/SIGTERM) or the duration has passed.
pub fn run(opts: &RunOptions, stop: &Arc<AtomicBool>) -> Result<CaptureStats, CaptureError> {
    if let Some(msg) = iface_error(&opts.iface, iface_state(&opts.iface)) {
        return Err(CaptureError::Interface(msg));
    }
    let kernel_filters: Vec<(u32, u32)> = opts
        .setup
        .filters
        .iter()
        .map(IdFilter::kernel_filter)
        .collect();
    let open = || {
        Receiver::open(
            &opts.iface,
            &kernel_filters,
            opts.timestamps,
            opts.rcvbuf,
            Duration::from_micros(POLL_INTERVAL_US),
        )
    };
    let mut receiver = Some(open().map_err(|source| CaptureError::Open {
        iface: opts.iface.clone(),
        source,
    })?);
    let hardware = receiver.as_ref().is_some_and(Receiver::hardware_timestamps);
    let start = clock::anchor_now();
    let mut rec =
        Recording::start(&opts.setup, None, start).map_err(|source| CaptureError::Start {
            dir: opts.setup.dir.clone(),
            source,
        })?;
    rec.stats.hardware_timestamps = hardware;
    let deadline = opts
        .duration
        .map(|d| start.mono_us + u64::try_from(d.as_micros()).unwrap_or(u64::MAX));
    let mut hw_map = HwClockMapper::new();
    // Interface removed: the socket is gone, reopen it (since, attempts).
    let mut lost_at: Option<(u64, u32)> = None;
    // Interface down: the socket stays bound and receives again once it is up (since).
    let mut down_since: Option<u64> = None;
    let mut next_retry_us = 0;
    let mut next_offset_us = 0;
    let mut offset_ns = clock::realtime_offset_ns();
    // Record times never step back: file order is arrival order.
    let mut last_t_us = 0u64;
    let mut failure = None;
    while !stop.load(Ordering::Relaxed) {
        let now = clock::mono_us();
        if deadline.is_some_and(|d| now >= d) {
            break;
        }
        if now >= next_offset_us {
            next_offset_us = now + POLL_INTERVAL_US;
            offset_ns = clock::realtime_offset_ns();
            if let Some(since) = down_since {
                if iface_state(&opts.iface) == IfaceState::Up {
                    down_since = None;
                    let gap = now.saturating_sub(since);
                    rec.on_interface_back(now, gap, 0);
                    eprintln!(
                        "capture: `{}` is up again after {:.1} s",
                        opts.iface,
                        gap as f64 / 1e6
                    );
                }
            }
        }
        rec.poll(now, clock::realtime_us());
        if let Some(e) = rec.write_error() {
            failure = Some(e);
            break;
        }
        let Some(rx) = receiver.as_mut() else {
            // Interface gone: retry, keep polling (flush, RTC sync) meanwhile.
            if now >= next_retry_us {
                next_retry_us = now + RETRY_INTERVAL.as_micros() as u64;
                if let Some((since, attempts)) = lost_at.as_mut() {
                    *attempts += 1;
                    if iface_state(&opts.iface) == IfaceState::Up {
                        if let Ok(r) = open() {
                            receiver = Some(r);
                            let gap = now.saturating_sub(*since);
                            let n = *attempts;
                            lost_at = None;
                            rec.on_socket_reopened();
                            rec.on_interface_back(now, gap, n);
                            eprintln!(
                                "capture: `{}` is back after {:.1} s",
                                opts.iface,
                                gap as f64 / 1e6
                            );
                            continue;
                        }
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        match rx.recv() {
            Ok(Some(r)) => {
                let sw_mono = r.software_ns.map_or_else(clock::mono_us, |ns| {
                    clock::realtime_ns_to_mono_us_with(ns, offset_ns)
                });
                let t_us = match r.hardware_ns {
                    Some(hw) if hardware => hw_map.map(hw, sw_mono.saturating_mul(1000)) / 1000,
                    _ => sw_mono,
                }
                .max(last_t_us);
                last_t_us = t_us;
                // Frames queued before the link went down still arrive after the error.
                if let Some(since) = down_since {
                    if iface_state(&opts.iface) == IfaceState::Up {
                        down_since = None;
                        rec.on_interface_back(t_us, t_us.saturating_sub(since), 0);
                    }
                }
                rec.on_frame(t_us, &r);
            }
            Ok(None) => {}
            Err(e) if e.raw_os_error() == Some(nix::libc::ENETDOWN) => {
                // Reported once per down transition; the bound socket receives again after up.
                if down_since.is_none() {
                    eprintln!("capture: `{}` is down; waiting for it", opts.iface);
                    down_since = Some(now);
                    rec.on_interface_lost(now, nix::libc::ENETDOWN);
                }
            }
            Err(e) if is_interface_gone(&e) => {
                let errno = e.raw_os_error().unwrap_or(0);
                eprintln!(
                    "capture: `{}` lost ({e}); retrying every {} ms",
                    opts.iface,
                    RETRY_INTERVAL.as_millis()
                );
                receiver = None;
                down_since = None;
                lost_at = Some((now, 0));
                rec.on_interface_lost(now, errno);
            }
            Err(e) => {
                failure = Some(CaptureError::Socket {
                    action: "receiving on",
                    iface: opts.iface.clone(),
                    source: e,
                });
                break;
            }
        }
    }
    let stats = rec.stop(clock::mono_us());
    match failure {
        Some(f) => Err(f),
        None => Ok(stats),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::tests::temp_dir;
    use crate::socket::{self, CAN_EFF_FLAG, CAN_ERR_FLAG};
    use mb_log::{decode_all, RecordKind};

    fn setup(dir: &std::path::Path, filters: &str, split_bytes: u32) -> RecordingSetup {
        RecordingSetup {
            dir: dir.to_path_buf(),
            header: host_header("vcan0", 500_000),
            config_text: host_config_text("vcan0", filters, "software"),
            split: SplitPolicy {
                max_bytes: split_bytes,
                max_duration_us: 0,
            },
            filters: if filters.is_empty() {
                vec![]
            } else {
                filter::parse_list(filters).unwrap()
            },
        }
    }

    fn rx(can_id: u32, dlc: u8, byte: u8, drops: u32) -> Received {
        Received {
            frame: socket::frame(can_id, dlc, [byte; 8]),
            software_ns: None,
            hardware_ns: None,
            kernel_drops: drops,
        }
    }

    fn all_records(paths: &[PathBuf]) -> Vec<Record> {
        let mut out = vec![];
        for p in paths {
            let log = decode_all(&std::fs::read(p).unwrap());
            assert!(log.issues.is_empty(), "{}: {:?}", p.display(), log.issues);
            for f in &log.files {
                out.extend(f.records.iter().copied());
            }
        }
        out
    }

    #[test]
    fn frames_events_and_drops_reach_the_file() {
        let (_tmp, dir) = temp_dir("basic");
        let start = RtcAnchor {
            unix_us: 1_760_000_000_000_000,
            mono_us: 5_000_000,
            valid: true,
        };
        let mut rec = Recording::start(&setup(&dir, "", 64 << 20), None, start).unwrap();
        let mut t = start.mono_us;
        for i in 0..1000u32 {
            t += 150;
            rec.on_frame(t, &rx(0x100 + (i % 5), (i % 9) as u8, i as u8, 0));
            rec.poll(t, start.unix_us + (t - start.mono_us) as i64);
        }
        // The kernel dropped 7 frames before the next one arrived.
        rec.on_frame(t + 10, &rx(0x1234_5678 | CAN_EFF_FLAG, 8, 0xEE, 7));
        rec.on_frame(t + 20, &rx(CAN_ERR_FLAG | 0x4, 8, 0x11, 7));
        rec.on_frame(t + 30, &rx(0x7FF, 2, 0x22, 9));
        let stats = rec.stop(t + 40);
        assert_eq!(stats.frames_received, 1003);
        assert_eq!(stats.kernel_drops, 9);
        assert_eq!(stats.error_frames, 1);
        assert_eq!(stats.files, vec![sink::split_path(&dir, 1, 0)]);
        let records = all_records(&stats.files);
        let cans: Vec<_> = records
            .iter()
            .filter_map(|r| match r.kind {
                RecordKind::Can(c) => Some((r.t_us, c)),
                _ => None,
            })
            .collect();
        assert_eq!(cans.len(), 1003);
        for (i, (t_us, c)) in cans.iter().take(1000).enumerate() {
            assert_eq!(*t_us, start.mono_us + 150 * (i as u64 + 1));
            assert_eq!(c.id, 0x100 + (i as u32 % 5));
            assert_eq!(c.dlc, (i % 9) as u8);
            assert!(c.data().iter().all(|&b| b == i as u8));
        }
        assert!(cans[1000].1.extended && cans[1000].1.id == 0x1234_5678);
        assert!(cans[1001].1.error && cans[1001].1.id == 0x4);
        let drops: Vec<_> = records
            .iter()
            .filter_map(|r| match r.kind {
                RecordKind::Dropped(d) => Some(d),
                _ => None,
            })
            .collect();
        assert_eq!(
            drops,
            vec![
                Dropped {
                    since_last: 7,
                    total: 7
                },
                Dropped {
                    since_last: 2,
                    total: 9
                }
            ]
        );
        let events: Vec<_> = records
            .iter()
            .filter_map(|r| match r.kind {
                RecordKind::Event(e) => Some(e.code),
                _ => None,
            })
            .collect();
        assert_eq!(
            events,
            vec![
                EventCode::RecordingStart,
                EventCode::Other(host_event::CAN_ERROR),
                EventCode::RecordingStop
            ]
        );
        let syncs = records
            .iter()
            .filter(|r| matches!(r.kind, RecordKind::RtcSync(_)))
            .count();
        // 150 ms of frames: the one at file start (next due 1 s later).
        assert_eq!(syncs, 1);
    }

    #[test]
    fn splits_by_size_and_every_split_has_an_rtc_sync() {
        let (_tmp, dir) = temp_dir("split");
        let start = RtcAnchor {
            unix_us: 1_760_000_000_000_000,
            mono_us: 1_000,
            valid: true,
        };
        // The recorder's minimum split is 4 blocks; 8 KiB = 16 blocks per file.
        let mut rec = Recording::start(&setup(&dir, "", 8192), None, start).unwrap();
        let mut t = start.mono_us;
        for i in 0..2000u32 {
            t += 200;
            rec.on_frame(t, &rx(0x200, 8, i as u8, 0));
            rec.poll(t, start.unix_us + (t - start.mono_us) as i64);
        }
        let stats = rec.stop(t);
        assert!(stats.files.len() >= 5, "{} files", stats.files.len());
        for (split, path) in stats.files.iter().enumerate() {
            assert_eq!(path, &sink::split_path(&dir, 1, split as u32));
            assert!(std::fs::metadata(path).unwrap().len() <= 8192);
            let log = decode_all(&std::fs::read(path).unwrap());
            let f = &log.files[0];
            assert_eq!(f.header.as_ref().unwrap().split, split as u32);
            assert!(
                f.records
                    .iter()
                    .any(|r| matches!(r.kind, RecordKind::RtcSync(_))),
                "split {split} without RTC sync"
            );
        }
        let cans = all_records(&stats.files)
            .into_iter()
            .filter(|r| matches!(r.kind, RecordKind::Can(_)))
            .count();
        assert_eq!(cans, 2000, "nothing lost across splits");
    }

    #[test]
    fn filter_and_next_session() {
        let (_tmp, dir) = temp_dir("filter");
        let start = RtcAnchor {
            unix_us: 1_760_000_000_000_000,
            mono_us: 1_000,
            valid: true,
        };
        let s = setup(&dir, "100:7F0", 64 << 20);
        let first = Recording::start(&s, None, start).unwrap().stop(2_000);
        let mut rec = Recording::start(&s, None, start).unwrap();
        for id in [0x100, 0x10F, 0x110, 0x200] {
            rec.on_frame(3_000, &rx(id, 1, 0, 0));
        }
        let stats = rec.stop(4_000);
        assert_eq!(first.files, vec![sink::split_path(&dir, 1, 0)]);
        assert_eq!(stats.files, vec![sink::split_path(&dir, 2, 0)]);
        assert_eq!((stats.frames_logged, stats.frames_filtered), (2, 2));
    }

    #[test]
    fn interface_gap_events() {
        let (_tmp, dir) = temp_dir("gap");
        let start = RtcAnchor {
            unix_us: 1_760_000_000_000_000,
            mono_us: 1_000,
            valid: true,
        };
        let mut rec = Recording::start(&setup(&dir, "", 64 << 20), None, start).unwrap();
        rec.on_frame(2_000, &rx(0x1, 0, 0, 3));
        rec.on_interface_lost(3_000, nix::libc::ENODEV);
        // New socket: counter restarts at 0, a later 1 is one new drop.
        rec.on_socket_reopened();
        rec.on_interface_back(2_503_000, 2_500_000, 12);
        rec.on_frame(2_504_000, &rx(0x1, 0, 0, 1));
        let stats = rec.stop(2_505_000);
        assert_eq!(stats.kernel_drops, 4);
        assert_eq!(stats.interface_gaps, 1);
        let events: Vec<_> = all_records(&stats.files)
            .into_iter()
            .filter_map(|r| match r.kind {
                RecordKind::Event(e) if matches!(e.code, EventCode::Other(_)) => Some(e),
                _ => None,
            })
            .collect();
        assert_eq!(events.len(), 2);
        assert_eq!(events[0].code, EventCode::Other(host_event::INTERFACE_LOST));
        assert_eq!(events[0].arg0, nix::libc::ENODEV as u32);
        assert_eq!(events[1].code, EventCode::Other(host_event::INTERFACE_BACK));
        assert_eq!((events[1].arg0, events[1].arg1), (2500, 12));
    }
}
