//! The measurement box in the loop is the real `mb-firmware` acquisition, fed what its pins see:
//! its records of a simulated ride match the physical truth the simulator knows. Injection
//! pulse widths within 1 µs, engine speed within 0.5 %, ignition advance within 0.5 deg with
//! the coil's dwell, roll and pitch within 0.5 deg once the attitude filter has settled, and
//! every CAN frame that was on the bus while the box recorded is in the log, in several
//! scenarios, modes, seeds and IMU mountings.

use std::collections::HashMap;

use mb_firmware::imu::AxisMap;
use mb_log::{Direction, EventCode, Record, RecordKind};
use mb_sim::box_inputs::capture_us;
use mb_sim::recorder::VecSink;
use mb_sim::scenario;
use mb_sim::sim::{run, RunOutput, SimConfig};
use mb_sim::Mode;
use scooter_bus::messages::{MbEngine, MbHeartbeat, MbStats, MbStatus};

/// The chip turned 90 deg about z (its x pointing left), which the board maps back.
const ROTATED: AxisMap = AxisMap {
    index: [1, 0, 2],
    negate: [false, true, false],
};

/// The chip upside down, its x pointing backwards.
const FLIPPED: AxisMap = AxisMap {
    index: [0, 1, 2],
    negate: [true, false, true],
};

struct Ride {
    name: String,
    out: RunOutput,
    records: Vec<Record>,
    start_us: u64,
    stop_us: u64,
    /// Settled IMU records the ride must have at least (S3 climbs a 15 % slope from a stop
    /// and hardly ever holds its speed for 5 s).
    min_settled: usize,
}

fn ride(name: &str, mode: Mode, seed: u64, axes: AxisMap) -> Ride {
    let s = scenario::by_name(name, seed).unwrap_or_else(|| panic!("{name}"));
    let mut cfg = SimConfig::new(s, mode, seed);
    cfg.keep_truth = true;
    cfg.sample_period_us = 0;
    cfg.imu_axes = axes;
    let mut sink = VecSink::default();
    let out = run(&cfg, &mut sink);
    let records = sink.records();
    let event_t = |code: EventCode| {
        records.iter().find_map(|r| match r.kind {
            RecordKind::Event(e) if e.code == code => Some(r.t_us),
            _ => None,
        })
    };
    let start_us = event_t(EventCode::RecordingStart).unwrap_or_else(|| panic!("{name}: start"));
    let stop_us = event_t(EventCode::RecordingStop).unwrap_or_else(|| panic!("{name}: stop"));
    Ride {
        name: format!("{name} {} seed {seed}", mode.name()),
        out,
        records,
        start_us,
        stop_us,
        min_settled: if name == "s3" { 10 } else { 300 },
    }
}

fn rides() -> Vec<Ride> {
    vec![
        ride("s1", Mode::Vc, 1, AxisMap::IDENTITY),
        ride("s1", Mode::Original, 4, ROTATED),
        ride("s2", Mode::Vc, 2, FLIPPED),
        ride("s3", Mode::Vc, 3, AxisMap::IDENTITY),
        ride("s2", Mode::Original, 6, ROTATED),
    ]
}

fn injection_widths_within_1_us(r: &Ride) {
    let truth: HashMap<u64, f64> = r
        .out
        .truth
        .injections
        .iter()
        .map(|(t, w)| (capture_us(*t), *w))
        .collect();
    let mut matched = 0;
    for rec in &r.records {
        if let RecordKind::Injection(i) = rec.kind {
            let width = truth
                .get(&rec.t_us)
                .unwrap_or_else(|| panic!("{}: no injection started at {}", r.name, rec.t_us));
            let err = (f64::from(i.width_us) - width).abs();
            assert!(err < 1.0, "{}: {} us vs {width} us", r.name, i.width_us);
            matched += 1;
        }
    }
    // Every pulse that opened and closed while the box recorded is in the log.
    let expected = r
        .out
        .truth
        .injections
        .iter()
        .filter(|(t, w)| capture_us(*t) >= r.start_us && capture_us(t + w) < r.stop_us)
        .count();
    assert!(expected > 500, "{}: {expected}", r.name);
    assert_eq!(matched, expected, "{}", r.name);
}

fn engine_speed_within_half_a_percent(r: &Ride) {
    let truth: HashMap<u64, f64> = r
        .out
        .truth
        .revolutions
        .iter()
        .map(|(t, rpm)| (capture_us(*t), *rpm))
        .collect();
    let mut matched = 0;
    for rec in &r.records {
        if let RecordKind::EngineSpeed(e) = rec.kind {
            let rpm = truth
                .get(&rec.t_us)
                .unwrap_or_else(|| panic!("{}: no revolution ended at {}", r.name, rec.t_us));
            let logged = 60e6 / f64::from(e.rev_period_us);
            assert!(
                (logged / rpm - 1.0).abs() < 0.005,
                "{}: {logged} rpm vs {rpm} rpm",
                r.name
            );
            matched += 1;
        }
    }
    let expected = r
        .out
        .truth
        .revolutions
        .iter()
        .filter(|(t, _)| (r.start_us..r.stop_us).contains(&capture_us(*t)))
        .count();
    assert!(expected > 1000, "{}: {expected}", r.name);
    // The decoder needs a revolution to sync after power-up; recording starts later.
    assert_eq!(matched, expected, "{}", r.name);
}

fn ignition_within_half_a_degree(r: &Ride) {
    let truth: HashMap<u64, (f64, f64)> = r
        .out
        .truth
        .sparks
        .iter()
        .map(|(t, adv, dwell)| (capture_us(*t), (*adv, *dwell)))
        .collect();
    let mut matched = 0;
    for rec in &r.records {
        if let RecordKind::Ignition(i) = rec.kind {
            let (adv, dwell) = truth
                .get(&rec.t_us)
                .unwrap_or_else(|| panic!("{}: no spark at {}", r.name, rec.t_us));
            let logged = f64::from(i.advance_ddeg) / 10.0;
            assert!(
                (logged - adv).abs() < 0.5,
                "{}: {logged} vs {adv} deg",
                r.name
            );
            assert!(
                (f64::from(i.dwell_us) - dwell).abs() <= 1.0,
                "{}: dwell {} vs {dwell} us",
                r.name,
                i.dwell_us
            );
            matched += 1;
        }
    }
    assert!(matched > 500, "{}: {matched}", r.name);
}

fn attitude_within_half_a_degree_once_settled(r: &Ride) {
    // Settled: 5 filter time constants after the recording started and after the last time
    // the scooter's acceleration, averaged over the filter's 1 s time constant, exceeded
    // 0.03 m/s² (the filtered accelerometer then measures gravity only). The average, not the
    // instant: at the limit the controller's corrections are brief ±0.03-0.05 m/s² blips
    // around a mean of ~0.003 m/s², which the filter averages out.
    const SETTLE_US: u64 = 5_000_000;
    const WINDOW_US: u64 = 1_000_000;
    let attitude = &r.out.truth.attitude;
    let mut quiet_since = 0u64;
    let (mut first, mut sum) = (0usize, 0.0f64);
    let mut settled: HashMap<u64, (f64, f64)> = HashMap::new();
    for (i, (t, roll, pitch, a)) in attitude.iter().enumerate() {
        sum += a;
        while attitude[first].0 + WINDOW_US <= *t {
            sum -= attitude[first].3;
            first += 1;
        }
        let mean_a = sum / (i + 1 - first) as f64;
        if mean_a.abs() > 0.03 {
            quiet_since = *t;
        }
        if t.saturating_sub(quiet_since) >= SETTLE_US && *t >= r.start_us + SETTLE_US {
            settled.insert(*t, (*roll, *pitch));
        }
    }
    let (mut checked, mut worst) = (0, 0.0f64);
    let mut pitches = Vec::new();
    for rec in &r.records {
        if let RecordKind::Imu(s) = rec.kind {
            if let Some((roll, pitch)) = settled.get(&rec.t_us) {
                let dr = (f64::from(s.roll_cdeg) / 100.0 - roll).abs();
                let dp = (f64::from(s.pitch_cdeg) / 100.0 - pitch).abs();
                worst = worst.max(dr).max(dp);
                pitches.push(*pitch);
                checked += 1;
            }
        }
    }
    assert!(
        checked >= r.min_settled,
        "{}: {checked} settled samples",
        r.name
    );
    assert!(worst < 0.5, "{}: {worst} deg", r.name);
    eprintln!(
        "{}: {checked} settled IMU records, worst attitude error {worst:.3} deg, pitch {:.2}..{:.2} deg",
        r.name,
        pitches.iter().copied().fold(f64::INFINITY, f64::min),
        pitches.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
}

fn every_bus_frame_in_the_log(r: &Ride) {
    let mut on_bus: Vec<(u64, u16, Vec<u8>)> = r
        .out
        .truth
        .frames
        .iter()
        .filter(|(t, _)| (r.start_us..r.stop_us).contains(t))
        .map(|(t, f)| (*t, f.id, f.payload().to_vec()))
        .collect();
    let mut logged: Vec<(u64, u16, Vec<u8>)> = Vec::new();
    for rec in &r.records {
        if let RecordKind::Can(c) = rec.kind {
            // The box's own frames (the DBC's MB node) are logged as sent.
            let own =
                [MbHeartbeat::ID, MbStatus::ID, MbStats::ID, MbEngine::ID].contains(&(c.id as u16));
            let expected = if own { Direction::Tx } else { Direction::Rx };
            assert_eq!(c.direction, expected, "{}: {c:?}", r.name);
            logged.push((rec.t_us, c.id as u16, c.data().to_vec()));
        }
    }
    assert!(on_bus.len() > 4000, "{}: {}", r.name, on_bus.len());
    on_bus.sort();
    logged.sort();
    assert!(
        on_bus == logged,
        "{}: {} frames on the bus, {} logged",
        r.name,
        on_bus.len(),
        logged.len()
    );
}

#[test]
fn records_match_the_physical_truth() {
    for r in rides() {
        assert_eq!(r.out.summary.dropped, 0, "{}", r.name);
        injection_widths_within_1_us(&r);
        engine_speed_within_half_a_percent(&r);
        ignition_within_half_a_degree(&r);
        attitude_within_half_a_degree_once_settled(&r);
        every_bus_frame_in_the_log(&r);
    }
}

#[test]
fn the_hmi_stop_press_is_logged_by_the_firmware_and_ends_the_file() {
    let s = scenario::by_name("s1", 5).unwrap_or_else(|| panic!("s1"));
    let mut cfg = SimConfig::new(s, Mode::Vc, 5);
    cfg.recording_stop_at_m = Some(200.0);
    let mut sink = VecSink::default();
    let out = run(&cfg, &mut sink);
    let records = sink.records();
    let stop_press = records
        .iter()
        .position(|r| {
            matches!(r.kind, RecordKind::Event(e) if e.code == EventCode::HmiCommand
                && e.arg0 == mb_firmware::acquisition::hmi_event::RECORDING
                && e.arg1 == u32::from(scooter_bus::enums::RecordingRequest::Stop.raw()))
        })
        .unwrap_or_else(|| panic!("no HMI stop event"));
    let last = records.last().map(|r| r.kind);
    assert!(
        matches!(last, Some(RecordKind::Event(e)) if e.code == EventCode::RecordingStop),
        "{last:?}"
    );
    // The stop takes effect at the box's next millisecond poll.
    let (t_press, t_stop) = (records[stop_press].t_us, records[records.len() - 1].t_us);
    assert!(
        t_stop >= t_press && t_stop - t_press <= 1_000,
        "{t_press} {t_stop}"
    );
    assert!(
        (out.summary.recorded_distance_m - 200.0).abs() < 2.0,
        "{}",
        out.summary.recorded_distance_m
    );
    assert!(out.summary.distance_m > 400.0, "the ride goes on");
}
