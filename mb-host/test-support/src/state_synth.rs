//! Synthetic measurement-box logs for mb-report's tests and bench, written with the real encoders
//! (`mb-log` for records and blocks, `scooter-bus` for CAN frames), at the box's realistic
//! record rates: MECU_Velocity 50 Hz, TVA_Position 50 Hz, MECU_State 10 Hz, IMU 100 Hz,
//! battery 10 Hz, one engine-speed record per revolution, one injection and one ignition
//! record per four-stroke cycle.

use mb_log::header::{FileHeader, RtcAnchor};
use mb_log::record::{
    BatteryVoltage, CanFrame, Direction, EngineSpeed, IgnitionEvent, ImuSample, InjectionPulse,
    Record, RecordKind,
};
use mb_rides::calibration::Calibration;
use scooter_bus::enums::{
    ActiveErrors, CruiseState, DrivingMode, FailSafeClass, IgnitionRelay, TssSource, TvaError,
    TvaStatus,
};
use scooter_bus::messages::{MecuState, MecuVelocity, TvaPosition};

/// The state of the scooter at an instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Set velocity, km/h.
    pub set_kmh: f64,
    /// Measured front-wheel velocity, km/h.
    pub measured_kmh: f64,
    /// Rear (TSS) velocity, km/h.
    pub rear_kmh: f64,
    /// Throttle valve, %.
    pub valve_percent: f64,
    /// Engine speed, rpm (0 = stopped: no cycles).
    pub rpm: f64,
    /// Injection pulse width, us (0 = no record).
    pub pulse_us: f64,
    /// Ignition advance, deg BTDC.
    pub advance_deg: f64,
    /// Battery, V (0 = no battery records).
    pub battery_v: f64,
    /// IMU pitch, deg (positive nose down).
    pub pitch_deg: f64,
}

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthRide {
    /// Length, s.
    pub duration_s: f64,
    /// Logged driving mode.
    pub mode: DrivingMode,
    /// Session counter in the header.
    pub session: u32,
    /// UTC of the start, us.
    pub start_unix_us: i64,
    /// Write CAN frames (velocity, throttle, state).
    pub can: bool,
    /// Write injection records.
    pub injections: bool,
}

impl SynthRide {
    /// A ride with every record type.
    pub fn new(duration_s: f64, mode: DrivingMode, session: u32) -> SynthRide {
        SynthRide {
            duration_s,
            mode,
            session,
            start_unix_us: 1_780_000_000_000_000,
            can: true,
            injections: true,
        }
    }

    /// Records of the ride, time-ordered, from a state function of time (s).
    pub fn records(&self, state: impl Fn(f64) -> State) -> Vec<Record> {
        let mut out = Vec::new();
        self.for_each_record(state, |r| out.push(r));
        out
    }

    /// Streams the records (the bench's 1-hour log without holding them all).
    pub fn for_each_record(&self, state: impl Fn(f64) -> State, mut emit: impl FnMut(Record)) {
        const MONO0_US: u64 = 5_000_000;
        let end_us = (self.duration_s * 1e6).round().max(0.0) as u64;
        // Periodic streams: (period us, next due).
        let mut next_velocity = 0u64;
        let mut next_state = 0u64;
        let mut next_imu = 0u64;
        let mut next_battery = 0u64;
        let mut next_rev = 0u64;
        let mut next_cycle = 0u64;
        let mut counter = 0u8;
        let mut t = 0u64;
        loop {
            let due = [
                next_velocity,
                next_state,
                next_imu,
                next_battery,
                next_rev,
                next_cycle,
            ];
            t = due.iter().copied().min().unwrap_or(u64::MAX).max(t);
            if t > end_us {
                break;
            }
            let s = state(t as f64 / 1e6);
            let mono = MONO0_US + t;
            let mut push = |kind: RecordKind| emit(Record::new(mono, kind));
            if t == next_battery {
                next_battery += 100_000;
                if s.battery_v > 0.0 {
                    push(RecordKind::Battery(BatteryVoltage {
                        millivolts: (s.battery_v * 1000.0).round().clamp(0.0, 65535.0) as u16,
                    }));
                }
            }
            if t == next_state {
                next_state += 100_000;
                if self.can {
                    let frame = MecuState {
                        counter,
                        driving_mode: self.mode,
                        tss_source: if self.mode == DrivingMode::VelocityControl {
                            TssSource::Emulated
                        } else {
                            TssSource::Original
                        },
                        ignition_relay: IgnitionRelay::Closed,
                        fail_safe_class: FailSafeClass::None,
                        cruise_state: CruiseState::Off,
                        active_errors: ActiveErrors::empty(),
                        cruise_set_speed_kmh: 0.0,
                        tss_frequency_hz: 0.0,
                    }
                    .encode();
                    push(can(&frame));
                }
            }
            if t == next_velocity {
                next_velocity += 20_000;
                if self.can {
                    counter = counter.wrapping_add(1) & 0x0F;
                    let v = MecuVelocity {
                        counter,
                        front_valid: true,
                        rear_valid: true,
                        set_velocity_kmh: s.set_kmh as f32,
                        front_velocity_kmh: s.measured_kmh as f32,
                        rear_velocity_kmh: s.rear_kmh as f32,
                    }
                    .encode();
                    push(can(&v));
                    let p = TvaPosition {
                        counter,
                        status: TvaStatus::Ready,
                        calibration_required: false,
                        position_pct: s.valve_percent as f32,
                        error: TvaError::None,
                    }
                    .encode();
                    push(can(&p));
                }
            }
            if t == next_imu {
                next_imu += 10_000;
                push(RecordKind::Imu(ImuSample {
                    accel_cms2: [0, 0, 981],
                    gyro_ddps: [0, 0, 0],
                    roll_cdeg: 0,
                    pitch_cdeg: (s.pitch_deg * 100.0).round().clamp(-9000.0, 9000.0) as i16,
                    long_accel_cms2: 0,
                }));
            }
            if t == next_rev {
                let period = if s.rpm > 100.0 {
                    (60e6 / s.rpm).round() as u64
                } else {
                    100_000
                };
                next_rev += period;
                push(RecordKind::EngineSpeed(EngineSpeed {
                    rev_period_us: if s.rpm > 100.0 { period as u32 } else { 0 },
                }));
            }
            if t == next_cycle {
                let period = if s.rpm > 100.0 {
                    (120e6 / s.rpm).round() as u64
                } else {
                    100_000
                };
                next_cycle += period;
                if s.rpm > 100.0 {
                    push(RecordKind::Ignition(IgnitionEvent {
                        advance_ddeg: (s.advance_deg * 10.0).round() as i16,
                        dwell_us: 0,
                    }));
                    if self.injections && s.pulse_us > 0.0 {
                        push(RecordKind::Injection(InjectionPulse {
                            width_us: s.pulse_us.round() as u32,
                        }));
                    }
                }
            }
        }
    }

    /// The file header (calibration from the defaults).
    pub fn header(&self) -> FileHeader {
        FileHeader {
            format_minor: mb_log::FORMAT_MINOR,
            device_id: 0x5C00_7E12_3456_789A,
            session: self.session,
            split: 0,
            start: RtcAnchor {
                unix_us: self.start_unix_us,
                mono_us: 5_000_000,
                valid: true,
            },
            calibration: Calibration::default().to_log_header(),
            ..Default::default()
        }
    }

    /// The encoded file.
    pub fn encode(&self, state: impl Fn(f64) -> State) -> Vec<u8> {
        encode_records(&self.header(), &self.records(state))
    }
}

fn can(frame: &scooter_bus::Frame) -> RecordKind {
    match CanFrame::new(u32::from(frame.id), false, frame.payload(), Direction::Rx) {
        Some(f) => RecordKind::Can(f),
        None => RecordKind::Battery(BatteryVoltage::default()),
    }
}

/// A plausible mixed ride: urban stop-and-go then the limit, as a function of time.
pub fn urban_rural(mode: DrivingMode) -> impl Fn(f64) -> State {
    move |t: f64| {
        let cycle = t % 120.0;
        // 0-20 s accelerate to 30, 20-50 s cruise 30, 50-60 s stop, 60-70 s accelerate to the
        // limit, 70-110 s at the limit, 110-120 s brake.
        let v: f64 = if cycle < 20.0 {
            cycle * 1.5
        } else if cycle < 50.0 {
            30.0
        } else if cycle < 60.0 {
            (30.0 - (cycle - 50.0) * 3.0).max(0.0)
        } else if cycle < 70.0 {
            (cycle - 60.0) * 4.5
        } else if cycle < 110.0 {
            44.9
        } else {
            (44.9 - (cycle - 110.0) * 4.49).max(0.0)
        };
        let at_limit = v > 43.0;
        let vc = mode == DrivingMode::VelocityControl;
        let rpm = if v < 1.0 { 1800.0 } else { 4000.0 + v * 70.0 };
        let valve = if at_limit {
            if vc {
                50.0
            } else {
                100.0
            }
        } else {
            10.0 + v
        };
        let pulse = if at_limit {
            if vc {
                4800.0
            } else {
                6000.0
            }
        } else {
            1500.0 + v * 60.0
        };
        let advance = if at_limit {
            if vc {
                5.0
            } else {
                -16.0
            }
        } else {
            20.0
        };
        State {
            set_kmh: v,
            measured_kmh: v,
            rear_kmh: v * 1.01,
            valve_percent: valve,
            rpm,
            pulse_us: pulse,
            advance_deg: advance,
            battery_v: 13.8,
            pitch_deg: if cycle < 60.0 { -1.0 } else { 1.5 },
        }
    }
}

/// Encodes a header and records into file bytes (header blocks, then packed data blocks).
pub fn encode_records(header: &FileHeader, records: &[Record]) -> Vec<u8> {
    let mut out = Vec::new();
    let Ok(blocks) = mb_log::encode_header(header, b"") else {
        return out;
    };
    let mut writer = blocks.data_writer();
    for b in blocks {
        out.extend_from_slice(&b);
    }
    for r in records {
        if let Ok(Some(b)) = writer.push(r) {
            out.extend_from_slice(&b);
        }
    }
    if let Some(b) = writer.flush() {
        out.extend_from_slice(&b);
    }
    out
}
