//! A scripted closed-loop reference run whose digest identifies the exact outputs: the same
//! build of this crate must give the same digest on the host and on the Cortex-M4F
//! (`xtask/qemu-tests` runs it under QEMU and compares with the host, bit for bit).
//!
//! The script: start-up, full grip to the limit, part grip, cruise set and released, a TPS
//! channel mismatch (fail-safe class 3) and its recovery, and a coast to standstill. The plant
//! is a small f32 longitudinal model; sensor edges are placed with integer arithmetic. The
//! digest is a CRC-32 over every transmitted frame and the bit patterns of the throttle
//! command, emulated TSS frequency and relay state of every step.

use crc::{Crc, CRC_32_ISO_HDLC};
use scooter_bus::{
    CruiseRequest, DrivingModeRequest, FailSafeClass, HmiCommand, HmiHeartbeat, IgnitionRelay,
    NodeState, RecordingRequest, TpsHeartbeat, TpsPosition, TpsStatus, TvaCommand, TvaError,
    TvaHeartbeat, TvaPosition, TvaRequest, TvaStatus,
};

use crate::params::{DISTANCE_PER_STEP_M, TSS_PULSES_PER_WHEEL_REV, WHEEL_CIRCUMFERENCE_M};
use crate::{Inputs, Mecu, MecuConfig, Outputs, SpeedInput};

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// What a reference run produced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReferenceResult {
    /// CRC-32 over all outputs.
    pub digest: u32,
    /// Control steps run.
    pub steps: u32,
    /// Highest measured speed, in 0.01 km/h.
    pub max_speed_centi_kmh: u32,
    /// Steps spent in fail-safe class 3.
    pub class3_steps: u32,
}

/// Which MECU entry point the reference run is calling.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MecuCall {
    /// [`Mecu::on_frame`].
    Frame,
    /// [`Mecu::on_wheel_edge`].
    WheelEdge,
    /// [`Mecu::step`].
    Step,
}

/// Hooks for a harness that meters the reference run (the QEMU target tests count
/// instructions per call and record every step's outputs). `()` observes nothing.
pub trait Observer {
    /// Every call into the MECU goes through here; the default just makes it.
    fn call<R>(&mut self, _what: MecuCall, call: impl FnOnce() -> R) -> R {
        call()
    }
    /// After each 20 ms step (`step` counts from 0), with its outputs.
    fn stepped(&mut self, _step: u32, _now_us: u64, _out: &Outputs) {}
}

impl Observer for () {}

/// Grip position (%) the scripted rider holds at `ms`.
fn grip_at(ms: u64) -> f32 {
    match ms {
        0..=1_499 => 0.0,
        1_500..=29_999 => 100.0,
        30_000..=44_999 => 60.0,
        45_000..=47_999 => 60.0, // cruise is set at 45 s, then the grip is released
        _ => 0.0,
    }
}

/// Run the reference script for `seconds` of simulated time (70 s covers all of it).
pub fn reference_run(seconds: u32) -> ReferenceResult {
    reference_run_observed(seconds, &mut ())
}

/// [`reference_run`] with every MECU call and step output passed through `obs`.
pub fn reference_run_observed(seconds: u32, obs: &mut impl Observer) -> ReferenceResult {
    let mut mecu = Mecu::new(MecuConfig::default());
    let mut digest = CRC32.digest();
    let mut counters = [0u8; 6];
    let mut next = |k: usize| {
        let c = counters[k];
        counters[k] = (c + 1) % 16;
        c
    };
    let per_pulse_um = [
        (DISTANCE_PER_STEP_M * 1e6) as u64,
        (DISTANCE_PER_STEP_M * 1e6) as u64,
        (WHEEL_CIRCUMFERENCE_M * 1e6) as u64 / u64::from(TSS_PULSES_PER_WHEEL_REV),
    ];
    let inputs_by_sensor = [SpeedInput::FrontA, SpeedInput::FrontB, SpeedInput::RearTss];
    // Sensor B sits half a step after A, the rear TSS anywhere.
    let mut dist_um: [u64; 3] = [0, per_pulse_um[1] / 2, per_pulse_um[2] / 3];
    let mut v_ms: f32 = 0.0;
    let mut tva_pos: f32 = 0.0;
    let mut tva_cmd: f32 = 0.0;
    let mut tva_request = TvaRequest::Close;
    let mut relay = IgnitionRelay::Closed;
    let mut result = ReferenceResult {
        digest: 0,
        steps: 0,
        max_speed_centi_kmh: 0,
        class3_steps: 0,
    };

    for ms in 0..u64::from(seconds) * 1000 {
        let now = ms * 1000;
        let grip = grip_at(ms);
        // A TPS channel fault from 55 s to 56 s (class 3, recovers with the grip at rest).
        let channel_offset = if (55_000..56_000).contains(&ms) {
            20.0
        } else {
            0.0
        };
        if ms % 10 == 0 {
            let f = TpsPosition {
                counter: next(0),
                status: TpsStatus::Ok,
                calibration_required: false,
                grip_position_pct: grip,
                channel_a_pct: grip + channel_offset,
                channel_b_pct: grip,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
            let f = TvaPosition {
                counter: next(1),
                status: TvaStatus::Ready,
                calibration_required: false,
                position_pct: tva_pos,
                error: TvaError::None,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
        }
        if ms % 50 == 5 {
            let cruise_request = if (45_000..45_150).contains(&ms) {
                CruiseRequest::Set
            } else {
                CruiseRequest::None
            };
            let f = HmiCommand {
                counter: next(2),
                driving_mode_request: DrivingModeRequest::VelocityControl,
                cruise_request,
                recording_request: RecordingRequest::None,
                brake_active: ms >= 62_000,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
        }
        if ms % 100 == 7 {
            let uptime_s = (ms / 1000) as u16;
            let node_state = NodeState::Operational;
            let (software_major, software_minor) = (1, 0);
            let f = TpsHeartbeat {
                counter: next(3),
                node_state,
                uptime_s,
                software_major,
                software_minor,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
            let f = TvaHeartbeat {
                counter: next(4),
                node_state,
                uptime_s,
                software_major,
                software_minor,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
            let f = HmiHeartbeat {
                counter: next(5),
                node_state,
                uptime_s,
                software_major,
                software_minor,
            }
            .encode();
            obs.call(MecuCall::Frame, || mecu.on_frame(now, f.id, f.payload()));
        }

        // Sensor edges within this millisecond, placed by integer interpolation.
        let step_um = (v_ms * 1000.0) as u64;
        for k in 0..3 {
            let before = dist_um[k];
            let after = before + step_um;
            let mut boundary = (before / per_pulse_um[k] + 1) * per_pulse_um[k];
            while boundary <= after && step_um > 0 {
                let t = now + (boundary - before) * 1000 / step_um;
                obs.call(MecuCall::WheelEdge, || {
                    mecu.on_wheel_edge(t, inputs_by_sensor[k], t as u32)
                });
                boundary += per_pulse_um[k];
            }
            dist_um[k] = after;
        }

        if ms % 20 == 0 {
            let out = obs.call(MecuCall::Step, || mecu.step(now, &Inputs::default()));
            obs.stepped(result.steps, now, &out);
            for f in &out.frames {
                digest.update(&f.id.to_le_bytes());
                digest.update(f.payload());
                if f.id == TvaCommand::ID {
                    if let Ok(cmd) = TvaCommand::decode(f.payload()) {
                        tva_cmd = cmd.position_pct;
                        tva_request = cmd.request;
                    }
                }
            }
            digest.update(&out.throttle_pct.to_bits().to_le_bytes());
            digest.update(&out.tss_emulated_hz.to_bits().to_le_bytes());
            digest.update(&[out.ignition_relay.raw()]);
            relay = out.ignition_relay;
            result.steps += 1;
            let centi = (out.status.speed.v_kmh * 100.0) as u32;
            result.max_speed_centi_kmh = result.max_speed_centi_kmh.max(centi);
            if out.status.class == FailSafeClass::ThrottleReset {
                result.class3_steps += 1;
            }
        }

        // TVA: first-order towards its target.
        let target = if tva_request == TvaRequest::Position {
            tva_cmd
        } else {
            0.0
        };
        tva_pos += (target - tva_pos) * 0.1;

        // Plant (f32): 2.2 kW at full throttle, air and rolling resistance, engine braking.
        let throttle = if relay == IgnitionRelay::Closed {
            tva_pos / 100.0
        } else {
            0.0
        };
        let m = 179.0f32;
        let m_eff = m + (0.327 + 1.3228) / (0.226 * 0.226);
        let drive = 2200.0 * throttle / v_ms.max(2.0);
        let engine_brake = if v_ms > 3.0 {
            30.0 * (1.0 - throttle)
        } else {
            0.0
        };
        let air = 0.5 * 1.225 * 0.78 * 0.64 * v_ms * v_ms;
        let roll = if v_ms > 0.0 { 0.015 * m * 9.81 } else { 0.0 };
        let brake = if ms >= 62_000 { 400.0 } else { 0.0 };
        let force = drive - engine_brake - air - roll - brake;
        v_ms = (v_ms + force / m_eff * 0.001).max(0.0);
    }
    result.digest = digest.finalize();
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_run_is_deterministic_and_covers_the_script() {
        let a = reference_run(70);
        let b = reference_run(70);
        assert_eq!(a, b);
        eprintln!("{a:?}");
        assert_eq!(a.steps, 3500);
        // Full grip reaches the limit without exceeding it noticeably.
        assert!(
            a.max_speed_centi_kmh > 4400 && a.max_speed_centi_kmh <= 4530,
            "{a:?}"
        );
        // The TPS fault put the MECU in class 3 for a while.
        assert!(a.class3_steps > 40, "{a:?}");
        // A shorter run is a different output sequence.
        assert_ne!(reference_run(69).digest, a.digest);
    }
}
