//! Card write stalls under a 100 %-loaded bus: 250 ms stalls at random moments
//! lose nothing; a stall beyond the queue's capacity drops records and the
//! dropped count in the log is exact.

mod common;

use common::*;
use mb_firmware::queue::QUEUE_BLOCKS;
use mb_log::{decode_all, RecordKind};
use rand::{RngExt, SeedableRng};

fn stop_and_finish(rig: &mut Rig) {
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(3_000_000);
    rig.run_until(rig.clock.now() + 100_000);
}

#[test]
fn random_250ms_stalls_at_full_load_lose_nothing() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("stall250");
    let mut rig = Rig::new(&img);
    // The densest load in bytes per second: DLC 0 frames back to back (47 bits,
    // 10 638 frames/s, 12-byte records), engine at 9000 rpm, IMU at 200 Hz.
    rig.work.dlc = Some(0);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    let t0 = rig.clock.now() + 200_000;
    let mut rng = rand_pcg::Pcg32::seed_from_u64(0x5D);
    let mut stalls = Vec::new();
    let mut t = t0;
    for _ in 0..10 {
        t += rng.random_range(400_000..900_000);
        stalls.push(t);
    }
    *rig.card.stalls.borrow_mut() = stalls.clone();
    rig.run_until(t + 1_000_000);
    stop_and_finish(&mut rig);
    assert_eq!(rig.card.stalls_done.get(), 10, "every stall happened");
    assert!(rig.card.longest_write_us.get() >= 250_000);
    // The logger saw it too, and MB_Stats reported it.
    assert!(rig.logger.longest_write_us() >= 250_000);
    let stats: Vec<_> = rig
        .tx
        .iter()
        .filter(|(_, f)| f.id == scooter_bus::MbStats::ID)
        .filter_map(|(_, f)| scooter_bus::MbStats::decode(f.payload()).ok())
        .collect();
    assert!(stats.iter().any(|s| s.longest_write_stall_ms >= 250));
    assert_eq!(
        rig.acquisition.recorder().dropped_total(),
        0,
        "nothing dropped"
    );
    let max_queue = rig.max_queue;
    eprintln!("deepest queue: {max_queue} of {QUEUE_BLOCKS} blocks");
    assert!(
        max_queue > 50,
        "the stalls really filled the queue: {max_queue}"
    );
    assert!(max_queue <= QUEUE_BLOCKS);
    let fed = rig.work.fed_can.clone();
    drop(rig);
    let files = read_logs(&img);
    let recs: Vec<_> = files
        .iter()
        .flat_map(|(_, d)| decode_all(d).files.into_iter().flat_map(|f| f.records))
        .collect();
    let can: Vec<_> = recs
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Can(c) => Some(c),
            _ => None,
        })
        .collect();
    assert!(fed.len() > 60_000);
    assert!(
        can == fed,
        "every frame back: {} of {}",
        can.len(),
        fed.len()
    );
    assert!(!recs
        .iter()
        .any(|r| matches!(r.kind, RecordKind::Dropped(_))));
}

#[test]
fn stall_beyond_capacity_counts_drops_exactly() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("stall600");
    // Only CAN frames produce records mid-recording, so the count is checkable.
    put_root_file(&img, "MBCONFIG.TXT", b"battery_hz = 0\nrtc_sync_s = 3600\n");
    let mut rig = Rig::new(&img);
    rig.work.dlc = Some(0);
    rig.work.unique_ext_ids = true;
    rig.work.engine = false;
    rig.work.imu = false;
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    let t0 = rig.clock.now();
    // Two long stalls: 600 ms and 1 s.
    *rig.card.stalls.borrow_mut() = vec![t0 + 1_000_000];
    rig.card.stall_us.set(600_000);
    rig.run_until(t0 + 2_500_000);
    rig.card.stalls.borrow_mut().push(rig.clock.now());
    rig.card.stall_us.set(1_000_000);
    rig.run_until(t0 + 5_000_000);
    stop_and_finish(&mut rig);
    assert_eq!(rig.card.stalls_done.get(), 2);
    let dropped = rig.acquisition.recorder().dropped_total();
    // Extended DLC 0: 7463 frames/s, 187 blocks/s; 96 blocks last 0.51 s.
    assert!(dropped > 1000, "dropped {dropped}");
    let fed = rig.work.fed_can.clone();
    drop(rig);

    let files = read_logs(&img);
    assert_eq!(files.len(), 1);
    let log = decode_all(&files[0].1);
    assert!(log.issues.is_empty(), "{:?}", log.issues);
    let recs = &log.files[0].records;
    let reported: Vec<mb_log::Dropped> = recs
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Dropped(d) => Some(d),
            _ => None,
        })
        .collect();
    assert!(
        reported.len() >= 2,
        "one report after each stall: {reported:?}"
    );
    let reported_sum: u64 = reported.iter().map(|d| u64::from(d.since_last)).sum();
    assert_eq!(reported_sum, dropped, "log reports the recorder's count");
    assert_eq!(u64::from(reported.last().unwrap().total), dropped);
    let can: Vec<_> = recs
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Can(c) => Some(c),
            _ => None,
        })
        .collect();
    // Exact: every frame fed is either in the log or counted as dropped.
    assert_eq!(can.len() as u64 + reported_sum, fed.len() as u64);
    // And what is there is in order (a subsequence of what was fed), with the gaps
    // exactly where the Dropped records say.
    let mut it = fed.iter();
    let mut gap_total = 0u64;
    for c in &can {
        let mut skipped = 0;
        for f in it.by_ref() {
            if f == c {
                break;
            }
            skipped += 1;
        }
        gap_total += skipped;
    }
    assert_eq!(gap_total, reported_sum);
}
