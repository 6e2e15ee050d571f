//! Consumer side: the SD writer, a sans-io state machine over `embedded-sdmmc`
//! 0.10, generic over its `BlockDevice`.
//!
//! [`Logger::poll`] does a bounded amount of work per call (one mount attempt,
//! or one file open/close, or one 512-byte block write, or one flush) and is
//! given the monotonic time. The card layout is CANedge-style:
//!
//! ```text
//! /MBCONFIG.TXT              optional config (see `config`)
//! /00000001/00000001.MBL     session 1, split 0 (first file)
//! /00000001/00000002.MBL     session 1, split 1
//! /00000002/00000001.MBL     session 2 ...
//! ```
//!
//! Session folders and split files are 8 decimal digits (8.3 names, no long
//! names needed); a new session is the highest folder number on the card + 1.
//!
//! Durability: embedded-sdmmc writes each full block straight to the card and
//! allocates clusters in the FAT as the file grows, but the file size reaches
//! the directory entry only on flush/close. The logger flushes every
//! [`FLUSH_INTERVAL_US`] while data was written, so after a power cut the
//! directory entry covers everything written up to the last flush (at most
//! 0.5 s old); the blocks after it sit in clusters that `fsck.fat` reports as
//! a file-size/cluster-chain mismatch (the documented damage class).
//!
//! Errors: a full card closes the file cleanly and reports `Full`; any device
//! error drops all handles, reports `WriteError` (or `Absent` when even the
//! mount fails) and retries with exponential backoff while acquisition keeps
//! filling the queue; the block that failed is kept and written first after
//! the file is reopened (append).

use crate::config::{self, Config, ConfigError, CONFIG_FILE_NAME, MAX_CONFIG_BYTES};
use crate::queue::{BlockSource, BlockTag, QueuedBlock};
use embedded_sdmmc::{
    BlockDevice, Error as FsError, Mode, RawDirectory, RawFile, RawVolume, TimeSource, VolumeIdx,
    VolumeManager,
};
use heapless::String;

/// Flush the open file at most this often (only when something was written).
pub const FLUSH_INTERVAL_US: u64 = 500_000;
/// First retry after a card error; doubles per failure up to [`RETRY_MAX_US`].
pub const RETRY_MIN_US: u64 = 100_000;
pub const RETRY_MAX_US: u64 = 5_000_000;

/// The card counts as full when less than this is free (per FSInfo at mount,
/// minus what was written). Stopping early keeps clear of the last clusters,
/// where embedded-sdmmc 0.10 underflows its free-cluster counter (a panic with
/// overflow checks) and reports an allocation that succeeded as failed.
pub const FULL_RESERVE_BYTES: u64 = 256 * 1024;

/// File extension of log files.
pub const LOG_EXTENSION: &str = "MBL";

type Vm<D, T> = VolumeManager<D, T, 2, 1, 1>;

/// State of the card as the bus reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CardStatus {
    /// Not mounted yet, or the card does not answer.
    Absent,
    Ready,
    Full,
    WriteError,
    /// No MBR with a FAT16/FAT32 partition.
    Unsupported,
}

/// What the logger did in one poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    Idle,
    Mounted,
    MountFailed,
    Opened {
        session: u32,
        split: u32,
    },
    Wrote,
    Flushed,
    Closed,
    Failed,
    /// Card full: blocks discarded.
    Discarded,
}

/// The config file's result, picked up once by the acquisition side.
#[derive(Debug, Clone)]
pub struct ConfigLoad {
    /// `Ok(None)`: no config file on the card (defaults, no error).
    pub result: Result<Option<Config>, ConfigError>,
    pub text: heapless::Vec<u8, MAX_CONFIG_BYTES>,
}

/// Counters for status and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoggerStats {
    pub blocks_written: u64,
    pub flushes: u64,
    /// Blocks thrown away: card full, or written after the last flush before a card error.
    pub blocks_lost: u64,
    pub errors: u32,
    pub mounts: u32,
}

#[derive(Debug, Clone, Copy)]
struct OpenFile {
    session: u32,
    split: u32,
    dir: RawDirectory,
    file: RawFile,
    dirty: bool,
    last_flush_us: u64,
    blocks_since_flush: u64,
}

/// The SD writer. `T` is the FAT timestamp source.
pub struct Logger<D: BlockDevice, T: TimeSource> {
    vm: Option<Vm<D, T>>,
    volume: Option<(RawVolume, RawDirectory)>,
    open: Option<OpenFile>,
    /// File to reopen after a card error (session, split).
    resume: Option<(u32, u32)>,
    retry_block: Option<QueuedBlock>,
    card: CardStatus,
    retry_at_us: u64,
    backoff_us: u64,
    highest_session: Option<u32>,
    free_bytes: u64,
    /// FSInfo had a free count (else only DiskFull tells).
    free_known: bool,
    cluster_bytes: u32,
    config: Option<ConfigLoad>,
    stats: LoggerStats,
    /// Start of the last poll that touched the card (its duration is known at the next poll).
    card_op_started_us: Option<u64>,
    longest_op_us: u64,
}

impl<D: BlockDevice, T: TimeSource> Logger<D, T> {
    /// `clock` stamps directory entries: the board passes a `TimeSource` that
    /// reads the RTC; tests pass `&FatClock`.
    pub fn new(device: D, clock: T) -> Self {
        Logger {
            vm: Some(VolumeManager::new_with_limits(device, clock, 5000)),
            volume: None,
            open: None,
            resume: None,
            retry_block: None,
            card: CardStatus::Absent,
            retry_at_us: 0,
            backoff_us: RETRY_MIN_US,
            highest_session: None,
            free_bytes: 0,
            free_known: false,
            cluster_bytes: 0,
            config: None,
            stats: LoggerStats::default(),
            card_op_started_us: None,
            longest_op_us: 0,
        }
    }

    pub fn card(&self) -> CardStatus {
        self.card
    }

    pub fn stats(&self) -> LoggerStats {
        self.stats
    }

    /// The session number a new recording gets (None until the card is mounted).
    pub fn next_session(&self) -> Option<u32> {
        self.volume?;
        Some(self.highest_session.unwrap_or(0).saturating_add(1))
    }

    /// Session and split of the open file.
    pub fn open_file(&self) -> Option<(u32, u32)> {
        self.open.map(|f| (f.session, f.split)).or(self.resume)
    }

    /// Free space on the card, bytes (from FSInfo at mount, minus what was written).
    pub fn free_bytes(&self) -> u64 {
        self.free_bytes
    }

    /// The config file result, once after each mount.
    pub fn take_config(&mut self) -> Option<ConfigLoad> {
        self.config.take()
    }

    /// Give the device back (tests: inspect the card after a run).
    pub fn into_device(mut self) -> Option<D> {
        self.vm.take().map(|vm| vm.free().0)
    }

    /// Longest card operation (one poll that wrote, flushed, opened or
    /// mounted), measured from its start to the next poll: the worst stall seen.
    pub fn longest_write_us(&self) -> u64 {
        self.longest_op_us
    }

    /// The snapshot the acquisition side needs (`stalled_for_us` is the board's:
    /// only it can see a write that has not returned yet).
    pub fn view(&self) -> crate::acquisition::LoggerView {
        crate::acquisition::LoggerView {
            card: self.card,
            next_session: self.next_session(),
            free_bytes: self.free_bytes,
            stalled_for_us: 0,
            longest_write_us: self.longest_op_us,
        }
    }

    /// Do one bounded step of work.
    pub fn poll(&mut self, now_us: u64, queue: &mut impl BlockSource) -> Step {
        if let Some(started) = self.card_op_started_us.take() {
            self.longest_op_us = self.longest_op_us.max(now_us.saturating_sub(started));
        }
        let step = self.step(now_us, queue);
        if !matches!(step, Step::Idle | Step::Discarded) {
            self.card_op_started_us = Some(now_us);
        }
        step
    }

    fn step(&mut self, now_us: u64, queue: &mut impl BlockSource) -> Step {
        match self.card {
            CardStatus::Full => {
                // Nothing can be written: keep the queue from blocking acquisition.
                if queue.pop().is_some() {
                    self.stats.blocks_lost += 1;
                    return Step::Discarded;
                }
                // Look again now and then: the card may have been swapped or emptied.
                if now_us < self.retry_at_us {
                    return Step::Idle;
                }
                self.drop_handles();
                return match self.mount() {
                    Ok(()) if !self.nearly_full() => {
                        self.card = CardStatus::Ready;
                        Step::Mounted
                    }
                    Ok(()) | Err(_) => {
                        self.drop_handles();
                        self.card = CardStatus::Full;
                        self.retry_at_us = now_us.saturating_add(RETRY_MAX_US);
                        Step::MountFailed
                    }
                };
            }
            CardStatus::Absent | CardStatus::WriteError | CardStatus::Unsupported => {
                if now_us < self.retry_at_us {
                    return Step::Idle;
                }
                return match self.mount() {
                    Ok(()) => {
                        self.backoff_us = RETRY_MIN_US;
                        self.card = CardStatus::Ready;
                        Step::Mounted
                    }
                    Err(status) => {
                        self.fail(now_us, status);
                        Step::MountFailed
                    }
                };
            }
            CardStatus::Ready => {}
        }
        // Reopen the file a card error interrupted.
        if self.open.is_none() {
            if let Some((session, split)) = self.resume {
                return match self.open_log(session, split, now_us) {
                    Ok(()) => {
                        self.resume = None;
                        Step::Opened { session, split }
                    }
                    Err(e) => self.on_error(now_us, e),
                };
            }
        }
        if let Some(block) = self.retry_block.take() {
            return self.write_block(now_us, block);
        }
        if let Some(f) = self.open {
            if f.dirty && now_us.saturating_sub(f.last_flush_us) >= FLUSH_INTERVAL_US {
                return self.flush(now_us);
            }
        }
        let Some(item) = queue.pop() else {
            return Step::Idle;
        };
        match item.tag {
            BlockTag::FileStart { session, split } => {
                if self.open.is_some() {
                    if let Err(e) = self.close() {
                        self.retry_block = Some(item);
                        return self.on_error(now_us, e);
                    }
                }
                self.highest_session =
                    Some(self.highest_session.map_or(session, |h| h.max(session)));
                if let Err(e) = self.open_log(session, split, now_us) {
                    self.resume = Some((session, split));
                    self.retry_block = Some(item);
                    return self.on_error(now_us, e);
                }
                self.retry_block = Some(item);
                Step::Opened { session, split }
            }
            BlockTag::Body => self.write_block(now_us, item),
            BlockTag::FileEnd => match self.close() {
                Ok(()) => Step::Closed,
                Err(e) => self.on_error(now_us, e),
            },
        }
    }

    fn write_block(&mut self, now_us: u64, item: QueuedBlock) -> Step {
        let (Some(vm), Some(mut f)) = (self.vm.as_ref(), self.open) else {
            // A block for a file that never opened (stopped before the card came back).
            self.stats.blocks_lost += 1;
            return Step::Idle;
        };
        if self.nearly_full() {
            return self.full(now_us);
        }
        match vm.write(f.file, &item.data) {
            Ok(()) => {
                f.dirty = true;
                f.blocks_since_flush += 1;
                self.open = Some(f);
                self.stats.blocks_written += 1;
                self.free_bytes = self.free_bytes.saturating_sub(item.data.len() as u64);
                Step::Wrote
            }
            Err(FsError::DiskFull) | Err(FsError::NotEnoughSpace) => {
                // Close what is there so it stays readable.
                self.free_bytes = 0;
                self.full(now_us)
            }
            Err(e) => {
                self.retry_block = Some(item);
                self.on_error(now_us, e)
            }
        }
    }

    fn flush(&mut self, now_us: u64) -> Step {
        let (Some(vm), Some(mut f)) = (self.vm.as_ref(), self.open) else {
            return Step::Idle;
        };
        match vm.flush_file(f.file) {
            Ok(()) => {
                f.dirty = false;
                f.last_flush_us = now_us;
                f.blocks_since_flush = 0;
                self.open = Some(f);
                self.stats.flushes += 1;
                Step::Flushed
            }
            Err(e) => self.on_error(now_us, e),
        }
    }

    fn close(&mut self) -> Result<(), FsError<D::Error>> {
        let Some(f) = self.open.take() else {
            return Ok(());
        };
        let Some(vm) = self.vm.as_ref() else {
            return Ok(());
        };
        let closed = vm.close_file(f.file);
        let _ = vm.close_dir(f.dir);
        if closed.is_err() {
            // Handles are gone either way; the caller resumes this file after the retry.
            self.resume = Some((f.session, f.split));
            self.stats.blocks_lost += f.blocks_since_flush;
        } else {
            self.stats.flushes += 1;
        }
        closed
    }

    fn on_error(&mut self, now_us: u64, _e: FsError<D::Error>) -> Step {
        if let Some(f) = self.open.take() {
            // Written since the last flush: on the card, but beyond the file's recorded size.
            self.stats.blocks_lost += f.blocks_since_flush;
            self.resume = Some((f.session, f.split));
        }
        self.fail(now_us, CardStatus::WriteError);
        Step::Failed
    }

    /// Drop every handle (free and rebuild the volume manager) and schedule a retry.
    fn fail(&mut self, now_us: u64, status: CardStatus) {
        self.stats.errors = self.stats.errors.saturating_add(1);
        self.drop_handles();
        self.card = status;
        self.retry_at_us = now_us.saturating_add(self.backoff_us);
        self.backoff_us = (self.backoff_us * 2).min(RETRY_MAX_US);
    }

    /// Forget every open handle: free the volume manager and build a new one.
    fn drop_handles(&mut self) {
        self.volume = None;
        self.open = None;
        if let Some(vm) = self.vm.take() {
            let (dev, clock) = vm.free();
            self.vm = Some(VolumeManager::new_with_limits(dev, clock, 5000));
        }
    }

    fn nearly_full(&self) -> bool {
        self.free_known && self.free_bytes < FULL_RESERVE_BYTES
    }

    fn full(&mut self, now_us: u64) -> Step {
        self.stats.blocks_lost += 1;
        let _ = self.close();
        self.card = CardStatus::Full;
        self.retry_at_us = now_us.saturating_add(RETRY_MAX_US);
        Step::Failed
    }

    fn mount(&mut self) -> Result<(), CardStatus> {
        let vm = self.vm.as_ref().ok_or(CardStatus::Absent)?;
        let volume = vm.open_raw_volume(VolumeIdx(0)).map_err(|e| match e {
            FsError::DeviceError(_) => CardStatus::Absent,
            _ => CardStatus::Unsupported,
        })?;
        let root = vm
            .open_root_dir(volume)
            .map_err(|_| CardStatus::Unsupported)?;
        let mut highest: Option<u32> = None;
        let scan = vm.iterate_dir(root, |entry| {
            if entry.attributes.is_directory() && entry.name.extension().is_empty() {
                if let Some(n) = parse_counter(entry.name.base_name()) {
                    highest = Some(highest.map_or(n, |h| h.max(n)));
                }
            }
            core::ops::ControlFlow::Continue(())
        });
        if scan.is_err() {
            let _ = vm.close_dir(root);
            let _ = vm.close_volume(volume);
            return Err(CardStatus::Absent);
        }
        self.highest_session = match (self.highest_session, highest) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        self.config = Some(read_config(vm, root));
        let info = vm.device(|d| fsinfo_free_bytes(d));
        self.free_known = info.is_some();
        let (free, cluster) = info.unwrap_or((0, 0));
        self.free_bytes = free;
        self.cluster_bytes = cluster;
        self.volume = Some((volume, root));
        self.stats.mounts += 1;
        Ok(())
    }

    fn open_log(&mut self, session: u32, split: u32, now_us: u64) -> Result<(), FsError<D::Error>> {
        let vm = self.vm.as_ref().ok_or(FsError::NotFound)?;
        let (_, root) = self.volume.ok_or(FsError::NotFound)?;
        let dir_name = counter_name(session, None);
        match vm.make_dir_in_dir(root, dir_name.as_str()) {
            Ok(()) | Err(FsError::DirAlreadyExists) => {}
            Err(e) => return Err(e),
        }
        let dir = vm.open_dir(root, dir_name.as_str())?;
        let file_name = counter_name(split.saturating_add(1), Some(LOG_EXTENSION));
        let file = match vm.open_file_in_dir(dir, file_name.as_str(), Mode::ReadWriteCreateOrAppend)
        {
            Ok(f) => f,
            Err(e) => {
                let _ = vm.close_dir(dir);
                return Err(e);
            }
        };
        self.open = Some(OpenFile {
            session,
            split,
            dir,
            file,
            dirty: false,
            last_flush_us: now_us,
            blocks_since_flush: 0,
        });
        Ok(())
    }
}

/// `NNNNNNNN` or `NNNNNNNN.EXT` for a counter (saturates at 99 999 999).
pub fn counter_name(n: u32, ext: Option<&str>) -> String<12> {
    use core::fmt::Write;
    let mut s = String::new();
    let _ = write!(s, "{:08}", n.min(99_999_999));
    if let Some(e) = ext {
        let _ = write!(s, ".{e}");
    }
    s
}

fn parse_counter(base: &[u8]) -> Option<u32> {
    if base.len() != 8 || !base.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(base).ok()?.parse().ok()
}

fn read_config<D: BlockDevice, T: TimeSource>(vm: &Vm<D, T>, root: RawDirectory) -> ConfigLoad {
    let mut text = heapless::Vec::new();
    let file = match vm.open_file_in_dir(root, CONFIG_FILE_NAME, Mode::ReadOnly) {
        Ok(f) => f,
        Err(_) => {
            return ConfigLoad {
                result: Ok(None),
                text,
            }
        }
    };
    let mut buf = [0u8; 128];
    let mut too_large = false;
    loop {
        match vm.read(file, &mut buf) {
            Ok(0) => break,
            Ok(n) => {
                if text.extend_from_slice(buf.get(..n).unwrap_or(&[])).is_err() {
                    too_large = true;
                    break;
                }
            }
            Err(_) => break,
        }
    }
    let _ = vm.close_file(file);
    let result = if too_large {
        Err(ConfigError {
            line: 0,
            key: String::new(),
            kind: config::ConfigErrorKind::TooLarge,
        })
    } else {
        config::parse(&text).map(Some)
    };
    ConfigLoad { result, text }
}

/// Free space from the FAT32 FSInfo sector of partition 1: (bytes, cluster bytes).
/// `None` when the card has no such sector or the count is unknown (0xFFFFFFFF).
fn fsinfo_free_bytes<D: BlockDevice>(dev: &mut D) -> Option<(u64, u32)> {
    use embedded_sdmmc::{Block, BlockIdx};
    let mut b = [Block::new()];
    dev.read(&mut b, BlockIdx(0)).ok()?;
    let mbr = &b[0].contents;
    let lba = u32::from_le_bytes(mbr.get(454..458)?.try_into().ok()?);
    dev.read(&mut b, BlockIdx(lba)).ok()?;
    let bpb = &b[0].contents;
    let bytes_per_sector = u16::from_le_bytes(bpb.get(11..13)?.try_into().ok()?);
    let sectors_per_cluster = *bpb.get(13)?;
    let fsinfo = u16::from_le_bytes(bpb.get(48..50)?.try_into().ok()?);
    let cluster = u32::from(bytes_per_sector) * u32::from(sectors_per_cluster);
    if fsinfo == 0 || fsinfo == 0xFFFF || cluster == 0 {
        return None;
    }
    dev.read(&mut b, BlockIdx(lba + u32::from(fsinfo))).ok()?;
    let info = &b[0].contents;
    if info.get(484..488)? != b"rrAa" {
        return None;
    }
    let free = u32::from_le_bytes(info.get(488..492)?.try_into().ok()?);
    if free == u32::MAX {
        return None;
    }
    Some((u64::from(free) * u64::from(cluster), cluster))
}
