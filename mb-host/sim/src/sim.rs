//! The closed loop: rider -> TPS -> CAN -> vc-ecu `Mecu` (unmodified) -> CAN -> TVA -> engine
//! and CVT -> longitudinal dynamics -> wheel-speed edges -> `Mecu`; the original EC between the
//! TSS selector and the ignition; the measurement box recording all of it.
//!
//! Fixed 1 ms semi-implicit Euler step (configurable); the MECU steps every 20 ms exactly as the
//! board's loop does; nodes send at their DBC cycle times. Everything random comes from seeded
//! PCG streams, and nothing reads the wall clock, so a run is a pure function of its inputs.

use mb_log::{
    BatteryVoltage, CanFrame, Direction, EngineSpeed, Event, EventCode, IgnitionEvent, ImuSample,
    InjectionPulse, Record, RecordKind,
};
use mb_rides::fuel::FuelModel;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use scooter_bus::enums::{DrivingModeRequest, IgnitionRelay, RecordingRequest, TssSource};
use scooter_bus::messages::{HmiCommand, MecuState};
use scooter_bus::Frame;
use vc_ecu::mecu::{Inputs, Mecu, MecuConfig};
use vc_ecu::params::{
    PiParamSet, CONTROL_PERIOD_US, ENCODER_STEPS, TSS_PULSES_PER_WHEEL_REV, WHEEL_CIRCUMFERENCE_M,
};
use vc_ecu::wheel_speed::SpeedInput;

use crate::engine_controller::EngineController;
use crate::error::MbConfigError;
use crate::nodes::{gauss, HmiInputs, HmiNode, MbNode, TpsNode, TvaNode};
use crate::params::{SimParams, G};
use crate::powertrain;
use crate::recorder::RecordSink;
use crate::rider::{Goal, Rider};
use crate::scenario::{Gradient, RouteRider, Scenario};
use crate::sensors::{Edge, PulseSensor};
use crate::vehicle::{forces, VehicleState};
use crate::Mode;
use mb_firmware::config::Config as MbConfig;
use mb_firmware::selection::CanId;

/// Fixed epoch of the simulated RTC: 2024-04-01T08:00:00Z (no wall clock anywhere).
pub const RTC_EPOCH_S: u64 = 1_711_958_400;

/// The HMI's recording-start press, s after power-up (choice).
pub const RECORDING_START_S: f64 = 0.3;

/// Run configuration.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// The scenario.
    pub scenario: Scenario,
    /// Driving mode.
    pub mode: Mode,
    /// Seed of every random stream.
    pub seed: u64,
    /// Model parameters.
    pub params: SimParams,
    /// vc-ecu PI parameter set.
    pub pi_set: PiParamSet,
    /// Time-series sample period, us (0: no samples).
    pub sample_period_us: u64,
    /// Keep the controller's input/output sequence (host-vs-target equivalence check).
    pub trace: bool,
    /// UTC of monotonic 0, s since the Unix epoch.
    pub rtc_epoch_s: u64,
    /// Session number of the recording on the card (`<session>/` folder, header field).
    pub session: u32,
    /// The rider presses "stop recording" on the HMI once this distance is passed, m (the
    /// simulation itself goes on to the end of the scenario).
    pub recording_stop_at_m: Option<f64>,
    /// The measurement box's card config (`MBCONFIG.TXT`): record rates, CAN selection,
    /// splits. Parsed by `mb-firmware`; see [`SimConfig::set_mb_config`].
    pub mb_config_text: String,
    mb_config: MbConfig,
}

/// The box's card config for simulated rides: everything at the firmware's usual rates.
pub const DEFAULT_MB_CONFIG: &str =
    "# mb-sim: measurement-box config (MBCONFIG.TXT) of simulated rides
imu_hz = 100
engine_every_rev = 1
injection = on
ignition = on
battery_hz = 10
rtc_sync_s = 10
split_mib = 64
split_s = 600
";

/// A lighter config for long rides (the stored copy of the road cycle in sample-logs/, sized
/// to fit the folder's budget): every injection and ignition, engine speed every 20th
/// revolution, IMU at its lowest rate (25 Hz), battery at 1 Hz, and only the CAN messages the
/// fuel report and plots need, at 2 Hz.
pub const LONG_RIDE_MB_CONFIG: &str =
    "# mb-sim: measurement-box config (MBCONFIG.TXT) for long rides
imu_hz = 25
engine_every_rev = 20
injection = on
ignition = on
battery_hz = 1
rtc_sync_s = 60
split_mib = 64
split_s = 1800
can = accept id 0x111 every 500ms  # MECU_Velocity
can = accept id 0x101 every 500ms  # TVA_Command
can = accept id 0x102 every 500ms  # TPS_Position
can = accept id 0x103 every 500ms  # TVA_Position
can = accept id 0x110 every 500ms  # MECU_State
can = accept id 0x120 every 500ms  # HMI_Command
can = reject range 0x000-0x7FF
";

impl SimConfig {
    /// Defaults for a scenario and mode: road PI set, 20 ms samples, no trace.
    pub fn new(scenario: Scenario, mode: Mode, seed: u64) -> Self {
        Self {
            scenario,
            mode,
            seed,
            params: SimParams::default(),
            pi_set: PiParamSet::Road,
            sample_period_us: CONTROL_PERIOD_US,
            trace: false,
            rtc_epoch_s: RTC_EPOCH_S,
            session: 1,
            recording_stop_at_m: None,
            mb_config_text: DEFAULT_MB_CONFIG.to_string(),
            mb_config: mb_firmware::config::parse(DEFAULT_MB_CONFIG.as_bytes()).unwrap_or_default(),
        }
    }

    /// Use a card config text; errors name the line and key.
    pub fn set_mb_config(&mut self, text: &str) -> Result<(), MbConfigError> {
        let cfg = mb_firmware::config::parse(text.as_bytes()).map_err(MbConfigError::from)?;
        self.mb_config = cfg;
        self.mb_config_text = text.to_string();
        Ok(())
    }

    /// The parsed card config.
    pub fn mb_config(&self) -> &MbConfig {
        &self.mb_config
    }
}

/// One time-series sample (every `sample_period_us`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Scenario time (the paper's axis; negative during standby and pre-roll), s.
    pub t_s: f64,
    /// Distance, m.
    pub x_m: f64,
    /// True speed, km/h.
    pub v_kmh: f64,
    /// Speed measured by the MECU (Eq. 1), km/h.
    pub v_meas_kmh: f64,
    /// MECU set velocity, km/h (0 in original mode).
    pub v_set_kmh: f64,
    /// Rider's grip, %.
    pub grip_pct: f64,
    /// MECU throttle command, %.
    pub throttle_cmd_pct: f64,
    /// Real throttle-valve opening, %.
    pub throttle_pct: f64,
    /// Engine speed, rpm.
    pub rpm: f64,
    /// Ignition advance, deg BTDC (negative: after TDC).
    pub advance_deg: f64,
    /// EC retard, deg.
    pub retard_deg: f64,
    /// Speed the EC believes, km/h.
    pub ec_speed_kmh: f64,
    /// Fuel per cycle the engine takes now (lambda = 1), mg.
    pub fuel_mg_per_cycle: f64,
    /// Fuel injected so far (as the host computes it from the pulses), mg.
    pub fuel_total_mg: f64,
    /// Road gradient, %.
    pub gradient_pct: f64,
    /// Drive force at the wheel, N.
    pub drive_n: f64,
    /// Brake force, N.
    pub brake_n: f64,
    /// Charge fraction phi.
    pub charge_fraction: f64,
}

/// Totals of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Simulated time, s.
    pub duration_s: f64,
    /// Distance, m.
    pub distance_m: f64,
    /// Fuel the injector delivered, from the logged pulses through the host's fuel model, mg.
    pub fuel_mg: f64,
    /// Fuel the engine model asked for (lambda = 1), mg.
    pub fuel_model_mg: f64,
    /// Fuel volume at +15 C, ml.
    pub fuel_ml: f64,
    /// Injection pulses.
    pub injections: u64,
    /// Records emitted.
    pub records: u64,
    /// CAN frames on the bus.
    pub frames: u64,
    /// Frames the MECU rejected (checksum, counter, length).
    pub mecu_rejected: u64,
    /// Largest true speed, km/h.
    pub v_max_kmh: f64,
    /// Distance while the box was recording, m.
    pub recorded_distance_m: f64,
    /// Fuel injected while the box was recording, ml at +15 C.
    pub recorded_fuel_ml: f64,
}

impl Summary {
    /// Consumption, l/100 km (0 for no distance).
    pub fn l_per_100km(&self) -> f64 {
        if self.distance_m > 0.0 {
            self.fuel_ml / 1000.0 / (self.distance_m / 100_000.0)
        } else {
            0.0
        }
    }
}

/// One entry of the controller trace: every input the MECU got and every step's outputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TraceEvent {
    /// `Mecu::on_wheel_edge`.
    Edge(Edge),
    /// `Mecu::on_frame`.
    Frame {
        /// Time, us.
        t_us: u64,
        /// The frame.
        frame: Frame,
    },
    /// `Mecu::step` and what it returned.
    Step {
        /// Time, us.
        t_us: u64,
        /// Throttle command, %.
        throttle_pct: f32,
        /// TSS selector.
        emulated: bool,
        /// Emulated TSS frequency, Hz.
        tss_hz: f32,
        /// Measured speed, km/h.
        v_kmh: f32,
        /// Set velocity, km/h.
        v_set_kmh: f32,
    },
}

impl TraceEvent {
    /// CSV line: `t_us,kind,a,b,c,d,e` (edge: input,ticks; frame: id hex, data hex; step:
    /// throttle, tss source, tss Hz, v, v_set).
    pub fn csv(&self) -> String {
        match self {
            TraceEvent::Edge(e) => {
                let input = match e.input {
                    SpeedInput::FrontA => "front_a",
                    SpeedInput::FrontB => "front_b",
                    SpeedInput::RearTss => "rear_tss",
                };
                format!("{},edge,{},{},,,", e.now_us, input, e.capture_ticks)
            }
            TraceEvent::Frame { t_us, frame } => {
                let hex: String = frame.payload().iter().map(|b| format!("{b:02X}")).collect();
                format!("{t_us},frame,{:03X},{hex},,,", frame.id)
            }
            TraceEvent::Step {
                t_us,
                throttle_pct,
                emulated,
                tss_hz,
                v_kmh,
                v_set_kmh,
            } => format!(
                "{t_us},step,{throttle_pct},{},{tss_hz},{v_kmh},{v_set_kmh}",
                if *emulated { "emulated" } else { "original" }
            ),
        }
    }

    /// Header line of [`TraceEvent::csv`].
    pub const CSV_HEADER: &'static str = "t_us,kind,a,b,c,d,e";
}

/// What a run produced.
#[derive(Clone, Debug, Default)]
pub struct RunOutput {
    /// Time series.
    pub samples: Vec<Sample>,
    /// Totals.
    pub summary: Summary,
    /// Controller trace (empty unless asked for).
    pub trace: Vec<TraceEvent>,
}

/// The measurement box's view: which frames it decodes for its events.
#[derive(Debug, Default)]
struct MbState {
    recording: bool,
    last_recording_request: RecordingRequest,
    mode: Option<u8>,
    class: Option<u8>,
}

/// Run a simulation, sending every record of the recording to `sink` (told when the HMI starts
/// and stops the recording).
pub fn run(config: &SimConfig, sink: &mut dyn RecordSink) -> RunOutput {
    let p = &config.params;
    let scenario = &config.scenario;
    let step_us = p.integration.step_us.clamp(100, 10_000);
    let dt = step_us as f64 * 1e-6;
    let seed = config.seed;
    let mut rng_nodes = Pcg64Mcg::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 1);
    let mut rng_engine = Pcg64Mcg::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 2);

    let fuel_model = FuelModel::new(&mb_rides::calibration::Calibration::default());
    let circumference = f64::from(WHEEL_CIRCUMFERENCE_M);
    let sp = &p.sensors;
    let mut sensors = [
        PulseSensor::new(
            SpeedInput::FrontA,
            ENCODER_STEPS,
            circumference,
            sp.wss_tooth_error,
            0.0,
            sp.wss_jitter_us,
            seed ^ 0xA,
        ),
        PulseSensor::new(
            SpeedInput::FrontB,
            ENCODER_STEPS,
            circumference,
            sp.wss_tooth_error,
            sp.wss_b_offset_steps,
            sp.wss_jitter_us,
            seed ^ 0xB,
        ),
        PulseSensor::new(
            SpeedInput::RearTss,
            TSS_PULSES_PER_WHEEL_REV,
            circumference,
            sp.wss_tooth_error * 2.0,
            0.21,
            sp.wss_jitter_us * 5.0,
            seed ^ 0xC,
        ),
    ];

    let initial_mode: scooter_bus::enums::DrivingMode = config.mode.into();
    let mut mecu = Mecu::new(MecuConfig {
        param_set: config.pi_set,
        initial_mode,
        ..MecuConfig::default()
    });
    let mut tps = TpsNode::new(p);
    let mut tva = TvaNode::new(p);
    let mut hmi = HmiNode::new(config.rtc_epoch_s);
    let mut mb_node = MbNode::default();
    let mut mb = MbState::default();
    let mut ec = EngineController::new();
    let mut rider = Rider::new(config.mode, scenario.brakes);
    let mut route_rider = RouteRider::default();
    let mut veh = VehicleState::default();

    let mut rpm = p.engine.idle_rpm;
    let mut crank_revs = 0.0f64;
    let mut last_rev_us = 0.0f64;
    let mut rev_count: u64 = 0;
    let mut battery_mv: u16 = (sp.battery_idle_v * 1000.0) as u16;

    let mut tss_source = TssSource::Emulated;
    let mut tss_emulated_hz = 0.0f64;
    let mut relay_closed = true;
    let mut last_status = vc_ecu::mecu::Status::default();
    let mut throttle_cmd = 0.0f64;
    let mut anchor_x: Option<f64> = None;
    let mut recording_pressed = false;
    let mut last_pitch = 0.0f64;
    let mut stop_pressed = false;
    let mut recorded_fuel_mg = 0.0;
    let mut out = RunOutput::default();
    let mut summary = Summary::default();
    let mut frames: Vec<Frame> = Vec::with_capacity(16);
    let mut edges: Vec<Edge> = Vec::with_capacity(16);
    let mode_request = match config.mode {
        Mode::Original => DrivingModeRequest::Original,
        Mode::Vc => DrivingModeRequest::VelocityControl,
    };
    let mut script_idx = 0usize;
    let mbc = config.mb_config.clone();
    let mut can_selection = mb_firmware::selection::CanSelection::new(&mbc.can).unwrap_or_default();
    let imu_period_us = (1_000_000 / u64::from(mbc.imu_hz.max(1))).max(step_us) / step_us * step_us;
    // Update (and log) the battery at the configured rate (every 100 ms when it is not logged);
    // periods are rounded to the solver step.
    let battery_update_us = if mbc.battery_hz > 0 {
        (1_000_000 / u64::from(mbc.battery_hz)).max(step_us) / step_us * step_us
    } else {
        100_000
    };
    let rtc_period_us = u64::from(mbc.rtc_sync_s.max(1)) * 1_000_000;
    let engine_every = u64::from(mbc.engine_every_rev);
    let duration_us = (scenario.duration_s * 1e6) as u64;
    let t0_us = (scenario.t0_s * 1e6) as u64;
    let mut fuel_total_mg = 0.0;
    let mut end_us = duration_us;

    let mut t_us: u64 = 0;
    while t_us < duration_us {
        let t_s = t_us as f64 * 1e-6;
        let v_kmh = veh.v_ms * 3.6;

        // Rider and HMI.
        let goal = match &scenario.route {
            Some(route) => {
                let g = route_rider.goal(route, t_s, veh.x_m, v_kmh);
                if route_rider.finished() && v_kmh < 0.01 {
                    end_us = t_us;
                    break;
                }
                g
            }
            None => {
                while scenario
                    .script
                    .get(script_idx + 1)
                    .is_some_and(|(ts, _)| *ts <= t_s)
                {
                    script_idx += 1;
                }
                scenario
                    .script
                    .get(script_idx)
                    .map_or(Goal::Stop, |(_, g)| *g)
            }
        };
        let r = rider.step(p, goal, v_kmh, dt);
        let grip_pct = r.grip_pct;
        let brake_n = r.brake_n;
        let mut hmi_inputs = HmiInputs {
            mode: mode_request,
            brake: brake_n > 0.0,
            ..HmiInputs::default()
        };
        if !recording_pressed && t_s >= RECORDING_START_S {
            recording_pressed = true;
            hmi_inputs.recording = RecordingRequest::Start;
        }
        if !stop_pressed && config.recording_stop_at_m.is_some_and(|m| veh.x_m >= m) {
            stop_pressed = true;
            hmi_inputs.recording = RecordingRequest::Stop;
        }

        // Bus traffic due now.
        frames.clear();
        tps.poll(t_us, grip_pct, &mut rng_nodes, &mut frames);
        tva.poll(t_us, &mut rng_nodes, &mut frames);
        hmi.poll(t_us, &hmi_inputs, &mut frames);
        mb_node.poll(t_us, &mut frames);
        let node_frames = frames.len();
        if t_us % CONTROL_PERIOD_US == 0 {
            let outputs = mecu.step(t_us, &Inputs::default());
            throttle_cmd = f64::from(outputs.throttle_pct);
            tss_source = outputs.tss_source;
            tss_emulated_hz = f64::from(outputs.tss_emulated_hz);
            relay_closed = outputs.ignition_relay == IgnitionRelay::Closed;
            last_status = outputs.status;
            if config.trace {
                out.trace.push(TraceEvent::Step {
                    t_us,
                    throttle_pct: outputs.throttle_pct,
                    emulated: outputs.tss_source == TssSource::Emulated,
                    tss_hz: outputs.tss_emulated_hz,
                    v_kmh: outputs.status.speed.v_kmh,
                    v_set_kmh: outputs.status.v_set_kmh,
                });
            }
            frames.extend(outputs.frames.iter().copied());
        }
        for (i, frame) in frames.iter().enumerate() {
            summary.frames += 1;
            // The MECU does not receive its own frames.
            if i < node_frames {
                if config.trace {
                    out.trace.push(TraceEvent::Frame {
                        t_us,
                        frame: *frame,
                    });
                }
                if let vc_ecu::can_protocol::RxOutcome::Rejected(_) =
                    mecu.on_frame(t_us, frame.id, frame.payload())
                {
                    summary.mecu_rejected += 1;
                }
            }
            tva.on_frame(t_us, frame);
            let was_recording = mb.recording;
            mb_observe(&mut mb, t_us, frame, sink, &mut summary);
            if mb.recording && !was_recording {
                can_selection.reset();
            }
            if mb.recording && can_selection.keep(CanId::standard(u32::from(frame.id)), t_us) {
                let direction = if frame.id == scooter_bus::messages::MbHeartbeat::ID {
                    Direction::Tx
                } else {
                    Direction::Rx
                };
                if let Some(can) =
                    CanFrame::new(u32::from(frame.id), false, frame.payload(), direction)
                {
                    emit(
                        sink,
                        &mb,
                        &mut summary,
                        Record::new(t_us, RecordKind::Can(can)),
                    );
                }
            }
        }

        // Physics over (t, t + dt].
        tva.step(t_us, dt);
        let throttle = tva.position_pct() / 100.0;
        let tss_hz = match tss_source {
            TssSource::Emulated => tss_emulated_hz,
            TssSource::Original => p.ignition.ec_tss_hz_per_kmh * v_kmh,
        };
        ec.step(p, tss_hz, dt);
        let rpm_target = if relay_closed {
            powertrain::target_rpm(p, v_kmh, throttle)
        } else {
            0.0
        };
        let tau = p.cvt.rpm_time_constant_s;
        rpm += (if tau > 0.0 { (dt / tau).min(1.0) } else { 1.0 }) * (rpm_target - rpm);
        let advance_deg = ec.advance_deg(p, rpm);
        let pt = if relay_closed && rpm > 100.0 {
            powertrain::evaluate(p, veh.v_ms, throttle, rpm, advance_deg)
        } else {
            powertrain::PowertrainOutput::default()
        };
        let gradient_pct = match &scenario.gradient {
            Gradient::Distance(road) => road.gradient_percent(veh.x_m),
            Gradient::Anchored {
                t_s: at,
                before_pct,
                profile,
            } => {
                if t_s >= *at && anchor_x.is_none() {
                    anchor_x = Some(veh.x_m);
                }
                match anchor_x {
                    Some(ax) => profile.gradient_percent(veh.x_m - ax),
                    None => *before_pct,
                }
            }
        };
        let gradient_pct = gradient_pct + p.road.gradient_pct(veh.x_m);
        let angle = (gradient_pct / 100.0).atan();
        let f = forces(p, veh.v_ms, angle, pt.wheel_force_n, brake_n);
        let x0 = veh.x_m;
        let a_prev = veh.a_ms2;
        veh.step(p, &f, dt);
        if mb.recording {
            summary.recorded_distance_m += veh.x_m - x0;
        }
        summary.v_max_kmh = summary.v_max_kmh.max(veh.v_ms * 3.6);

        let t0f = t_us as f64;
        let t1f = (t_us + step_us) as f64;
        edges.clear();
        for s in sensors.iter_mut() {
            s.advance(t0f, x0, t1f, veh.x_m, &mut edges);
        }
        edges.sort_by_key(|e| e.now_us);
        for e in &edges {
            mecu.on_wheel_edge(e.now_us, e.input, e.capture_ticks);
            if config.trace {
                out.trace.push(TraceEvent::Edge(*e));
            }
        }

        // Engine events: a revolution record each turn, injection and ignition each cycle.
        if rpm > 100.0 {
            let revs_before = crank_revs;
            crank_revs += rpm / 60.0 * dt;
            let mut next = revs_before.floor() + 1.0;
            while next <= crank_revs {
                let frac = (next - revs_before) / (crank_revs - revs_before);
                let te = t0f + frac * (t1f - t0f);
                let period = (te - last_rev_us).round().clamp(0.0, f64::from(u32::MAX));
                last_rev_us = te;
                rev_count += 1;
                let te_us = te.round() as u64;
                if mb.recording && engine_every > 0 && rev_count % engine_every == 0 {
                    let rec = RecordKind::EngineSpeed(EngineSpeed {
                        rev_period_us: period as u32,
                    });
                    emit(sink, &mb, &mut summary, Record::new(te_us, rec));
                }
                if rev_count % 2 == 0 {
                    // One four-stroke cycle: injection for this cycle's charge, then the spark.
                    let battery_v = f64::from(battery_mv) / 1000.0;
                    let width = fuel_model
                        .pulse_width_us_for_mass(pt.fuel_mg, battery_v)
                        .round()
                        .clamp(0.0, 1e6);
                    let injected = fuel_model.mass_mg(width, battery_v);
                    summary.injections += 1;
                    summary.fuel_mg += injected;
                    summary.fuel_model_mg += pt.fuel_mg;
                    fuel_total_mg += injected;
                    if mb.recording {
                        recorded_fuel_mg += injected;
                    }
                    if mb.recording && mbc.injection {
                        let inj = RecordKind::Injection(InjectionPulse {
                            width_us: width as u32,
                        });
                        emit(sink, &mb, &mut summary, Record::new(te_us, inj));
                    }
                    if mb.recording && mbc.ignition {
                        let ign = RecordKind::Ignition(IgnitionEvent {
                            advance_ddeg: (advance_deg * 10.0).round().clamp(-1800.0, 1800.0)
                                as i16,
                            dwell_us: 0,
                        });
                        let spark_us =
                            te_us + (60.0e6 / rpm.max(1.0) * (1.0 - advance_deg / 360.0)) as u64;
                        emit(sink, &mb, &mut summary, Record::new(spark_us, ign));
                    }
                }
                next += 1.0;
            }
        }

        // IMU, battery and RTC sync at the configured rates.
        if t_us % imu_period_us == 0 && mb.recording {
            let pitch = -angle; // nose down positive on a downhill
            let a = veh.a_ms2;
            let ax = a + G * (-pitch).sin() + gauss(&mut rng_engine, sp.imu_accel_noise);
            let az = G * pitch.cos() + gauss(&mut rng_engine, sp.imu_accel_noise);
            let ay = gauss(&mut rng_engine, sp.imu_accel_noise);
            // Pitch rate (ISO 8855 y axis) from the change of the road angle since the last sample.
            let pitch_rate_dps = (pitch - last_pitch).to_degrees() / (imu_period_us as f64 * 1e-6);
            last_pitch = pitch;
            let gyro_y = pitch_rate_dps + gauss(&mut rng_engine, sp.imu_gyro_noise);
            let c = |v: f64| (v * 100.0).round().clamp(-32768.0, 32767.0) as i16;
            let d = |v: f64| (v * 10.0).round().clamp(-32768.0, 32767.0) as i16;
            let imu = ImuSample {
                accel_cms2: [c(ax), c(ay), c(az)],
                gyro_ddps: [
                    d(gauss(&mut rng_engine, sp.imu_gyro_noise)),
                    d(gyro_y),
                    d(gauss(&mut rng_engine, sp.imu_gyro_noise)),
                ],
                roll_cdeg: 0,
                pitch_cdeg: (pitch.to_degrees() * 100.0)
                    .round()
                    .clamp(-32768.0, 32767.0) as i16,
                long_accel_cms2: c(0.5 * (a + a_prev)),
            };
            emit(
                sink,
                &mb,
                &mut summary,
                Record::new(t_us, RecordKind::Imu(imu)),
            );
        }
        // The battery voltage the injection uses is the one the box logs (same update
        // instants), so the host's dead-time correction sees what the injector saw.
        if t_us % battery_update_us == 0 {
            let run_share = ((rpm - p.engine.idle_rpm) / 2000.0).clamp(0.0, 1.0);
            let v = sp.battery_idle_v
                + (sp.battery_running_v - sp.battery_idle_v) * run_share
                + gauss(&mut rng_engine, sp.battery_noise_v);
            battery_mv = (v * 1000.0).round().clamp(0.0, 65535.0) as u16;
            if mb.recording && mbc.battery_hz > 0 {
                emit(
                    sink,
                    &mb,
                    &mut summary,
                    Record::new(
                        t_us,
                        RecordKind::Battery(BatteryVoltage {
                            millivolts: battery_mv,
                        }),
                    ),
                );
            }
        }
        if t_us % rtc_period_us == 0 && mb.recording {
            let unix_us = i64::try_from(hmi.unix_time_us(t_us)).unwrap_or(i64::MAX);
            let rec = RecordKind::RtcSync(mb_log::RtcSync {
                unix_us,
                source: mb_log::rtc_source::BOX_RTC,
            });
            emit(sink, &mb, &mut summary, Record::new(t_us, rec));
        }

        if config.sample_period_us > 0 && t_us % config.sample_period_us == 0 {
            out.samples.push(Sample {
                t_s: (t_us as f64 - t0_us as f64) * 1e-6,
                x_m: veh.x_m,
                v_kmh: veh.v_ms * 3.6,
                v_meas_kmh: f64::from(last_status.speed.v_kmh),
                v_set_kmh: f64::from(last_status.v_set_kmh),
                grip_pct,
                throttle_cmd_pct: throttle_cmd,
                throttle_pct: tva.position_pct(),
                rpm,
                advance_deg,
                retard_deg: ec.retard_deg(),
                ec_speed_kmh: ec.speed_kmh(),
                fuel_mg_per_cycle: pt.fuel_mg,
                fuel_total_mg,
                gradient_pct,
                drive_n: pt.wheel_force_n,
                brake_n,
                charge_fraction: pt.charge_fraction,
            });
        }
        t_us += step_us;
    }
    if mb.recording {
        sink.recording(false, end_us.min(t_us));
    }
    summary.duration_s = end_us.min(t_us) as f64 * 1e-6;
    summary.distance_m = veh.x_m;
    summary.fuel_ml = fuel_model.mass_to_volume_ul(summary.fuel_mg) / 1000.0;
    summary.recorded_fuel_ml = fuel_model.mass_to_volume_ul(recorded_fuel_mg) / 1000.0;
    out.summary = summary;
    out
}

fn emit(sink: &mut dyn RecordSink, mb: &MbState, summary: &mut Summary, record: Record) {
    if mb.recording {
        summary.records += 1;
        sink.record(record);
    }
}

/// The MB decodes HMI commands (recording start/stop) and the MECU state (mode, fail-safe) to
/// log events.
fn mb_observe(
    mb: &mut MbState,
    t_us: u64,
    frame: &Frame,
    sink: &mut dyn RecordSink,
    summary: &mut Summary,
) {
    if frame.id == HmiCommand::ID {
        if let Ok(cmd) = HmiCommand::decode(frame.payload()) {
            let req = cmd.recording_request;
            if mb.last_recording_request == RecordingRequest::None {
                match req {
                    // The recorder logs the start/stop events itself.
                    RecordingRequest::Start if !mb.recording => {
                        sink.recording(true, t_us);
                        mb.recording = true;
                        mb.mode = None;
                        mb.class = None;
                    }
                    RecordingRequest::Stop if mb.recording => {
                        mb.recording = false;
                        sink.recording(false, t_us);
                    }
                    _ => {}
                }
            }
            mb.last_recording_request = req;
        }
    } else if frame.id == MecuState::ID {
        if let Ok(state) = MecuState::decode(frame.payload()) {
            let mode = state.driving_mode.raw();
            if mb.mode != Some(mode) {
                let ev = Event {
                    code: EventCode::ModeChange,
                    arg0: u32::from(mode),
                    arg1: u32::from(mb.mode.unwrap_or(0)),
                };
                emit(sink, mb, summary, Record::new(t_us, RecordKind::Event(ev)));
                mb.mode = Some(mode);
            }
            let class = state.fail_safe_class.raw();
            if mb.class != Some(class) {
                let bits = u32::from(state.active_errors.bits());
                let ev = Event {
                    code: EventCode::FailSafe,
                    arg0: u32::from(class),
                    arg1: bits,
                };
                emit(sink, mb, summary, Record::new(t_us, RecordKind::Event(ev)));
                mb.class = Some(class);
            }
        }
    }
}
