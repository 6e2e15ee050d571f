//! `Mecu` fed arbitrary timed frame sequences and wheel edges.
//!
//! Input bytes are read as operations (see [`Op::read`]): raw frames with any id, DLC and data;
//! frames of the ids the MECU reads (and of its own ids) with fuzzed payloads but a valid
//! checksum, so they get past the E2E check; well-formed sensor and HMI frames with fuzzed
//! values and counters; wheel edges; time advancing by fuzzed amounts, a control step at every
//! 20 ms boundary.
//!
//! Checked at every step:
//! * no panic;
//! * the throttle command is finite, within 0..100 % and equal to the TVA_Command frame sent;
//! * it is never above what the set-velocity rule allows: the set velocity is at most 45 km/h
//!   and, without active cruise control, at most the grip's set velocity; in original mode
//!   the command is the grip or 0; in class 3 and 4 it is 0 with request `Close`;
//! * a class-4 state, once entered, is never cleared by anything on the bus or at the sensors.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scooter_bus::e2e::fill_checksum;
use scooter_bus::{
    BusMessage, CruiseRequest, CruiseState, DrivingMode, DrivingModeRequest, FailSafeClass, Frame,
    HmiCommand, HmiHeartbeat, IgnitionRelay, MbHeartbeat, MecuState, NodeState, RecordingRequest,
    TpsHeartbeat, TpsPosition, TpsStatus, TvaCommand, TvaError, TvaHeartbeat, TvaPosition,
    TvaRequest, TvaStatus,
};
use vc_ecu::params::{CONTROL_PERIOD_US, V_MAX_KMH};
use vc_ecu::set_velocity::set_velocity_kmh;
use vc_ecu::{Mecu, MecuConfig, Outputs, SpeedInput};

/// Ids that reach the MECU's receive logic (the ones it reads and its own).
const IDS: [u16; 9] = [
    TpsPosition::ID,
    TpsHeartbeat::ID,
    TvaPosition::ID,
    TvaHeartbeat::ID,
    HmiCommand::ID,
    HmiHeartbeat::ID,
    MbHeartbeat::ID,
    TvaCommand::ID,
    MecuState::ID,
];

/// One operation read from the fuzz input.
enum Op {
    Raw(Frame),
    Checked(Frame),
    Tps {
        grip: f32,
        status: u8,
        offset: f32,
        counter: u8,
    },
    Tva {
        offset: f32,
        status: u8,
        error: u8,
        counter: u8,
    },
    Hmi {
        mode: u8,
        cruise: u8,
        brake: bool,
        counter: u8,
    },
    Heartbeats {
        state: u8,
        counter: u8,
    },
    Edge {
        input: SpeedInput,
        dt_ticks: u16,
    },
    Wait {
        us: u32,
    },
}

impl Op {
    /// The next operation and the rest of the input, `None` when it runs out.
    fn read(data: &[u8]) -> Option<(Op, &[u8])> {
        let (&tag, rest) = data.split_first()?;
        let (args, rest) = rest.split_at_checked(10)?;
        let a = |i: usize| args[i];
        let payload: [u8; 8] = args[2..10].try_into().ok()?;
        let op = match tag % 8 {
            0 => Op::Raw(Frame {
                id: u16::from_le_bytes([a(0), a(1)]) & 0x7FF,
                len: a(2) % 9,
                data: payload,
            }),
            1 => {
                let id = IDS[usize::from(a(0)) % IDS.len()];
                let mut data = payload;
                fill_checksum(id, &mut data);
                Op::Checked(Frame { id, len: 8, data })
            }
            2 => Op::Tps {
                grip: f32::from(a(0)) * 0.5 - 10.0,
                status: a(1) % 8,
                offset: f32::from(a(2) as i8) * 0.2,
                counter: a(3),
            },
            3 => Op::Tva {
                offset: f32::from(a(0) as i8) * 0.5,
                status: a(1) % 8,
                error: a(2) % 12,
                counter: a(3),
            },
            4 => Op::Hmi {
                mode: a(0) % 4,
                cruise: a(1) % 5,
                brake: a(2) & 1 == 1,
                counter: a(3),
            },
            5 => Op::Heartbeats {
                state: a(0) % 8,
                counter: a(1),
            },
            6 => Op::Edge {
                input: match a(0) % 3 {
                    0 => SpeedInput::FrontA,
                    1 => SpeedInput::FrontB,
                    _ => SpeedInput::RearTss,
                },
                dt_ticks: u16::from_le_bytes([a(1), a(2)]),
            },
            _ => Op::Wait {
                us: u32::from(u16::from_le_bytes([a(0), a(1)])) * u32::from(a(2) % 16 + 1),
            },
        };
        Some((op, rest))
    }
}

/// The fuzzed MECU and what the checks remember across steps.
struct Harness {
    mecu: Mecu,
    now_us: u64,
    next_step_us: u64,
    ticks: [u32; 3],
    last_command_pct: f32,
    class4_seen: bool,
}

impl Harness {
    fn new() -> Self {
        Self {
            mecu: Mecu::new(MecuConfig::default()),
            now_us: 0,
            next_step_us: 0,
            ticks: [0; 3],
            last_command_pct: 0.0,
            class4_seen: false,
        }
    }

    fn frame(&mut self, frame: Frame) {
        self.mecu.on_frame(self.now_us, frame.id, frame.payload());
    }

    fn apply(&mut self, op: Op) {
        match op {
            Op::Raw(frame) | Op::Checked(frame) => self.frame(frame),
            Op::Tps {
                grip,
                status,
                offset,
                counter,
            } => self.frame(
                TpsPosition {
                    counter: counter % 16,
                    status: TpsStatus::from_raw(status.into()).unwrap_or_default(),
                    calibration_required: false,
                    grip_position_pct: grip,
                    channel_a_pct: grip + offset,
                    channel_b_pct: grip,
                }
                .encode(),
            ),
            Op::Tva {
                offset,
                status,
                error,
                counter,
            } => self.frame(
                TvaPosition {
                    counter: counter % 16,
                    status: TvaStatus::from_raw(status.into()).unwrap_or_default(),
                    calibration_required: false,
                    position_pct: (self.last_command_pct + offset).clamp(0.0, 100.0),
                    error: TvaError::from_raw(error.into()).unwrap_or_default(),
                }
                .encode(),
            ),
            Op::Hmi {
                mode,
                cruise,
                brake,
                counter,
            } => self.frame(
                HmiCommand {
                    counter: counter % 16,
                    driving_mode_request: DrivingModeRequest::from_raw(mode.into())
                        .unwrap_or_default(),
                    cruise_request: CruiseRequest::from_raw(cruise.into()).unwrap_or_default(),
                    recording_request: RecordingRequest::None,
                    brake_active: brake,
                }
                .encode(),
            ),
            Op::Heartbeats { state, counter } => {
                let node_state = NodeState::from_raw(state.into()).unwrap_or_default();
                let counter = counter % 16;
                let uptime_s = (self.now_us / 1_000_000) as u16;
                self.frame(
                    TpsHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major: 0,
                        software_minor: 1,
                    }
                    .encode(),
                );
                self.frame(
                    TvaHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major: 0,
                        software_minor: 1,
                    }
                    .encode(),
                );
                self.frame(
                    HmiHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major: 0,
                        software_minor: 1,
                    }
                    .encode(),
                );
            }
            Op::Edge { input, dt_ticks } => {
                let k = input as usize;
                self.ticks[k] = self.ticks[k].wrapping_add(u32::from(dt_ticks));
                self.mecu.on_wheel_edge(self.now_us, input, self.ticks[k]);
            }
            Op::Wait { us } => {
                let until = self.now_us.saturating_add(u64::from(us));
                while self.next_step_us <= until {
                    self.now_us = self.next_step_us;
                    let out = self.mecu.step(self.now_us, &Default::default());
                    self.check(&out);
                    self.next_step_us += CONTROL_PERIOD_US;
                }
                self.now_us = until;
            }
        }
    }

    fn check(&mut self, out: &Outputs) {
        let throttle = out.throttle_pct;
        let status = &out.status;
        assert!(
            throttle.is_finite() && (0.0..=100.0).contains(&throttle),
            "{throttle}"
        );
        let sent = out
            .frames
            .iter()
            .find(|f| f.id == TvaCommand::ID)
            .expect("TVA_Command");
        let cmd = TvaCommand::decode(sent.payload()).expect("own TVA_Command decodes");
        assert!(
            (cmd.position_pct - throttle).abs() <= 0.005 + 1e-4,
            "{cmd:?} vs {throttle}"
        );
        assert!(
            status.v_set_kmh >= 0.0 && status.v_set_kmh <= V_MAX_KMH,
            "{status:?}"
        );
        match status.mode {
            DrivingMode::VelocityControl if status.cruise != CruiseState::Active => {
                assert!(
                    status.v_set_kmh <= set_velocity_kmh(status.grip_pct),
                    "{status:?}"
                );
            }
            DrivingMode::Original => {
                assert!(
                    throttle == 0.0 || throttle == status.grip_pct,
                    "{throttle} {status:?}"
                );
            }
            _ => {}
        }
        if status.class.raw() >= FailSafeClass::ThrottleReset.raw() {
            assert_eq!(throttle, 0.0);
            assert_eq!(status.v_set_kmh, 0.0);
            assert_eq!(cmd.request, TvaRequest::Close);
        }
        if status.class == FailSafeClass::EngineShutdown {
            self.class4_seen = true;
        }
        if self.class4_seen {
            assert_eq!(
                status.class,
                FailSafeClass::EngineShutdown,
                "class 4 cleared"
            );
            assert_eq!(out.ignition_relay, IgnitionRelay::Open);
            assert!(out.class4_latched);
        }
        self.last_command_pct = throttle;
    }
}

fuzz_target!(|data: &[u8]| {
    let mut harness = Harness::new();
    let mut rest = data;
    while let Some((op, next)) = Op::read(rest) {
        harness.apply(op);
        rest = next;
    }
    // Let every timeout run out at the end.
    harness.apply(Op::Wait { us: 2_000_000 });
});
