//! Table-driven fail-safe test: every error of the paper's table and every CAN timeout,
//! injected into a running controller through real encoded frames and sensor edges. For each
//! case: detection time, class, the table's action, the HMI notification (decoded
//! `MECU_State`), and the documented recovery rule.

mod common;

use common::{Fault, Msg, Rig};
use scooter_bus::{
    CruiseRequest, CruiseState, ErrorId, FailSafeClass, IgnitionRelay, NodeState, TpsStatus,
    TvaError, TvaRequest, TvaStatus,
};
use vc_ecu::{Mecu, MecuConfig};

struct Case {
    name: &'static str,
    id: ErrorId,
    inject: fn(&mut Rig),
    clear: fn(&mut Rig),
    /// Detection must happen within this (timeout or debounce + one step + margin).
    detect_within_ms: u64,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "TPS calibration required",
            id: ErrorId::TpsCalibrationRequired,
            inject: |r| r.tps_calibration = true,
            clear: |r| r.tps_calibration = false,
            detect_within_ms: 40,
        },
        Case {
            name: "TVA calibration required",
            id: ErrorId::TvaCalibrationRequired,
            inject: |r| r.tva_calibration = true,
            clear: |r| r.tva_calibration = false,
            detect_within_ms: 40,
        },
        Case {
            name: "HMI_Command timeout",
            id: ErrorId::HmiCanError,
            inject: |r| r.fault(Msg::HmiCommand, Fault::Silent),
            clear: |r| r.fault(Msg::HmiCommand, Fault::None),
            detect_within_ms: 250 + 60,
        },
        Case {
            name: "HMI_Heartbeat timeout",
            id: ErrorId::HmiCanError,
            inject: |r| r.fault(Msg::HmiHeartbeat, Fault::Silent),
            clear: |r| r.fault(Msg::HmiHeartbeat, Fault::None),
            detect_within_ms: 500 + 120,
        },
        Case {
            name: "HMI_Command checksum errors",
            id: ErrorId::HmiCanError,
            inject: |r| r.fault(Msg::HmiCommand, Fault::Corrupt),
            clear: |r| r.fault(Msg::HmiCommand, Fault::None),
            detect_within_ms: 250 + 60,
        },
        Case {
            name: "HMI_Command alive counter frozen",
            id: ErrorId::HmiCanError,
            inject: |r| r.fault(Msg::HmiCommand, Fault::Repeat),
            clear: |r| r.fault(Msg::HmiCommand, Fault::None),
            detect_within_ms: 250 + 60,
        },
        Case {
            name: "HMI node reports Fault",
            id: ErrorId::HmiCanError,
            inject: |r| r.hmi_node_state = NodeState::Fault,
            clear: |r| r.hmi_node_state = NodeState::Operational,
            detect_within_ms: 140,
        },
        Case {
            name: "WSS front sensors disagree",
            id: ErrorId::WssInaccuracy,
            inject: |r| r.sensor_b_scale = 0.6,
            clear: |r| r.sensor_b_scale = 1.0,
            detect_within_ms: 200 + 60,
        },
        Case {
            name: "WSS both front sensors dead while the rear turns",
            id: ErrorId::WssInaccuracy,
            inject: |r| {
                r.sensor_a_scale = 0.0;
                r.sensor_b_scale = 0.0;
            },
            clear: |r| {
                r.sensor_a_scale = 1.0;
                r.sensor_b_scale = 1.0;
            },
            // Standstill timeout (200 ms) + decay below 0.5 km/h + 500 ms plausibility time.
            detect_within_ms: 200 + 500 + 500,
        },
        Case {
            name: "TPS_Position timeout",
            id: ErrorId::TpsError,
            inject: |r| r.fault(Msg::TpsPosition, Fault::Silent),
            clear: |r| r.fault(Msg::TpsPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TPS_Heartbeat timeout",
            id: ErrorId::TpsError,
            inject: |r| r.fault(Msg::TpsHeartbeat, Fault::Silent),
            clear: |r| r.fault(Msg::TpsHeartbeat, Fault::None),
            detect_within_ms: 500 + 120,
        },
        Case {
            name: "TPS_Position checksum errors",
            id: ErrorId::TpsError,
            inject: |r| r.fault(Msg::TpsPosition, Fault::Corrupt),
            clear: |r| r.fault(Msg::TpsPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TPS_Position alive counter frozen",
            id: ErrorId::TpsError,
            inject: |r| r.fault(Msg::TpsPosition, Fault::Repeat),
            clear: |r| r.fault(Msg::TpsPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TPS_Position out of range (120 %)",
            id: ErrorId::TpsError,
            inject: |r| r.tps_raw_grip = Some(12_000),
            clear: |r| r.tps_raw_grip = None,
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TPS reports channel mismatch",
            id: ErrorId::TpsError,
            inject: |r| r.tps_status = TpsStatus::ChannelMismatch,
            clear: |r| r.tps_status = TpsStatus::Ok,
            detect_within_ms: 40,
        },
        Case {
            name: "TPS raw channels implausible (MECU check)",
            id: ErrorId::TpsError,
            inject: |r| r.tps_channel_a_offset = 12.0,
            clear: |r| r.tps_channel_a_offset = 0.0,
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TPS node reports Fault",
            id: ErrorId::TpsError,
            inject: |r| r.tps_node_state = NodeState::Fault,
            clear: |r| r.tps_node_state = NodeState::Operational,
            detect_within_ms: 140,
        },
        Case {
            name: "TVA_Position timeout",
            id: ErrorId::TvaError,
            inject: |r| r.fault(Msg::TvaPosition, Fault::Silent),
            clear: |r| r.fault(Msg::TvaPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TVA_Heartbeat timeout",
            id: ErrorId::TvaError,
            inject: |r| r.fault(Msg::TvaHeartbeat, Fault::Silent),
            clear: |r| r.fault(Msg::TvaHeartbeat, Fault::None),
            detect_within_ms: 500 + 120,
        },
        Case {
            name: "TVA_Position checksum errors",
            id: ErrorId::TvaError,
            inject: |r| r.fault(Msg::TvaPosition, Fault::Corrupt),
            clear: |r| r.fault(Msg::TvaPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TVA_Position alive counter frozen",
            id: ErrorId::TvaError,
            inject: |r| r.fault(Msg::TvaPosition, Fault::Repeat),
            clear: |r| r.fault(Msg::TvaPosition, Fault::None),
            detect_within_ms: 50 + 40,
        },
        Case {
            name: "TVA reports error code (blocked)",
            id: ErrorId::TvaError,
            inject: |r| r.tva_error = TvaError::Blocked,
            clear: |r| r.tva_error = TvaError::None,
            detect_within_ms: 40,
        },
        Case {
            name: "TVA status Error",
            id: ErrorId::TvaError,
            inject: |r| r.tva_status = TvaStatus::Error,
            clear: |r| r.tva_status = TvaStatus::Ready,
            detect_within_ms: 40,
        },
        Case {
            name: "TVA does not follow the command (stuck 25 % open)",
            id: ErrorId::TvaError,
            inject: |r| {
                r.tva_stuck = true;
                r.tva_pos += 25.0;
            },
            clear: |r| r.tva_stuck = false,
            detect_within_ms: 300 + 60,
        },
        Case {
            name: "rogue TPS_Position (valid CRC, counter one ahead of the real TPS)",
            id: ErrorId::TpsError,
            inject: |r| r.rogue_tps_grip = Some(100.0),
            clear: |r| r.rogue_tps_grip = None,
            // Three colliding frames, 10 ms apart, + one step.
            detect_within_ms: 30 + 40,
        },
        Case {
            name: "foreign TVA_Command (the MECU's own id)",
            id: ErrorId::TvaError,
            inject: |r| r.rogue_tva_command = Some(100.0),
            clear: |r| r.rogue_tva_command = None,
            detect_within_ms: 20 + 20,
        },
        Case {
            name: "foreign MECU_State (the MECU's own id)",
            id: ErrorId::HmiCanError,
            inject: |r| r.rogue_mecu_state = true,
            clear: |r| r.rogue_mecu_state = false,
            detect_within_ms: 20 + 20,
        },
    ]
}

/// Riding at ~28 km/h on cruise control with the grip released, no errors.
fn cruising_rig() -> Rig {
    cruising_rig_with(false)
}

fn cruising_rig_with(batch_edges: bool) -> Rig {
    let mut rig = Rig::new();
    rig.batch_edges = batch_edges;
    rig.run_ms(1_500);
    rig.grip_pct = 60.0;
    rig.run_ms(15_000);
    rig.press(CruiseRequest::Set);
    rig.run_ms(300);
    rig.grip_pct = 0.0;
    rig.run_ms(2_000);
    let s = rig.state();
    assert_eq!(s.fail_safe_class, FailSafeClass::None, "{s:?}");
    assert_eq!(s.cruise_state, CruiseState::Active);
    assert!(rig.last.throttle_pct > 0.0);
    rig
}

#[test]
fn every_table_error_and_can_timeout() {
    every_case(false);
}

#[test]
fn every_table_error_with_edges_read_out_per_step_like_the_board() {
    every_case(true);
}

fn every_case(batch_edges: bool) {
    for case in cases() {
        let name = case.name;
        let class = case.id.class();
        let mut rig = cruising_rig_with(batch_edges);
        (case.inject)(&mut rig);
        let took = rig
            .run_until(case.detect_within_ms + 20, |r| {
                r.state().active_errors.contains(case.id)
            })
            .unwrap_or_else(|| panic!("{name}: not detected within {} ms", case.detect_within_ms));

        // HMI notification: MECU_State carries the ID and the class (decoded from the frame).
        let s = rig.state();
        assert_eq!(s.fail_safe_class, class, "{name}: class");
        assert_eq!(
            s.active_errors.bits(),
            1 << (case.id as u8 - 1),
            "{name}: only this error is active: {:?}",
            s.active_errors
        );
        assert_eq!(rig.mecu.fail_safe_class(), class);

        // The table's action, exactly.
        let cmd = rig.tva_command();
        match class {
            FailSafeClass::Warning => {
                assert_eq!(s.cruise_state, CruiseState::Active, "{name}: cruise stays");
                assert_eq!(cmd.request, TvaRequest::Position, "{name}");
                assert_eq!(s.ignition_relay, IgnitionRelay::Closed, "{name}");
                assert!(cmd.position_pct > 0.0, "{name}: still controlling");
            }
            FailSafeClass::CruiseDisabled => {
                assert_eq!(s.cruise_state, CruiseState::Inhibited, "{name}: cruise off");
                assert_eq!(s.ignition_relay, IgnitionRelay::Closed, "{name}");
                // Throttle requests are still accepted.
                rig.grip_pct = 60.0;
                rig.run_ms(200);
                let cmd = rig.tva_command();
                assert_eq!(cmd.request, TvaRequest::Position, "{name}");
                assert!(cmd.position_pct > 0.0, "{name}: grip still controls");
                rig.press(CruiseRequest::Set);
                rig.run_ms(300);
                assert_eq!(
                    rig.state().cruise_state,
                    CruiseState::Inhibited,
                    "{name}: no Set"
                );
            }
            FailSafeClass::ThrottleReset => {
                assert_eq!(cmd.request, TvaRequest::Close, "{name}");
                assert_eq!(cmd.position_pct, 0.0, "{name}: TVA reset");
                assert_eq!(
                    rig.velocity().set_velocity_kmh,
                    0.0,
                    "{name}: set velocity reset"
                );
                assert_eq!(s.cruise_state, CruiseState::Inhibited, "{name}");
                assert_eq!(s.ignition_relay, IgnitionRelay::Closed, "{name}");
                // No throttle request accepted.
                rig.grip_pct = 60.0;
                for _ in 0..50 {
                    rig.run_ms(20);
                    assert_eq!(rig.tva_command().position_pct, 0.0, "{name}: grip ignored");
                }
            }
            FailSafeClass::EngineShutdown => {
                assert_eq!(s.ignition_relay, IgnitionRelay::Open, "{name}: relay opens");
                assert_eq!(rig.last.ignition_relay, IgnitionRelay::Open, "{name}");
                assert_eq!(cmd.request, TvaRequest::Close, "{name}");
                assert!(rig.last.class4_latched);
            }
            FailSafeClass::None => unreachable!(),
        }

        // Recovery.
        (case.clear)(&mut rig);
        match class {
            FailSafeClass::Warning => {
                rig.run_ms(100);
                assert!(
                    !rig.state().active_errors.contains(case.id),
                    "{name}: clears"
                );
                assert_eq!(rig.state().fail_safe_class, FailSafeClass::None);
            }
            FailSafeClass::CruiseDisabled => {
                rig.run_ms(600);
                assert!(
                    rig.state().active_errors.contains(case.id),
                    "{name}: latched 1 s"
                );
                rig.run_ms(1_000);
                let s = rig.state();
                assert_eq!(s.fail_safe_class, FailSafeClass::None, "{name}: recovers");
                assert_eq!(
                    s.cruise_state,
                    CruiseState::Suspended,
                    "{name}: not auto-resumed"
                );
                rig.press(CruiseRequest::Resume);
                rig.run_ms(300);
                assert_eq!(
                    rig.state().cruise_state,
                    CruiseState::Active,
                    "{name}: resume"
                );
            }
            FailSafeClass::ThrottleReset => {
                // Cause gone but grip open: stays latched.
                rig.run_ms(2_000);
                assert!(
                    rig.state().active_errors.contains(case.id),
                    "{name}: grip open"
                );
                assert_eq!(rig.tva_command().position_pct, 0.0);
                rig.grip_pct = 0.0;
                rig.run_until(1_200, |r| r.state().fail_safe_class == FailSafeClass::None)
                    .unwrap_or_else(|| panic!("{name}: recovers with the grip at rest"));
                rig.grip_pct = 60.0;
                rig.run_ms(500);
                assert!(
                    rig.tva_command().position_pct > 0.0,
                    "{name}: throttle accepted again"
                );
                assert_eq!(rig.tva_command().request, TvaRequest::Position);
            }
            FailSafeClass::EngineShutdown => {
                rig.run_ms(5_000);
                assert_eq!(
                    rig.state().ignition_relay,
                    IgnitionRelay::Open,
                    "{name}: latched"
                );
                assert_eq!(rig.state().fail_safe_class, FailSafeClass::EngineShutdown);
                // Kept across a watchdog reset, cleared by a power cycle only.
                let latch = rig.last.class4_latched;
                let mut after_reset = Mecu::new(MecuConfig {
                    class4_latched: latch,
                    ..MecuConfig::default()
                });
                let out = after_reset.step(rig.now_us, &Default::default());
                assert_eq!(
                    out.ignition_relay,
                    IgnitionRelay::Open,
                    "{name}: survives reset"
                );
                let mut power_cycled = Mecu::new(MecuConfig::default());
                let out = power_cycled.step(0, &Default::default());
                assert_eq!(out.ignition_relay, IgnitionRelay::Closed);
            }
            FailSafeClass::None => unreachable!(),
        }
        eprintln!("{name}: {class:?} detected after {took} ms, recovery ok");
    }
}

#[test]
fn watchdog_fed_only_while_the_loop_runs() {
    let mut rig = Rig::new();
    assert!(!rig.mecu.watchdog_may_be_fed(0), "no step yet");
    rig.run_ms(1_000);
    assert!(rig.mecu.watchdog_may_be_fed(rig.now_us));
    // The loop stalls: 41 ms after the last step the watchdog must starve.
    let last_step = rig.now_us - 20_000;
    assert!(rig.mecu.watchdog_may_be_fed(last_step + 40_000));
    assert!(!rig.mecu.watchdog_may_be_fed(last_step + 41_000));
    // Time running backwards marks the loop unhealthy.
    let mut m = Mecu::default();
    m.step(100_000, &Default::default());
    m.step(50_000, &Default::default());
    assert!(!m.watchdog_may_be_fed(50_000));
    // In class 4 the loop still runs (it holds the relay open): keep feeding.
    let mut rig = cruising_rig();
    rig.tva_error = TvaError::OverCurrent;
    rig.run_ms(100);
    assert_eq!(rig.state().fail_safe_class, FailSafeClass::EngineShutdown);
    assert!(rig.mecu.watchdog_may_be_fed(rig.now_us));
}

#[test]
fn startup_grace_then_missing_nodes_are_errors() {
    // Nothing on the bus at all.
    let mut m = Mecu::default();
    let out = m.step(0, &Default::default());
    assert_eq!(out.status.class, FailSafeClass::None);
    assert_eq!(out.throttle_pct, 0.0, "no TPS yet: no throttle");
    let mut t = 0;
    while t <= 1_100_000 {
        m.step(t, &Default::default());
        t += 20_000;
    }
    let errors = m.active_errors();
    assert!(errors.contains(ErrorId::TpsError));
    assert!(errors.contains(ErrorId::TvaError));
    assert!(errors.contains(ErrorId::HmiCanError));
    assert_eq!(m.fail_safe_class(), FailSafeClass::EngineShutdown);
}
