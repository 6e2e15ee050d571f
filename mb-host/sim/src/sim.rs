//! The closed loop: rider -> TPS -> CAN -> vc-ecu `Mecu` (unmodified) -> CAN -> TVA -> engine
//! and CVT -> longitudinal dynamics -> wheel-speed edges -> `Mecu`; the original EC between the
//! TSS selector and the ignition; the measurement box (the real `mb-firmware` acquisition code)
//! recording all of it from what its pins see.
//!
//! [`run`] is a loop over named phases, one per component group: the rider and HMI, the bus
//! nodes' transmissions (TPS, TVA, HMI, MECU, box), the bus delivering them, the plant
//! ([`crate::plant`]), the wheel-speed sensors into the MECU, the engine's crank, injector and
//! coil lines into the box, the IMU and battery into the box ([`crate::box_inputs`]), and the
//! time series.
//!
//! Fixed 1 ms semi-implicit Euler step (configurable); the MECU steps every 20 ms exactly as the
//! board's loop does; nodes send at their DBC cycle times. Everything random comes from seeded
//! PCG streams, and nothing reads the wall clock, so a run is a pure function of its inputs.

use mb_firmware::imu::AxisMap;
use mb_rides::fuel::FuelModel;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use scooter_bus::enums::{
    DrivingModeRequest, IgnitionRelay, RecordingRequest, TssSource, TvaRequest,
};
use scooter_bus::Frame;
use vc_ecu::mecu::{Inputs, Mecu, MecuConfig};
use vc_ecu::params::{
    PiParamSet, CONTROL_PERIOD_US, ENCODER_STEPS, TSS_PULSES_PER_WHEEL_REV, WHEEL_CIRCUMFERENCE_M,
};
use vc_ecu::wheel_speed::SpeedInput;

use crate::box_inputs::{
    BatterySensor, EngineSignals, ImuSensor, PinEdge, BATTERY_SAMPLE_US, BATTERY_UPDATE_US,
    IMU_PERIOD_US,
};
use crate::error::MbConfigError;
use crate::faults::{FaultLayer, FaultOutcome, FaultSpec};
use crate::measurement_box::{BoxSetup, MeasurementBox};
use crate::nodes::{HmiInputs, HmiNode, TpsNode, TvaNode};
use crate::params::SimParams;
use crate::plant::{Plant, PlantInputs, PlantStep};
use crate::recorder::RecordSink;
use crate::rider::{Goal, Rider};
use crate::scenario::{RouteRider, Scenario};
use crate::sensors::{Edge, PulseSensor};
use crate::Mode;
use mb_firmware::config::Config as MbConfig;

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
    /// Faults and attacks injected between the components ([`crate::faults`]; none: a
    /// healthy ride).
    pub faults: Vec<FaultSpec>,
    /// Keep the physical truth ([`Truth`]) to check the box's records against.
    pub keep_truth: bool,
    /// How the box's board maps its IMU chip's axes to the vehicle's (the chip's mounting;
    /// the board crate mounts it flat, x forward: [`AxisMap::IDENTITY`]).
    pub imu_axes: AxisMap,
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

/// The box's card config for simulated rides: everything at the firmware's usual rates, and
/// the box's own frames too, so the log holds every frame on the bus.
pub const DEFAULT_MB_CONFIG: &str =
    "# mb-sim: measurement-box config (MBCONFIG.TXT) of simulated rides
imu_hz = 100
engine_every_rev = 1
injection = on
ignition = on
can_tx = on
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
            faults: Vec::new(),
            keep_truth: false,
            imu_axes: AxisMap::IDENTITY,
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
    /// Records the box's recorder took.
    pub records: u64,
    /// Records the box's recorder dropped (0: the simulated card never stalls).
    pub dropped: u64,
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
    /// The physical truth (empty unless asked for).
    pub truth: Truth,
    /// What each injected fault did and how the system answered, in the order given.
    pub faults: Vec<FaultOutcome>,
}

/// What the simulator knows happened physically, to check the box's records against (kept
/// only with [`SimConfig::keep_truth`]).
#[derive(Clone, Debug, Default)]
pub struct Truth {
    /// Injection pulses: true start, µs, and width, µs.
    pub injections: Vec<(f64, f64)>,
    /// Crank revolutions: true time of the tooth 0 that ended each, µs, and the engine speed
    /// averaged over it, rpm.
    pub revolutions: Vec<(f64, f64)>,
    /// Sparks: true time, µs, advance, deg BTDC, dwell, µs.
    pub sparks: Vec<(f64, f64, f64)>,
    /// Attitude at each IMU sample: time, µs, roll and pitch (ISO 8855), deg, and the
    /// longitudinal acceleration, m/s².
    pub attitude: Vec<(u64, f64, f64, f64)>,
    /// Every frame on the bus, at the time it was sent, µs.
    pub frames: Vec<(u64, Frame)>,
}

/// Who put a frame on the bus (a CAN controller does not receive its own frames).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Origin {
    Node,
    Mecu,
    MeasurementBox,
    /// A node that does not belong on the bus ([`crate::faults`]).
    Rogue,
}

/// The MECU's last step outputs that act on the plant.
#[derive(Clone, Copy, Debug)]
struct MecuActs {
    throttle_cmd_pct: f64,
    tss_source: TssSource,
    tss_emulated_hz: f64,
    relay_closed: bool,
    status: vc_ecu::mecu::Status,
}

/// The rider's and the HMI's inputs for one step.
#[derive(Clone, Copy, Debug)]
struct RiderStep {
    grip_pct: f64,
    brake_n: f64,
    hmi: HmiInputs,
}

/// The simulated world: every component, each with its own step, and what the run collects.
struct World<'a> {
    config: &'a SimConfig,
    step_us: u64,
    dt: f64,
    rng_nodes: Pcg64Mcg,
    rng_engine: Pcg64Mcg,
    fuel_model: FuelModel,
    // The rider and the HMI.
    rider: Rider,
    route_rider: RouteRider,
    script_idx: usize,
    mode_request: DrivingModeRequest,
    recording_pressed: bool,
    stop_pressed: bool,
    // Bus nodes and the bus.
    mecu: Mecu,
    acts: MecuActs,
    tps: TpsNode,
    tva: TvaNode,
    hmi: HmiNode,
    mb: MeasurementBox,
    bus: Vec<(Origin, Frame)>,
    faults: FaultLayer,
    // The plant and its sensors.
    plant: Plant,
    last: PlantStep,
    wheel_sensors: [PulseSensor; 3],
    wheel_edges: Vec<Edge>,
    engine: EngineSignals,
    pin_edges: Vec<PinEdge>,
    imu: ImuSensor,
    next_imu_us: u64,
    last_imu_us: Option<u64>,
    battery: BatterySensor,
    // Results.
    out: RunOutput,
    fuel_total_mg: f64,
    recorded_fuel_mg: f64,
}

impl<'a> World<'a> {
    fn new(config: &'a SimConfig) -> Self {
        let p = &config.params;
        let seed = config.seed;
        let step_us = p.integration.step_us.clamp(100, 10_000);
        let circumference = f64::from(WHEEL_CIRCUMFERENCE_M);
        let sp = &p.sensors;
        let wheel_sensors = [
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
        let mecu = Mecu::new(MecuConfig {
            param_set: config.pi_set,
            initial_mode: config.mode.into(),
            ..MecuConfig::default()
        });
        let mb = MeasurementBox::new(&BoxSetup {
            config_text: &config.mb_config_text,
            session: config.session,
            rtc_epoch_s: config.rtc_epoch_s,
            imu_axes: config.imu_axes,
        });
        Self {
            config,
            step_us,
            dt: step_us as f64 * 1e-6,
            rng_nodes: Pcg64Mcg::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 1),
            rng_engine: Pcg64Mcg::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 2),
            fuel_model: FuelModel::new(&mb_rides::calibration::Calibration::default()),
            rider: Rider::new(config.mode, config.scenario.brakes),
            route_rider: RouteRider::default(),
            script_idx: 0,
            mode_request: match config.mode {
                Mode::Original => DrivingModeRequest::Original,
                Mode::Vc => DrivingModeRequest::VelocityControl,
            },
            recording_pressed: false,
            stop_pressed: false,
            mecu,
            acts: MecuActs {
                throttle_cmd_pct: 0.0,
                tss_source: TssSource::Emulated,
                tss_emulated_hz: 0.0,
                relay_closed: true,
                status: vc_ecu::mecu::Status::default(),
            },
            tps: TpsNode::new(p),
            tva: TvaNode::new(p),
            hmi: HmiNode::new(config.rtc_epoch_s),
            mb,
            bus: Vec::with_capacity(16),
            faults: FaultLayer::new(&config.faults, seed, step_us),
            plant: Plant::new(p),
            last: PlantStep::default(),
            wheel_sensors,
            wheel_edges: Vec::with_capacity(16),
            engine: EngineSignals::default(),
            pin_edges: Vec::with_capacity(16),
            imu: ImuSensor::new(config.imu_axes, sp, seed ^ 0x1D),
            next_imu_us: 0,
            last_imu_us: None,
            battery: BatterySensor::new(sp.battery_idle_v),
            out: RunOutput::default(),
            fuel_total_mg: 0.0,
            recorded_fuel_mg: 0.0,
        }
    }

    /// The rider's grip and brake and the HMI buttons; `None` once a route is finished and the
    /// scooter stands.
    fn rider_phase(&mut self, t_us: u64) -> Option<RiderStep> {
        let scenario = &self.config.scenario;
        let t_s = t_us as f64 * 1e-6;
        let v_kmh = self.plant.v_kmh();
        let x_m = self.plant.veh.x_m;
        let goal = match &scenario.route {
            Some(route) => {
                let g = self.route_rider.goal(route, t_s, x_m, v_kmh);
                if self.route_rider.finished() && v_kmh < 0.01 {
                    return None;
                }
                g
            }
            None => {
                while scenario
                    .script
                    .get(self.script_idx + 1)
                    .is_some_and(|(ts, _)| *ts <= t_s)
                {
                    self.script_idx += 1;
                }
                scenario
                    .script
                    .get(self.script_idx)
                    .map_or(Goal::Stop, |(_, g)| *g)
            }
        };
        let r = self.rider.step(&self.config.params, goal, v_kmh, self.dt);
        let mut hmi = HmiInputs {
            mode: self.mode_request,
            brake: r.brake_n > 0.0,
            ..HmiInputs::default()
        };
        if !self.recording_pressed && t_s >= RECORDING_START_S {
            self.recording_pressed = true;
            hmi.recording = RecordingRequest::Start;
        }
        if !self.stop_pressed && self.config.recording_stop_at_m.is_some_and(|m| x_m >= m) {
            self.stop_pressed = true;
            hmi.recording = RecordingRequest::Stop;
        }
        Some(RiderStep {
            grip_pct: r.grip_pct,
            brake_n: r.brake_n,
            hmi,
        })
    }

    /// Every node's frames due now: TPS, TVA, HMI, the MECU's control step (every 20 ms) and
    /// the box's poll.
    fn nodes_phase(&mut self, t_us: u64, rider: &RiderStep, sink: &mut dyn RecordSink) {
        let mut frames = Vec::with_capacity(8);
        self.tps
            .poll(t_us, rider.grip_pct, &mut self.rng_nodes, &mut frames);
        self.tva.poll(t_us, &mut self.rng_nodes, &mut frames);
        self.hmi.poll(t_us, &rider.hmi, &mut frames);
        self.bus.clear();
        self.bus.extend(frames.drain(..).map(|f| (Origin::Node, f)));
        if t_us % CONTROL_PERIOD_US == 0 {
            self.mecu_step(t_us);
        }
        self.mb.poll(sink, t_us, &mut frames);
        self.bus
            .extend(frames.drain(..).map(|f| (Origin::MeasurementBox, f)));
    }

    fn mecu_step(&mut self, t_us: u64) {
        let outputs = self.mecu.step(t_us, &Inputs::default());
        self.faults.observe_step(
            t_us,
            &outputs.status,
            outputs.tva_request == TvaRequest::Close,
            outputs.ignition_relay == IgnitionRelay::Open,
        );
        self.acts = MecuActs {
            throttle_cmd_pct: f64::from(outputs.throttle_pct),
            tss_source: outputs.tss_source,
            tss_emulated_hz: f64::from(outputs.tss_emulated_hz),
            relay_closed: outputs.ignition_relay == IgnitionRelay::Closed,
            status: outputs.status,
        };
        if self.config.trace {
            self.out.trace.push(TraceEvent::Step {
                t_us,
                throttle_pct: outputs.throttle_pct,
                emulated: outputs.tss_source == TssSource::Emulated,
                tss_hz: outputs.tss_emulated_hz,
                v_kmh: outputs.status.speed.v_kmh,
                v_set_kmh: outputs.status.v_set_kmh,
            });
        }
        self.bus
            .extend(outputs.frames.iter().map(|f| (Origin::Mecu, *f)));
    }

    /// The bus delivers this step's frames to every node but their sender.
    fn bus_phase(&mut self, t_us: u64, sink: &mut dyn RecordSink) {
        self.faults.on_bus(t_us, &mut self.bus);
        let mecu_connected = self.faults.mecu_connected(t_us);
        for (origin, frame) in &self.bus {
            self.out.summary.frames += 1;
            if self.config.keep_truth {
                self.out.truth.frames.push((t_us, *frame));
            }
            if *origin != Origin::Mecu && mecu_connected {
                if self.config.trace {
                    self.out.trace.push(TraceEvent::Frame {
                        t_us,
                        frame: *frame,
                    });
                }
                if let vc_ecu::can_protocol::RxOutcome::Rejected(_) =
                    self.mecu.on_frame(t_us, frame.id, frame.payload())
                {
                    self.out.summary.mecu_rejected += 1;
                }
            }
            self.tva.on_frame(t_us, frame);
            self.hmi.on_frame(t_us, frame);
            if *origin != Origin::MeasurementBox {
                self.mb.on_frame(sink, t_us, frame);
            }
        }
    }

    /// Throttle valve mechanics, then the plant over `(t, t + dt]`.
    fn plant_phase(&mut self, t_us: u64, rider: &RiderStep) {
        let config = self.config;
        self.tva
            .set_mechanics(self.faults.valve(t_us, self.tva.position_pct()));
        self.tva.step(t_us, self.dt);
        let inputs = PlantInputs {
            t_s: t_us as f64 * 1e-6,
            throttle: self.tva.position_pct() / 100.0,
            tss_source: self.acts.tss_source,
            tss_emulated_hz: self.acts.tss_emulated_hz,
            relay_closed: self.acts.relay_closed,
            brake_n: rider.brake_n,
        };
        self.last = self
            .plant
            .step(&config.params, &config.scenario, &inputs, self.dt);
        let s = &mut self.out.summary;
        if self.mb.is_recording() {
            s.recorded_distance_m += self.plant.veh.x_m - self.last.x0_m;
        }
        s.v_max_kmh = s.v_max_kmh.max(self.plant.v_kmh());
        self.faults.observe_speed(t_us, self.plant.v_kmh());
    }

    /// Wheel-speed edges of the step into the MECU's input capture.
    fn wheel_sensor_phase(&mut self, t_us: u64) {
        let (t0, t1) = (t_us as f64, (t_us + self.step_us) as f64);
        self.wheel_edges.clear();
        for s in self.wheel_sensors.iter_mut() {
            s.advance(
                t0,
                self.last.x0_m,
                t1,
                self.plant.veh.x_m,
                &mut self.wheel_edges,
            );
        }
        self.wheel_edges.sort_by_key(|e| e.now_us);
        self.faults.on_wheel_edges(t_us, &mut self.wheel_edges);
        for e in &self.wheel_edges {
            self.mecu.on_wheel_edge(e.now_us, e.input, e.capture_ticks);
            if self.config.trace {
                self.out.trace.push(TraceEvent::Edge(*e));
            }
        }
    }

    /// Crank, injector and coil edges of the step into the box; the fuel the injector
    /// delivered.
    fn engine_phase(&mut self, t_us: u64, sink: &mut dyn RecordSink) {
        let (t0, t1) = (t_us as f64, (t_us + self.step_us) as f64);
        let battery_v = self.battery.volts();
        let fuel_mg = self.last.pt.fuel_mg;
        let model = &self.fuel_model;
        self.pin_edges.clear();
        let step = self.engine.step(
            t0,
            t1,
            self.plant.rpm,
            self.last.advance_deg,
            || {
                model
                    .pulse_width_us_for_mass(fuel_mg, battery_v)
                    .clamp(0.0, 1e6)
            },
            &mut self.pin_edges,
        );
        self.mb.on_edges(sink, &self.pin_edges);
        if let Some((t_open, width)) = step.injection {
            let injected = model.mass_mg(width, battery_v);
            let s = &mut self.out.summary;
            s.injections += 1;
            s.fuel_mg += injected;
            s.fuel_model_mg += fuel_mg;
            self.fuel_total_mg += injected;
            if self.mb.is_recording() {
                self.recorded_fuel_mg += injected;
            }
            if self.config.keep_truth {
                self.out.truth.injections.push((t_open, width));
            }
        }
        if self.config.keep_truth {
            let truth = &mut self.out.truth;
            truth.sparks.extend(step.spark);
            truth.revolutions.extend(step.revolution);
        }
    }

    /// IMU samples at the chip's output rate; the battery's charging voltage and the box's ADC.
    fn box_sensor_phase(&mut self, t_us: u64, sink: &mut dyn RecordSink) {
        if t_us >= self.next_imu_us {
            self.next_imu_us = t_us + IMU_PERIOD_US;
            let dt_s = self
                .last_imu_us
                .map_or(0.0, |last| (t_us - last) as f64 * 1e-6);
            self.last_imu_us = Some(t_us);
            let pitch = -self.last.angle_rad; // nose down positive on a downhill
            let a = self.plant.veh.a_ms2;
            let chip = self.imu.sample(a, pitch, dt_s);
            self.mb.on_imu(sink, t_us, &chip);
            if self.config.keep_truth {
                self.out
                    .truth
                    .attitude
                    .push((t_us, 0.0, pitch.to_degrees(), a));
            }
        }
        let sp = &self.config.params.sensors;
        if t_us % BATTERY_UPDATE_US == 0 {
            let idle = self.config.params.engine.idle_rpm;
            let run_share = (self.plant.rpm - idle) / 2000.0;
            self.battery.update(sp, run_share, &mut self.rng_engine);
        }
        if t_us % BATTERY_SAMPLE_US == 0 {
            self.mb.on_battery(sink, t_us, self.battery.adc_counts());
        }
    }

    /// The time-series sample due now.
    fn sample_phase(&mut self, t_us: u64, rider: &RiderStep) {
        let period = self.config.sample_period_us;
        if period == 0 || t_us % period != 0 {
            return;
        }
        let t0_us = (self.config.scenario.t0_s * 1e6) as u64;
        let (plant, last, acts) = (&self.plant, &self.last, &self.acts);
        self.out.samples.push(Sample {
            t_s: (t_us as f64 - t0_us as f64) * 1e-6,
            x_m: plant.veh.x_m,
            v_kmh: plant.v_kmh(),
            v_meas_kmh: f64::from(acts.status.speed.v_kmh),
            v_set_kmh: f64::from(acts.status.v_set_kmh),
            grip_pct: rider.grip_pct,
            throttle_cmd_pct: acts.throttle_cmd_pct,
            throttle_pct: self.tva.position_pct(),
            rpm: plant.rpm,
            advance_deg: last.advance_deg,
            retard_deg: plant.ec.retard_deg(),
            ec_speed_kmh: plant.ec.speed_kmh(),
            fuel_mg_per_cycle: last.pt.fuel_mg,
            fuel_total_mg: self.fuel_total_mg,
            gradient_pct: last.gradient_pct,
            drive_n: last.pt.wheel_force_n,
            brake_n: rider.brake_n,
            charge_fraction: last.pt.charge_fraction,
        });
    }

    /// The ride ends at `end_us`: the box closes its recording; the totals.
    fn finish(mut self, end_us: u64, sink: &mut dyn RecordSink) -> RunOutput {
        self.mb.finish(sink, end_us);
        let s = &mut self.out.summary;
        s.duration_s = end_us as f64 * 1e-6;
        s.distance_m = self.plant.veh.x_m;
        s.fuel_ml = self.fuel_model.mass_to_volume_ul(s.fuel_mg) / 1000.0;
        s.recorded_fuel_ml = self.fuel_model.mass_to_volume_ul(self.recorded_fuel_mg) / 1000.0;
        s.records = self.mb.records();
        s.dropped = self.mb.dropped();
        self.out.faults = self.faults.outcomes().to_vec();
        self.out
    }
}

/// Run a simulation; the measurement box's card blocks go to `sink`.
pub fn run(config: &SimConfig, sink: &mut dyn RecordSink) -> RunOutput {
    let mut world = World::new(config);
    let duration_us = (config.scenario.duration_s * 1e6) as u64;
    let mut t_us: u64 = 0;
    while t_us < duration_us {
        let Some(rider) = world.rider_phase(t_us) else {
            break;
        };
        world.nodes_phase(t_us, &rider, sink);
        world.bus_phase(t_us, sink);
        world.plant_phase(t_us, &rider);
        world.wheel_sensor_phase(t_us);
        world.engine_phase(t_us, sink);
        world.box_sensor_phase(t_us, sink);
        world.sample_phase(t_us, &rider);
        t_us += world.step_us;
    }
    world.finish(t_us, sink)
}
