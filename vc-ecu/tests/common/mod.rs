//! A test rig around `Mecu`: TPS, TVA and HMI nodes that send real encoded frames at their DBC
//! periods, wheel sensors that produce capture edges, and a crude longitudinal vehicle model.
//! Fault injection is by flags on the node models.
#![allow(dead_code)]

use scooter_bus::e2e::fill_checksum;
use scooter_bus::{
    CruiseRequest, DrivingModeRequest, Frame, HmiCommand, HmiHeartbeat, MecuState, MecuVelocity,
    NodeState, TpsHeartbeat, TpsPosition, TpsStatus, TvaCommand, TvaError, TvaHeartbeat,
    TvaPosition, TvaRequest, TvaStatus,
};
use vc_ecu::params::{DISTANCE_PER_STEP_M, TSS_PULSES_PER_WHEEL_REV, WHEEL_CIRCUMFERENCE_M};
use vc_ecu::{Inputs, Mecu, MecuConfig, Outputs, SpeedInput};

/// Messages the rig's nodes send (index into the fault arrays).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Msg {
    TpsPosition = 0,
    TpsHeartbeat = 1,
    TvaPosition = 2,
    TvaHeartbeat = 3,
    HmiCommand = 4,
    HmiHeartbeat = 5,
}

/// How a message is disturbed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Fault {
    #[default]
    None,
    /// Not sent at all.
    Silent,
    /// A payload bit flipped after the checksum was computed.
    Corrupt,
    /// Alive counter frozen (every frame a repetition).
    Repeat,
}

pub struct Rig {
    pub mecu: Mecu,
    pub now_us: u64,
    pub inputs: Inputs,
    pub last: Outputs,
    /// Highest front speed seen (km/h, from MECU_Velocity).
    pub faults: [Fault; 6],
    counters: [u8; 6],

    // TPS model
    pub grip_pct: f32,
    pub tps_status: TpsStatus,
    pub tps_calibration: bool,
    pub tps_channel_a_offset: f32,
    /// Send this raw GripPosition value instead (out-of-range injection).
    pub tps_raw_grip: Option<u16>,
    pub tps_node_state: NodeState,

    // TVA model
    pub tva_pos: f32,
    pub tva_cmd: f32,
    pub tva_request: TvaRequest,
    pub tva_status: TvaStatus,
    pub tva_error: TvaError,
    pub tva_calibration: bool,
    pub tva_stuck: bool,

    // HMI model
    pub mode_request: DrivingModeRequest,
    cruise_request: CruiseRequest,
    cruise_hold: u8,
    pub brake: bool,
    pub hmi_node_state: NodeState,

    // Vehicle and sensors
    pub vehicle_model: bool,
    pub v_ms: f64,
    pub slope: f64,
    pub sensor_a_scale: f64,
    pub sensor_b_scale: f64,
    pub rear_scale: f64,
    phase: [f64; 3],
    pub max_front_kmh: f32,
    /// Deliver edges as the board does: queued, read out at the next step, stamped with the
    /// step time (the capture ticks stay exact).
    pub batch_edges: bool,
    queued: Vec<(SpeedInput, u32)>,

    // Rogue node (attacks): frames with a valid checksum, sent 5 ms after each real frame.
    /// Send TPS_Position with this grip, its counter one ahead of the real TPS's last one.
    pub rogue_tps_grip: Option<f32>,
    /// Send TVA_Command (the MECU's own id) with this position.
    pub rogue_tva_command: Option<f32>,
    /// Send MECU_State (the MECU's own id) every 20 ms.
    pub rogue_mecu_state: bool,
    last_real_tps_counter: u8,
}

const DT_US: u64 = 1000;

impl Rig {
    pub fn new() -> Self {
        Self::with_config(MecuConfig::default())
    }

    pub fn with_config(config: MecuConfig) -> Self {
        Self {
            mecu: Mecu::new(config),
            now_us: 0,
            inputs: Inputs::default(),
            last: Outputs::default(),
            faults: [Fault::None; 6],
            counters: [0; 6],
            grip_pct: 0.0,
            tps_status: TpsStatus::Ok,
            tps_calibration: false,
            tps_channel_a_offset: 0.0,
            tps_raw_grip: None,
            tps_node_state: NodeState::Operational,
            tva_pos: 0.0,
            tva_cmd: 0.0,
            tva_request: TvaRequest::Close,
            tva_status: TvaStatus::Ready,
            tva_error: TvaError::None,
            tva_calibration: false,
            tva_stuck: false,
            mode_request: DrivingModeRequest::None,
            cruise_request: CruiseRequest::None,
            cruise_hold: 0,
            brake: false,
            hmi_node_state: NodeState::Operational,
            vehicle_model: true,
            v_ms: 0.0,
            slope: 0.0,
            sensor_a_scale: 1.0,
            sensor_b_scale: 1.0,
            rear_scale: 1.0,
            phase: [0.0, 0.5, 0.25],
            max_front_kmh: 0.0,
            batch_edges: false,
            queued: Vec::new(),
            rogue_tps_grip: None,
            rogue_tva_command: None,
            rogue_mecu_state: false,
            last_real_tps_counter: 0,
        }
    }

    pub fn fault(&mut self, msg: Msg, fault: Fault) {
        self.faults[msg as usize] = fault;
    }

    /// Press a cruise button (held for 3 HMI frames, as the DBC says).
    pub fn press(&mut self, request: CruiseRequest) {
        self.cruise_request = request;
        self.cruise_hold = 3;
    }

    pub fn v_kmh(&self) -> f32 {
        (self.v_ms * 3.6) as f32
    }

    /// Decoded MECU_State of the last step.
    pub fn state(&self) -> MecuState {
        let f = self
            .frame(MecuState::ID)
            .expect("MECU_State sent every step");
        MecuState::decode(f.payload()).expect("MECU_State decodes")
    }

    pub fn velocity(&self) -> MecuVelocity {
        let f = self
            .frame(MecuVelocity::ID)
            .expect("MECU_Velocity sent every step");
        MecuVelocity::decode(f.payload()).expect("MECU_Velocity decodes")
    }

    pub fn tva_command(&self) -> TvaCommand {
        let f = self
            .frame(TvaCommand::ID)
            .expect("TVA_Command sent every step");
        TvaCommand::decode(f.payload()).expect("TVA_Command decodes")
    }

    fn frame(&self, id: u16) -> Option<Frame> {
        self.last.frames.iter().find(|f| f.id == id).copied()
    }

    fn send(&mut self, msg: Msg, frame: Frame) {
        let mut frame = frame;
        match self.faults[msg as usize] {
            Fault::Silent => return,
            Fault::Corrupt => frame.data[2] ^= 0x04,
            _ => {}
        }
        self.mecu.on_frame(self.now_us, frame.id, frame.payload());
    }

    fn counter(&mut self, msg: Msg) -> u8 {
        let i = msg as usize;
        let c = self.counters[i];
        if self.faults[i] != Fault::Repeat {
            self.counters[i] = (c + 1) % 16;
        }
        c
    }

    /// The rogue node: 5 ms after each real frame, so it never comes too early by its own
    /// timing; only its collisions with the real sender's counter sequence can give it away.
    fn send_rogue(&mut self) {
        let ms = self.now_us / 1000;
        if ms % 10 == 5 {
            if let Some(grip) = self.rogue_tps_grip {
                let frame = TpsPosition {
                    counter: (self.last_real_tps_counter + 1) % 16,
                    status: TpsStatus::Ok,
                    calibration_required: false,
                    grip_position_pct: grip,
                    channel_a_pct: grip,
                    channel_b_pct: grip,
                }
                .encode();
                self.mecu.on_frame(self.now_us, frame.id, frame.payload());
            }
        }
        if ms % 20 == 5 {
            if let Some(position_pct) = self.rogue_tva_command {
                let frame = TvaCommand {
                    counter: 0,
                    request: TvaRequest::Position,
                    position_pct,
                }
                .encode();
                self.mecu.on_frame(self.now_us, frame.id, frame.payload());
            }
            if self.rogue_mecu_state {
                let frame = self.state_frame_copy();
                self.mecu.on_frame(self.now_us, frame.id, frame.payload());
            }
        }
    }

    fn state_frame_copy(&self) -> Frame {
        self.frame(MecuState::ID).unwrap_or(Frame {
            id: MecuState::ID,
            len: 8,
            data: [0; 8],
        })
    }

    fn send_nodes(&mut self) {
        let ms = self.now_us / 1000;
        if ms % 10 == 0 {
            let counter = self.counter(Msg::TpsPosition);
            self.last_real_tps_counter = counter;
            let grip = self.grip_pct;
            let mut frame = TpsPosition {
                counter,
                status: self.tps_status,
                calibration_required: self.tps_calibration,
                grip_position_pct: grip,
                channel_a_pct: grip + self.tps_channel_a_offset,
                channel_b_pct: grip,
            }
            .encode();
            if let Some(raw) = self.tps_raw_grip {
                frame.data[2..4].copy_from_slice(&raw.to_le_bytes());
                fill_checksum(TpsPosition::ID, &mut frame.data);
            }
            self.send(Msg::TpsPosition, frame);

            let counter = self.counter(Msg::TvaPosition);
            let frame = TvaPosition {
                counter,
                status: self.tva_status,
                calibration_required: self.tva_calibration,
                position_pct: self.tva_pos,
                error: self.tva_error,
            }
            .encode();
            self.send(Msg::TvaPosition, frame);
        }
        if ms % 50 == 5 {
            let cruise = if self.cruise_hold > 0 {
                self.cruise_hold -= 1;
                self.cruise_request
            } else {
                CruiseRequest::None
            };
            let counter = self.counter(Msg::HmiCommand);
            let frame = HmiCommand {
                counter,
                driving_mode_request: self.mode_request,
                cruise_request: cruise,
                recording_request: scooter_bus::RecordingRequest::None,
                brake_active: self.brake,
            }
            .encode();
            self.send(Msg::HmiCommand, frame);
        }
        if ms % 100 == 7 {
            let uptime_s = (self.now_us / 1_000_000) as u16;
            let c = self.counter(Msg::TpsHeartbeat);
            let f = TpsHeartbeat {
                counter: c,
                node_state: self.tps_node_state,
                uptime_s,
                software_major: 1,
                software_minor: 0,
            }
            .encode();
            self.send(Msg::TpsHeartbeat, f);
            let c = self.counter(Msg::TvaHeartbeat);
            let f = TvaHeartbeat {
                counter: c,
                node_state: NodeState::Operational,
                uptime_s,
                software_major: 1,
                software_minor: 0,
            }
            .encode();
            self.send(Msg::TvaHeartbeat, f);
            let c = self.counter(Msg::HmiHeartbeat);
            let f = HmiHeartbeat {
                counter: c,
                node_state: self.hmi_node_state,
                uptime_s,
                software_major: 1,
                software_minor: 0,
            }
            .encode();
            self.send(Msg::HmiHeartbeat, f);
        }
    }

    fn emit_edges(&mut self) {
        let inputs = [
            (
                SpeedInput::FrontA,
                self.sensor_a_scale,
                DISTANCE_PER_STEP_M as f64,
            ),
            (
                SpeedInput::FrontB,
                self.sensor_b_scale,
                DISTANCE_PER_STEP_M as f64,
            ),
            (
                SpeedInput::RearTss,
                self.rear_scale,
                WHEEL_CIRCUMFERENCE_M as f64 / TSS_PULSES_PER_WHEEL_REV as f64,
            ),
        ];
        for (k, (input, scale, per_pulse)) in inputs.into_iter().enumerate() {
            // Pulses per microsecond.
            let rate = self.v_ms * scale / per_pulse / 1e6;
            let start = self.phase[k];
            let end = start + rate * DT_US as f64;
            let mut next = start.floor() + 1.0;
            while next <= end && rate > 0.0 {
                let t = self.now_us + ((next - start) / rate) as u64;
                if self.batch_edges {
                    self.queued.push((input, t as u32));
                } else {
                    self.mecu.on_wheel_edge(t, input, t as u32);
                }
                next += 1.0;
            }
            self.phase[k] = end - end.floor();
        }
    }

    fn tva_model(&mut self) {
        if self.tva_stuck {
            return;
        }
        let target = match self.tva_request {
            TvaRequest::Position => self.tva_cmd,
            _ => 0.0,
        };
        // Reaches the target within ~60 ms.
        self.tva_pos += (target - self.tva_pos) * 0.1;
    }

    fn vehicle(&mut self) {
        if !self.vehicle_model {
            return;
        }
        let v = self.v_ms;
        // A progressive butterfly: the engine's air charge follows the valve characteristic
        // the MECU is calibrated with (vc_ecu::throttle_map).
        let throttle = if self.last.ignition_relay == scooter_bus::IgnitionRelay::Open {
            0.0
        } else {
            f64::from(vc_ecu::throttle_map::charge_for_valve(self.tva_pos)) / 100.0
        };
        let m = 179.0;
        let m_eff = m + (0.327 + 1.3228) / (0.226f64 * 0.226);
        let power = 2200.0 * throttle;
        let drive = power / v.max(2.0);
        let engine_brake = if v > 3.0 {
            30.0 * (1.0 - throttle)
        } else {
            0.0
        };
        let air = 0.5 * 1.225 * 0.78 * 0.64 * v * v;
        let roll = if v > 0.0 { 0.015 * m * 9.81 } else { 0.0 };
        let grade = m * 9.81 * self.slope;
        let force = drive - engine_brake - air - roll - grade;
        let dt = DT_US as f64 * 1e-6;
        self.v_ms = (v + force / m_eff * dt).max(0.0);
    }

    /// Run the rig for `ms` milliseconds; the MECU steps every 20 ms.
    pub fn run_ms(&mut self, ms: u64) {
        for _ in 0..ms {
            self.send_nodes();
            self.send_rogue();
            self.emit_edges();
            if (self.now_us / 1000) % 20 == 0 {
                for (input, ticks) in std::mem::take(&mut self.queued) {
                    self.mecu.on_wheel_edge(self.now_us, input, ticks);
                }
                self.last = self.mecu.step(self.now_us, &self.inputs);
                let cmd = self.tva_command();
                self.tva_cmd = cmd.position_pct;
                self.tva_request = cmd.request;
                self.max_front_kmh = self.max_front_kmh.max(self.velocity().front_velocity_kmh);
            }
            self.tva_model();
            self.vehicle();
            self.now_us += DT_US;
        }
    }

    /// Run until `cond` holds (checked after every step) or `max_ms` passed; returns the
    /// milliseconds it took.
    pub fn run_until(&mut self, max_ms: u64, mut cond: impl FnMut(&Rig) -> bool) -> Option<u64> {
        for k in 0..max_ms / 20 {
            self.run_ms(20);
            if cond(self) {
                return Some((k + 1) * 20);
            }
        }
        None
    }
}
