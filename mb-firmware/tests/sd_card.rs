//! The SD logger against real FAT32 images made by mkfs.fat: a normal
//! recording (fsck clean, every record back), splits and sessions, config on
//! the card, full card, card errors with retry.

mod common;

use common::*;
use mb_firmware::logger::CardStatus;
use mb_log::{decode_all, EventCode, Record, RecordKind};

fn records_of(files: &[(String, Vec<u8>)]) -> Vec<Record> {
    files
        .iter()
        .flat_map(|(_, data)| decode_all(data).files.into_iter().flat_map(|f| f.records))
        .collect()
}

fn can_frames(records: &[Record]) -> Vec<mb_log::CanFrame> {
    records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Can(c) => Some(c),
            _ => None,
        })
        .collect()
}

fn assert_fsck_clean(path: &std::path::Path) {
    let (code, text) = fsck(path);
    assert_eq!(code, 0, "fsck.fat -n reported problems:\n{text}");
    assert!(
        !text.contains("differ") && !text.contains("Free cluster"),
        "{text}"
    );
}

#[test]
fn normal_recording_reads_back_exactly_and_fsck_is_clean() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("normal");
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 500_000);
    assert_eq!(rig.logger.card(), CardStatus::Ready, "card mounted");
    assert_eq!(rig.logger.next_session(), Some(1));
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 3_000_000);
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(2_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    assert!(rig.logger.open_file().is_none(), "file closed after stop");
    assert_eq!(rig.acquisition.recorder().dropped_total(), 0);
    let fed = rig.work.fed_can.clone();
    let imu_fed = rig.work.imu_fed;
    drop(rig);

    assert_fsck_clean(&img);
    let files = read_logs(&img);
    assert!(
        files == read_logs_fatfs(&img),
        "fatfs reads the same files and bytes"
    );
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["/00000001/00000001.MBL"]);
    let (_, data) = &files[0];
    assert_eq!(data.len() % 512, 0, "whole blocks only");
    let log = decode_all(data);
    assert!(log.issues.is_empty(), "decoder issues: {:?}", log.issues);
    assert_eq!(log.files.len(), 1);
    let header = log.files[0].header.expect("header");
    assert_eq!((header.session, header.split), (1, 0));
    assert!(header.start.valid, "{header:?}");
    let records = &log.files[0].records;

    // Every CAN frame fed while recording, in order, exactly.
    let got = can_frames(records);
    // DLC 0..=8 back to back: 79 bits on average, 6329 frames/s.
    assert!(fed.len() > 18_900, "full load for 3 s: {}", fed.len());
    assert_eq!(got.len(), fed.len());
    assert!(got == fed, "CAN frames differ");

    let count = |f: fn(&RecordKind) -> bool| records.iter().filter(|r| f(&r.kind)).count();
    assert_eq!(count(|k| matches!(k, RecordKind::Imu(_))) as u64, imu_fed);
    assert_eq!(count(|k| matches!(k, RecordKind::Dropped(_))), 0);
    // 9000 rpm for 3 s: 450 revolutions (minus sync), sparks and injections alike.
    let revs: Vec<u32> = records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::EngineSpeed(e) => Some(e.rev_period_us),
            _ => None,
        })
        .collect();
    assert!(
        (440..=452).contains(&revs.len()),
        "{} revolutions",
        revs.len()
    );
    for p in &revs {
        let rpm = 60.0e6 / f64::from(*p);
        assert!((rpm - 9000.0).abs() < 10.0, "rpm {rpm}");
    }
    let sparks: Vec<i16> = records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Ignition(i) => Some(i.advance_ddeg),
            _ => None,
        })
        .collect();
    assert!(sparks.len() >= 440);
    assert!(
        sparks.iter().all(|a| (a - 100).abs() <= 2),
        "10 deg BTDC: {:?}",
        &sparks[..5]
    );
    let widths: Vec<u32> = records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Injection(i) => Some(i.width_us),
            _ => None,
        })
        .collect();
    // From tooth 12 to tooth 20 at 9000 rpm: 8 * 277.8 µs.
    assert!(
        (220..=227).contains(&widths.len()),
        "{} injections",
        widths.len()
    );
    assert!(
        widths.iter().all(|w| (2221..=2223).contains(w)),
        "{:?}",
        &widths[..3]
    );
    let events: Vec<EventCode> = records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Event(e) => Some(e.code),
            _ => None,
        })
        .collect();
    assert_eq!(events.first(), Some(&EventCode::RecordingStart));
    assert_eq!(events.last(), Some(&EventCode::RecordingStop));
    assert!(count(|k| matches!(k, RecordKind::RtcSync(_))) >= 1);
    assert!(count(|k| matches!(k, RecordKind::Battery(_))) >= 29);
}

#[test]
fn sessions_and_splits_get_canedge_names() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("splits");
    // 1 MiB splits, 1 s time splits.
    put_root_file(&img, "MBCONFIG.TXT", b"split_mib = 1\nsplit_s = 0\n");
    let mut rig = Rig::new(&img);
    // DLC 0 at full load plus engine and IMU: ~137 KB/s, a 1 MiB split every ~7.7 s.
    rig.work.dlc = Some(0);
    rig.run_until(rig.clock.now() + 500_000);
    assert_eq!(rig.acquisition.config().split_bytes, 1 << 20);
    for _ in 0..2 {
        rig.acquisition.request_start();
        rig.run_until(rig.clock.now() + 9_000_000);
        rig.acquisition.request_stop();
        rig.step();
        rig.drain(2_000_000);
        rig.run_until(rig.clock.now() + 200_000);
    }
    let fed = rig.work.fed_can.clone();
    drop(rig);
    assert_fsck_clean(&img);
    let files = read_logs(&img);
    assert!(
        files == read_logs_fatfs(&img),
        "fatfs reads the same files and bytes"
    );
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names
        .iter()
        .all(|n| n.len() == "/00000001/00000001.MBL".len()));
    assert_eq!(
        names,
        [
            "/00000001/00000001.MBL",
            "/00000001/00000002.MBL",
            "/00000002/00000001.MBL",
            "/00000002/00000002.MBL"
        ]
    );
    for (name, data) in &files {
        assert!(
            data.len() <= 1 << 20,
            "{name} exceeds the split size: {}",
            data.len()
        );
        let log = decode_all(data);
        assert!(log.issues.is_empty(), "{name}: {:?}", log.issues);
        let h = log.files[0].header.unwrap();
        let expect = format!("/{:08}/{:08}.MBL", h.session, h.split + 1);
        assert_eq!(name, &expect);
        assert_eq!(log.files[0].config, b"split_mib = 1\nsplit_s = 0\n");
    }
    // Across all files and both sessions, every frame once, in order.
    assert!(can_frames(&records_of(&files)) == fed);
}

#[test]
fn time_split_and_split_size_from_config() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("timesplit");
    put_root_file(&img, "MBCONFIG.TXT", b"split_s = 1\nimu_hz = 100\n");
    let mut rig = Rig::new(&img);
    rig.work.dlc = Some(8);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 3_500_000);
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(2_000_000);
    rig.run_until(rig.clock.now() + 200_000);
    let fed = rig.work.fed_can.clone();
    drop(rig);
    assert_fsck_clean(&img);
    let files = read_logs(&img);
    assert!(
        files == read_logs_fatfs(&img),
        "fatfs reads the same files and bytes"
    );
    assert_eq!(
        files.len(),
        4,
        "3.5 s in 1 s splits: {:?}",
        files.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let mut last_end = 0u64;
    for (i, (_, data)) in files.iter().enumerate() {
        let log = decode_all(data);
        let recs = &log.files[0].records;
        let first = recs.first().unwrap().t_us;
        let last = recs.last().unwrap().t_us;
        assert!(
            last - first <= 1_050_000,
            "file {i} spans {} µs",
            last - first
        );
        assert!(first >= last_end, "files in time order");
        last_end = last;
        if i + 1 < files.len() {
            assert!(recs
                .iter()
                .any(|r| matches!(r.kind, RecordKind::Event(e) if e.code == EventCode::Split)));
        }
    }
    // The chip delivers 200 Hz, the config asks for 100 Hz in the log.
    let imu = records_of(&files)
        .iter()
        .filter(|r| matches!(r.kind, RecordKind::Imu(_)))
        .count();
    assert!(
        (348..=352).contains(&imu),
        "{imu} IMU records in 3.5 s at 100 Hz"
    );
    assert!(can_frames(&records_of(&files)) == fed);
}

#[test]
fn bad_config_on_card_is_logged_and_defaults_used() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("badconfig");
    put_root_file(&img, "MBCONFIG.TXT", b"imu_hz = 200\nsplit_mib = lots\n");
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 300_000);
    let err = rig
        .acquisition
        .config_error()
        .cloned()
        .expect("config error reported");
    assert_eq!((err.line, err.key.as_str()), (2, "split_mib"));
    assert_eq!(
        rig.acquisition.config().split_bytes,
        mb_firmware::config::Config::default().split_bytes
    );
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(1_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    drop(rig);
    let recs = records_of(&read_logs(&img));
    let ev = recs
        .iter()
        .find_map(|r| match r.kind {
            RecordKind::Event(e) if e.code == EventCode::ConfigError => Some(e),
            _ => None,
        })
        .expect("config error event in the log");
    assert_eq!(ev.arg0, 2, "line number");
}

#[test]
fn start_without_card_is_refused_and_reported() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("nocard");
    let mut rig = Rig::new(&img);
    rig.card.dead.set(true);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 1_000_000);
    assert!(!rig.acquisition.recorder().is_recording());
    let st = rig.acquisition.status(&rig.view());
    assert_eq!(st.card_state, scooter_bus::CardState::Absent);
    assert_eq!(st.recording_state, scooter_bus::RecordingState::Error);
    // The card comes back: mounted at the next retry, recording can start.
    rig.card.dead.set(false);
    rig.run_until(rig.clock.now() + 6_000_000);
    assert_eq!(rig.logger.card(), CardStatus::Ready);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 200_000);
    assert!(rig.acquisition.recorder().is_recording());
}

#[test]
fn card_error_mid_recording_retries_and_resumes_the_file() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("cardfail");
    let mut rig = Rig::new(&img);
    rig.work.dlc = Some(8);
    rig.work.engine = false;
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 1_000_000);
    // The card stops answering for 150 ms (contact bounce): acquisition goes on into the queue.
    rig.card.dead.set(true);
    let t_fail = rig.clock.now();
    while rig.clock.now() < t_fail + 150_000 {
        rig.work
            .feed(&mut rig.acquisition, &mut *rig.queue, rig.clock.now());
        let view = rig.view();
        rig.acquisition
            .poll(&mut *rig.queue, rig.clock.now(), &view);
        let now = rig.clock.now();
        rig.logger.poll(now, &mut *rig.queue);
        rig.clock.advance(100);
    }
    // Failed write, then the remount attempts find no card.
    assert!(matches!(
        rig.logger.card(),
        CardStatus::WriteError | CardStatus::Absent
    ));
    let st = rig.acquisition.status(&rig.view());
    assert!(matches!(
        st.card_state,
        scooter_bus::CardState::WriteError | scooter_bus::CardState::Absent
    ));
    assert!(
        rig.acquisition.recorder().is_recording(),
        "acquisition goes on"
    );
    rig.card.dead.set(false);
    rig.run_until(rig.clock.now() + 1_500_000);
    assert_eq!(rig.logger.card(), CardStatus::Ready);
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(2_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    let stats = rig.logger.stats();
    let dropped = rig.acquisition.recorder().dropped_total();
    let fed = rig.work.fed_can.len();
    drop(rig);
    assert!(stats.errors >= 1 && stats.mounts >= 2, "{stats:?}");
    let (code, text) = fsck(&img);
    // The interrupted file resumed by append: at most the lost-clusters class.
    assert!(code == 0 || !text.contains("Bad"), "{text}");
    let files = read_logs(&img);
    assert_eq!(files.len(), 1, "the same file continued");
    let log = decode_all(&files[0].1);
    let got = can_frames(&log.files[0].records).len();
    // Lost: the blocks written after the last flush before the error (at most one
    // flush interval) plus anything dropped while the queue was full.
    let lost_records = fed - got;
    assert!(
        (lost_records as u64) <= stats.blocks_lost * 24 + dropped,
        "lost {lost_records}, blocks lost {}, dropped {dropped}",
        stats.blocks_lost
    );
    // DLC 8 at full load fills ~190 blocks/s; one 0.5 s flush interval of them.
    assert!(
        stats.blocks_lost <= 110,
        "at most one flush interval: {}",
        stats.blocks_lost
    );
}

#[test]
fn full_card_stops_cleanly_and_reports() {
    if !dosfstools() {
        return;
    }
    // Smallest FAT32: 34 MiB with 512-byte clusters, filled but for ~1.7 MiB.
    let img = make_partition_with("full", 34 * 1024, 1);
    let free0 = {
        let (_, text) = fsck(&img);
        text.contains("clusters")
    };
    assert!(free0);
    put_root_file(
        &img,
        "FILLER.BIN",
        &vec![0xA5; 32 * 1024 * 1024 - 200 * 1024],
    );
    let mut rig = Rig::new(&img);
    rig.work.dlc = Some(8);
    rig.run_until(rig.clock.now() + 300_000);
    let free = rig.logger.free_bytes();
    assert!(
        (100_000..2_000_000).contains(&free),
        "free before recording: {free}"
    );
    rig.acquisition.request_start();
    // ~95 KB/s of DLC 8 frames: full after ~18 s.
    rig.run_until(rig.clock.now() + 25_000_000);
    assert_eq!(
        rig.logger.card(),
        CardStatus::Full,
        "{:?} free {}",
        rig.logger.stats(),
        rig.logger.free_bytes()
    );
    assert!(
        !rig.acquisition.recorder().is_recording(),
        "recording stopped"
    );
    let st = rig.acquisition.status(&rig.view());
    assert_eq!(st.card_state, scooter_bus::CardState::Full);
    assert_eq!(st.recording_state, scooter_bus::RecordingState::Error);
    assert_eq!(st.free_space_mib, 0);
    // Acquisition is never blocked: the queue keeps draining (blocks discarded).
    assert!(rig.queue.len() < 10);
    let fed = rig.work.fed_can.clone();
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 500_000);
    assert!(
        !rig.acquisition.recorder().is_recording(),
        "no start on a full card"
    );
    drop(rig);
    let (code, text) = fsck(&img);
    assert_eq!(code, 0, "closed cleanly: {text}");
    let files = read_logs(&img);
    assert_eq!(files.len(), 1);
    let log = decode_all(&files[0].1);
    assert!(log.issues.is_empty(), "{:?}", log.issues);
    let got = can_frames(&log.files[0].records);
    assert!(got.len() > 5_000, "{}", got.len());
    assert!(
        got[..] == fed[..got.len()],
        "what is on the card is the start of the ride"
    );
}

#[test]
fn full_card_recovers_when_space_is_freed() {
    if !dosfstools() {
        return;
    }
    let img = make_partition_with("full-freed", 34 * 1024, 1);
    put_root_file(
        &img,
        "FILLER.BIN",
        &vec![0x5A; 33 * 1024 * 1024 - 512 * 1024],
    );
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 10_000_000);
    assert_eq!(rig.logger.card(), CardStatus::Full);
    // The rider swaps in an empty card (same slot: the image is overwritten in place).
    let fresh = make_partition_with("full-freed-new", 34 * 1024, 1);
    std::fs::copy(&fresh, &img).unwrap();
    rig.run_until(rig.clock.now() + 6_000_000);
    assert_eq!(
        rig.logger.card(),
        CardStatus::Ready,
        "re-checked and found space"
    );
    assert!(rig.logger.free_bytes() > 30 << 20);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 1_000_000);
    // Sessions continue from the box's own counter on the new card.
    assert_eq!(rig.acquisition.recorder().current_file(), Some((2, 0)));
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(2_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    drop(rig);
    let names: Vec<String> = read_logs(&img).into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["/00000002/00000001.MBL"]);
}
