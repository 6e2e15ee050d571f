//! The simulated bus nodes other than the MECU and the measurement box
//! (`crate::measurement_box`): TPS (the rider's grip), TVA (throttle valve) and HMI (mode,
//! cruise, recording). Each sends real encoded `scooter-bus` frames (CRC-8, alive counters) at
//! the DBC cycle times.

use crate::faults::ValveMechanics;
use rand::RngExt;
use rand_pcg::Pcg64Mcg;
use scooter_bus::e2e::AliveCounter;
use scooter_bus::enums::{
    CruiseRequest, DrivingModeRequest, NodeState, RecordingRequest, TpsStatus, TvaError,
    TvaRequest, TvaStatus,
};
use scooter_bus::messages::{TpsHeartbeat, TpsPosition, TvaCommand, TvaHeartbeat, TvaPosition};
use scooter_bus::Frame;

use crate::params::SimParams;

/// Software version the simulated nodes report in their heartbeats.
const SW_VERSION: (u8, u8) = (0, 1);

/// A periodic transmission schedule, us.
#[derive(Clone, Copy, Debug)]
struct Period {
    next_us: u64,
    period_us: u64,
}

impl Period {
    fn new(offset_us: u64, period_us: u64) -> Self {
        Self {
            next_us: offset_us,
            period_us,
        }
    }

    fn due(&mut self, now_us: u64) -> bool {
        if now_us >= self.next_us {
            self.next_us += self.period_us;
            true
        } else {
            false
        }
    }
}

fn uptime(now_us: u64) -> u16 {
    u16::try_from(now_us / 1_000_000).unwrap_or(u16::MAX)
}

/// Gaussian noise of standard deviation `sigma`.
pub fn gauss(rng: &mut Pcg64Mcg, sigma: f64) -> f64 {
    use rand_distr::{Distribution, StandardNormal};
    let z: f64 = StandardNormal.sample(rng);
    sigma * z
}

/// Throttle-grip sensor: two AMR channels with noise, plausibility-checked output.
#[derive(Debug)]
pub struct TpsNode {
    position: Period,
    heartbeat: Period,
    counter: AliveCounter,
    hb_counter: AliveCounter,
    noise: f64,
}

impl TpsNode {
    /// A TPS with the configured noise.
    pub fn new(p: &SimParams) -> Self {
        Self {
            position: Period::new(3_000, 10_000),
            heartbeat: Period::new(7_000, 100_000),
            counter: AliveCounter::new(),
            hb_counter: AliveCounter::new(),
            noise: p.actuators.tps_noise_pct,
        }
    }

    /// Frames due at `now_us` for a grip at `grip_pct`.
    pub fn poll(&mut self, now_us: u64, grip_pct: f64, rng: &mut Pcg64Mcg, out: &mut Vec<Frame>) {
        if self.position.due(now_us) {
            let a = grip_pct + gauss(rng, self.noise);
            let b = grip_pct + gauss(rng, self.noise);
            let grip = (0.5 * (a + b)).clamp(0.0, 100.0);
            out.push(
                TpsPosition {
                    counter: self.counter.next_value(),
                    status: TpsStatus::Ok,
                    calibration_required: false,
                    grip_position_pct: grip as f32,
                    channel_a_pct: a.clamp(-50.0, 150.0) as f32,
                    channel_b_pct: b.clamp(-50.0, 150.0) as f32,
                }
                .encode(),
            );
        }
        if self.heartbeat.due(now_us) {
            out.push(
                TpsHeartbeat {
                    counter: self.hb_counter.next_value(),
                    node_state: NodeState::Operational,
                    uptime_s: uptime(now_us),
                    software_major: SW_VERSION.0,
                    software_minor: SW_VERSION.1,
                }
                .encode(),
            );
        }
    }
}

/// Throttle-valve actuator: first-order, rate-limited position loop around the command it
/// decodes from `TVA_Command`; reports its Hall position.
#[derive(Debug)]
pub struct TvaNode {
    position_pct: f64,
    target_pct: f64,
    disabled: bool,
    last_command_us: Option<u64>,
    report: Period,
    heartbeat: Period,
    counter: AliveCounter,
    hb_counter: AliveCounter,
    noise: f64,
    tau_s: f64,
    rate_pct_s: f64,
    rejected: u32,
    mechanics: ValveMechanics,
}

impl TvaNode {
    /// A TVA at the idle stop.
    pub fn new(p: &SimParams) -> Self {
        Self {
            position_pct: 0.0,
            target_pct: 0.0,
            disabled: false,
            last_command_us: None,
            report: Period::new(5_000, 10_000),
            heartbeat: Period::new(9_000, 100_000),
            counter: AliveCounter::new(),
            hb_counter: AliveCounter::new(),
            noise: p.actuators.tva_noise_pct,
            tau_s: p.actuators.tva_time_constant_s,
            rate_pct_s: p.actuators.tva_rate_pct_per_s,
            rejected: 0,
            mechanics: ValveMechanics::Healthy,
        }
    }

    /// The valve's mechanics from now on (a stuck or slow valve, [`crate::faults`]).
    pub fn set_mechanics(&mut self, mechanics: ValveMechanics) {
        self.mechanics = mechanics;
    }

    /// A frame on the bus; the TVA acts on valid `TVA_Command` frames only.
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) {
        if frame.id != TvaCommand::ID {
            return;
        }
        match TvaCommand::decode(frame.payload()) {
            Ok(cmd) => {
                self.last_command_us = Some(now_us);
                match cmd.request {
                    TvaRequest::Position => {
                        self.disabled = false;
                        self.target_pct = f64::from(cmd.position_pct).clamp(0.0, 100.0);
                    }
                    TvaRequest::Close | TvaRequest::Calibrate => {
                        self.disabled = false;
                        self.target_pct = 0.0;
                    }
                    TvaRequest::Disable => {
                        self.disabled = true;
                        self.target_pct = 0.0;
                    }
                }
            }
            Err(_) => self.rejected = self.rejected.saturating_add(1),
        }
    }

    /// Advance the mechanics by `dt` s; a command timeout (100 ms, DBC) closes the valve.
    pub fn step(&mut self, now_us: u64, dt: f64) {
        let timed_out = self
            .last_command_us
            .is_none_or(|t| now_us.saturating_sub(t) > 100_000);
        let target = if timed_out { 0.0 } else { self.target_pct };
        let slow = match self.mechanics {
            ValveMechanics::Healthy => 1.0,
            ValveMechanics::Slow { factor } => factor.max(1.0),
            ValveMechanics::Stuck { pct } => {
                self.position_pct = pct.clamp(0.0, 100.0);
                return;
            }
        };
        let tau_s = self.tau_s * slow;
        let alpha = if tau_s > 0.0 {
            (dt / tau_s).min(1.0)
        } else {
            1.0
        };
        let wanted = alpha * (target - self.position_pct);
        let max = self.rate_pct_s / slow * dt;
        self.position_pct = (self.position_pct + wanted.clamp(-max, max)).clamp(0.0, 100.0);
    }

    /// True valve opening, %.
    pub fn position_pct(&self) -> f64 {
        self.position_pct
    }

    /// Commands that failed their checks.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// Frames due at `now_us`.
    pub fn poll(&mut self, now_us: u64, rng: &mut Pcg64Mcg, out: &mut Vec<Frame>) {
        if self.report.due(now_us) {
            let measured = (self.position_pct + gauss(rng, self.noise)).clamp(0.0, 100.0);
            out.push(
                TvaPosition {
                    counter: self.counter.next_value(),
                    status: if self.disabled {
                        TvaStatus::Disabled
                    } else {
                        TvaStatus::Ready
                    },
                    calibration_required: false,
                    position_pct: measured as f32,
                    error: TvaError::None,
                }
                .encode(),
            );
        }
        if self.heartbeat.due(now_us) {
            out.push(
                TvaHeartbeat {
                    counter: self.hb_counter.next_value(),
                    node_state: NodeState::Operational,
                    uptime_s: uptime(now_us),
                    software_major: SW_VERSION.0,
                    software_minor: SW_VERSION.1,
                }
                .encode(),
            );
        }
    }
}

/// What the rider asks the HMI for at a moment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HmiInputs {
    /// Driving mode to request.
    pub mode: DrivingModeRequest,
    /// A cruise button press (edge; the HMI holds it for 3 frames).
    pub cruise: CruiseRequest,
    /// A recording button press (edge).
    pub recording: RecordingRequest,
    /// Brake switch.
    pub brake: bool,
}

/// The virtual dashboard: the HMI firmware's logic (`hmi::Hmi`), fed every bus frame, with the
/// rider's requests entered as joystick pushes; the HMI decides what they mean from what it
/// sees on the bus (set or resume, start or stop, a mode change only at standstill) and sends
/// `HMI_Command` every 50 ms, its heartbeat, and `HMI_RtcSet` once at start-up (its RTC is
/// valid).
#[derive(Debug)]
pub struct HmiNode {
    hmi: hmi::Hmi,
    rtc_epoch_us: u64,
    clock_sent: bool,
}

impl HmiNode {
    /// An HMI whose clock reads `rtc_epoch_s` (Unix time) at simulation time 0.
    pub fn new(rtc_epoch_s: u64) -> Self {
        Self {
            hmi: hmi::Hmi::new(hmi::eco::ORIGINAL_MODE_REFERENCE),
            rtc_epoch_us: rtc_epoch_s.saturating_mul(1_000_000),
            clock_sent: false,
        }
    }

    /// A frame on the bus.
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) {
        self.hmi.on_frame(now_us, frame.id, frame.payload());
    }

    /// Frames due at `now_us`, after the rider's requests in `inputs` (a mode the HMI does not
    /// ask for yet is pushed again until the HMI takes it).
    pub fn poll(&mut self, now_us: u64, inputs: &HmiInputs, out: &mut Vec<Frame>) {
        if !self.clock_sent {
            self.clock_sent = true;
            self.hmi
                .set_clock(now_us, self.unix_time_us(now_us) / 1000, false);
        }
        self.hmi.set_brake(inputs.brake);
        let mode = match inputs.mode {
            DrivingModeRequest::Original => Some(hmi::Direction::Left),
            DrivingModeRequest::VelocityControl => Some(hmi::Direction::Right),
            DrivingModeRequest::None => None,
        };
        let cruise = match inputs.cruise {
            CruiseRequest::Set | CruiseRequest::Resume => Some(hmi::Direction::Up),
            CruiseRequest::Cancel => Some(hmi::Direction::Down),
            CruiseRequest::None => None,
        };
        let recording =
            (inputs.recording != RecordingRequest::None).then_some(hmi::Direction::Press);
        if inputs.mode != self.hmi.mode_request() {
            if let Some(push) = mode {
                self.hmi.on_joystick(now_us, push);
            }
        }
        for push in [cruise, recording].into_iter().flatten() {
            self.hmi.on_joystick(now_us, push);
        }
        self.hmi.poll(now_us, |f| out.push(f));
    }

    /// What the dashboard shows at `now_us`.
    pub fn screen(&self, now_us: u64) -> hmi::Screen {
        self.hmi.screen(now_us)
    }

    /// Unix time in us at simulation time `now_us`.
    pub fn unix_time_us(&self, now_us: u64) -> u64 {
        self.rtc_epoch_us + now_us
    }
}

/// Small helper for components that need a uniform draw.
pub fn uniform(rng: &mut Pcg64Mcg, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn tva_reaches_a_step_within_60_ms() {
        let p = SimParams::default();
        let mut tva = TvaNode::new(&p);
        let cmd = TvaCommand {
            counter: 0,
            request: TvaRequest::Position,
            position_pct: 100.0,
        }
        .encode();
        tva.on_frame(0, &cmd);
        for i in 0..60 {
            tva.step(i * 1000, 0.001);
        }
        assert!(tva.position_pct() > 99.5, "{}", tva.position_pct());
    }

    #[test]
    fn tps_frames_decode_with_valid_checksums() {
        let p = SimParams::default();
        let mut tps = TpsNode::new(&p);
        let mut rng = Pcg64Mcg::seed_from_u64(1);
        let mut out = Vec::new();
        for t in (0..200_000).step_by(1000) {
            tps.poll(t, 42.0, &mut rng, &mut out);
        }
        let positions: Vec<_> = out
            .iter()
            .filter(|f| f.id == TpsPosition::ID)
            .map(|f| TpsPosition::decode(f.payload()))
            .collect();
        assert_eq!(positions.len(), 20);
        for (i, d) in positions.iter().enumerate() {
            let d = d
                .as_ref()
                .map_err(|e| format!("{e}"))
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(usize::from(d.counter), i % 16);
            assert!((d.grip_position_pct - 42.0).abs() < 0.5);
        }
    }
}
