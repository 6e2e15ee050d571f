//! Pipeline throughput: a synthetic 100 %-loaded 500 kbit/s bus plus engine
//! (9000 rpm) and IMU (200 Hz) inputs through acquisition -> records -> blocks ->
//! queue -> logger -> FAT32 (embedded-sdmmc) on a RAM block device.
//!
//! Prints records/s and bytes/record next to the rate the box must sustain,
//! and a baseline measured in the same run: the same records packed by
//! mb-log's `BlockWriter` alone (no acquisition logic, no queue, no file system).
//!
//! Run: `cargo bench -p mb-firmware --bench pipeline` (needs `mkfs.fat` to
//! format the RAM card; prints SKIPPED without it).

use embedded_sdmmc::{Block, BlockCount, BlockDevice, BlockIdx};
use mb_firmware::acquisition::{Acquisition, LoggerView};
use mb_firmware::engine::TriggerWheel;
use mb_firmware::imu::{ImuSample, G};
use mb_firmware::logger::Logger;
use mb_firmware::queue::{BlockQueue, QueuedBlock};
use mb_firmware::time::{FatClock, UtcClock};
use mb_log::{BlockWriter, CanFrame, Direction, FileHeader, Record, RecordKind};
use std::cell::RefCell;
use std::collections::HashMap;
use std::time::Instant;

const PART_START: u32 = 2048;
const SIM_SECONDS: u64 = 20;

/// A card in RAM: only blocks ever written (or formatted non-zero) are stored.
struct RamCard {
    blocks: RefCell<HashMap<u32, [u8; 512]>>,
    part_blocks: u32,
}

#[derive(Debug)]
struct RamError;
impl std::fmt::Display for RamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ram card")
    }
}
impl std::error::Error for RamError {}

impl BlockDevice for RamCard {
    type Error = RamError;
    fn read(&self, blocks: &mut [Block], start: BlockIdx) -> Result<(), RamError> {
        let map = self.blocks.borrow();
        for (i, b) in blocks.iter_mut().enumerate() {
            b.contents = map.get(&(start.0 + i as u32)).copied().unwrap_or([0; 512]);
        }
        Ok(())
    }
    fn write(&self, blocks: &[Block], start: BlockIdx) -> Result<(), RamError> {
        let mut map = self.blocks.borrow_mut();
        for (i, b) in blocks.iter().enumerate() {
            map.insert(start.0 + i as u32, b.contents);
        }
        Ok(())
    }
    fn num_blocks(&self) -> Result<BlockCount, RamError> {
        Ok(BlockCount(PART_START + self.part_blocks))
    }
}

/// Format a 2200 MiB FAT32 (32 KiB clusters) with mkfs.fat and load its non-zero blocks.
fn ram_card() -> Option<RamCard> {
    let mkfs = ["/usr/sbin/mkfs.fat", "/sbin/mkfs.fat"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists())?;
    let tmp = tempfile::tempdir().ok()?;
    let path = tmp.path().join("card.img");
    let ok = std::process::Command::new(mkfs)
        .args(["-F", "32", "-s", "64", "-h", "2048", "-C"])
        .arg(&path)
        .arg((2200 * 1024).to_string())
        .output()
        .ok()?
        .status
        .success();
    if !ok {
        return None;
    }
    let data = std::fs::read(&path).ok()?;
    drop(tmp);
    let mut map = HashMap::new();
    for (i, chunk) in data.chunks(512).enumerate() {
        if chunk.iter().any(|&b| b != 0) {
            let mut b = [0u8; 512];
            b[..chunk.len()].copy_from_slice(chunk);
            map.insert(PART_START + i as u32, b);
        }
    }
    let mut mbr = [0u8; 512];
    mbr[446 + 4] = 0x0C;
    mbr[446 + 8..446 + 12].copy_from_slice(&PART_START.to_le_bytes());
    let part_blocks = (data.len() / 512) as u32;
    mbr[446 + 12..446 + 16].copy_from_slice(&part_blocks.to_le_bytes());
    mbr[510] = 0x55;
    mbr[511] = 0xAA;
    map.insert(0, mbr);
    Some(RamCard {
        blocks: RefCell::new(map),
        part_blocks,
    })
}

enum Input {
    Can(CanFrame),
    Tooth,
    Spark,
    Injector(bool),
    Imu,
}

/// The synthetic full-load input stream, time-ordered.
fn workload() -> Vec<(u64, Input)> {
    let mut ev = Vec::new();
    let end = SIM_SECONDS * 1_000_000;
    // CAN: DLC cycling 0..=8, back to back, no stuff bits (2 µs per bit).
    let mut t = 0.0f64;
    let mut seq = 0u64;
    while t < end as f64 {
        let dlc = (seq % 9) as usize;
        let data = seq.to_le_bytes();
        let id = 0x400 + (seq % 0x3FF) as u32;
        let f = CanFrame::new(id, false, &data[..dlc], Direction::Rx).unwrap();
        t += (47 + 8 * dlc) as f64 * 2.0;
        ev.push((t as u64, Input::Can(f)));
        seq += 1;
    }
    // Engine at 9000 rpm, 24-1 wheel; spark 10 deg BTDC; injection every other revolution.
    let pitch = 60.0e6 / 9000.0 / 24.0;
    let mut k = 0u64;
    loop {
        let t = k as f64 * pitch;
        if t >= end as f64 {
            break;
        }
        let pos = k % 24;
        if pos != 23 {
            ev.push((t as u64, Input::Tooth));
        }
        if pos == 3 {
            ev.push(((t + pitch / 3.0) as u64, Input::Spark));
        }
        if pos == 12 && (k / 24) % 2 == 0 {
            ev.push((t as u64 + 1, Input::Injector(true)));
        }
        if pos == 20 && (k / 24) % 2 == 0 {
            ev.push((t as u64 + 1, Input::Injector(false)));
        }
        k += 1;
    }
    for i in 0..end / 5_000 {
        ev.push((i * 5_000, Input::Imu));
    }
    ev.sort_by_key(|(t, _)| *t);
    ev
}

fn main() {
    let Some(card) = ram_card() else {
        eprintln!("SKIPPED: mkfs.fat not found (apt-get install dosfstools)");
        return;
    };
    let inputs = workload();
    let fat_clock: &'static FatClock = Box::leak(Box::new(FatClock::new()));
    let mut logger = Logger::new(card, fat_clock);
    let mut queue: Box<BlockQueue> = Box::new(BlockQueue::new());
    let utc = UtcClock::from_rtc(1_797_141_600, 0, 0);
    let mut acquisition = Acquisition::new(FileHeader::default(), TriggerWheel::KISBEE_24_1, utc);
    let imu = ImuSample {
        accel: [0.3, -0.2, G],
        gyro: [0.01, 0.0, -0.02],
    };
    // Mount.
    for _ in 0..10 {
        logger.poll(0, &mut *queue);
    }
    let view = |l: &Logger<RamCard, &FatClock>| LoggerView {
        card: l.card(),
        next_session: l.next_session(),
        free_bytes: l.free_bytes(),
        stalled_for_us: 0,
        longest_write_us: 0,
    };
    acquisition.request_start();
    acquisition.poll(&mut *queue, 0, &view(&logger));

    let started = Instant::now();
    let mut next_poll = 0u64;
    for (t, input) in &inputs {
        let t = *t;
        match input {
            Input::Can(f) => acquisition.on_can(&mut *queue, t, f),
            Input::Tooth => acquisition.on_tooth(&mut *queue, t),
            Input::Spark => acquisition.on_spark(&mut *queue, t, 2000),
            Input::Injector(a) => acquisition.on_injector(&mut *queue, t, *a),
            Input::Imu => acquisition.on_imu(&mut *queue, t, &imu),
        }
        if t >= next_poll {
            // The 1 ms acquisition tick; the SD task drains the queue.
            next_poll = t + 1_000;
            acquisition.poll(&mut *queue, t, &view(&logger));
            while !queue.is_empty() {
                logger.poll(t, &mut *queue);
            }
        }
    }
    let end = SIM_SECONDS * 1_000_000;
    acquisition.request_stop();
    acquisition.poll(&mut *queue, end, &view(&logger));
    for i in 0..1000 {
        logger.poll(end + i, &mut *queue);
    }
    let pipeline_s = started.elapsed().as_secs_f64();
    let stats = logger.stats();
    let records = acquisition.recorder().records_accepted();
    let file_bytes = stats.blocks_written * 512;
    assert_eq!(acquisition.recorder().dropped_total(), 0);

    // Baseline: the same number and mix of records through BlockWriter alone.
    let recs: Vec<Record> = inputs
        .iter()
        .filter_map(|(t, i)| match i {
            Input::Can(f) => Some(Record::new(*t, RecordKind::Can(*f))),
            _ => None,
        })
        .collect();
    let started = Instant::now();
    let mut w = BlockWriter::new(1, 1);
    let mut blocks = 0u64;
    let mut sink: Vec<QueuedBlock> = Vec::with_capacity(4);
    for r in &recs {
        if let Some(b) = w.push(r).unwrap() {
            blocks += 1;
            sink.clear();
            sink.push(QueuedBlock {
                tag: mb_firmware::queue::BlockTag::Body,
                data: b,
            });
        }
    }
    std::hint::black_box(&sink);
    let baseline_s = started.elapsed().as_secs_f64();

    let rate = records as f64 / pipeline_s;
    let baseline_rate = recs.len() as f64 / baseline_s;
    // What the box must sustain: the densest bus (DLC 0, 10 638 frames/s) plus the
    // engine at 10 000 rpm (rev, spark, injection: 417/s) and IMU at 200 Hz.
    let required = 10_638.0 + 417.0 + 200.0;
    let sim_rate = records as f64 / SIM_SECONDS as f64;
    println!(
        "pipeline: {SIM_SECONDS} s of full-load input ({records} records, {} blocks written)",
        stats.blocks_written
    );
    println!(
        "  records/s         {rate:>12.0}   ({:.1} x the required {required:.0} records/s)",
        rate / required
    );
    println!(
        "  bytes/record      {:>12.2}   (file bytes / records, incl. block framing and header)",
        file_bytes as f64 / records as f64
    );
    println!("  input rate        {sim_rate:>12.0}   records/s of this mix (DLC 0..8 cycling)");
    println!(
        "  real-time factor  {:>12.1}   x",
        SIM_SECONDS as f64 / pipeline_s
    );
    println!(
        "baseline (BlockWriter only, CAN records): {baseline_rate:.0} records/s, {blocks} blocks; pipeline/baseline = {:.3}",
        rate / baseline_rate
    );
}
