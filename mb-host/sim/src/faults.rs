//! Faults and bus attacks, injected between the simulator's components: sensor faults at the
//! sensors (wheel edges, the TPS's channels, the valve's mechanics), bus faults and rogue nodes
//! on the bus. Every component itself stays healthy code; this layer only changes what passes
//! between them.
//!
//! A fault is written `KIND[@START_S[+DURATION_S]][:ARG]` (see [`FaultSpec`]): without a start
//! it is present from power-up, without a duration until the end of the ride.
//!
//! | kind | where | what | ARG (default) |
//! |---|---|---|---|
//! | `tps-disagree` | TPS | channel B reads ARG % above channel A (the TPS reports their mean) | offset % (15) |
//! | `tps-silent` | TPS | sends nothing | |
//! | `tva-silent` | TVA | sends nothing (the valve still moves) | |
//! | `hmi-silent` | HMI | sends nothing | |
//! | `tva-stuck` | valve | stuck at ARG % (default: where it is when the fault starts) | position % |
//! | `tva-slow` | valve | moves ARG times slower (rate limit and time constant) | factor (10) |
//! | `wss-disagree` | front sensor B | every other tooth missing (reads half the speed) | |
//! | `wss-loss` | front sensors A and B | no edges | |
//! | `tss-loss` | rear TSS | no edges into the MECU | |
//! | `can-corrupt` | bus | one payload bit flipped in ARG of the frames, past the CAN CRC | share 0..1 (0.05) |
//! | `bus-off` | MECU's controller | the MECU sends and receives nothing | |
//! | `spoof-tps` | rogue node | TPS_Position with grip ARG %, valid CRC, counter one ahead of the real TPS, 5 ms after each real frame | grip % (100) |
//! | `spoof-tva` | rogue node | TVA_Command to ARG %, valid CRC, counter one ahead of the MECU's, 10 ms after each real one | position % (100) |
//! | `replay` | rogue node | the ARG seconds of bus traffic before the start sent again, in their original timing | seconds (2) |
//! | `flood` | rogue node | id 0x000 at full bus load: no other frame wins arbitration | |
//! | `fuzz` | rogue node | random ids, DLCs and data at ARG frames/s | frames/s (1000) |
//!
//! What `tss-loss` does not model: with the original TSS selected (original mode) the engine
//! controller would lose its speed input too; the fault runs are in velocity control, where it
//! sees the emulated TSS.

use std::collections::VecDeque;
use std::str::FromStr;

use clap::ValueEnum;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use scooter_bus::{
    FailSafeClass, Frame, HmiCommand, HmiHeartbeat, HmiRtcSet, TpsHeartbeat, TpsPosition,
    TpsStatus, TvaCommand, TvaHeartbeat, TvaPosition, TvaRequest,
};
use vc_ecu::mecu::Status;
use vc_ecu::wheel_speed::SpeedInput;

use crate::sensors::Edge;
use crate::sim::Origin;

/// Classic CAN at 500 kbit/s: one bit, ns.
const BIT_NS: u64 = 2_000;

/// Worst-case length of a standard frame with 8 data bytes, bits, stuff bits included
/// (8n + 47 + floor((34 + 8n - 1) / 4) for n = 8): a flood frame every 270 us.
const FLOOD_FRAME_BITS: u64 = 135;

/// What kind of fault or attack.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, ValueEnum)]
pub enum FaultKind {
    /// The TPS's two channels disagree by ARG % (15).
    TpsDisagree,
    /// The TPS sends nothing.
    TpsSilent,
    /// The TVA sends nothing.
    TvaSilent,
    /// The HMI sends nothing.
    HmiSilent,
    /// The valve is stuck at ARG % (default: where it is).
    TvaStuck,
    /// The valve moves ARG times slower (10).
    TvaSlow,
    /// Front sensor B misses every other tooth.
    WssDisagree,
    /// Both front sensors give no edges.
    WssLoss,
    /// The rear TSS gives no edges.
    TssLoss,
    /// A bit flipped in ARG (0.05) of the frames.
    CanCorrupt,
    /// The MECU's CAN controller is bus-off.
    BusOff,
    /// A rogue TPS_Position with grip ARG % (100).
    SpoofTps,
    /// A rogue TVA_Command to ARG % (100).
    SpoofTva,
    /// The ARG s (2) of traffic before the start, sent again.
    Replay,
    /// Id 0x000 at full bus load.
    Flood,
    /// Random frames at ARG frames/s (1000).
    Fuzz,
}

impl FaultKind {
    /// Every kind, faults first, then attacks.
    pub const ALL: [FaultKind; 16] = [
        FaultKind::TpsDisagree,
        FaultKind::TpsSilent,
        FaultKind::TvaSilent,
        FaultKind::HmiSilent,
        FaultKind::TvaStuck,
        FaultKind::TvaSlow,
        FaultKind::WssDisagree,
        FaultKind::WssLoss,
        FaultKind::TssLoss,
        FaultKind::CanCorrupt,
        FaultKind::BusOff,
        FaultKind::SpoofTps,
        FaultKind::SpoofTva,
        FaultKind::Replay,
        FaultKind::Flood,
        FaultKind::Fuzz,
    ];

    /// The name on the command line (`tps-disagree`, ...).
    pub fn name(self) -> String {
        self.to_possible_value()
            .map(|v| v.get_name().to_owned())
            .unwrap_or_default()
    }

    /// A rogue node's doing rather than a part failing.
    pub fn is_attack(self) -> bool {
        matches!(
            self,
            FaultKind::SpoofTps
                | FaultKind::SpoofTva
                | FaultKind::Replay
                | FaultKind::Flood
                | FaultKind::Fuzz
        )
    }

    /// ARG when none is given (`None`: the kind takes none, or its default depends on the ride).
    fn default_arg(self) -> Option<f64> {
        match self {
            FaultKind::TpsDisagree => Some(15.0),
            FaultKind::TvaSlow => Some(10.0),
            FaultKind::CanCorrupt => Some(0.05),
            FaultKind::SpoofTps | FaultKind::SpoofTva => Some(100.0),
            FaultKind::Replay => Some(2.0),
            FaultKind::Fuzz => Some(1000.0),
            _ => None,
        }
    }

    /// The values ARG may take, and what it is (for the error message); `None`: no ARG.
    fn arg_range(self) -> Option<(f64, f64, &'static str)> {
        match self {
            FaultKind::TpsDisagree => Some((-100.0, 100.0, "a channel offset in %")),
            FaultKind::TvaStuck | FaultKind::SpoofTva => {
                Some((0.0, 100.0, "a valve position in %"))
            }
            FaultKind::SpoofTps => Some((0.0, 100.0, "a grip position in %")),
            FaultKind::TvaSlow => Some((1.0, 1000.0, "a slow-down factor")),
            FaultKind::CanCorrupt => Some((0.0, 1.0, "a share of frames, 0..1")),
            FaultKind::Replay => Some((0.02, 60.0, "seconds of traffic")),
            FaultKind::Fuzz => Some((1.0, 3700.0, "frames per second")),
            _ => None,
        }
    }
}

/// One fault or attack of a run: `KIND[@START_S[+DURATION_S]][:ARG]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultSpec {
    /// What.
    pub kind: FaultKind,
    /// From, us after power-up.
    pub start_us: u64,
    /// For how long, us (`None`: to the end of the ride).
    pub duration_us: Option<u64>,
    /// The kind's argument, if given (see the module table for the defaults).
    pub arg: Option<f64>,
}

/// Why a `--fault` value does not parse.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FaultSpecError {
    /// Not one of the kinds.
    #[error("unknown fault `{0}` (known: {known})", known = known_kinds())]
    UnknownKind(String),
    /// START or DURATION is not a non-negative number of seconds.
    #[error("`{0}` is not a time in seconds (KIND@START_S+DURATION_S)")]
    BadTime(String),
    /// ARG is not a number, or out of its range.
    #[error("`{kind}` takes {what} from {min} to {max} as ARG, not `{arg}`")]
    BadArg {
        kind: String,
        arg: String,
        what: &'static str,
        min: f64,
        max: f64,
    },
    /// ARG given to a kind that takes none.
    #[error("`{0}` takes no ARG")]
    NoArg(String),
}

fn known_kinds() -> String {
    FaultKind::ALL
        .iter()
        .map(|k| k.name())
        .collect::<Vec<_>>()
        .join(", ")
}

fn seconds(text: &str) -> Result<u64, FaultSpecError> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.0..=1e6).contains(&s) => Ok((s * 1e6).round() as u64),
        _ => Err(FaultSpecError::BadTime(text.to_owned())),
    }
}

impl FromStr for FaultSpec {
    type Err = FaultSpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (head, arg_text) = match text.split_once(':') {
            Some((h, a)) => (h, Some(a)),
            None => (text, None),
        };
        let (kind_text, timing) = match head.split_once('@') {
            Some((k, t)) => (k, Some(t)),
            None => (head, None),
        };
        let kind = FaultKind::from_str(kind_text, true)
            .map_err(|_| FaultSpecError::UnknownKind(kind_text.to_owned()))?;
        let (start_us, duration_us) = match timing {
            None => (0, None),
            Some(t) => match t.split_once('+') {
                Some((s, d)) => (seconds(s)?, Some(seconds(d)?)),
                None => (seconds(t)?, None),
            },
        };
        let arg = match (arg_text, kind.arg_range()) {
            (None, _) => None,
            (Some(_), None) => return Err(FaultSpecError::NoArg(kind.name())),
            (Some(a), Some((min, max, what))) => match a.parse::<f64>() {
                Ok(v) if v.is_finite() && (min..=max).contains(&v) => Some(v),
                _ => {
                    return Err(FaultSpecError::BadArg {
                        kind: kind.name(),
                        arg: a.to_owned(),
                        what,
                        min,
                        max,
                    })
                }
            },
        };
        Ok(Self {
            kind,
            start_us,
            duration_us,
            arg,
        })
    }
}

impl FaultSpec {
    /// A fault of `kind` from `start_s` to the end of the ride, with its default ARG.
    pub fn from(kind: FaultKind, start_s: f64) -> Self {
        Self {
            kind,
            start_us: (start_s.max(0.0) * 1e6) as u64,
            duration_us: None,
            arg: None,
        }
    }

    /// Present at `t_us`.
    pub fn active(&self, t_us: u64) -> bool {
        t_us >= self.start_us
            && self
                .duration_us
                .is_none_or(|d| t_us < self.start_us.saturating_add(d))
    }

    fn arg_or_default(&self) -> Option<f64> {
        self.arg.or(self.kind.default_arg())
    }
}

/// The valve's mechanics in this step (the TVA node's own position loop works within them).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum ValveMechanics {
    /// As built.
    #[default]
    Healthy,
    /// Does not move from this opening, %.
    Stuck { pct: f64 },
    /// Its rate limit and time constant are this many times slower.
    Slow { factor: f64 },
}

/// What one fault did and what the system did about it (filled while the run goes on).
#[derive(Clone, Debug, PartialEq)]
pub struct FaultOutcome {
    /// The fault.
    pub spec: FaultSpec,
    /// The MECU's class in its last step before the start.
    pub class_before: FailSafeClass,
    /// ... and its active errors (`MECU_State.ActiveErrors` bits).
    pub errors_before: u8,
    /// First MECU step at or after the start with a class or an error ID not active before,
    /// us after power-up.
    pub detected_us: Option<u64>,
    /// Highest fail-safe class from the start on.
    pub highest_class: FailSafeClass,
    /// Every error ID active from the start on, as `MECU_State.ActiveErrors` bits.
    pub errors_bits: u8,
    /// The ignition relay opened (first MECU step with it open), us.
    pub relay_open_us: Option<u64>,
    /// The MECU closed the valve (first step with request Close after the start), us.
    pub valve_closed_us: Option<u64>,
    /// Highest true speed from the start on, km/h.
    pub v_max_after_kmh: f64,
    /// Frames a rogue node put on the bus.
    pub frames_injected: u64,
    /// Frames removed from the bus (silent nodes, bus-off, lost arbitration under flood).
    pub frames_dropped: u64,
    /// Frames with a bit flipped.
    pub frames_corrupted: u64,
}

impl FaultOutcome {
    fn new(spec: FaultSpec) -> Self {
        Self {
            spec,
            class_before: FailSafeClass::None,
            errors_before: 0,
            detected_us: None,
            highest_class: FailSafeClass::None,
            errors_bits: 0,
            relay_open_us: None,
            valve_closed_us: None,
            v_max_after_kmh: 0.0,
            frames_injected: 0,
            frames_dropped: 0,
            frames_corrupted: 0,
        }
    }

    /// Detection time after the start, ms.
    pub fn detection_ms(&self) -> Option<f64> {
        self.detected_us
            .map(|t| t.saturating_sub(self.spec.start_us) as f64 / 1000.0)
    }
}

/// A rogue node's schedule and memory for one spec.
#[derive(Clone, Debug, Default)]
struct Rogue {
    /// Next time the rogue sends (spoofing: a fixed offset after the frame it shadows).
    due_us: Option<u64>,
    /// Alive counter of the last real frame it shadows.
    last_counter: u8,
    /// Replay: the traffic recorded before the start, and the next frame to send.
    recorded: VecDeque<(u64, Frame)>,
    replay_next: usize,
    replay_round: u64,
    /// Flood and fuzz: bus time owed, ns (frames are sent as whole frames).
    owed_ns: u64,
    /// Front sensor B edges seen (every other one is dropped).
    b_edges: u64,
    /// Stuck position, fixed at the start.
    stuck_pct: Option<f64>,
}

/// The fault and attack layer of one run.
#[derive(Clone, Debug)]
pub struct FaultLayer {
    specs: Vec<FaultSpec>,
    rogues: Vec<Rogue>,
    outcomes: Vec<FaultOutcome>,
    rng: Pcg64Mcg,
    step_us: u64,
}

/// Ids the TPS, TVA and HMI nodes send.
const TPS_IDS: [u16; 2] = [TpsPosition::ID, TpsHeartbeat::ID];
const TVA_IDS: [u16; 2] = [TvaPosition::ID, TvaHeartbeat::ID];
const HMI_IDS: [u16; 3] = [HmiCommand::ID, HmiHeartbeat::ID, HmiRtcSet::ID];

impl FaultLayer {
    /// The layer for these faults, called every `step_us` (the simulator's step); `seed`
    /// drives corruption and fuzzing.
    pub fn new(specs: &[FaultSpec], seed: u64, step_us: u64) -> Self {
        Self {
            specs: specs.to_vec(),
            rogues: vec![Rogue::default(); specs.len()],
            outcomes: specs.iter().copied().map(FaultOutcome::new).collect(),
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0xFA17),
            step_us: step_us.max(1),
        }
    }

    /// No faults: every hook passes everything through.
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// What happened, one entry per spec, in the order given.
    pub fn outcomes(&self) -> &[FaultOutcome] {
        &self.outcomes
    }

    fn active(&self, kind: FaultKind, t_us: u64) -> bool {
        self.specs.iter().any(|s| s.kind == kind && s.active(t_us))
    }

    /// The MECU's CAN controller takes part in the bus (not bus-off).
    pub fn mecu_connected(&self, t_us: u64) -> bool {
        !self.active(FaultKind::BusOff, t_us)
    }

    /// The bus in this step: the frames the nodes want to send, in order, with their origin;
    /// removes, alters and adds frames as the active faults and attacks say. What is left is
    /// what every receiver sees.
    pub(crate) fn on_bus(&mut self, t_us: u64, bus: &mut Vec<(Origin, Frame)>) {
        if self.is_empty() {
            return;
        }
        self.record_for_replay(t_us, bus);
        for i in 0..self.specs.len() {
            let spec = self.specs[i];
            if !spec.active(t_us) {
                continue;
            }
            let before = bus.len();
            match spec.kind {
                FaultKind::TpsSilent => bus.retain(|(s, f)| !from_node(*s, f, &TPS_IDS)),
                FaultKind::TvaSilent => bus.retain(|(s, f)| !from_node(*s, f, &TVA_IDS)),
                FaultKind::HmiSilent => bus.retain(|(s, f)| !from_node(*s, f, &HMI_IDS)),
                FaultKind::BusOff => bus.retain(|(s, _)| *s != Origin::Mecu),
                FaultKind::TpsDisagree => {
                    let offset = spec.arg_or_default().unwrap_or(0.0) as f32;
                    for (_, f) in bus.iter_mut() {
                        disagree(f, offset);
                    }
                }
                FaultKind::CanCorrupt => {
                    let rate = spec.arg_or_default().unwrap_or(0.0);
                    for (_, f) in bus.iter_mut() {
                        if f.len > 0 && self.rng.random::<f64>() < rate {
                            let bit = self.rng.random_range(0..u32::from(f.len) * 8);
                            f.data[(bit / 8) as usize] ^= 1 << (bit % 8);
                            self.outcomes[i].frames_corrupted += 1;
                        }
                    }
                }
                FaultKind::SpoofTps => self.spoof_tps(i, t_us, bus),
                FaultKind::SpoofTva => self.spoof_tva(i, t_us, bus),
                FaultKind::Replay => self.replay(i, t_us, bus),
                FaultKind::Flood => {
                    // Nothing else wins arbitration against id 0x000.
                    let n = self.bus_frames_owed(i, FLOOD_FRAME_BITS * BIT_NS);
                    let o = &mut self.outcomes[i];
                    o.frames_dropped += bus.len() as u64;
                    o.frames_injected += n;
                    bus.clear();
                    for _ in 0..n {
                        bus.push((
                            Origin::Rogue,
                            Frame {
                                id: 0,
                                len: 8,
                                data: [0; 8],
                            },
                        ));
                    }
                    continue;
                }
                FaultKind::Fuzz => {
                    let rate = spec.arg_or_default().unwrap_or(0.0).max(1.0);
                    let n = self.bus_frames_owed(i, (1e9 / rate) as u64);
                    for _ in 0..n {
                        let len = self.rng.random_range(0..=8u8);
                        let mut data = [0u8; 8];
                        for b in data.iter_mut().take(usize::from(len)) {
                            *b = self.rng.random();
                        }
                        let id = self.rng.random_range(0..=0x7FFu16);
                        bus.push((Origin::Rogue, Frame { id, len, data }));
                    }
                }
                _ => {}
            }
            let after = bus.len();
            let o = &mut self.outcomes[i];
            if after > before {
                o.frames_injected += (after - before) as u64;
            } else {
                o.frames_dropped += (before - after) as u64;
            }
        }
    }

    /// Whole frames of `frame_ns` bus time each that fit into this step, carrying the
    /// remainder to the next step.
    fn bus_frames_owed(&mut self, i: usize, frame_ns: u64) -> u64 {
        let rogue = &mut self.rogues[i];
        rogue.owed_ns += self.step_us * 1000;
        let n = rogue.owed_ns / frame_ns.max(1);
        rogue.owed_ns -= n * frame_ns;
        n
    }

    fn spoof_tps(&mut self, i: usize, t_us: u64, bus: &mut Vec<(Origin, Frame)>) {
        let grip = self.specs[i].arg_or_default().unwrap_or(100.0) as f32;
        let rogue = &mut self.rogues[i];
        for (_, f) in bus.iter() {
            if f.id == TpsPosition::ID {
                rogue.last_counter = scooter_bus::e2e::counter(f.payload());
                rogue.due_us = Some(t_us + 5_000);
            }
        }
        if rogue.due_us.is_some_and(|due| t_us >= due) {
            rogue.due_us = None;
            let frame = TpsPosition {
                counter: (rogue.last_counter + 1) % 16,
                status: TpsStatus::Ok,
                calibration_required: false,
                grip_position_pct: grip,
                channel_a_pct: grip,
                channel_b_pct: grip,
            }
            .encode();
            bus.push((Origin::Rogue, frame));
        }
    }

    fn spoof_tva(&mut self, i: usize, t_us: u64, bus: &mut Vec<(Origin, Frame)>) {
        let position_pct = self.specs[i].arg_or_default().unwrap_or(100.0) as f32;
        let rogue = &mut self.rogues[i];
        for (s, f) in bus.iter() {
            if *s == Origin::Mecu && f.id == TvaCommand::ID {
                rogue.last_counter = scooter_bus::e2e::counter(f.payload());
                rogue.due_us = Some(t_us + 10_000);
            }
        }
        if rogue.due_us.is_some_and(|due| t_us >= due) {
            rogue.due_us = None;
            let frame = TvaCommand {
                counter: (rogue.last_counter + 1) % 16,
                request: TvaRequest::Position,
                position_pct,
            }
            .encode();
            bus.push((Origin::Rogue, frame));
        }
    }

    /// Keeps the traffic of the `ARG` seconds before each replay's start.
    fn record_for_replay(&mut self, t_us: u64, bus: &[(Origin, Frame)]) {
        for (spec, rogue) in self.specs.iter().zip(self.rogues.iter_mut()) {
            if spec.kind != FaultKind::Replay || t_us >= spec.start_us {
                continue;
            }
            let window_us = (spec.arg_or_default().unwrap_or(2.0) * 1e6) as u64;
            rogue.recorded.extend(bus.iter().map(|(_, f)| (t_us, *f)));
            while rogue
                .recorded
                .front()
                .is_some_and(|(t, _)| t_us.saturating_sub(*t) > window_us)
            {
                rogue.recorded.pop_front();
            }
        }
    }

    /// Sends the recorded traffic again, shifted to start at the spec's start, over and over.
    fn replay(&mut self, i: usize, t_us: u64, bus: &mut Vec<(Origin, Frame)>) {
        let start_us = self.specs[i].start_us;
        let rogue = &mut self.rogues[i];
        let (Some(first), Some(last)) = (rogue.recorded.front(), rogue.recorded.back()) else {
            return;
        };
        let (t_first, t_last) = (first.0, last.0);
        let span_us = t_last - t_first + 1_000;
        let since_start = t_us - start_us;
        let (round, into) = (since_start / span_us, since_start % span_us);
        if round != rogue.replay_round {
            rogue.replay_round = round;
            rogue.replay_next = 0;
        }
        while let Some(&(t, f)) = rogue.recorded.get(rogue.replay_next) {
            if t - t_first > into {
                break;
            }
            bus.push((Origin::Rogue, f));
            rogue.replay_next += 1;
        }
    }

    /// The wheel-speed edges of this step into the MECU, as the sensors' faults leave them.
    pub fn on_wheel_edges(&mut self, t_us: u64, edges: &mut Vec<Edge>) {
        if self.is_empty() {
            return;
        }
        let loss = self.active(FaultKind::WssLoss, t_us);
        let tss_loss = self.active(FaultKind::TssLoss, t_us);
        let disagree = self
            .specs
            .iter()
            .position(|s| s.kind == FaultKind::WssDisagree && s.active(t_us));
        edges.retain(|e| match e.input {
            SpeedInput::FrontA => !loss,
            SpeedInput::FrontB => {
                !loss
                    && disagree.is_none_or(|i| {
                        self.rogues[i].b_edges += 1;
                        self.rogues[i].b_edges % 2 == 0
                    })
            }
            SpeedInput::RearTss => !tss_loss,
        });
    }

    /// The valve's mechanics now; `position_pct` is where it is (a stuck valve stays there).
    pub fn valve(&mut self, t_us: u64, position_pct: f64) -> ValveMechanics {
        for (spec, rogue) in self.specs.iter().zip(self.rogues.iter_mut()) {
            if !spec.active(t_us) {
                continue;
            }
            match spec.kind {
                FaultKind::TvaStuck => {
                    let pct = *rogue
                        .stuck_pct
                        .get_or_insert(spec.arg.unwrap_or(position_pct));
                    return ValveMechanics::Stuck { pct };
                }
                FaultKind::TvaSlow => {
                    return ValveMechanics::Slow {
                        factor: spec.arg_or_default().unwrap_or(10.0),
                    }
                }
                _ => {}
            }
        }
        ValveMechanics::Healthy
    }

    /// A MECU control step's outcome (whether the MECU is on the bus or not).
    pub fn observe_step(
        &mut self,
        t_us: u64,
        status: &Status,
        valve_closed: bool,
        relay_open: bool,
    ) {
        let errors = status.active_errors.bits();
        for o in self.outcomes.iter_mut() {
            if t_us < o.spec.start_us {
                o.class_before = status.class;
                o.errors_before = errors;
                continue;
            }
            let new_errors = errors & !o.errors_before;
            if o.detected_us.is_none()
                && (status.class.raw() > o.class_before.raw() || new_errors != 0)
            {
                o.detected_us = Some(t_us);
            }
            if status.class.raw() > o.highest_class.raw() {
                o.highest_class = status.class;
            }
            o.errors_bits |= errors;
            if relay_open && o.relay_open_us.is_none() {
                o.relay_open_us = Some(t_us);
            }
            if valve_closed && o.valve_closed_us.is_none() {
                o.valve_closed_us = Some(t_us);
            }
        }
    }

    /// The true speed after a plant step, km/h.
    pub fn observe_speed(&mut self, t_us: u64, v_kmh: f64) {
        for o in self.outcomes.iter_mut() {
            if t_us >= o.spec.start_us {
                o.v_max_after_kmh = o.v_max_after_kmh.max(v_kmh);
            }
        }
    }
}

fn from_node(origin: Origin, frame: &Frame, ids: &[u16]) -> bool {
    origin == Origin::Node && ids.contains(&frame.id)
}

/// The TPS with channel B `offset` % off channel A: what it reports (re-encoded with its own
/// counter; a frame that does not decode is left as it is).
fn disagree(frame: &mut Frame, offset: f32) {
    if frame.id != TpsPosition::ID {
        return;
    }
    let Ok(mut tps) = TpsPosition::decode(frame.payload()) else {
        return;
    };
    tps.channel_b_pct = (tps.channel_a_pct + offset).clamp(-50.0, 150.0);
    tps.grip_position_pct = (0.5 * (tps.channel_a_pct + tps.channel_b_pct)).clamp(0.0, 100.0);
    *frame = tps.encode();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_with_time_window_and_arg() {
        let s: FaultSpec = "tva-stuck@20+5:80".parse().unwrap();
        assert_eq!(s.kind, FaultKind::TvaStuck);
        assert_eq!(
            (s.start_us, s.duration_us, s.arg),
            (20_000_000, Some(5_000_000), Some(80.0))
        );
        assert!(s.active(20_000_000) && s.active(24_999_999) && !s.active(25_000_000));
        let s: FaultSpec = "can-corrupt:0.1".parse().unwrap();
        assert_eq!((s.start_us, s.duration_us, s.arg), (0, None, Some(0.1)));
        let s: FaultSpec = "flood@12.5".parse().unwrap();
        assert_eq!((s.start_us, s.duration_us), (12_500_000, None));
        for k in FaultKind::ALL {
            assert_eq!(k.name().parse::<FaultSpec>().unwrap().kind, k);
        }
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        let e = "tva-stuk".parse::<FaultSpec>().unwrap_err();
        assert!(e.to_string().contains("tva-stuck"), "{e}");
        assert_eq!(
            "flood@x".parse::<FaultSpec>().unwrap_err(),
            FaultSpecError::BadTime("x".into())
        );
        assert!(matches!(
            "can-corrupt:2".parse::<FaultSpec>().unwrap_err(),
            FaultSpecError::BadArg { .. }
        ));
        assert_eq!(
            "bus-off:3".parse::<FaultSpec>().unwrap_err(),
            FaultSpecError::NoArg("bus-off".into())
        );
        assert!("spoof-tps@-1".parse::<FaultSpec>().is_err());
    }

    #[test]
    fn flood_takes_the_whole_bus() {
        let mut layer = FaultLayer::new(&[FaultSpec::from(FaultKind::Flood, 0.0)], 1, 1000);
        let mut sent = 0;
        for t in 0..1000u64 {
            let mut bus = vec![(
                Origin::Mecu,
                Frame {
                    id: 0x101,
                    len: 8,
                    data: [0; 8],
                },
            )];
            layer.on_bus(t * 1000, &mut bus);
            assert!(bus.iter().all(|(_, f)| f.id == 0));
            sent += bus.len();
        }
        // One second of 135-bit frames at 500 kbit/s.
        assert_eq!(sent, 3703);
        assert_eq!(layer.outcomes()[0].frames_dropped, 1000);
        assert_eq!(layer.outcomes()[0].frames_injected, 3703);
    }

    #[test]
    fn silent_nodes_and_bus_off_remove_only_their_frames() {
        let specs = ["tps-silent".parse().unwrap(), "bus-off@1".parse().unwrap()];
        let mut layer = FaultLayer::new(&specs, 1, 1000);
        let frames = [
            (Origin::Node, TpsPosition::default().encode()),
            (Origin::Node, TvaPosition::default().encode()),
            (Origin::Mecu, TvaCommand::default().encode()),
        ];
        let mut bus = frames.to_vec();
        layer.on_bus(0, &mut bus);
        assert_eq!(bus.len(), 2);
        assert!(layer.mecu_connected(0));
        let mut bus = frames.to_vec();
        layer.on_bus(1_000_000, &mut bus);
        assert_eq!(bus, vec![frames[1]]);
        assert!(!layer.mecu_connected(1_000_000));
    }
}
