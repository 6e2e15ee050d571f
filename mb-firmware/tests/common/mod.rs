//! Host rig for the SD tests: a FAT32 card image made by `mkfs.fat`, a
//! file-backed `BlockDevice` with a simulated clock (write cost, stalls, power
//! cut), a synthetic full-load workload and the simulation loop.
#![allow(dead_code)]

use embedded_sdmmc::{Block, BlockCount, BlockDevice, BlockIdx, Mode, VolumeIdx, VolumeManager};
use mb_firmware::acquisition::{Acquisition, LoggerView};
use mb_firmware::engine::TriggerWheel;
use mb_firmware::imu::{ImuSample as ImuInput, G};
use mb_firmware::logger::{Logger, Step};
use mb_firmware::queue::{BlockSource, QueuedBlock, QUEUE_BLOCKS};
use mb_firmware::time::{FatClock, UtcClock};
use mb_log::{CanFrame, Direction, FileHeader, FirmwareVersion};
use std::cell::{Cell, RefCell};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::rc::Rc;

/// Partition start on the simulated card (1 MiB, as SD cards are formatted).
pub const PART_START: u32 = 2048;
/// FAT32 with 32 KiB clusters needs >= 65525 clusters: 2200 MiB (sparse file).
pub const PART_KIB: u64 = 2200 * 1024;

// ---------------------------------------------------------------- tools

fn tool(name: &str) -> Option<PathBuf> {
    for dir in ["/usr/sbin", "/sbin", "/usr/bin", "/bin"] {
        let p = Path::new(dir).join(name);
        if p.exists() {
            return Some(p);
        }
    }
    None
}

/// dosfstools present? In CI (env CI set) a missing tool fails the test.
pub fn dosfstools() -> bool {
    let ok = tool("mkfs.fat").is_some() && tool("fsck.fat").is_some();
    if !ok {
        if std::env::var_os("CI").is_some() {
            panic!("mkfs.fat/fsck.fat not found (apt-get install dosfstools)");
        }
        eprintln!("SKIPPED: mkfs.fat/fsck.fat not found (apt-get install dosfstools)");
    }
    ok
}

/// A card image file in its own temporary folder, removed when this is dropped. Derefs to the
/// image's path.
pub struct CardImage {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for CardImage {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for CardImage {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

/// A fresh FAT32 partition image (32 KiB clusters) for one test.
pub fn make_partition(name: &str) -> CardImage {
    make_partition_with(name, PART_KIB, 64)
}

/// A FAT32 image of `kib` KiB with `sectors_per_cluster` (FAT32 needs at least
/// 65 525 clusters: 33 MiB with 1-sector clusters).
pub fn make_partition_with(name: &str, kib: u64, sectors_per_cluster: u32) -> CardImage {
    let dir = tempfile::Builder::new()
        .prefix(&format!("mb-firmware-card-{name}-"))
        .tempdir()
        .unwrap();
    let path = dir.path().join(format!("{name}.img"));
    let out = Command::new(tool("mkfs.fat").unwrap())
        .args(["-F", "32", "-h", "2048", "-n", "MBCARD", "-s"])
        .arg(sectors_per_cluster.to_string())
        .arg("-C")
        .arg(&path)
        .arg(kib.to_string())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "mkfs.fat: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    CardImage { _dir: dir, path }
}

/// `fsck.fat -n` on the partition: (exit code, output).
pub fn fsck(path: &Path) -> (i32, String) {
    let out = Command::new(tool("fsck.fat").unwrap())
        .arg("-n")
        .arg(path)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

// ---------------------------------------------------------------- clock and card

#[derive(Clone, Default)]
pub struct SimClock(Rc<Cell<u64>>);

impl SimClock {
    pub fn now(&self) -> u64 {
        self.0.get()
    }
    pub fn advance(&self, us: u64) {
        self.0.set(self.0.get() + us);
    }
}

#[derive(Debug)]
pub struct CardError(pub &'static str);
impl std::fmt::Display for CardError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}
impl std::error::Error for CardError {}

/// An SD card: synthetic MBR (one FAT32 LBA partition at [`PART_START`]) over a
/// partition image file. Every access costs simulated time; writes may stall
/// (the card holds busy) or the card may die (power cut) at a given write.
/// Test handle on a card: counters, power cut and stall schedule.
#[derive(Default)]
pub struct CardControl {
    pub writes: Cell<u64>,
    /// Fail this write (1-based count) and every access after it.
    pub die_at_write: Cell<Option<u64>>,
    pub dead: Cell<bool>,
    /// Stall start times (simulated µs), each consumed by the first write at or after it.
    pub stalls: RefCell<Vec<u64>>,
    pub stall_us: Cell<u64>,
    pub stalls_done: Cell<u32>,
    pub longest_write_us: Cell<u64>,
}

pub struct FileCard {
    file: File,
    part_blocks: u32,
    pub clock: SimClock,
    pub write_cost_us: u64,
    pub read_cost_us: u64,
    pub ctl: Rc<CardControl>,
}

impl FileCard {
    pub fn open(path: &Path, clock: SimClock) -> Self {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .unwrap();
        let len = file.metadata().unwrap().len();
        FileCard {
            file,
            part_blocks: (len / 512) as u32,
            clock,
            write_cost_us: 300,
            read_cost_us: 200,
            ctl: Rc::new(CardControl {
                stall_us: Cell::new(250_000),
                ..CardControl::default()
            }),
        }
    }

    fn mbr(&self) -> [u8; 512] {
        let mut b = [0u8; 512];
        let e = &mut b[446..462];
        e[4] = 0x0C; // FAT32 LBA
        e[8..12].copy_from_slice(&PART_START.to_le_bytes());
        e[12..16].copy_from_slice(&self.part_blocks.to_le_bytes());
        b[510] = 0x55;
        b[511] = 0xAA;
        b
    }
}

impl BlockDevice for FileCard {
    type Error = CardError;

    fn read(&self, blocks: &mut [Block], start: BlockIdx) -> Result<(), CardError> {
        if self.ctl.dead.get() {
            return Err(CardError("card dead"));
        }
        for (i, b) in blocks.iter_mut().enumerate() {
            self.clock.advance(self.read_cost_us);
            let idx = start.0 + i as u32;
            if idx == 0 {
                b.contents = self.mbr();
            } else if idx < PART_START {
                b.contents = [0; 512];
            } else {
                let off = u64::from(idx - PART_START) * 512;
                self.file
                    .read_exact_at(&mut b.contents, off)
                    .map_err(|_| CardError("read past end"))?;
            }
        }
        Ok(())
    }

    fn write(&self, blocks: &[Block], start: BlockIdx) -> Result<(), CardError> {
        for (i, b) in blocks.iter().enumerate() {
            if self.ctl.dead.get() {
                return Err(CardError("card dead"));
            }
            let n = self.ctl.writes.get() + 1;
            if self.ctl.die_at_write.get().is_some_and(|d| n >= d) {
                self.ctl.dead.set(true);
                return Err(CardError("power cut"));
            }
            self.ctl.writes.set(n);
            let mut cost = self.write_cost_us;
            {
                let mut stalls = self.ctl.stalls.borrow_mut();
                if stalls.first().is_some_and(|&s| self.clock.now() >= s) {
                    stalls.remove(0);
                    cost += self.ctl.stall_us.get();
                    self.ctl.stalls_done.set(self.ctl.stalls_done.get() + 1);
                }
            }
            self.clock.advance(cost);
            self.ctl
                .longest_write_us
                .set(self.ctl.longest_write_us.get().max(cost));
            let idx = start.0 + i as u32;
            if idx >= PART_START {
                let off = u64::from(idx - PART_START) * 512;
                self.file
                    .write_all_at(&b.contents, off)
                    .map_err(|_| CardError("write past end"))?;
            }
        }
        Ok(())
    }

    fn num_blocks(&self) -> Result<BlockCount, CardError> {
        Ok(BlockCount(PART_START + self.part_blocks))
    }
}

/// Reads every `.MBL` file (sorted by session/split) through a fresh volume manager.
pub fn read_logs(path: &Path) -> Vec<(String, Vec<u8>)> {
    let card = FileCard::open(path, SimClock::default());
    let vm: VolumeManager<_, _, 4, 4, 1> = VolumeManager::new_with_limits(card, FatClock::new(), 1);
    let vol = vm.open_raw_volume(VolumeIdx(0)).unwrap();
    let root = vm.open_root_dir(vol).unwrap();
    let mut sessions = Vec::new();
    vm.iterate_dir(root, |e| {
        if e.attributes.is_directory()
            && e.name.base_name().iter().all(u8::is_ascii_digit)
            && e.name.base_name().len() == 8
        {
            sessions.push(String::from_utf8_lossy(e.name.base_name()).to_string());
        }
        core::ops::ControlFlow::Continue(())
    })
    .unwrap();
    sessions.sort();
    let mut out = Vec::new();
    for s in sessions {
        let dir = vm.open_dir(root, s.as_str()).unwrap();
        let mut files = Vec::new();
        vm.iterate_dir(dir, |e| {
            if e.name.extension() == b"MBL" {
                files.push(format!(
                    "{}.MBL",
                    String::from_utf8_lossy(e.name.base_name())
                ));
            }
            core::ops::ControlFlow::Continue(())
        })
        .unwrap();
        files.sort();
        for f in files {
            let h = vm
                .open_file_in_dir(dir, f.as_str(), Mode::ReadOnly)
                .unwrap();
            let mut data = Vec::new();
            let mut buf = [0u8; 4096];
            loop {
                let n = vm.read(h, &mut buf).unwrap();
                if n == 0 {
                    break;
                }
                data.extend_from_slice(&buf[..n]);
            }
            vm.close_file(h).unwrap();
            out.push((format!("/{s}/{f}"), data));
        }
        vm.close_dir(dir).unwrap();
    }
    out
}

/// The same files read with `fatfs`, a FAT implementation independent of
/// embedded-sdmmc (names and bytes must agree).
pub fn read_logs_fatfs(path: &Path) -> Vec<(String, Vec<u8>)> {
    use std::io::Read;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .unwrap();
    let fs = fatfs::FileSystem::new(file, fatfs::FsOptions::new()).unwrap();
    let root = fs.root_dir();
    let mut out = Vec::new();
    let mut sessions: Vec<String> = root
        .iter()
        .map(|e| e.unwrap())
        .filter(|e| {
            e.is_dir()
                && e.file_name().len() == 8
                && e.file_name().bytes().all(|b| b.is_ascii_digit())
        })
        .map(|e| e.file_name())
        .collect();
    sessions.sort();
    for s in sessions {
        let dir = root.open_dir(&s).unwrap();
        let mut files: Vec<String> = dir
            .iter()
            .map(|e| e.unwrap())
            .filter(|e| e.is_file() && e.file_name().ends_with(".MBL"))
            .map(|e| e.file_name())
            .collect();
        files.sort();
        for f in files {
            let mut data = Vec::new();
            dir.open_file(&f).unwrap().read_to_end(&mut data).unwrap();
            out.push((format!("/{s}/{f}"), data));
        }
    }
    out
}

/// Write a file into the root directory of the card (e.g. the config).
pub fn put_root_file(path: &Path, name: &str, content: &[u8]) {
    let card = FileCard::open(path, SimClock::default());
    let vm: VolumeManager<_, _, 4, 4, 1> = VolumeManager::new_with_limits(card, FatClock::new(), 1);
    let vol = vm.open_raw_volume(VolumeIdx(0)).unwrap();
    let root = vm.open_root_dir(vol).unwrap();
    let f = vm
        .open_file_in_dir(root, name, Mode::ReadWriteCreateOrTruncate)
        .unwrap();
    vm.write(f, content).unwrap();
    vm.close_file(f).unwrap();
    vm.close_dir(root).unwrap();
    vm.close_volume(vol).unwrap();
}

// ---------------------------------------------------------------- workload

/// Synthetic full load: CAN frames back to back at 500 kbit/s (no bit stuffing,
/// the densest case), engine at `rpm` (24-1 wheel, injection every other
/// revolution, spark 10 deg BTDC), IMU at 200 Hz, battery ADC every 10 ms.
pub struct Workload {
    pub can_next_us: f64,
    pub can_seq: u64,
    /// DLC of the frames (None: cycle through 0..=8).
    pub dlc: Option<u8>,
    /// Extended ids numbered by sequence, so every frame is unique.
    pub unique_ext_ids: bool,
    pub tooth_k: u64,
    pub rpm: f64,
    pub engine: bool,
    pub imu_next_us: u64,
    pub imu: bool,
    pub battery_next_us: u64,
    pub inj_open: bool,
    pub spark_pending: Option<u64>,
    /// Frames fed, in order (only while collecting).
    pub fed_can: Vec<CanFrame>,
    pub imu_fed: u64,
    pub start_us: u64,
}

impl Workload {
    pub fn new(start_us: u64) -> Self {
        Workload {
            can_next_us: start_us as f64,
            can_seq: 0,
            dlc: None,
            unique_ext_ids: false,
            tooth_k: 0,
            rpm: 9000.0,
            engine: true,
            imu_next_us: start_us,
            imu: true,
            battery_next_us: start_us,
            inj_open: false,
            spark_pending: None,
            fed_can: Vec::new(),
            imu_fed: 0,
            start_us,
        }
    }

    fn next_frame(&mut self) -> (CanFrame, f64) {
        let dlc = self.dlc.unwrap_or((self.can_seq % 9) as u8);
        // Ids 0x400..0x7FE: clear of the scooter's own messages (0x101..0x310).
        let id = 0x400 + (self.can_seq % 0x3FF) as u32;
        let mut data = [0u8; 8];
        data.copy_from_slice(&self.can_seq.to_le_bytes());
        let (id, ext) = if self.unique_ext_ids {
            (0x0100_0000 + self.can_seq as u32, true)
        } else {
            (id, false)
        };
        let f = CanFrame::new(id, ext, &data[..dlc as usize], Direction::Rx).unwrap();
        self.can_seq += 1;
        // SOF..EOF (44 + 8 * dlc bits, 64 + 8 * dlc extended) + 3 bits intermission,
        // 2 µs per bit; no stuff bits (the densest case).
        let bits = if ext { 67.0 } else { 47.0 } + 8.0 * f64::from(dlc);
        (f, bits * 2.0)
    }

    fn tooth_time(&self, k: u64) -> f64 {
        self.start_us as f64 + k as f64 * 60.0e6 / self.rpm / 24.0
    }

    /// Feed every input with a timestamp up to `now` (inclusive), in time order
    /// per source (sources interleave as separate interrupts would).
    pub fn feed(
        &mut self,
        acq: &mut Acquisition,
        q: &mut impl mb_firmware::queue::BlockSink,
        now: u64,
    ) {
        while self.can_next_us <= now as f64 {
            let t = self.can_next_us;
            let (f, dur) = self.next_frame();
            // Stamped at the end of frame reception.
            let stamp = (t + dur) as u64;
            if stamp > now {
                self.can_seq -= 1;
                break;
            }
            acq.on_can(q, stamp, &f);
            if acq.recorder().is_recording() {
                self.fed_can.push(f);
            }
            self.can_next_us = t + dur;
        }
        if self.engine {
            loop {
                let t = self.tooth_time(self.tooth_k);
                if t > now as f64 {
                    break;
                }
                let pos = self.tooth_k % 24;
                // Spark 10 deg before TDC (TDC 60 deg after tooth 0): at 50 deg, between
                // teeth 3 and 4.
                if let Some(s) = self.spark_pending {
                    if (s as f64) < t {
                        acq.on_spark(q, s, 2000);
                        self.spark_pending = None;
                    }
                }
                if pos != 23 {
                    acq.on_tooth(q, t as u64);
                }
                if pos == 3 {
                    let us_per_deg = 60.0e6 / self.rpm / 360.0;
                    self.spark_pending = Some((t + 5.0 * us_per_deg) as u64);
                }
                // Injection every other revolution, 3 ms from tooth 12.
                if pos == 12 && (self.tooth_k / 24) % 2 == 0 {
                    acq.on_injector(q, t as u64, true);
                    self.inj_open = true;
                }
                if pos == 20 && self.inj_open {
                    acq.on_injector(q, t as u64, false);
                    self.inj_open = false;
                }
                self.tooth_k += 1;
            }
        }
        if self.imu {
            while self.imu_next_us <= now {
                let t = self.imu_next_us;
                let s = ImuInput {
                    accel: [0.3, -0.2, G],
                    gyro: [0.01, 0.0, -0.02],
                };
                acq.on_imu(q, t, &s);
                if acq.recorder().is_recording() {
                    self.imu_fed += 1;
                }
                self.imu_next_us += 5_000;
            }
        }
        while self.battery_next_us <= now {
            acq.on_battery(q, self.battery_next_us, 2800);
            self.battery_next_us += 10_000;
        }
    }
}

// ---------------------------------------------------------------- rig

/// Queue adapter that remembers what the logger took (for power-cut accounting).
pub struct Tap<'a, Q: BlockSource> {
    pub q: &'a mut Q,
    pub taken: &'a mut Vec<QueuedBlock>,
}

impl<Q: BlockSource> BlockSource for Tap<'_, Q> {
    fn peek(&self) -> Option<&QueuedBlock> {
        self.q.peek()
    }
    fn pop(&mut self) -> Option<QueuedBlock> {
        let b = self.q.pop()?;
        self.taken.push(b.clone());
        Some(b)
    }
    fn len(&self) -> usize {
        self.q.len()
    }
}

pub type Queue = heapless::spsc::Queue<QueuedBlock, { QUEUE_BLOCKS + 1 }>;

pub fn template() -> FileHeader {
    FileHeader {
        device_id: 0x4D42_0000_0000_0001,
        firmware: FirmwareVersion {
            major: 0,
            minor: 1,
            patch: 0,
            build: 0,
        },
        calibration: mb_log::Calibration {
            // A small port injector: 0.75 g/s at 300 kPa, run at 300 kPa.
            injector_flow_ug_per_s: 750_000,
            injector_ref_pressure_kpa: 300,
            fuel_pressure_kpa: 300,
            fuel_density_15c_g_per_m3: 745_000,
            // rusEFI's example dead times (docs/design.md §8).
            dead_time: mb_log::DeadTimeTable::new(&[
                mb_log::DeadTimePoint {
                    battery_mv: 6000,
                    dead_time_us: 3370,
                },
                mb_log::DeadTimePoint {
                    battery_mv: 8000,
                    dead_time_us: 1970,
                },
                mb_log::DeadTimePoint {
                    battery_mv: 10000,
                    dead_time_us: 1380,
                },
            ])
            .unwrap(),
            crank_teeth_per_rev: 24,
            crank_missing_teeth: 1,
            tdc_after_gap_ddeg: 600,
            can_bitrate: 500_000,
            ..mb_log::Calibration::default()
        },
        ..FileHeader::default()
    }
}

pub struct Rig {
    pub clock: SimClock,
    pub acquisition: Acquisition,
    pub logger: Logger<FileCard, &'static FatClock>,
    pub queue: Box<Queue>,
    pub work: Workload,
    /// Blocks the logger took, in order, and the steps it reported.
    pub taken: Vec<QueuedBlock>,
    pub steps: Vec<(Step, usize)>,
    pub max_queue: usize,
    pub record_steps: bool,
    pub card: Rc<CardControl>,
    /// Frames the box sent, with the time.
    pub tx: Vec<(u64, scooter_bus::Frame)>,
    pub rtc_writes: Vec<(u32, u16)>,
}

impl Rig {
    pub fn new(card_path: &Path) -> Self {
        let clock = SimClock::default();
        clock.advance(1_000_000);
        let card = FileCard::open(card_path, clock.clone());
        let ctl = card.ctl.clone();
        let fat_clock: &'static FatClock = Box::leak(Box::new(FatClock::new()));
        // 2026-12-13T06:00:00Z
        fat_clock.set_unix_s(1_797_141_600);
        let utc = UtcClock::from_rtc(1_797_141_600, 0, clock.now());
        Rig {
            acquisition: Acquisition::new(template(), TriggerWheel::KISBEE_24_1, utc),
            logger: Logger::new(card, fat_clock),
            queue: Box::new(Queue::new()),
            work: Workload::new(clock.now()),
            clock,
            taken: Vec::new(),
            steps: Vec::new(),
            max_queue: 0,
            record_steps: false,
            card: ctl,
            tx: Vec::new(),
            rtc_writes: Vec::new(),
        }
    }

    pub fn view(&self) -> LoggerView {
        self.logger.view()
    }

    /// Run the simulation until `until_us` (simulated).
    pub fn run_until(&mut self, until_us: u64) {
        while self.clock.now() < until_us {
            if !self.step() {
                break;
            }
        }
    }

    /// One loop iteration; false when the card died.
    pub fn step(&mut self) -> bool {
        let now = self.clock.now();
        self.work.feed(&mut self.acquisition, &mut *self.queue, now);
        if let Some(load) = self.logger.take_config() {
            self.acquisition.apply_config(load);
        }
        let view = self.view();
        let out = self.acquisition.poll(&mut *self.queue, now, &view);
        self.tx.extend(out.tx.iter().map(|f| (now, *f)));
        self.rtc_writes.extend(out.rtc_write);
        self.max_queue = self.max_queue.max(self.queue.len());
        let before = self.clock.now();
        let step = {
            let mut tap = Tap {
                q: &mut *self.queue,
                taken: &mut self.taken,
            };
            self.logger.poll(before, &mut tap)
        };
        if self.record_steps {
            self.steps.push((step, self.taken.len()));
        }
        if self.clock.now() == before {
            self.clock.advance(100);
        }
        !self.card.dead.get()
    }

    /// A frame from another node arrives now.
    pub fn receive(&mut self, frame: scooter_bus::Frame) {
        let f = CanFrame::new(u32::from(frame.id), false, frame.payload(), Direction::Rx).unwrap();
        let now = self.clock.now();
        self.acquisition.on_can(&mut *self.queue, now, &f);
    }

    /// Let the queue drain (the logger catches up) without new recording inputs
    /// beyond the workload's own flow.
    pub fn drain(&mut self, max_us: u64) {
        let end = self.clock.now() + max_us;
        while self.clock.now() < end
            && (!self.queue.is_empty() || self.acquisition.recorder().outbox_len() > 0)
        {
            self.step();
        }
    }
}
