//! The main ECU: everything wired together behind `on_frame`, `on_wheel_edge` and `step`.

use heapless::Vec;
use scooter_bus::e2e::AliveCounter;
use scooter_bus::{
    ActiveErrors, CruiseRequest, CruiseState, DrivingMode, DrivingModeRequest, FailSafeClass,
    Frame, HmiCommand, HmiHeartbeat, IgnitionRelay, MbHeartbeat, MecuHeartbeat, MecuState,
    MecuVelocity, NodeState, TpsHeartbeat, TpsPosition, TpsStatus, TssSource, TvaCommand, TvaError,
    TvaHeartbeat, TvaPosition, TvaRequest,
};

use crate::can_protocol::{cycle_time_us, RxMessage, RxOutcome, RxReject, Schedule};
use crate::cruise::{Cruise, CruiseButton, CruiseInputs};
use crate::driving_mode::DrivingModeSelector;
use crate::failsafe::{Causes, FailSafe};
use crate::intrusion::{is_own_id, Impersonation};
use crate::params::{
    PiParamSet, SLIP_MIN_SPEED_KMH, STARTUP_GRACE_US, TSS_PULSES_PER_WHEEL_REV,
    TVA_TRACKING_BAND_PCT, TVA_TRACKING_TIME_US, WATCHDOG_MAX_STEP_AGE_US, WHEEL_CIRCUMFERENCE_M,
};
use crate::set_velocity::{grip_at_rest, set_velocity_kmh};
use crate::tss_emulation::emulated_tss_hz;
use crate::velocity_controller::{IntegratorGate, PiStep, VelocityController};
use crate::wheel_speed::{held_for, SpeedEstimate, SpeedInput, WheelSpeed};

/// Software version sent in `MECU_Heartbeat` (major, minor of the crate version).
pub const SOFTWARE_VERSION: (u8, u8) = (0, 1);

/// The TPS's two raw AMR channels must agree with each other and with the checked grip
/// position within this, % (choice; the MECU's own TPS plausibility check, fail-safe ID 5).
pub const TPS_CHANNEL_BOUND_PCT: f32 = 5.0;

/// ... for this long before it is an error (choice: five TPS frames).
pub const TPS_CHANNEL_TIME_US: u64 = 50_000;

/// Start-up configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MecuConfig {
    /// PI parameter set (changeable at run time with [`Mecu::set_param_set`]).
    pub param_set: PiParamSet,
    /// Eq. 9 gate.
    pub gate: IntegratorGate,
    /// Driving mode after power-up.
    pub initial_mode: DrivingMode,
    /// Class 4 latch carried over a watchdog/system reset (false after power-on).
    pub class4_latched: bool,
}

impl Default for MecuConfig {
    fn default() -> Self {
        Self {
            param_set: PiParamSet::Road,
            gate: IntegratorGate::Band,
            initial_mode: DrivingMode::VelocityControl,
            class4_latched: false,
        }
    }
}

/// Inputs read by the board besides CAN frames and wheel edges.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Inputs {
    /// A brake-light switch wired to the MECU, if any (OR-ed with `HMI_Command.BrakeActive`);
    /// leave false if not wired.
    pub brake_switch: bool,
}

/// What one control step decided (besides the frames).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Outputs {
    /// Frames to transmit now, in this order.
    pub frames: Vec<Frame, 4>,
    /// Throttle-valve command sent in TVA_Command, 0..100 %.
    pub throttle_pct: f32,
    /// Request sent in TVA_Command (`Close` in fail-safe class 3 and 4).
    pub tva_request: TvaRequest,
    /// Ignition relay: `Open` shuts the engine down (fail-safe class 4).
    pub ignition_relay: IgnitionRelay,
    /// TSS selector switch position.
    pub tss_source: TssSource,
    /// Emulated TSS frequency for the PWM output, Hz (0 = output off). Only meaningful while
    /// `tss_source` is `Emulated`; see [`crate::tss_emulation::pwm_setting`].
    pub tss_emulated_hz: f32,
    /// Keep this across a watchdog reset (board: RTC backup register) and pass it back as
    /// [`MecuConfig::class4_latched`].
    pub class4_latched: bool,
    /// Diagnostics of this step.
    pub status: Status,
}

/// Diagnostics of one control step (for logs, the simulator and tests).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Status {
    /// Active driving mode.
    pub mode: DrivingMode,
    /// Highest active fail-safe class.
    pub class: FailSafeClass,
    /// Active fail-safe error IDs.
    pub active_errors: ActiveErrors,
    /// Cruise-control state.
    pub cruise: CruiseState,
    /// Speed sensors.
    pub speed: SpeedEstimate,
    /// Grip position used this step, % (0 when the TPS is not valid).
    pub grip_pct: f32,
    /// Set velocity tracked, km/h (0 when VC is not running).
    pub v_set_kmh: f32,
    /// Controller internals (zero when VC is not running).
    pub pi: PiStep,
}

/// Everything received, with its monitors.
#[derive(Clone, Debug, Default)]
struct Rx {
    tps_position: RxMessage<TpsPosition>,
    tps_heartbeat: RxMessage<TpsHeartbeat>,
    tva_position: RxMessage<TvaPosition>,
    tva_heartbeat: RxMessage<TvaHeartbeat>,
    hmi_command: RxMessage<HmiCommand>,
    hmi_heartbeat: RxMessage<HmiHeartbeat>,
    mb_heartbeat: RxMessage<MbHeartbeat>,
}

/// Counters and schedules of what the MECU sends.
#[derive(Clone, Debug)]
struct Tx {
    tva_command: AliveCounter,
    state: AliveCounter,
    velocity: AliveCounter,
    heartbeat: AliveCounter,
    heartbeat_schedule: Schedule,
}

/// The control loop's own timing, kept across steps.
#[derive(Clone, Debug, Default)]
struct LoopClock {
    /// Time of the first call into the MECU (frame, edge or step): the start of the start-up
    /// grace period and of every receive timeout.
    boot_us: Option<u64>,
    last_step_us: Option<u64>,
    /// The last step saw time run forwards and a finite speed ([`Mecu::watchdog_may_be_fed`]).
    healthy: bool,
}

impl LoopClock {
    fn boot(&mut self, now_us: u64) -> u64 {
        *self.boot_us.get_or_insert(now_us)
    }

    fn start_step(&mut self, now_us: u64) -> StepTime {
        let boot_us = self.boot(now_us);
        let time_ok = self.last_step_us.is_none_or(|last| now_us >= last);
        self.last_step_us = Some(now_us);
        StepTime {
            now_us,
            boot_us,
            time_ok,
            after_grace: now_us.saturating_sub(boot_us) > STARTUP_GRACE_US,
        }
    }
}

/// The MECU's own plausibility monitors of the TPS and the TVA, kept across steps.
#[derive(Clone, Debug, Default)]
struct Monitors {
    /// Since when the TPS's raw channels disagree (part of fail-safe ID 5).
    tps_mismatch_since: Option<u64>,
    /// Since when the TVA's position is off the last command (part of fail-safe ID 6).
    tva_off_since: Option<u64>,
    /// The throttle position commanded by the last step, %.
    last_throttle_pct: f32,
}

/// The HMI's cruise buttons, kept across frames: a button acts on its press, the transition
/// of `HMI_Command.CruiseRequest` from `None`.
#[derive(Clone, Debug)]
struct CruiseButtons {
    /// A press not yet handed to cruise control (taken by the next step).
    pending: Option<CruiseButton>,
    /// The request in the last HMI_Command.
    last_request: CruiseRequest,
}

/// When this step runs.
#[derive(Clone, Copy, Debug)]
struct StepTime {
    now_us: u64,
    boot_us: u64,
    /// Time did not run backwards since the last step.
    time_ok: bool,
    /// The start-up grace period is over.
    after_grace: bool,
}

/// The received messages that are current in this step (`None`: never received, timed out or
/// faulted).
#[derive(Clone, Copy, Debug)]
struct Received {
    tps: Option<TpsPosition>,
    tps_heartbeat: Option<TpsHeartbeat>,
    tva: Option<TvaPosition>,
    tva_heartbeat: Option<TvaHeartbeat>,
    hmi: Option<HmiCommand>,
    hmi_heartbeat: Option<HmiHeartbeat>,
}

/// What the TPS checks found in this step.
#[derive(Clone, Copy, Debug)]
struct TpsCheck {
    /// Fail-safe ID 5.
    error: bool,
    /// No error and status `Ok`: the grip position may be used.
    valid: bool,
    /// Grip position, % (0 unless `valid`).
    grip_pct: f32,
}

/// What the checks of all inputs found in this step.
#[derive(Clone, Copy, Debug)]
struct Checked {
    /// The fail-safe causes present now.
    causes: Causes,
    tps_valid: bool,
    grip_pct: f32,
}

/// What the controller decided in this step.
#[derive(Clone, Copy, Debug)]
struct Control {
    mode: DrivingMode,
    /// TVA_Command position, 0..100 %.
    throttle_pct: f32,
    tva_request: TvaRequest,
    /// Set velocity tracked, km/h (0 when VC is not running).
    v_set_kmh: f32,
    pi: PiStep,
}

/// The TSS selector and the ignition relay in this step.
#[derive(Clone, Copy, Debug)]
struct Switches {
    tss_source: TssSource,
    /// PWM frequency of the emulated TSS, Hz (0 while the original TSS is selected).
    tss_emulated_hz: f32,
    /// The TSS frequency the engine controller sees (MECU_State): emulated or measured.
    tss_frequency_hz: f32,
    ignition_relay: IgnitionRelay,
}

/// The main ECU logic. See the crate documentation for the calling convention.
#[derive(Clone, Debug)]
pub struct Mecu {
    clock: LoopClock,
    wheels: WheelSpeed,
    pi: VelocityController,
    cruise: Cruise,
    mode: DrivingModeSelector,
    failsafe: FailSafe,
    rx: Rx,
    tx: Tx,
    buttons: CruiseButtons,
    monitors: Monitors,
    impersonation: Impersonation,
}

impl Default for Mecu {
    fn default() -> Self {
        Self::new(MecuConfig::default())
    }
}

impl Mecu {
    /// Power-up state.
    pub fn new(config: MecuConfig) -> Self {
        let mut pi = VelocityController::new(config.param_set);
        pi.set_gate(config.gate);
        Self {
            clock: LoopClock::default(),
            wheels: WheelSpeed::new(),
            pi,
            cruise: Cruise::new(),
            mode: DrivingModeSelector::new(config.initial_mode),
            failsafe: FailSafe::new(config.class4_latched),
            rx: Rx::default(),
            tx: Tx {
                tva_command: AliveCounter::new(),
                state: AliveCounter::new(),
                velocity: AliveCounter::new(),
                heartbeat: AliveCounter::new(),
                heartbeat_schedule: Schedule::every(cycle_time_us::<MecuHeartbeat>()),
            },
            buttons: CruiseButtons {
                pending: None,
                last_request: CruiseRequest::None,
            },
            monitors: Monitors::default(),
            impersonation: Impersonation::default(),
        }
    }

    /// Switch the PI parameter set at run time.
    pub fn set_param_set(&mut self, set: PiParamSet) {
        self.pi.set_param_set(set);
    }

    /// Access to the wheel-speed processing (diagnostics).
    pub fn wheel_speed(&self) -> &WheelSpeed {
        &self.wheels
    }

    /// A captured edge of a speed sensor: `capture_ticks` is the 32-bit, 1 MHz capture
    /// counter value, `now_us` the monotonic time.
    pub fn on_wheel_edge(&mut self, now_us: u64, input: SpeedInput, capture_ticks: u32) {
        self.clock.boot(now_us);
        self.wheels.on_edge(now_us, input, capture_ticks);
    }

    /// A received CAN frame (11-bit id, payload of DLC bytes).
    pub fn on_frame(&mut self, now_us: u64, id: u16, data: &[u8]) -> RxOutcome {
        self.clock.boot(now_us);
        if is_own_id(id) {
            self.impersonation.on_own_id(now_us, id);
            return RxOutcome::Rejected(RxReject::OwnId);
        }
        let rx = &mut self.rx;
        let result = match id {
            TpsPosition::ID => rx.tps_position.on_frame(now_us, data).map(drop),
            TpsHeartbeat::ID => rx.tps_heartbeat.on_frame(now_us, data).map(drop),
            TvaPosition::ID => rx.tva_position.on_frame(now_us, data).map(drop),
            TvaHeartbeat::ID => rx.tva_heartbeat.on_frame(now_us, data).map(drop),
            HmiHeartbeat::ID => rx.hmi_heartbeat.on_frame(now_us, data).map(drop),
            MbHeartbeat::ID => rx.mb_heartbeat.on_frame(now_us, data).map(drop),
            HmiCommand::ID => rx.hmi_command.on_frame(now_us, data).map(|cmd| {
                self.on_hmi_command(&cmd);
            }),
            _ => return RxOutcome::Ignored,
        };
        match result {
            Ok(()) => RxOutcome::Accepted,
            Err(reject) => RxOutcome::Rejected(reject),
        }
    }

    fn on_hmi_command(&mut self, cmd: &HmiCommand) {
        // Buttons are edge-triggered: act on the transition from None.
        let buttons = &mut self.buttons;
        if buttons.last_request == CruiseRequest::None {
            buttons.pending = match cmd.cruise_request {
                CruiseRequest::None => buttons.pending,
                CruiseRequest::Set => Some(CruiseButton::Set),
                CruiseRequest::Resume => Some(CruiseButton::Resume),
                CruiseRequest::Cancel => Some(CruiseButton::Cancel),
            };
        }
        buttons.last_request = cmd.cruise_request;
        match cmd.driving_mode_request {
            DrivingModeRequest::None => {}
            DrivingModeRequest::Original => self.mode.request(DrivingMode::Original),
            DrivingModeRequest::VelocityControl => self.mode.request(DrivingMode::VelocityControl),
        }
    }

    /// One 20 ms control step at `now_us`: read the inputs, check them, update the fail-safe
    /// state, control the throttle, set the TSS selector and the relay, build the frames.
    pub fn step(&mut self, now_us: u64, inputs: &Inputs) -> Outputs {
        let time = self.clock.start_step(now_us);
        let speed = self.wheels.evaluate(now_us);
        let rx = self.read_received(&time);
        let checked = self.check_inputs(&time, &rx, &speed);
        self.failsafe.update(now_us, &checked.causes);
        let mode = self.select_driving_mode(&speed, &checked);
        let control = self.control(&time, inputs, &rx, &speed, &checked, mode);
        let switches = self.switches(&speed);
        let frames = self.frames(&time, &control, &switches, &speed);
        self.clock.healthy = time.time_ok && speed.v_kmh.is_finite();
        Outputs {
            frames,
            throttle_pct: control.throttle_pct,
            tva_request: control.tva_request,
            ignition_relay: switches.ignition_relay,
            tss_source: switches.tss_source,
            tss_emulated_hz: switches.tss_emulated_hz,
            class4_latched: self.failsafe.class4_latched(),
            status: Status {
                mode,
                class: self.failsafe.class(),
                active_errors: self.failsafe.active(),
                cruise: self.cruise.state(),
                speed,
                grip_pct: checked.grip_pct,
                v_set_kmh: control.v_set_kmh,
                pi: control.pi,
            },
        }
    }

    /// The received messages that are current now.
    fn read_received(&self, time: &StepTime) -> Received {
        let (now, boot) = (time.now_us, time.boot_us);
        Received {
            tps: self.rx.tps_position.fresh(now, boot),
            tps_heartbeat: self.rx.tps_heartbeat.fresh(now, boot),
            tva: self.rx.tva_position.fresh(now, boot),
            tva_heartbeat: self.rx.tva_heartbeat.fresh(now, boot),
            hmi: self.rx.hmi_command.fresh(now, boot),
            hmi_heartbeat: self.rx.hmi_heartbeat.fresh(now, boot),
        }
    }

    /// The fail-safe causes present now, from the checks of every input.
    fn check_inputs(&mut self, time: &StepTime, rx: &Received, speed: &SpeedEstimate) -> Checked {
        let tps = self.check_tps(time, rx);
        let tva_error =
            self.check_tva(time, rx) || self.impersonation.tva_command_spoofed(time.now_us);
        let hmi_can_error = self.impersonation.status_spoofed(time.now_us)
            || self.rx.hmi_command.in_error(time.now_us, time.boot_us)
            || self.rx.hmi_heartbeat.in_error(time.now_us, time.boot_us)
            || rx.hmi_heartbeat.is_some_and(|h| node_failed(h.node_state));
        let causes = Causes {
            tps_calibration_required: rx.tps.is_some_and(|t| t.calibration_required)
                || rx
                    .tps_heartbeat
                    .is_some_and(|h| h.node_state == NodeState::Calibration),
            tva_calibration_required: rx.tva.is_some_and(|t| t.calibration_required)
                || rx
                    .tva_heartbeat
                    .is_some_and(|h| h.node_state == NodeState::Calibration),
            hmi_can_error,
            wss_inaccuracy: speed.wss_inaccurate,
            tps_error: tps.error,
            tva_error,
            grip_at_rest: tps.valid && grip_at_rest(tps.grip_pct),
        };
        Checked {
            causes,
            tps_valid: tps.valid,
            grip_pct: tps.grip_pct,
        }
    }

    /// The TPS: its own status, the plausibility of its raw channels, its node state.
    fn check_tps(&mut self, time: &StepTime, rx: &Received) -> TpsCheck {
        let (now, boot) = (time.now_us, time.boot_us);
        let status_bad = rx.tps.is_some_and(|t| match t.status {
            TpsStatus::Ok => false,
            TpsStatus::Init => time.after_grace,
            _ => true,
        });
        let mismatch = rx.tps.is_some_and(|t| {
            let mean = 0.5 * (t.channel_a_pct + t.channel_b_pct);
            (t.channel_a_pct - t.channel_b_pct).abs() > TPS_CHANNEL_BOUND_PCT
                || (t.grip_position_pct - mean).abs() > TPS_CHANNEL_BOUND_PCT
        });
        let implausible =
            held_for(&mut self.monitors.tps_mismatch_since, mismatch, now) >= TPS_CHANNEL_TIME_US;
        let error = self.rx.tps_position.in_error(now, boot)
            || self.rx.tps_heartbeat.in_error(now, boot)
            || status_bad
            || implausible
            || rx.tps_heartbeat.is_some_and(|h| node_failed(h.node_state));
        // GripPosition is valid only with Status Ok (DBC); Init during start-up reads 0.
        let valid = !error && rx.tps.is_some_and(|t| t.status == TpsStatus::Ok);
        let grip_pct = match rx.tps {
            Some(t) if valid => t.grip_position_pct.clamp(0.0, 100.0),
            _ => 0.0,
        };
        TpsCheck {
            error,
            valid,
            grip_pct,
        }
    }

    /// The TVA (fail-safe ID 6): its own error code and status, its node state, and whether
    /// it tracks the last command.
    fn check_tva(&mut self, time: &StepTime, rx: &Received) -> bool {
        let (now, boot) = (time.now_us, time.boot_us);
        let tracking_off = rx.tva.is_some_and(|t| {
            t.status != scooter_bus::TvaStatus::Calibrating
                && (t.position_pct - self.monitors.last_throttle_pct).abs() > TVA_TRACKING_BAND_PCT
        });
        let not_tracking =
            held_for(&mut self.monitors.tva_off_since, tracking_off, now) >= TVA_TRACKING_TIME_US;
        self.rx.tva_position.in_error(now, boot)
            || self.rx.tva_heartbeat.in_error(now, boot)
            || rx.tva.is_some_and(|t| {
                t.error != TvaError::None || t.status == scooter_bus::TvaStatus::Error
            })
            || not_tracking
            || rx.tva_heartbeat.is_some_and(|h| node_failed(h.node_state))
    }

    /// Driving mode: changes only at standstill with the grip at rest.
    fn select_driving_mode(&mut self, speed: &SpeedEstimate, checked: &Checked) -> DrivingMode {
        if self
            .mode
            .update(speed.standstill, checked.causes.grip_at_rest)
        {
            self.pi.reset();
        }
        self.mode.active()
    }

    /// Set velocity (grip or cruise) and throttle: the PI controller in velocity control, the
    /// grip in original mode, closed when the fail-safe state forbids throttle.
    fn control(
        &mut self,
        time: &StepTime,
        inputs: &Inputs,
        rx: &Received,
        speed: &SpeedEstimate,
        checked: &Checked,
        mode: DrivingMode,
    ) -> Control {
        let throttle_allowed = self.failsafe.throttle_allowed() && checked.tps_valid;
        let brake = inputs.brake_switch || rx.hmi.is_some_and(|h| h.brake_active);
        let grip_set = if throttle_allowed {
            set_velocity_kmh(checked.grip_pct)
        } else {
            0.0
        };
        let cruise_inputs = CruiseInputs {
            v_sc_kmh: speed.v_kmh,
            grip_set_kmh: grip_set,
            grip_at_rest: checked.causes.grip_at_rest,
            brake,
            allowed: mode == DrivingMode::VelocityControl
                && self.failsafe.cruise_allowed()
                && rx.hmi.is_some(),
        };
        let button = self.buttons.pending.take();
        let cruise_set = self.cruise.update(time.now_us, button, &cruise_inputs);

        let (throttle_pct, v_set_kmh, pi) = match mode {
            _ if !throttle_allowed || !self.failsafe.ignition_enabled() => {
                self.pi.reset();
                (0.0, 0.0, PiStep::default())
            }
            DrivingMode::Original => {
                self.pi.reset();
                (checked.grip_pct, 0.0, PiStep::default())
            }
            DrivingMode::VelocityControl => {
                let step = self.pi.step(cruise_set, speed.v_kmh);
                (step.throttle_pct, cruise_set, step)
            }
        };
        let throttle_pct = if throttle_pct.is_finite() {
            throttle_pct.clamp(0.0, 100.0)
        } else {
            0.0
        };
        self.monitors.last_throttle_pct = throttle_pct;
        let tva_request = if throttle_allowed && self.failsafe.ignition_enabled() {
            TvaRequest::Position
        } else {
            TvaRequest::Close
        };
        Control {
            mode,
            throttle_pct,
            tva_request,
            v_set_kmh,
            pi,
        }
    }

    /// The TSS selector (emulated TSS in velocity control) and the ignition relay (open in
    /// fail-safe class 4).
    fn switches(&self, speed: &SpeedEstimate) -> Switches {
        let tss_source = self.mode.tss_source();
        let tss_emulated_hz = match tss_source {
            TssSource::Emulated => emulated_tss_hz(speed.v_kmh),
            TssSource::Original => 0.0,
        };
        let tss_frequency_hz = match tss_source {
            TssSource::Emulated => tss_emulated_hz,
            TssSource::Original => {
                speed.rear_kmh / 3.6 / WHEEL_CIRCUMFERENCE_M * TSS_PULSES_PER_WHEEL_REV as f32
            }
        };
        let ignition_relay = if self.failsafe.ignition_enabled() {
            IgnitionRelay::Closed
        } else {
            IgnitionRelay::Open
        };
        Switches {
            tss_source,
            tss_emulated_hz,
            tss_frequency_hz,
            ignition_relay,
        }
    }

    /// The frames to send now: TVA_Command, MECU_State, MECU_Velocity and, when due,
    /// MECU_Heartbeat.
    fn frames(
        &mut self,
        time: &StepTime,
        control: &Control,
        switches: &Switches,
        speed: &SpeedEstimate,
    ) -> Vec<Frame, 4> {
        let class = self.failsafe.class();
        let mut frames = Vec::new();
        let tva_frame = TvaCommand {
            counter: self.tx.tva_command.next_value(),
            request: control.tva_request,
            position_pct: control.throttle_pct,
        }
        .encode();
        let state_frame = MecuState {
            counter: self.tx.state.next_value(),
            driving_mode: control.mode,
            tss_source: switches.tss_source,
            ignition_relay: switches.ignition_relay,
            fail_safe_class: class,
            cruise_state: self.cruise.state(),
            active_errors: self.failsafe.active(),
            cruise_set_speed_kmh: self.cruise.stored_kmh(),
            tss_frequency_hz: switches.tss_frequency_hz,
        }
        .encode();
        let velocity_frame = MecuVelocity {
            counter: self.tx.velocity.next_value(),
            front_valid: !speed.wss_inaccurate && speed.front_agree,
            rear_valid: speed.rear_kmh >= SLIP_MIN_SPEED_KMH,
            set_velocity_kmh: control.v_set_kmh,
            front_velocity_kmh: speed.v_kmh,
            rear_velocity_kmh: speed.rear_kmh,
        }
        .encode();
        // Capacity 4 holds all four; a failed push is impossible, and ignoring it keeps the
        // step panic-free.
        let _ = frames.push(tva_frame);
        let _ = frames.push(state_frame);
        let _ = frames.push(velocity_frame);
        if self.tx.heartbeat_schedule.due(time.now_us) {
            let uptime_s =
                (time.now_us.saturating_sub(time.boot_us) / 1_000_000).min(u64::from(u16::MAX));
            let heartbeat = MecuHeartbeat {
                counter: self.tx.heartbeat.next_value(),
                node_state: node_state(class, time.after_grace),
                uptime_s: uptime_s as u16,
                software_major: SOFTWARE_VERSION.0,
                software_minor: SOFTWARE_VERSION.1,
            };
            let _ = frames.push(heartbeat.encode());
        }
        frames
    }

    /// True only while the control loop is healthy: a step ran within the last two control
    /// periods, time did not run backwards and its values were finite. Feed the hardware
    /// watchdog only when this is true. (In class 4 the loop still runs and keeps the relay
    /// open, so the watchdog keeps being fed; see [`Outputs::class4_latched`].)
    pub fn watchdog_may_be_fed(&self, now_us: u64) -> bool {
        self.clock.healthy
            && self
                .clock
                .last_step_us
                .is_some_and(|last| now_us.saturating_sub(last) <= WATCHDOG_MAX_STEP_AGE_US)
    }

    /// Active fail-safe class.
    pub fn fail_safe_class(&self) -> FailSafeClass {
        self.failsafe.class()
    }

    /// Active fail-safe error IDs.
    pub fn active_errors(&self) -> ActiveErrors {
        self.failsafe.active()
    }

    /// Frames with the MECU's own ids received since power-up (another node impersonates it).
    pub fn impersonating_frames(&self) -> u32 {
        self.impersonation.frames()
    }

    /// The measurement box's heartbeat is current (informational; not a fail-safe input).
    pub fn measurement_box_present(&self, now_us: u64) -> bool {
        let boot = self.clock.boot_us.unwrap_or(now_us);
        self.rx.mb_heartbeat.fresh(now_us, boot).is_some()
    }
}

fn node_failed(state: NodeState) -> bool {
    matches!(state, NodeState::Fault | NodeState::Shutdown)
}

fn node_state(class: FailSafeClass, after_grace: bool) -> NodeState {
    match class {
        FailSafeClass::None if !after_grace => NodeState::Init,
        FailSafeClass::None => NodeState::Operational,
        FailSafeClass::Warning | FailSafeClass::CruiseDisabled => NodeState::Degraded,
        FailSafeClass::ThrottleReset => NodeState::Fault,
        FailSafeClass::EngineShutdown => NodeState::Shutdown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn software_version_matches_crate() {
        let expected = format!("{}.{}.", SOFTWARE_VERSION.0, SOFTWARE_VERSION.1);
        assert!(env!("CARGO_PKG_VERSION").starts_with(&expected));
    }
}
