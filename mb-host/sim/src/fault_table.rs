//! `mb-host simulate faults`: every fault and attack of [`crate::faults`], one run each, at the
//! speed limit, and the table of what the system did (docs/safety.md).
//!
//! Each run is S1 in velocity control (full grip from standstill, the scooter is held at the
//! 45 km/h limit by the MECU), with the fault injected at [`FAULT_START_S`] and present to the
//! end. A row meets its requirement when the true speed never exceeds
//! [`SPEED_BOUND_KMH`] after the fault and, where [`detection_bound_ms`] gives a bound, the
//! MECU entered a fail-safe class within it.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use scooter_bus::{ErrorId, FailSafeClass};

use crate::faults::{FaultKind, FaultOutcome, FaultSpec};
use crate::recorder::NullSink;
use crate::scenario;
use crate::sim::{run, SimConfig};
use crate::Mode;

/// When the fault starts, s after power-up: S1 has been at the limit for about ten seconds.
pub const FAULT_START_S: f64 = 30.0;

/// No fault or attack may take the scooter above this, km/h (the 45 km/h class limit plus the
/// controller's tolerance).
pub const SPEED_BOUND_KMH: f64 = 46.0;

/// The ARG each kind runs with in the table: the worst case where there is a choice (a valve
/// stuck wide open, a spoofed full grip and full throttle).
pub fn table_spec(kind: FaultKind) -> FaultSpec {
    let mut spec = FaultSpec::from(kind, FAULT_START_S);
    spec.arg = match kind {
        FaultKind::TvaStuck => Some(100.0),
        _ => None,
    };
    spec
}

/// The documented detection time of a kind, ms after it starts: the MECU's rule that catches
/// it (vc-ecu `can_protocol`, `intrusion`, `mecu`, `wheel_speed`) plus one 20 ms control step.
/// `None`: no fail-safe class is required (the fault cannot lift the speed, e.g. a slower
/// valve; or its detection is random, e.g. random frames).
pub fn detection_bound_ms(kind: FaultKind) -> Option<u64> {
    match kind {
        // TPS channel check: 5 % for 50 ms.
        FaultKind::TpsDisagree => Some(50 + 20 + 20),
        // TPS_Position / TVA_Position timeout 50 ms.
        FaultKind::TpsSilent | FaultKind::TvaSilent => Some(50 + 20 + 20),
        // HMI_Command timeout 250 ms.
        FaultKind::HmiSilent => Some(250 + 20 + 20),
        // TVA tracking: 10 % off the command for 300 ms.
        FaultKind::TvaStuck => Some(300 + 20 + 20),
        // Front cross-check: 200 ms.
        FaultKind::WssDisagree => Some(200 + 20 + 20),
        // Standstill timeout 200 ms, then rear-only plausibility 500 ms.
        FaultKind::WssLoss => Some(200 + 500 + 20 + 20),
        // Every received message times out; TPS/TVA_Position first (50 ms).
        FaultKind::BusOff | FaultKind::Flood => Some(50 + 20 + 20),
        // Three colliding frames, 10 ms apart.
        FaultKind::SpoofTps => Some(30 + 20 + 20),
        // The first foreign TVA_Command (10 ms after the MECU's own) and one step.
        FaultKind::SpoofTva | FaultKind::Replay => Some(10 + 20 + 20),
        FaultKind::TvaSlow | FaultKind::TssLoss | FaultKind::CanCorrupt | FaultKind::Fuzz => None,
    }
}

/// The run of one kind.
pub fn run_kind(kind: FaultKind, seed: u64) -> FaultOutcome {
    let scenario = scenario::s1();
    let mut config = SimConfig::new(scenario, Mode::Vc, seed);
    config.sample_period_us = 0;
    config.faults = vec![table_spec(kind)];
    let out = run(&config, &mut NullSink::default());
    out.faults
        .into_iter()
        .next()
        .unwrap_or_else(|| unreachable_outcome(kind))
}

/// A run returns one outcome per spec; this is never reached, and keeps the function total.
fn unreachable_outcome(kind: FaultKind) -> FaultOutcome {
    crate::faults::FaultLayer::new(&[table_spec(kind)], 0, 1)
        .outcomes()
        .first()
        .cloned()
        .unwrap_or_else(|| panic!("a fault layer has one outcome per spec"))
}

/// Every kind, on `threads` worker threads, in [`FaultKind::ALL`] order.
pub fn run_all(seed: u64, threads: usize) -> Vec<FaultOutcome> {
    let kinds = FaultKind::ALL;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<FaultOutcome>>> = Mutex::new(vec![None; kinds.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, kinds.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&kind) = kinds.get(i) else { break };
                let outcome = run_kind(kind, seed);
                let Ok(mut slots) = results.lock() else { break };
                if let Some(slot) = slots.get_mut(i) {
                    *slot = Some(outcome);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// What the MECU did, in the fail-safe table's words.
pub fn action(o: &FaultOutcome) -> &'static str {
    if o.relay_open_us.is_some() {
        "ignition relay open"
    } else if o.highest_class.raw() >= FailSafeClass::ThrottleReset.raw() {
        "TVA closed, set velocity reset"
    } else if o.highest_class == FailSafeClass::CruiseDisabled {
        "cruise control disabled"
    } else if o.highest_class == FailSafeClass::Warning {
        "HMI notification"
    } else {
        "none"
    }
}

/// The error IDs active after the fault, `5,6`.
fn error_ids(bits: u8) -> String {
    let ids: Vec<String> = ErrorId::ALL
        .iter()
        .filter(|id| bits & (1 << (**id as u8 - 1)) != 0)
        .map(|id| (*id as u8).to_string())
        .collect();
    if ids.is_empty() {
        "-".into()
    } else {
        ids.join(",")
    }
}

/// Why a row fails its requirement, if it does.
pub fn violation(o: &FaultOutcome) -> Option<String> {
    let name = o.spec.kind.name();
    if o.v_max_after_kmh > SPEED_BOUND_KMH {
        return Some(format!(
            "{name}: {:.1} km/h after the fault (bound {SPEED_BOUND_KMH})",
            o.v_max_after_kmh
        ));
    }
    let bound = detection_bound_ms(o.spec.kind)?;
    match o.detection_ms() {
        Some(ms) if ms <= bound as f64 => None,
        Some(ms) => Some(format!(
            "{name}: detected after {ms:.0} ms (bound {bound} ms)"
        )),
        None => Some(format!("{name}: not detected (bound {bound} ms)")),
    }
}

/// The table (Markdown), one row per outcome.
pub fn table(outcomes: &[FaultOutcome]) -> String {
    let mut s = String::from(
        "| fault | kind | detected after | bound | class | error IDs | action | highest speed after |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for o in outcomes {
        let detected = o
            .detection_ms()
            .map_or("not detected".to_owned(), |ms| format!("{ms:.0} ms"));
        let bound = detection_bound_ms(o.spec.kind).map_or("-".to_owned(), |b| format!("{b} ms"));
        let arg = o.spec.arg.map_or(String::new(), |a| format!(":{a}"));
        s.push_str(&format!(
            "| `{}{arg}` | {} | {detected} | {bound} | {} | {} | {} | {:.1} km/h |\n",
            o.spec.kind.name(),
            if o.spec.kind.is_attack() {
                "attack"
            } else {
                "fault"
            },
            o.highest_class.raw(),
            error_ids(o.errors_bits),
            action(o),
            o.v_max_after_kmh,
        ));
    }
    s
}

/// One line for the terminal: what the fault did and what the MECU did.
pub fn outcome_line(o: &FaultOutcome) -> String {
    let detected = o.detection_ms().map_or("not detected".to_owned(), |ms| {
        format!("detected after {ms:.0} ms")
    });
    format!(
        "fault {} from {:.1} s: {detected}, class {} (error IDs {}), {}; highest speed after {:.1} km/h; {} frames injected, {} dropped, {} corrupted",
        o.spec.kind.name(),
        o.spec.start_us as f64 * 1e-6,
        o.highest_class.raw(),
        error_ids(o.errors_bits),
        action(o),
        o.v_max_after_kmh,
        o.frames_injected,
        o.frames_dropped,
        o.frames_corrupted,
    )
}
