//! Property tests: the hard limits hold for arbitrary inputs and arbitrary bus traffic.

use proptest::prelude::*;
use scooter_bus::{
    CruiseRequest, DrivingModeRequest, FailSafeClass, Frame, HmiCommand, HmiHeartbeat,
    IgnitionRelay, NodeState, RecordingRequest, TpsHeartbeat, TpsPosition, TpsStatus, TvaCommand,
    TvaError, TvaHeartbeat, TvaPosition, TvaRequest, TvaStatus,
};
use vc_ecu::params::{PiParamSet, DISTANCE_PER_STEP_M, V_MAX_KMH};
use vc_ecu::set_velocity::set_velocity_kmh;
use vc_ecu::velocity_controller::{gains, IntegratorGate, VelocityController};
use vc_ecu::{Inputs, Mecu, MecuConfig, SpeedInput};

/// One thing that happens on the bus or at the sensors, between control steps.
#[derive(Clone, Debug)]
enum Op {
    // `counter: None` sends the next alive counter in sequence, `Some` a chosen one;
    // `pos: None` reports the TVA at its last command.
    Tps {
        grip: f32,
        status: u8,
        cal: bool,
        offset: f32,
        counter: Option<u8>,
    },
    Tva {
        pos: Option<f32>,
        error: u8,
        status: u8,
        cal: bool,
        counter: Option<u8>,
    },
    Hmi {
        cruise: u8,
        mode: u8,
        brake: bool,
        counter: Option<u8>,
    },
    Heartbeats {
        state: u8,
        counter: Option<u8>,
    },
    Garbage {
        id: u16,
        data: [u8; 8],
        len: u8,
    },
    Speed {
        kmh: f32,
        b_scale: f32,
    },
    Step {
        gap_ms: u8,
    },
    /// The clock jumps backwards (must not panic or break a limit).
    Rewind {
        ms: u16,
    },
}

fn counter() -> impl Strategy<Value = Option<u8>> {
    prop::option::weighted(0.02, 0u8..16)
}

/// Mostly healthy values, sometimes a fault.
fn mostly(healthy: u8, any_of: std::ops::Range<u8>) -> impl Strategy<Value = u8> {
    prop_oneof![49 => Just(healthy), 1 => any_of]
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        6 => (-10.0f32..120.0, mostly(0, 0..6), any::<bool>(), prop_oneof![19 => Just(0.0f32), 1 => -20.0f32..20.0], counter())
            .prop_map(|(grip, status, cal, offset, counter)| Op::Tps { grip, status, cal, offset, counter }),
        6 => (prop::option::weighted(0.02, 0.0f32..100.0), mostly(0, 0..9), mostly(0, 0..5), any::<bool>(), counter())
            .prop_map(|(pos, error, status, cal, counter)| Op::Tva { pos, error, status, cal, counter }),
        2 => (0u8..4, 0u8..3, any::<bool>(), counter())
            .prop_map(|(cruise, mode, brake, counter)| Op::Hmi { cruise, mode, brake, counter }),
        2 => (mostly(1, 0..6), counter()).prop_map(|(state, counter)| Op::Heartbeats { state, counter }),
        1 => (0x100u16..0x320, any::<[u8; 8]>(), 0u8..9)
            .prop_map(|(id, data, len)| Op::Garbage { id, data, len }),
        2 => (0.0f32..80.0, 0.5f32..1.5).prop_map(|(kmh, b_scale)| Op::Speed { kmh, b_scale }),
        5 => (0u8..30).prop_map(|gap_ms| Op::Step { gap_ms }),
        1 => (0u16..2000).prop_map(|ms| Op::Rewind { ms }),
    ]
}

fn deliver(m: &mut Mecu, now: u64, f: Frame) {
    m.on_frame(now, f.id, f.payload());
}

/// Runs the ops against a Mecu; calls `check` with every step's output and the TVA_Command
/// decoded from the real frame.
fn run(ops: &[Op], mut check: impl FnMut(&vc_ecu::Outputs, &TvaCommand, u64)) {
    let mut m = Mecu::new(MecuConfig::default());
    let mut now: u64 = 0;
    let mut speed = (0.0f32, 1.0f32);
    let mut phase = [0.0f64; 2];
    let mut counters = [0u8; 4];
    let mut last_cmd = 0.0f32;
    let mut next = |k: usize, chosen: Option<u8>| {
        let c = chosen.unwrap_or(counters[k]);
        counters[k] = (c + 1) % 16;
        c
    };
    for op in ops {
        match *op {
            Op::Tps {
                grip,
                status,
                cal,
                offset,
                counter,
            } => {
                let f = TpsPosition {
                    counter: next(0, counter),
                    status: TpsStatus::from_raw(status.into()).unwrap_or_default(),
                    calibration_required: cal,
                    grip_position_pct: grip,
                    channel_a_pct: grip + offset,
                    channel_b_pct: grip,
                }
                .encode();
                deliver(&mut m, now, f);
            }
            Op::Tva {
                pos,
                error,
                status,
                cal,
                counter,
            } => {
                let f = TvaPosition {
                    counter: next(1, counter),
                    status: TvaStatus::from_raw(status.into()).unwrap_or_default(),
                    calibration_required: cal,
                    position_pct: pos.unwrap_or(last_cmd),
                    error: TvaError::from_raw(error.into()).unwrap_or_default(),
                }
                .encode();
                deliver(&mut m, now, f);
            }
            Op::Hmi {
                cruise,
                mode,
                brake,
                counter,
            } => {
                let f = HmiCommand {
                    counter: next(2, counter),
                    driving_mode_request: DrivingModeRequest::from_raw(mode.into())
                        .unwrap_or_default(),
                    cruise_request: CruiseRequest::from_raw(cruise.into()).unwrap_or_default(),
                    recording_request: RecordingRequest::None,
                    brake_active: brake,
                }
                .encode();
                deliver(&mut m, now, f);
            }
            Op::Heartbeats { state, counter } => {
                let node_state = NodeState::from_raw(state.into()).unwrap_or_default();
                let counter = next(3, counter);
                let (uptime_s, software_major, software_minor) = (1, 1, 0);
                deliver(
                    &mut m,
                    now,
                    TpsHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major,
                        software_minor,
                    }
                    .encode(),
                );
                deliver(
                    &mut m,
                    now,
                    TvaHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major,
                        software_minor,
                    }
                    .encode(),
                );
                deliver(
                    &mut m,
                    now,
                    HmiHeartbeat {
                        counter,
                        node_state,
                        uptime_s,
                        software_major,
                        software_minor,
                    }
                    .encode(),
                );
            }
            Op::Garbage { id, data, len } => {
                m.on_frame(now, id, &data[..usize::from(len)]);
            }
            Op::Speed { kmh, b_scale } => speed = (kmh, b_scale),
            Op::Rewind { ms } => now = now.saturating_sub(u64::from(ms) * 1000),
            Op::Step { gap_ms } => {
                // Wheel edges over the gap, then one control step.
                let gap_us = u64::from(gap_ms) * 1000 + 1000;
                for (k, (input, scale)) in
                    [(SpeedInput::FrontA, 1.0), (SpeedInput::FrontB, speed.1)]
                        .into_iter()
                        .enumerate()
                {
                    let rate =
                        f64::from(speed.0 * scale) / 3.6 / f64::from(DISTANCE_PER_STEP_M) / 1e6;
                    let end = phase[k] + rate * gap_us as f64;
                    let mut next = phase[k].floor() + 1.0;
                    while next <= end && rate > 0.0 {
                        let t = now + ((next - phase[k]) / rate) as u64;
                        m.on_wheel_edge(t, input, t as u32);
                        next += 1.0;
                    }
                    phase[k] = end - end.floor();
                }
                now += gap_us;
                let out = m.step(now, &Inputs::default());
                let cmd = out
                    .frames
                    .iter()
                    .find(|f| f.id == TvaCommand::ID)
                    .map(|f| TvaCommand::decode(f.payload()).expect("own frame decodes"))
                    .expect("TVA_Command every step");
                last_cmd = cmd.position_pct;
                check(&out, &cmd, now);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn throttle_always_within_limits(ops in prop::collection::vec(op(), 1..300)) {
        run(&ops, |out, cmd, _| {
            assert!(out.throttle_pct >= 0.0 && out.throttle_pct <= 100.0, "{}", out.throttle_pct);
            assert!(cmd.position_pct >= 0.0 && cmd.position_pct <= 100.0);
            assert!((cmd.position_pct - out.throttle_pct).abs() <= 0.005 + 1e-4);
            assert!(out.status.v_set_kmh <= V_MAX_KMH && out.status.v_set_kmh >= 0.0);
        });
    }

    #[test]
    fn no_throttle_request_accepted_in_class_3(ops in prop::collection::vec(op(), 1..300)) {
        run(&ops, |out, cmd, _| {
            if out.status.class.raw() >= FailSafeClass::ThrottleReset.raw() {
                assert_eq!(out.throttle_pct, 0.0);
                assert_eq!(cmd.position_pct, 0.0);
                assert_eq!(cmd.request, TvaRequest::Close);
                assert_eq!(out.status.v_set_kmh, 0.0);
            }
        });
    }

    #[test]
    fn class_4_always_opens_the_relay_and_latches(ops in prop::collection::vec(op(), 1..300)) {
        let mut seen_class4 = false;
        run(&ops, |out, _, _| {
            if out.status.class == FailSafeClass::EngineShutdown {
                seen_class4 = true;
            }
            if seen_class4 {
                assert_eq!(out.status.class, FailSafeClass::EngineShutdown, "latched");
                assert_eq!(out.ignition_relay, IgnitionRelay::Open);
                assert!(out.class4_latched);
            } else {
                assert_eq!(out.ignition_relay, IgnitionRelay::Closed);
            }
        });
    }

    #[test]
    fn integrator_never_winds_past_its_clamp(
        seq in prop::collection::vec((-10.0f32..60.0, -5.0f32..70.0), 1..2000),
        road in any::<bool>(),
        signed in any::<bool>(),
    ) {
        let set = if road { PiParamSet::Road } else { PiParamSet::Sim };
        let mut c = VelocityController::new(set);
        if signed {
            c.set_gate(IntegratorGate::Signed);
        }
        for (v_set, v_sc) in seq {
            let s = c.step(v_set, v_sc);
            let ki = gains(&set.params(), v_sc, v_set).ki;
            // The integrator trims the feed-forward: FF + K_I * S stays inside the I-term limits.
            let fed = s.feed_forward_pct + ki * c.integral();
            prop_assert!((-1e-3..=100.0 + 1e-3).contains(&fed), "FF + K_I * S = {}", fed);
            let fed_term = s.feed_forward_pct + s.i_term;
            prop_assert!((-1e-3..=100.0 + 1e-3).contains(&fed_term), "FF + I = {}", fed_term);
            prop_assert!(s.p_term >= -100.0 && s.p_term <= 100.0);
            prop_assert!(s.throttle_pct >= 0.0 && s.throttle_pct <= 100.0);
        }
    }

    #[test]
    fn set_velocity_never_above_45(grip in any::<f32>()) {
        let v = set_velocity_kmh(grip);
        prop_assert!((0.0..=45.0).contains(&v), "{} -> {}", grip, v);
    }
}
