//! `vc-ecu` on the target: wheel speed (Eq. 1), TSS emulation (Eq. 2), the adaptive PI
//! (Eqs. 6-10) and the fail-safe state machine, from the crate's unit tests.

use scooter_bus::{
    ErrorId, FailSafeClass, HmiCommand, IgnitionRelay, TpsPosition, TpsStatus, TvaError,
    TvaPosition, TvaStatus,
};
use vc_ecu::failsafe::{action, Action, Causes, FailSafe};
use vc_ecu::params::{
    PiParamSet, DISTANCE_PER_STEP_M, I_GEAR, N_POLE, PI_ROAD, PI_SIM, RECOVERY_TIME_US,
    WHEEL_CIRCUMFERENCE_M, WSS_STANDSTILL_TIMEOUT_US, WSS_TIMER_HZ, WSS_XCHECK_ABS_KMH,
    WSS_XCHECK_TIME_US,
};
use vc_ecu::throttle_map::valve_for_demand;
use vc_ecu::tss_emulation::{emulated_tss_hz, pwm_setting};
use vc_ecu::velocity_controller::{feed_forward, gains, IntegratorGate, VelocityController};
use vc_ecu::wheel_speed::{
    cross_check_bound_kmh, eq1_speed_kmh, rear_wheel_state, PulseSpeedSensor, RearWheel, WheelSpeed,
};
use vc_ecu::{Mecu, MecuConfig, SpeedInput};

use super::TargetTest;

pub static TESTS: &[TargetTest] = &[
    TargetTest {
        name: "vc_ecu::wheel_speed::eq1_hand_computed",
        run: eq1_hand_computed,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::resolution_at_top_speed_is_002_kmh",
        run: resolution_at_top_speed_is_002_kmh,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::window_adapts_to_speed",
        run: window_adapts_to_speed,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::standstill_timeout_and_decay",
        run: standstill_timeout_and_decay,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::glitch_edges_ignored_and_counter_wraps",
        run: glitch_edges_ignored_and_counter_wraps,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::cross_check_trips_only_after_time",
        run: cross_check_trips_only_after_time,
    },
    TargetTest {
        name: "vc_ecu::wheel_speed::rear_slip_and_lock",
        run: rear_slip_and_lock,
    },
    TargetTest {
        name: "vc_ecu::tss_emulation::paper_figure_364_khz_at_50_kmh",
        run: paper_figure_364_khz_at_50_kmh,
    },
    TargetTest {
        name: "vc_ecu::tss_emulation::eq2_is_linear_and_zero_at_standstill",
        run: eq2_is_linear_and_zero_at_standstill,
    },
    TargetTest {
        name: "vc_ecu::tss_emulation::pwm_setting_170mhz_16bit",
        run: pwm_setting_170mhz_16bit,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::eq6_to_8_hand_computed",
        run: eq6_to_8_hand_computed,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::eq10_first_step_hand_computed",
        run: eq10_first_step_hand_computed,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::integrator_is_a_per_sample_sum",
        run: integrator_is_a_per_sample_sum,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::eq9_reset_beyond_threshold",
        run: eq9_reset_beyond_threshold,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::i_term_clamped_and_no_windup",
        run: i_term_clamped_and_no_windup,
    },
    TargetTest {
        name: "vc_ecu::velocity_controller::non_finite_inputs_close_the_throttle",
        run: non_finite_inputs_close_the_throttle,
    },
    TargetTest {
        name: "vc_ecu::failsafe::table_classes_and_actions",
        run: table_classes_and_actions,
    },
    TargetTest {
        name: "vc_ecu::failsafe::class3_needs_time_and_grip_at_rest",
        run: class3_needs_time_and_grip_at_rest,
    },
    TargetTest {
        name: "vc_ecu::failsafe::class4_latches_until_power_cycle",
        run: class4_latches_until_power_cycle,
    },
    TargetTest {
        name: "vc_ecu::mecu::startup_grace_then_missing_nodes_are_errors",
        run: startup_grace_then_missing_nodes_are_errors,
    },
    TargetTest {
        name: "vc_ecu::mecu::tva_error_opens_the_ignition_relay_and_latches",
        run: tva_error_opens_the_ignition_relay_and_latches,
    },
];

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-5
}

/// Feed `n` edges at a constant pulse width from `t0`; returns the time of the last edge.
fn drive(sensor: &mut PulseSpeedSensor, t0: u64, width: u32, n: u32) -> u64 {
    let mut t = t0;
    for _ in 0..n {
        sensor.on_edge(t, t as u32);
        t += width as u64;
    }
    t - width as u64
}

fn eq1_hand_computed() {
    // d_step = 2*pi*0.226/48 = 0.029582 m; 10 ms per step = 2.9582 m/s = 10.650 km/h.
    let v = eq1_speed_kmh(DISTANCE_PER_STEP_M, 1, 10_000);
    assert!((v - 10.6499).abs() < 1e-3, "{v}");
    let v4 = eq1_speed_kmh(DISTANCE_PER_STEP_M, 4, 40_000);
    assert!((v4 - v).abs() < 1e-4);
    assert_eq!(eq1_speed_kmh(DISTANCE_PER_STEP_M, 0, 0), 0.0);
}

fn resolution_at_top_speed_is_002_kmh() {
    let v_ms = 45.0 / 3.6;
    let ticks = (DISTANCE_PER_STEP_M / v_ms * WSS_TIMER_HZ as f32) as u32;
    assert!((2360..2370).contains(&ticks), "{ticks}");
    let step = eq1_speed_kmh(DISTANCE_PER_STEP_M, 1, ticks)
        - eq1_speed_kmh(DISTANCE_PER_STEP_M, 1, ticks + 1);
    assert!(step > 0.015 && step <= 0.02, "single-pulse step {step}");
    let mut s = PulseSpeedSensor::front_wheel();
    let t = drive(&mut s, 1_000, ticks, 20);
    assert_eq!(s.window().0, 8);
    let step8 = eq1_speed_kmh(DISTANCE_PER_STEP_M, 8, 8 * ticks)
        - eq1_speed_kmh(DISTANCE_PER_STEP_M, 8, 8 * ticks + 1);
    assert!(step8 < 0.0025, "{step8}");
    let v = s.speed_kmh(t);
    assert!((v - 45.0).abs() < 0.02, "{v}");
}

fn window_adapts_to_speed() {
    for (kmh, expected) in [(3.0f32, 1u32), (10.0, 1), (20.0, 3), (30.0, 5), (45.0, 8)] {
        let width = (DISTANCE_PER_STEP_M / (kmh / 3.6) * 1e6) as u32;
        let mut s = PulseSpeedSensor::front_wheel();
        let t = drive(&mut s, 5, width, 30);
        assert_eq!(s.window().0, expected, "at {kmh} km/h (width {width})");
        assert!((s.speed_kmh(t) - kmh).abs() < 0.01 * kmh);
    }
}

fn standstill_timeout_and_decay() {
    let mut s = PulseSpeedSensor::front_wheel();
    assert!(s.is_standstill(0));
    s.on_edge(1_000, 1_000);
    assert_eq!(s.speed_kmh(1_000), 0.0);
    let t = drive(&mut s, 11_000, 10_000, 5);
    assert!((s.speed_kmh(t) - 10.65).abs() < 0.01);
    // 50 ms without an edge: at most one step in 50 ms = 2.13 km/h.
    let v_late = s.speed_kmh(t + 50_000);
    assert!((v_late - 2.13).abs() < 0.01, "{v_late}");
    assert_eq!(s.speed_kmh(t + WSS_STANDSTILL_TIMEOUT_US + 1), 0.0);
    s.on_edge(t + 1_000_000, (t + 1_000_000) as u32);
    assert_eq!(s.speed_kmh(t + 1_000_000), 0.0);
}

fn glitch_edges_ignored_and_counter_wraps() {
    let mut s = PulseSpeedSensor::front_wheel();
    let start = u32::MAX - 15_000;
    for k in 0..6u32 {
        s.on_edge(10_000 * k as u64, start.wrapping_add(10_000 * k));
        if k == 3 {
            s.on_edge(10_000 * k as u64 + 50, start.wrapping_add(10_000 * k + 50));
        }
    }
    assert_eq!(s.glitches(), 1);
    assert!((s.speed_kmh(50_000) - 10.65).abs() < 0.01);
}

fn cross_check_trips_only_after_time() {
    let mut w = WheelSpeed::new();
    let wa = (DISTANCE_PER_STEP_M / (30.0 / 3.6) * 1e6) as u64;
    let wb = (DISTANCE_PER_STEP_M / (20.0 / 3.6) * 1e6) as u64;
    let (mut ta, mut tb) = (0u64, 0u64);
    let mut tripped_at = None;
    for cycle in 0..30u64 {
        let now = cycle * 20_000;
        while ta <= now {
            w.on_edge(ta, SpeedInput::FrontA, ta as u32);
            ta += wa;
        }
        while tb <= now {
            w.on_edge(tb, SpeedInput::FrontB, tb as u32);
            tb += wb;
        }
        let e = w.evaluate(now);
        if e.wss_inaccurate && tripped_at.is_none() {
            tripped_at = Some(now);
        }
        if now > 60_000 {
            assert!((e.v_kmh - e.front_a_kmh).abs() < 1e-6);
        }
    }
    let at = tripped_at.expect("disagreement must trip ID 4");
    assert!(at >= WSS_XCHECK_TIME_US, "tripped too early at {at}");
    assert!(at <= WSS_XCHECK_TIME_US + 100_000, "tripped late at {at}");
    assert_eq!(cross_check_bound_kmh(0.0, 0.0), WSS_XCHECK_ABS_KMH);
    assert!((cross_check_bound_kmh(45.0, 44.0) - 3.6).abs() < 1e-5);
}

fn rear_slip_and_lock() {
    assert_eq!(rear_wheel_state(5.0, 30.0), RearWheel::NotChecked);
    assert_eq!(rear_wheel_state(30.0, 30.5), RearWheel::Grip);
    assert_eq!(rear_wheel_state(30.0, 36.0), RearWheel::Slip);
    assert_eq!(rear_wheel_state(30.0, 10.0), RearWheel::Lock);
    // The rear TSS speed agrees with the front at 36 km/h (52 pulses per wheel turn).
    let f_hz = 10.0 / WHEEL_CIRCUMFERENCE_M * 52.0;
    let mut s = PulseSpeedSensor::rear_tss();
    let t = drive(&mut s, 7, (1e6 / f_hz) as u32, 40);
    assert!((s.speed_kmh(t) - 36.0).abs() < 0.05);
}

fn paper_figure_364_khz_at_50_kmh() {
    let f = emulated_tss_hz(50.0);
    // Hand-computed: 50 * 104 / 1.419999 = 3661.97 Hz; the paper's 3.64 kHz within 1 %.
    assert!((f - 3661.97).abs() < 0.05, "{f}");
    assert!((f - 3640.0).abs() / 3640.0 < 0.01, "{f}");
}

fn eq2_is_linear_and_zero_at_standstill() {
    assert_eq!(emulated_tss_hz(0.0), 0.0);
    assert_eq!(emulated_tss_hz(-3.0), 0.0);
    assert_eq!(emulated_tss_hz(f32::NAN), 0.0);
    let f45 = emulated_tss_hz(45.0);
    assert!((f45 / emulated_tss_hz(22.5) - 2.0).abs() < 1e-6);
    let physical = 45.0 / 3.6 / WHEEL_CIRCUMFERENCE_M * (I_GEAR * N_POLE) as f32;
    assert!((f45 / physical - 7.2).abs() < 1e-4);
}

fn pwm_setting_170mhz_16bit() {
    let s = pwm_setting(3661.97, 170_000_000, 16).expect("in range");
    assert_eq!(s.psc, 0);
    assert_eq!(s.arr, 46_422);
    assert_eq!(s.ccr, 46_423 / 2);
    assert!((s.actual_mhz as f64 - 3_661_970.0).abs() < 100.0);
    let low = pwm_setting(10.0, 170_000_000, 16).expect("in range");
    assert!(low.arr <= 0xFFFF);
    assert_eq!(low.psc, 259);
    assert!((low.actual_mhz as i64 - 10_000).abs() < 2);
    assert_eq!(pwm_setting(10.0, 170_000_000, 32).map(|s| s.psc), Some(0));
    assert_eq!(pwm_setting(0.0, 170_000_000, 16), None);
    assert_eq!(pwm_setting(f32::NAN, 170_000_000, 16), None);
    assert_eq!(pwm_setting(1e9, 170_000_000, 16), None);
}

fn eq6_to_8_hand_computed() {
    let g = gains(&PI_ROAD, 22.5, 45.0);
    // K_P = 0.5 * (16 - 2.1) + 2.1 = 9.05; K_I = 19.5/45*0.065 + 0.01; T_I = 6.3.
    assert!(close(g.kp, 9.05), "{g:?}");
    assert!(close(g.ki, 0.0381667), "{g:?}");
    assert!(close(g.t_i, 6.3), "{g:?}");
    let s = gains(&PI_SIM, 0.0, 0.0);
    assert!(close(s.kp, 2.1));
    assert!(close(s.ki, -3.0 / 45.0 * 0.05 + 0.02));
    assert!(close(s.t_i, 1.44));
    let top = gains(&PI_SIM, 60.0, 45.0);
    assert!(close(top.kp, 16.0));
    assert!(close(top.ki, 42.0 / 45.0 * 0.05 + 0.02));
    assert!(close(top.t_i, 6.84));
}

fn eq10_first_step_hand_computed() {
    let mut c = VelocityController::new(PiParamSet::Road);
    let s = c.step(30.0, 27.0);
    let kp = 27.0 / 45.0 * 13.9 + 2.1;
    let ki = 24.0 / 45.0 * 0.065 + 0.01;
    assert!(s.integrator_enabled);
    assert!(close(s.p_term, kp * 3.0));
    assert!(close(c.integral(), 3.0));
    assert!(close(s.i_term, ki * 3.0));
    let ff = feed_forward(30.0);
    assert!(close(s.feed_forward_pct, ff));
    assert!(close(s.demand_pct, ff + kp * 3.0 + ki * 3.0));
    assert!(close(
        s.throttle_pct,
        valve_for_demand(ff + kp * 3.0 + ki * 3.0)
    ));
}

fn integrator_is_a_per_sample_sum() {
    let mut c = VelocityController::new(PiParamSet::Sim);
    for _ in 0..50 {
        c.step(20.0, 19.0);
    }
    assert!(close(c.integral(), 50.0), "{}", c.integral());
}

fn eq9_reset_beyond_threshold() {
    let mut c = VelocityController::new(PiParamSet::Road);
    for _ in 0..10 {
        c.step(30.0, 29.0);
    }
    assert!(c.integral() > 0.0);
    let s = c.step(45.0, 30.0);
    assert!(!s.integrator_enabled);
    assert_eq!(c.integral(), 0.0);
    assert_eq!(s.i_term, 0.0);
    for _ in 0..10 {
        c.step(30.0, 29.0);
    }
    let s = c.step(30.0, 40.0);
    assert!(!s.integrator_enabled);
    assert_eq!(c.integral(), 0.0);
    assert_eq!(s.throttle_pct, 0.0);
    c.set_gate(IntegratorGate::Signed);
    for _ in 0..200 {
        c.step(30.0, 29.0);
    }
    let before = c.integral();
    let s = c.step(30.0, 40.0);
    assert!(s.integrator_enabled);
    assert_eq!(c.integral(), before);
    assert_eq!(s.throttle_pct, 0.0);
    let s = c.step(30.0, 30.1);
    assert!(s.throttle_pct > 0.0);
    assert!(c.integral() < before);
}

fn i_term_clamped_and_no_windup() {
    let mut c = VelocityController::new(PiParamSet::Road);
    for _ in 0..100_000 {
        let s = c.step(41.0, 40.0);
        let fed = s.feed_forward_pct + s.i_term;
        assert!((0.0..=100.0).contains(&fed));
        assert!(s.throttle_pct <= 100.0);
    }
    let g = gains(&PI_ROAD, 40.0, 41.0);
    let ff = feed_forward(41.0);
    assert!(ff + g.kp + g.ki * c.integral() <= 100.0 + 1e-3);
    assert!(ff + g.kp + g.ki * c.integral() >= 100.0 - g.ki - 1e-3);
    let s = c.step(41.0, 41.5);
    assert!(s.throttle_pct < 100.0);
}

fn non_finite_inputs_close_the_throttle() {
    let mut c = VelocityController::new(PiParamSet::Road);
    c.step(20.0, 19.0);
    let s = c.step(f32::NAN, 10.0);
    assert_eq!(s.throttle_pct, 0.0);
    assert_eq!(c.integral(), 0.0);
}

fn table_classes_and_actions() {
    let expected = [
        (ErrorId::TpsCalibrationRequired, 1, Action::HmiNotification),
        (ErrorId::TvaCalibrationRequired, 1, Action::HmiNotification),
        (ErrorId::HmiCanError, 2, Action::DisableCruiseControl),
        (ErrorId::WssInaccuracy, 3, Action::ResetTvaAndSetVelocity),
        (ErrorId::TpsError, 3, Action::ResetTvaAndSetVelocity),
        (ErrorId::TvaError, 4, Action::EngineShutdown),
    ];
    for (id, class, act) in expected {
        assert_eq!(id.class().raw(), class, "{id:?}");
        assert_eq!(action(id), act, "{id:?}");
    }
}

fn class3_needs_time_and_grip_at_rest() {
    let mut f = FailSafe::new(false);
    let mut c = Causes {
        tps_error: true,
        ..Causes::default()
    };
    f.update(0, &c);
    assert_eq!(f.class(), FailSafeClass::ThrottleReset);
    assert!(!f.throttle_allowed() && !f.cruise_allowed() && f.ignition_enabled());
    c.tps_error = false;
    f.update(20_000, &c);
    f.update(20_000 + RECOVERY_TIME_US, &c);
    assert_eq!(f.class(), FailSafeClass::ThrottleReset, "grip not at rest");
    c.grip_at_rest = true;
    f.update(40_000 + RECOVERY_TIME_US, &c);
    assert_eq!(f.class(), FailSafeClass::None);
}

fn class4_latches_until_power_cycle() {
    let mut f = FailSafe::new(false);
    let tva = Causes {
        tva_error: true,
        ..Causes::default()
    };
    f.update(0, &tva);
    let calm = Causes {
        grip_at_rest: true,
        ..Causes::default()
    };
    for k in 1..1000 {
        f.update(k * 20_000, &calm);
    }
    assert!(!f.ignition_enabled());
    assert!(f.class4_latched());
    assert!(!FailSafe::new(true).ignition_enabled());
    assert!(FailSafe::new(false).ignition_enabled());
}

fn startup_grace_then_missing_nodes_are_errors() {
    let mut m = Mecu::new(MecuConfig::default());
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

/// Healthy TPS, TVA and HMI traffic for `ms` milliseconds from `*now_ms`, the TVA reporting
/// `tva_error`; returns the last step's relay and class.
fn drive_bus(
    m: &mut Mecu,
    now_ms: &mut u64,
    ms: u64,
    counters: &mut [u8; 3],
    tva_error: TvaError,
) -> (IgnitionRelay, FailSafeClass) {
    let mut last = (IgnitionRelay::Closed, FailSafeClass::None);
    for _ in 0..ms {
        let t = *now_ms;
        let now = t * 1000;
        let mut next = |k: usize| {
            let c = counters[k];
            counters[k] = (c + 1) % 16;
            c
        };
        if t % 10 == 0 {
            let f = TpsPosition {
                counter: next(0),
                status: TpsStatus::Ok,
                calibration_required: false,
                grip_position_pct: 0.0,
                channel_a_pct: 0.0,
                channel_b_pct: 0.0,
            }
            .encode();
            m.on_frame(now, f.id, f.payload());
            let status = if tva_error == TvaError::None {
                TvaStatus::Ready
            } else {
                TvaStatus::Error
            };
            let f = TvaPosition {
                counter: next(1),
                status,
                calibration_required: false,
                position_pct: 0.0,
                error: tva_error,
            }
            .encode();
            m.on_frame(now, f.id, f.payload());
        }
        if t % 50 == 5 {
            let f = HmiCommand {
                counter: next(2),
                ..HmiCommand::default()
            }
            .encode();
            m.on_frame(now, f.id, f.payload());
        }
        if t % 20 == 0 {
            let out = m.step(now, &Default::default());
            last = (out.ignition_relay, out.status.class);
        }
        *now_ms += 1;
    }
    last
}

fn tva_error_opens_the_ignition_relay_and_latches() {
    let mut m = Mecu::new(MecuConfig::default());
    let (mut now_ms, mut counters) = (0u64, [0u8; 3]);
    let (relay, _) = drive_bus(&mut m, &mut now_ms, 500, &mut counters, TvaError::None);
    assert_eq!(relay, IgnitionRelay::Closed);
    let (relay, class) = drive_bus(&mut m, &mut now_ms, 200, &mut counters, TvaError::Blocked);
    assert_eq!(class, FailSafeClass::EngineShutdown);
    assert_eq!(relay, IgnitionRelay::Open);
    assert!(m.active_errors().contains(ErrorId::TvaError));
    // The TVA recovers; class 4 stays until power cycle.
    let (relay, class) = drive_bus(&mut m, &mut now_ms, 3000, &mut counters, TvaError::None);
    assert_eq!(class, FailSafeClass::EngineShutdown);
    assert_eq!(relay, IgnitionRelay::Open);
}
