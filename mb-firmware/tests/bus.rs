//! The box on the bus: start/stop from HMI_Command, RTC set from HMI_RtcSet,
//! MB_Status / MB_Stats / MB_Engine / MB_Heartbeat at their DBC periods.

mod common;

use common::*;
use mb_log::{decode_all, rtc_source, RecordKind};
use scooter_bus::{
    HmiCommand, HmiRtcSet, MbEngine, MbHeartbeat, MbStats, MbStatus, RecordingRequest,
    RecordingState,
};

fn hmi(rig: &mut Rig, counter: &mut u8, req: RecordingRequest, frames: usize) {
    for _ in 0..frames {
        let f = HmiCommand {
            counter: *counter,
            recording_request: req,
            ..HmiCommand::default()
        }
        .encode();
        *counter = (*counter + 1) % 16;
        rig.receive(f);
        rig.run_until(rig.clock.now() + 50_000);
    }
}

fn decoded<T>(rig: &Rig, id: u16, dec: fn(&[u8]) -> Option<T>) -> Vec<(u64, T)> {
    rig.tx
        .iter()
        .filter(|(_, f)| f.id == id)
        .filter_map(|(t, f)| dec(f.payload()).map(|m| (*t, m)))
        .collect()
}

#[test]
fn hmi_starts_and_stops_recordings_and_status_follows() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("bus-startstop");
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 500_000);
    let mut ctr = 0;
    // The HMI holds each request for 3 frames (edge-triggered): one recording.
    hmi(&mut rig, &mut ctr, RecordingRequest::Start, 3);
    assert!(rig.acquisition.recorder().is_recording());
    assert_eq!(rig.acquisition.recorder().current_file(), Some((1, 0)));
    hmi(&mut rig, &mut ctr, RecordingRequest::None, 5);
    rig.run_until(rig.clock.now() + 1_000_000);
    // A corrupted command (bad checksum) is ignored.
    let mut bad = HmiCommand {
        counter: ctr,
        recording_request: RecordingRequest::Stop,
        ..HmiCommand::default()
    }
    .encode();
    bad.data[0] ^= 0x55;
    rig.receive(bad);
    rig.run_until(rig.clock.now() + 100_000);
    assert!(
        rig.acquisition.recorder().is_recording(),
        "bad checksum ignored"
    );
    hmi(&mut rig, &mut ctr, RecordingRequest::Stop, 3);
    assert!(!rig.acquisition.recorder().is_recording());
    hmi(&mut rig, &mut ctr, RecordingRequest::None, 2);
    rig.drain(1_000_000);
    hmi(&mut rig, &mut ctr, RecordingRequest::Start, 3);
    assert_eq!(
        rig.acquisition.recorder().current_file(),
        Some((2, 0)),
        "new session at each start"
    );
    rig.run_until(rig.clock.now() + 1_000_000);

    let status = decoded(&rig, MbStatus::ID, |d| MbStatus::decode(d).ok());
    // MB_Status every 200 ms.
    let span_s = (status.last().unwrap().0 - status.first().unwrap().0) as f64 / 1e6;
    let rate = (status.len() - 1) as f64 / span_s;
    assert!((rate - 5.0).abs() < 0.2, "MB_Status at {rate} Hz");
    let last = status.last().unwrap().1;
    assert_eq!(last.recording_state, RecordingState::Recording);
    assert_eq!((last.session, last.split), (2, 1));
    // The 2200 MiB card holds a few MiB of logs.
    assert!(
        (2150..2200).contains(&last.free_space_mib),
        "free {}",
        last.free_space_mib
    );
    assert!(status
        .iter()
        .any(|(_, s)| s.recording_state == RecordingState::Idle));

    let stats = decoded(&rig, MbStats::ID, |d| MbStats::decode(d).ok());
    assert!(stats.len() >= 3);
    assert!(stats.iter().all(|(_, s)| s.dropped_records == 0));

    let engine = decoded(&rig, MbEngine::ID, |d| MbEngine::decode(d).ok());
    let (_, e) = engine.last().unwrap();
    assert!((8990..=9010).contains(&e.engine_speed_rpm), "{e:?}");
    assert!((e.ignition_advance_deg - 10.0).abs() < 0.2, "{e:?}");
    assert!((e.injection_time_ms - 2.222).abs() < 0.01, "{e:?}");
    // 75 pulses/s of (2.222 - 1.380 ms dead time at 12.5 V) x 0.75 g/s, 745 g/l.
    let want_l_h = 75.0 * 0.75 * (2.222e-3 - 1.380e-3) / 745.0 * 3600.0;
    // 7.5 pulses per 100 ms window: average the last 20 windows.
    let tail = &engine[engine.len() - 20..];
    let mean = tail
        .iter()
        .map(|(_, m)| f64::from(m.fuel_rate_l_per_h))
        .sum::<f64>()
        / 20.0;
    assert!((mean - want_l_h).abs() < 0.005, "{mean} vs {want_l_h}");

    let hb = decoded(&rig, MbHeartbeat::ID, |d| MbHeartbeat::decode(d).ok());
    assert!(hb.len() > 20);
    for w in hb.windows(2) {
        assert_eq!(w[1].1.counter, (w[0].1.counter + 1) % 16, "alive counter");
    }

    rig.acquisition.request_stop();
    rig.step();
    rig.drain(1_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    drop(rig);
    let names: Vec<String> = read_logs(&img).into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["/00000001/00000001.MBL", "/00000002/00000001.MBL"]);
}

#[test]
fn rtc_set_from_the_hmi() {
    if !dosfstools() {
        return;
    }
    let img = make_partition("bus-rtc");
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 500_000);
    // The phone says it is 2027-03-01T12:00:00.250Z.
    let t_set = rig.clock.now();
    rig.receive(
        HmiRtcSet {
            unix_time_s: 1_803_988_800,
            milliseconds: 250,
        }
        .encode(),
    );
    rig.run_until(rig.clock.now() + 500_000);
    assert_eq!(
        rig.rtc_writes,
        vec![(1_803_988_800, 250)],
        "board told to write the RTC"
    );
    let utc = rig.acquisition.clock().unix_us_at(t_set + 1_000_000);
    assert_eq!(utc, 1_803_988_800_250_000 + 1_000_000);
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(1_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    drop(rig);
    let files = read_logs(&img);
    let recs: Vec<_> = decode_all(&files[0].1).records().copied().collect();
    let host_sync = recs
        .iter()
        .find_map(|r| match r.kind {
            RecordKind::RtcSync(s) if s.source == rtc_source::HOST => Some((r.t_us, s)),
            _ => None,
        })
        .expect("RTC sync record from the HMI");
    assert_eq!(host_sync.0, t_set);
    assert_eq!(host_sync.1.unix_us, 1_803_988_800_250_000);
    let box_syncs = recs
        .iter()
        .filter(|r| matches!(r.kind, RecordKind::RtcSync(s) if s.source == rtc_source::BOX_RTC))
        .count();
    assert!(
        box_syncs >= 2,
        "periodic RTC sync, and one right after the set"
    );
}

#[test]
fn mecu_state_changes_and_hmi_requests_become_events() {
    use scooter_bus::{
        ActiveErrors, CruiseRequest, CruiseState, DrivingMode, DrivingModeRequest, ErrorId,
        FailSafeClass, MecuState,
    };
    if !dosfstools() {
        return;
    }
    let img = make_partition("bus-mecu");
    let mut rig = Rig::new(&img);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    rig.run_until(rig.clock.now() + 200_000);
    let mut counter = 0u8;
    let mut send = |rig: &mut Rig, st: MecuState| {
        let f = MecuState { counter, ..st }.encode();
        counter = (counter + 1) % 16;
        rig.receive(f);
        rig.run_until(rig.clock.now() + 20_000);
    };
    let base = MecuState::default();
    for _ in 0..3 {
        send(&mut rig, base);
    }
    let vc = MecuState {
        driving_mode: DrivingMode::VelocityControl,
        ..base
    };
    send(&mut rig, vc);
    send(&mut rig, vc);
    let errors = ActiveErrors::empty().with(ErrorId::TpsCalibrationRequired);
    let warn = MecuState {
        fail_safe_class: FailSafeClass::Warning,
        active_errors: errors,
        cruise_state: CruiseState::Active,
        cruise_set_speed_kmh: 40.0,
        ..vc
    };
    send(&mut rig, warn);
    send(&mut rig, warn);
    for (hmi_counter, req) in [
        DrivingModeRequest::Original,
        DrivingModeRequest::Original,
        DrivingModeRequest::None,
    ]
    .into_iter()
    .enumerate()
    {
        let f = HmiCommand {
            counter: hmi_counter as u8,
            driving_mode_request: req,
            cruise_request: if req == DrivingModeRequest::None {
                CruiseRequest::Cancel
            } else {
                CruiseRequest::None
            },
            ..HmiCommand::default()
        }
        .encode();
        rig.receive(f);
        rig.run_until(rig.clock.now() + 20_000);
    }
    rig.acquisition.request_stop();
    rig.step();
    rig.drain(1_000_000);
    rig.run_until(rig.clock.now() + 100_000);
    drop(rig);
    let recs: Vec<_> = decode_all(&read_logs(&img)[0].1)
        .records()
        .copied()
        .collect();
    let events: Vec<(mb_log::EventCode, u32, u32)> = recs
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Event(e) => Some((e.code, e.arg0, e.arg1)),
            _ => None,
        })
        .collect();
    use mb_firmware::acquisition::hmi_event;
    use mb_log::EventCode as E;
    let expected = [
        (E::RecordingStart, 1, 1),
        (E::ModeChange, 1, 0),
        (E::FailSafe, 1, u32::from(errors.bits())),
        (E::Cruise, CruiseState::Active.raw().into(), 4000),
        (E::HmiCommand, hmi_event::DRIVING_MODE, 1),
        (E::HmiCommand, hmi_event::CRUISE, 3),
        (E::RecordingStop, 1, 0),
    ];
    assert_eq!(events, expected);
}
