//! Faults and bus attacks in the loop (sensors, bus, MECU, TVA, engine controller, the box):
//! every kind keeps the scooter at or below 46 km/h, the MECU enters the fail-safe class the
//! table gives within the documented detection time and takes its action, and the box's log
//! holds the fail-safe event, the MECU_State frames that carry it and every frame of a flood.

use mb_log::{Direction, EventCode, Record, RecordKind};
use mb_sim::fault_table::{self, detection_bound_ms, FAULT_START_S, SPEED_BOUND_KMH};
use mb_sim::faults::{FaultKind, FaultOutcome, FaultSpec};
use mb_sim::recorder::VecSink;
use mb_sim::scenario;
use mb_sim::sim::{run, RunOutput, SimConfig};
use mb_sim::Mode;
use scooter_bus::messages::{MbEngine, MbHeartbeat, MbStats, MbStatus};
use scooter_bus::{ErrorId, FailSafeClass, MecuState};

/// The class and the error ID each kind must end in (`None`: only the speed bound applies).
fn expected(kind: FaultKind) -> Option<(FailSafeClass, ErrorId)> {
    use FailSafeClass::{CruiseDisabled, EngineShutdown, ThrottleReset};
    match kind {
        FaultKind::TpsDisagree | FaultKind::TpsSilent | FaultKind::SpoofTps => {
            Some((ThrottleReset, ErrorId::TpsError))
        }
        FaultKind::HmiSilent => Some((CruiseDisabled, ErrorId::HmiCanError)),
        FaultKind::WssDisagree | FaultKind::WssLoss => {
            Some((ThrottleReset, ErrorId::WssInaccuracy))
        }
        FaultKind::TvaSilent
        | FaultKind::TvaStuck
        | FaultKind::BusOff
        | FaultKind::SpoofTva
        | FaultKind::Replay
        | FaultKind::Flood => Some((EngineShutdown, ErrorId::TvaError)),
        FaultKind::TvaSlow | FaultKind::TssLoss | FaultKind::CanCorrupt | FaultKind::Fuzz => None,
    }
}

#[test]
fn every_fault_and_attack_meets_its_requirement() {
    let outcomes = fault_table::run_all(1, 2);
    assert_eq!(outcomes.len(), FaultKind::ALL.len());
    for o in &outcomes {
        let name = o.spec.kind.name();
        eprintln!("{}", fault_table::outcome_line(o));
        assert!(
            o.v_max_after_kmh > 40.0,
            "{name}: the fault starts at the limit"
        );
        assert!(o.v_max_after_kmh <= SPEED_BOUND_KMH, "{name}: {o:?}");
        assert_eq!(
            o.class_before,
            FailSafeClass::None,
            "{name}: healthy before"
        );
        assert_eq!(fault_table::violation(o), None, "{name}");
        let Some((class, id)) = expected(o.spec.kind) else {
            continue;
        };
        let bound = detection_bound_ms(o.spec.kind).unwrap_or_else(|| panic!("{name}: bound"));
        let took = o
            .detection_ms()
            .unwrap_or_else(|| panic!("{name}: not detected"));
        assert!(took <= bound as f64, "{name}: {took} ms > {bound} ms");
        assert_eq!(o.highest_class, class, "{name}");
        assert_ne!(o.errors_bits & (1 << (id as u8 - 1)), 0, "{name}: {id:?}");
        // The table's action, within the detection bound.
        let by = o.spec.start_us + bound * 1000;
        match class {
            FailSafeClass::EngineShutdown => {
                assert!(
                    o.relay_open_us.is_some_and(|t| t <= by),
                    "{name}: relay {o:?}"
                );
            }
            FailSafeClass::ThrottleReset => {
                assert!(
                    o.valve_closed_us.is_some_and(|t| t <= by),
                    "{name}: valve {o:?}"
                );
                assert_eq!(o.relay_open_us, None, "{name}: engine keeps running");
            }
            _ => assert_eq!(o.valve_closed_us, None, "{name}: throttle still accepted"),
        }
    }
}

/// S1 in velocity control with `faults`, the box's records kept.
fn ride(faults: &[&str], keep_truth: bool) -> (RunOutput, Vec<Record>) {
    let mut cfg = SimConfig::new(scenario::s1(), Mode::Vc, 1);
    cfg.sample_period_us = 0;
    cfg.keep_truth = keep_truth;
    cfg.faults = faults
        .iter()
        .map(|f| {
            f.parse::<FaultSpec>()
                .unwrap_or_else(|e| panic!("{f}: {e}"))
        })
        .collect();
    let mut sink = VecSink::default();
    let out = run(&cfg, &mut sink);
    let records = sink.records();
    (out, records)
}

/// The box's fail-safe event and a logged MECU_State with the class, after the fault.
fn logged_class(records: &[Record], after_us: u64) -> (Option<u8>, Option<FailSafeClass>) {
    let event = records.iter().rev().find_map(|r| match r.kind {
        RecordKind::Event(e) if e.code == EventCode::FailSafe && r.t_us >= after_us => {
            Some(e.arg0 as u8)
        }
        _ => None,
    });
    let state = records.iter().rev().find_map(|r| match r.kind {
        RecordKind::Can(c) if c.id == u32::from(MecuState::ID) && r.t_us >= after_us => {
            MecuState::decode(c.data()).ok().map(|s| s.fail_safe_class)
        }
        _ => None,
    });
    (event, state)
}

#[test]
fn the_box_logs_the_fail_safe_event_and_mecu_state() {
    let start_us = (FAULT_START_S * 1e6) as u64;
    // A bus-off and a flood keep MECU_State off the bus while they last; the box logs the
    // latched class once the bus is back.
    for (fault, class) in [
        ("hmi-silent@30", FailSafeClass::CruiseDisabled),
        ("tps-silent@30", FailSafeClass::ThrottleReset),
        ("spoof-tva@30", FailSafeClass::EngineShutdown),
        ("bus-off@30+2", FailSafeClass::EngineShutdown),
        ("flood@30+2", FailSafeClass::EngineShutdown),
    ] {
        let (out, records) = ride(&[fault], false);
        let o: &FaultOutcome = &out.faults[0];
        assert_eq!(o.highest_class, class, "{fault}");
        let (event, state) = logged_class(&records, start_us);
        assert_eq!(event, Some(class.raw()), "{fault}: FailSafe event");
        assert_eq!(state, Some(class), "{fault}: logged MECU_State");
    }
}

#[test]
fn under_flood_the_box_logs_every_frame_on_the_bus() {
    let (out, records) = ride(&["flood@30+2"], true);
    assert!(out.faults[0].frames_injected > 7000, "{:?}", out.faults[0]);
    let (start, stop) = (
        event_time(&records, EventCode::RecordingStart),
        event_time(&records, EventCode::RecordingStop),
    );
    // The box's own frames are logged as sent when it queues them (they wait out the flood
    // in its transmit mailbox), so the check is on what it received.
    let own = [MbHeartbeat::ID, MbStatus::ID, MbStats::ID, MbEngine::ID];
    let mut on_bus: Vec<(u64, u32, Vec<u8>)> = out
        .truth
        .frames
        .iter()
        .filter(|(t, f)| (start..stop).contains(t) && !own.contains(&f.id))
        .map(|(t, f)| (*t, u32::from(f.id), f.payload().to_vec()))
        .collect();
    let mut logged: Vec<(u64, u32, Vec<u8>)> = records
        .iter()
        .filter_map(|r| match r.kind {
            RecordKind::Can(c) if c.direction == Direction::Rx => {
                Some((r.t_us, c.id, c.data().to_vec()))
            }
            _ => None,
        })
        .collect();
    on_bus.sort();
    logged.sort();
    let dropped = out.summary.dropped as usize;
    assert_eq!(
        logged.len() + dropped,
        on_bus.len(),
        "logged {} + dropped {dropped} vs on the bus {}",
        logged.len(),
        on_bus.len()
    );
    if dropped == 0 {
        assert!(logged == on_bus, "the logged frames are the bus's");
    }
}

fn event_time(records: &[Record], code: EventCode) -> u64 {
    records
        .iter()
        .find_map(|r| match r.kind {
            RecordKind::Event(e) if e.code == code => Some(r.t_us),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no {code:?} event"))
}
