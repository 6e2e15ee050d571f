//! The box's acquisition side: inputs (CAN frames, crank teeth, injector and
//! ignition edges, IMU samples, battery ADC) -> mb-log records -> [`Recorder`].
//! Also the bus protocol: start/stop from `HMI_Command`, RTC set from
//! `HMI_RtcSet`, and `MB_Status` / `MB_Stats` at their DBC periods.
//!
//! On the board, [`Acquisition`] runs at interrupt priority and the
//! [`crate::logger::Logger`] in thread mode; they share only the block queue
//! and a [`LoggerView`] snapshot (copied under a critical section).

use crate::config::{Config, ConfigError};
use crate::engine::{
    ignition_event, BatteryDivider, CoilDecoder, CrankDecoder, InjectionDecoder, ToothOutcome,
    TriggerWheel,
};
use crate::imu::{ComplementaryFilter, ImuSample as ImuInput};
use crate::logger::{CardStatus, ConfigLoad};
use crate::queue::BlockSink;
use crate::recorder::{Recorder, SplitPolicy, StopReason};
use crate::selection::{CanId, CanSelection};
use crate::time::{RtcSyncSchedule, UtcClock};
use mb_log::{
    rtc_source, BatteryVoltage, CanFrame, EngineSpeed, Event, EventCode, FileHeader, IgnitionEvent,
    ImuSample, InjectionPulse, Record, RecordKind, RtcAnchor, RtcSync,
};
use scooter_bus::e2e::AliveCounter;
use scooter_bus::{
    CardState, CruiseRequest, CruiseState, DrivingMode, DrivingModeRequest, FailSafeClass,
    HmiCommand, HmiRtcSet, MbEngine, MbHeartbeat, MbStats, MbStatus, MecuState, NodeState,
    RecordingRequest, RecordingState,
};

/// `HmiCommand` event codes (arg0; arg1 is the request's DBC value).
pub mod hmi_event {
    pub const RECORDING: u32 = 1;
    pub const DRIVING_MODE: u32 = 2;
    pub const CRUISE: u32 = 3;
}

/// What the acquisition side needs to know about the SD writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggerView {
    pub card: CardStatus,
    /// Session number for a new recording (None: card not mounted).
    pub next_session: Option<u32>,
    pub free_bytes: u64,
    /// The writer is inside a write that has taken this long (0 = not stalled).
    pub stalled_for_us: u64,
    pub longest_write_us: u64,
}

/// Frames and actions for the board after a poll.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// Frames to transmit (status, stats, engine, heartbeat), at most four per poll.
    pub tx: heapless::Vec<scooter_bus::Frame, 4>,
    /// The HMI set the clock: write this UTC (seconds, milliseconds) into the RTC.
    pub rtc_write: Option<(u32, u16)>,
}

/// Counters for tests and status.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AcquisitionStats {
    pub can_seen: u64,
    pub can_kept: u64,
    pub start_refused: u32,
}

/// The acquisition side: every input of the box becomes a record (or is dropped by CAN
/// selection or a configured rate), and the bus protocol runs here.
#[derive(Debug)]
pub struct Acquisition {
    recorder: Recorder,
    config: Config,
    selection: CanSelection,
    crank: CrankDecoder,
    injection: InjectionDecoder,
    coil: CoilDecoder,
    filter: ComplementaryFilter,
    battery: BatteryDivider,
    clock: UtcClock,
    rtc_sync: RtcSyncSchedule,
    last_imu_us: Option<u64>,
    last_imu_logged_us: Option<u64>,
    last_battery_us: Option<u64>,
    revs_since_record: u16,
    last_recording_request: RecordingRequest,
    last_mode_request: DrivingModeRequest,
    last_cruise_request: CruiseRequest,
    /// Last MECU state seen: (driving mode, fail-safe class, active errors, cruise).
    last_mecu: Option<(DrivingMode, FailSafeClass, u8, CruiseState)>,
    start_requested: bool,
    stop_requested: bool,
    last_session: u32,
    pending_config_error: Option<ConfigError>,
    next_status_us: u64,
    next_stats_us: u64,
    rtc_written: Option<(u32, u16)>,
    stats: AcquisitionStats,
    calibration: mb_log::Calibration,
    engine_window: EngineWindow,
    next_engine_us: u64,
    next_heartbeat_us: u64,
    heartbeat: AliveCounter,
    software: (u8, u8),
}

/// What the HMI's engine display needs over the last `MB_Engine` period.
#[derive(Debug, Clone, Copy, Default)]
struct EngineWindow {
    fuel_ug: f32,
    last_injection_us: u32,
    last_advance_deg: f32,
    battery_mv: u16,
    last_engine_us: u64,
}

impl Acquisition {
    pub fn new(template: FileHeader, wheel: TriggerWheel, clock: UtcClock) -> Self {
        let config = Config::default();
        let mut c = Acquisition {
            recorder: Recorder::new(template, split_policy(&config)),
            selection: CanSelection::new(&config.can).unwrap_or_default(),
            config,
            crank: CrankDecoder::new(wheel),
            injection: InjectionDecoder::new(),
            coil: CoilDecoder::new(),
            filter: ComplementaryFilter::new(ComplementaryFilter::DEFAULT_TAU_S),
            battery: BatteryDivider::BOARD,
            clock,
            rtc_sync: RtcSyncSchedule::new(10_000_000),
            last_imu_us: None,
            last_imu_logged_us: None,
            last_battery_us: None,
            revs_since_record: 0,
            last_recording_request: RecordingRequest::None,
            last_mode_request: DrivingModeRequest::None,
            last_cruise_request: CruiseRequest::None,
            last_mecu: None,
            start_requested: false,
            stop_requested: false,
            last_session: 0,
            pending_config_error: None,
            next_status_us: 0,
            next_stats_us: 0,
            rtc_written: None,
            stats: AcquisitionStats::default(),
            calibration: template.calibration,
            engine_window: EngineWindow::default(),
            next_engine_us: 0,
            next_heartbeat_us: 0,
            heartbeat: AliveCounter::new(),
            software: (template.firmware.major, template.firmware.minor),
        };
        c.apply_rates();
        c
    }

    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }
    pub fn config(&self) -> &Config {
        &self.config
    }
    pub fn stats(&self) -> AcquisitionStats {
        self.stats
    }
    pub fn crank(&self) -> &CrankDecoder {
        &self.crank
    }
    pub fn clock(&self) -> &UtcClock {
        &self.clock
    }

    /// Take the config the logger read from the card. A bad file keeps the
    /// defaults and is logged as a `ConfigError` event at the next recording start.
    pub fn apply_config(&mut self, load: ConfigLoad) {
        match load.result {
            Ok(Some(cfg)) => {
                self.config = cfg;
                self.pending_config_error = None;
            }
            Ok(None) => self.config = Config::default(),
            Err(e) => {
                self.config = Config::default();
                self.pending_config_error = Some(e);
            }
        }
        self.selection = CanSelection::new(&self.config.can).unwrap_or_default();
        self.recorder.set_config_text(&load.text);
        self.recorder.set_split_policy(split_policy(&self.config));
        self.apply_rates();
    }

    /// The config error of the last config file, if any (reported on the bus).
    pub fn config_error(&self) -> Option<&ConfigError> {
        self.pending_config_error.as_ref()
    }

    fn apply_rates(&mut self) {
        self.rtc_sync = RtcSyncSchedule::new(u64::from(self.config.rtc_sync_s.max(1)) * 1_000_000);
    }

    /// Ask for a recording (as the HMI button does).
    pub fn request_start(&mut self) {
        self.start_requested = true;
        self.stop_requested = false;
    }
    pub fn request_stop(&mut self) {
        self.stop_requested = true;
        self.start_requested = false;
    }

    fn emit(&mut self, sink: &mut impl BlockSink, t_us: u64, kind: RecordKind) {
        self.recorder.emit(sink, Record::new(t_us, kind));
    }

    /// A received CAN frame.
    pub fn on_can(&mut self, sink: &mut impl BlockSink, t_us: u64, frame: &CanFrame) {
        self.stats.can_seen += 1;
        if !frame.extended && !frame.rtr && !frame.error {
            self.on_bus_message(sink, t_us, frame);
        }
        let id = CanId {
            raw: frame.id,
            extended: frame.extended,
        };
        if self.recorder.is_recording() && self.selection.keep(id, t_us) {
            self.stats.can_kept += 1;
            self.emit(sink, t_us, RecordKind::Can(*frame));
        }
    }

    fn on_bus_message(&mut self, sink: &mut impl BlockSink, t_us: u64, frame: &CanFrame) {
        let id = frame.id as u16;
        if id == HmiCommand::ID {
            if let Ok(cmd) = HmiCommand::decode(frame.data()) {
                // Edge-triggered: act on the change from None.
                if cmd.recording_request != self.last_recording_request {
                    match cmd.recording_request {
                        RecordingRequest::Start => self.request_start(),
                        RecordingRequest::Stop => self.request_stop(),
                        RecordingRequest::None => {}
                    }
                    if cmd.recording_request != RecordingRequest::None {
                        self.hmi_event(
                            sink,
                            t_us,
                            hmi_event::RECORDING,
                            cmd.recording_request.raw(),
                        );
                    }
                    self.last_recording_request = cmd.recording_request;
                }
                if cmd.driving_mode_request != self.last_mode_request {
                    if cmd.driving_mode_request != DrivingModeRequest::None {
                        let v = cmd.driving_mode_request.raw();
                        self.hmi_event(sink, t_us, hmi_event::DRIVING_MODE, v);
                    }
                    self.last_mode_request = cmd.driving_mode_request;
                }
                if cmd.cruise_request != self.last_cruise_request {
                    if cmd.cruise_request != CruiseRequest::None {
                        self.hmi_event(sink, t_us, hmi_event::CRUISE, cmd.cruise_request.raw());
                    }
                    self.last_cruise_request = cmd.cruise_request;
                }
            }
        } else if id == MecuState::ID {
            if let Ok(st) = MecuState::decode(frame.data()) {
                self.on_mecu_state(sink, t_us, &st);
            }
        } else if id == HmiRtcSet::ID {
            if let Ok(set) = HmiRtcSet::decode(frame.data()) {
                self.set_rtc(sink, t_us, set);
            }
        }
    }

    fn hmi_event(&mut self, sink: &mut impl BlockSink, t_us: u64, what: u32, value: u8) {
        self.emit(
            sink,
            t_us,
            RecordKind::Event(Event {
                code: EventCode::HmiCommand,
                arg0: what,
                arg1: u32::from(value),
            }),
        );
    }

    /// Mode changes, fail-safe transitions and cruise state changes of the MECU
    /// become events (the frames themselves are logged as CAN records too).
    fn on_mecu_state(&mut self, sink: &mut impl BlockSink, t_us: u64, st: &MecuState) {
        let now = (
            st.driving_mode,
            st.fail_safe_class,
            st.active_errors.bits(),
            st.cruise_state,
        );
        let prev = self.last_mecu.replace(now);
        let Some((mode, class, errors, cruise)) = prev else {
            return;
        };
        if mode != st.driving_mode {
            self.emit(
                sink,
                t_us,
                RecordKind::Event(Event {
                    code: EventCode::ModeChange,
                    arg0: u32::from(st.driving_mode.raw()),
                    arg1: u32::from(mode.raw()),
                }),
            );
        }
        if class != st.fail_safe_class || errors != now.2 {
            self.emit(
                sink,
                t_us,
                RecordKind::Event(Event {
                    code: EventCode::FailSafe,
                    arg0: u32::from(st.fail_safe_class.raw()),
                    arg1: u32::from(now.2),
                }),
            );
        }
        if cruise != st.cruise_state {
            let set = libm::roundf(st.cruise_set_speed_kmh * 100.0).clamp(0.0, u32::MAX as f32);
            self.emit(
                sink,
                t_us,
                RecordKind::Event(Event {
                    code: EventCode::Cruise,
                    arg0: u32::from(st.cruise_state.raw()),
                    arg1: set as u32,
                }),
            );
        }
    }

    fn set_rtc(&mut self, sink: &mut impl BlockSink, t_us: u64, set: HmiRtcSet) {
        self.clock = UtcClock::from_rtc(
            i64::from(set.unix_time_s),
            u32::from(set.milliseconds.min(999)) * 1000,
            t_us,
        );
        self.emit(
            sink,
            t_us,
            RecordKind::RtcSync(RtcSync {
                unix_us: self.clock.unix_us_at(t_us),
                source: rtc_source::HOST,
            }),
        );
        self.rtc_sync.force();
        self.rtc_written = Some((set.unix_time_s, set.milliseconds.min(999)));
    }

    /// A crank tooth edge.
    pub fn on_tooth(&mut self, sink: &mut impl BlockSink, t_us: u64) {
        if let ToothOutcome::Revolution(rev) = self.crank.on_tooth(t_us) {
            let every = self.config.engine_every_rev;
            if every == 0 {
                return;
            }
            self.revs_since_record += 1;
            if self.revs_since_record >= every {
                self.revs_since_record = 0;
                self.emit(
                    sink,
                    rev.t_us,
                    RecordKind::EngineSpeed(EngineSpeed {
                        rev_period_us: rev.period_us,
                    }),
                );
            }
        }
    }

    /// An injector line edge (`active` = injector open).
    pub fn on_injector(&mut self, sink: &mut impl BlockSink, t_us: u64, active: bool) {
        if let Some(p) = self.injection.on_edge(t_us, active) {
            self.account_fuel(p.width_us);
            self.engine_window.last_engine_us = t_us;
            if self.config.injection {
                self.emit(
                    sink,
                    p.start_us,
                    RecordKind::Injection(InjectionPulse {
                        width_us: p.width_us,
                    }),
                );
            }
        }
    }

    /// An edge of the ignition coil's primary line (`energised` = coil charging): the cut is
    /// the spark, logged with the dwell measured from the charging edge before it.
    pub fn on_coil(&mut self, sink: &mut impl BlockSink, t_us: u64, energised: bool) {
        if let Some(spark) = self.coil.on_edge(t_us, energised) {
            self.on_spark(sink, spark.t_us, spark.dwell_us);
        }
    }

    /// An ignition (spark) edge; `dwell_us` if the board measured the coil on-time.
    pub fn on_spark(&mut self, sink: &mut impl BlockSink, t_us: u64, dwell_us: u16) {
        if !self.config.ignition {
            return;
        }
        if let Some(ev) = ignition_event(&self.crank, t_us) {
            self.engine_window.last_advance_deg = ev.advance_deg;
            let ddeg = libm::roundf(ev.advance_deg * 10.0).clamp(-1800.0, 1800.0) as i16;
            self.emit(
                sink,
                t_us,
                RecordKind::Ignition(IgnitionEvent {
                    advance_ddeg: ddeg,
                    dwell_us,
                }),
            );
        }
    }

    /// One IMU sample (vehicle frame).
    pub fn on_imu(&mut self, sink: &mut impl BlockSink, t_us: u64, s: &ImuInput) {
        let dt = self
            .last_imu_us
            .map_or(0.0, |last| t_us.saturating_sub(last) as f32 * 1e-6);
        self.last_imu_us = Some(t_us);
        let att = self.filter.update(s, dt);
        // The filter sees every sample; the log gets `imu_hz` of them (the chip may
        // run faster). A tenth of a period of slack absorbs timestamp jitter.
        let period = 1_000_000 / u64::from(self.config.imu_hz.max(1));
        if self
            .last_imu_logged_us
            .is_some_and(|last| t_us.saturating_sub(last) < period - period / 10)
        {
            return;
        }
        self.last_imu_logged_us = Some(t_us);
        let sat = |v: f32| libm::roundf(v).clamp(-32768.0, 32767.0) as i16;
        let rec = ImuSample {
            accel_cms2: s.accel.map(|a| sat(a * 100.0)),
            gyro_ddps: s.gyro.map(|g| sat(g.to_degrees() * 10.0)),
            roll_cdeg: sat(att.roll_rad.to_degrees() * 100.0),
            pitch_cdeg: sat(att.pitch_rad.to_degrees() * 100.0),
            long_accel_cms2: sat(att.accel_long * 100.0),
        };
        self.emit(sink, t_us, RecordKind::Imu(rec));
    }

    /// A battery ADC reading (logged at the configured rate).
    pub fn on_battery(&mut self, sink: &mut impl BlockSink, t_us: u64, counts: u16) {
        if self.config.battery_hz == 0 {
            return;
        }
        let period = 1_000_000 / u64::from(self.config.battery_hz);
        if self
            .last_battery_us
            .is_some_and(|last| t_us.saturating_sub(last) < period)
        {
            return;
        }
        self.last_battery_us = Some(t_us);
        let mv = self.battery.millivolts(counts);
        self.engine_window.battery_mv = mv;
        self.emit(
            sink,
            t_us,
            RecordKind::Battery(BatteryVoltage { millivolts: mv }),
        );
    }

    /// Periodic work: start/stop, RTC sync records, sealing, splits, bus status.
    pub fn poll(&mut self, sink: &mut impl BlockSink, now_us: u64, logger: &LoggerView) -> Outputs {
        let out = self.poll_inner(sink, now_us, logger);
        if self.config.can_tx {
            for frame in &out.tx {
                self.log_sent(sink, now_us, frame);
            }
        }
        out
    }

    /// A frame the box sends, logged as "sent" through the CAN selection (`can_tx = on`).
    fn log_sent(&mut self, sink: &mut impl BlockSink, t_us: u64, frame: &scooter_bus::Frame) {
        let id = CanId::standard(u32::from(frame.id));
        if !self.recorder.is_recording() || !self.selection.keep(id, t_us) {
            return;
        }
        if let Some(can) = CanFrame::new(
            u32::from(frame.id),
            false,
            frame.payload(),
            mb_log::Direction::Tx,
        ) {
            self.stats.can_kept += 1;
            self.emit(sink, t_us, RecordKind::Can(can));
        }
    }

    fn poll_inner(
        &mut self,
        sink: &mut impl BlockSink,
        now_us: u64,
        logger: &LoggerView,
    ) -> Outputs {
        let mut out = Outputs {
            rtc_write: self.rtc_written.take(),
            ..Outputs::default()
        };
        if logger.card == CardStatus::Full && self.recorder.is_recording() {
            self.recorder.stop(sink, now_us, StopReason::CardFull);
        }
        if self.stop_requested {
            self.stop_requested = false;
            self.recorder.stop(sink, now_us, StopReason::Hmi);
        }
        // A start waits until the previous file's last blocks are queued.
        if self.start_requested && self.recorder.outbox_len() == 0 {
            self.start_requested = false;
            match logger.next_session {
                Some(next) if logger.card == CardStatus::Ready => {
                    let session = next.max(self.last_session.saturating_add(1));
                    self.last_session = session;
                    self.selection.reset();
                    self.recorder.start(sink, session, self.anchor(now_us));
                    self.rtc_sync.force();
                    if let Some(e) = self.pending_config_error.clone() {
                        self.emit(
                            sink,
                            now_us,
                            RecordKind::Event(Event {
                                code: EventCode::ConfigError,
                                arg0: e.line,
                                arg1: e.kind as u32,
                            }),
                        );
                    }
                }
                _ => self.stats.start_refused += 1,
            }
        }
        let before = self.recorder.current_file();
        self.recorder.poll(sink, now_us, Some(self.anchor(now_us)));
        if self.recorder.current_file() != before {
            self.rtc_sync.force();
        }
        if self.recorder.is_recording() && self.rtc_sync.due(now_us) {
            let unix_us = self.clock.unix_us_at(now_us);
            self.emit(
                sink,
                now_us,
                RecordKind::RtcSync(RtcSync {
                    unix_us,
                    source: rtc_source::BOX_RTC,
                }),
            );
        }
        if now_us >= self.next_status_us {
            self.next_status_us = now_us + period_us(MbStatus::SPEC.cycle_time_ms);
            let _ = out.tx.push(self.status(logger).encode());
        }
        if now_us >= self.next_stats_us {
            self.next_stats_us = now_us + period_us(MbStats::SPEC.cycle_time_ms);
            let cap = sink.capacity_slots().max(1);
            let used = cap - sink.free_slots().min(cap);
            let _ = out.tx.push(
                MbStats {
                    dropped_records: u32::try_from(self.recorder.dropped_total())
                        .unwrap_or(u32::MAX),
                    longest_write_stall_ms: u16::try_from(logger.longest_write_us / 1000)
                        .unwrap_or(u16::MAX),
                    queue_fill_pct: (used * 100 / cap) as u8,
                }
                .encode(),
            );
        }
        if now_us >= self.next_engine_us {
            let period = period_us(MbEngine::SPEC.cycle_time_ms);
            self.next_engine_us = now_us + period;
            let msg = self.engine_message(now_us, period as f32 * 1e-6);
            let _ = out.tx.push(msg.encode());
        }
        if now_us >= self.next_heartbeat_us {
            self.next_heartbeat_us = now_us + period_us(MbHeartbeat::SPEC.cycle_time_ms);
            let node_state = match logger.card {
                CardStatus::Ready if self.pending_config_error.is_none() => NodeState::Operational,
                CardStatus::Absent if logger.next_session.is_none() && now_us < 2_000_000 => {
                    NodeState::Init
                }
                _ => NodeState::Degraded,
            };
            let _ = out.tx.push(
                MbHeartbeat {
                    counter: self.heartbeat.next_value(),
                    node_state,
                    uptime_s: (now_us / 1_000_000).min(u64::from(u16::MAX)) as u16,
                    software_major: self.software.0,
                    software_minor: self.software.1,
                }
                .encode(),
            );
        }
        out
    }

    /// Fuel mass of one pulse (rusEFI model): static flow x (width - dead time),
    /// flow scaled by sqrt(actual / reference pressure). Zero without calibration.
    fn account_fuel(&mut self, width_us: u32) {
        self.engine_window.last_injection_us = width_us;
        let c = &self.calibration;
        if c.injector_flow_ug_per_s == 0 {
            return;
        }
        let dead = c
            .dead_time
            .dead_time_us_at(self.engine_window.battery_mv)
            .unwrap_or(0);
        let open_s = width_us.saturating_sub(dead) as f32 * 1e-6;
        let scale = if c.injector_ref_pressure_kpa > 0 && c.fuel_pressure_kpa > 0 {
            libm::sqrtf(f32::from(c.fuel_pressure_kpa) / f32::from(c.injector_ref_pressure_kpa))
        } else {
            1.0
        };
        self.engine_window.fuel_ug += c.injector_flow_ug_per_s as f32 * scale * open_s;
    }

    /// `MB_Engine` for the last `period_s`; resets the fuel window.
    fn engine_message(&mut self, now_us: u64, period_s: f32) -> MbEngine {
        let w = &mut self.engine_window;
        let stopped = now_us.saturating_sub(w.last_engine_us) > 1_000_000
            && self.crank.instantaneous_rpm().is_none();
        let rpm = if stopped {
            0.0
        } else {
            self.crank.instantaneous_rpm().unwrap_or(0.0)
        };
        let density_g_per_l = self.calibration.fuel_density_15c_g_per_m3 as f32 / 1000.0;
        let fuel_l_per_h = if density_g_per_l > 0.0 && period_s > 0.0 {
            w.fuel_ug * 1e-6 / density_g_per_l / period_s * 3600.0
        } else {
            0.0
        };
        w.fuel_ug = 0.0;
        MbEngine {
            engine_speed_rpm: libm::roundf(rpm).clamp(0.0, 16_000.0) as u16,
            injection_time_ms: (w.last_injection_us as f32 / 1000.0).min(50.0),
            fuel_rate_l_per_h: fuel_l_per_h.clamp(0.0, 20.0),
            ignition_advance_deg: w.last_advance_deg.clamp(-90.0, 90.0),
        }
    }

    /// The `MB_Status` message content.
    pub fn status(&self, logger: &LoggerView) -> MbStatus {
        let (session, split) = self
            .recorder
            .current_file()
            .unwrap_or((self.last_session, 0));
        let recording_state = if self.recorder.is_recording() {
            RecordingState::Recording
        } else if self.recorder.outbox_len() > 0 {
            RecordingState::Stopping
        } else if matches!(logger.card, CardStatus::Full | CardStatus::WriteError)
            || self.stats.start_refused > 0 && logger.card != CardStatus::Ready
        {
            RecordingState::Error
        } else {
            RecordingState::Idle
        };
        let card_state = match logger.card {
            CardStatus::Absent => CardState::Absent,
            CardStatus::Full => CardState::Full,
            CardStatus::WriteError => CardState::WriteError,
            CardStatus::Unsupported => CardState::Unsupported,
            CardStatus::Ready if logger.stalled_for_us >= 100_000 => CardState::Stalled,
            CardStatus::Ready => CardState::Ready,
        };
        MbStatus {
            recording_state,
            card_state,
            session: session.min(u32::from(u16::MAX)) as u16,
            split: split.saturating_add(1).min(u32::from(u16::MAX)) as u16,
            free_space_mib: (logger.free_bytes >> 20).min(0xFF_FFFF) as u32,
        }
    }

    fn anchor(&self, now_us: u64) -> RtcAnchor {
        RtcAnchor {
            unix_us: self.clock.unix_us_at(now_us),
            mono_us: now_us,
            valid: self.clock.is_valid(),
        }
    }
}

fn period_us(ms: Option<u16>) -> u64 {
    u64::from(ms.unwrap_or(1000).max(1)) * 1000
}

fn split_policy(c: &Config) -> SplitPolicy {
    SplitPolicy {
        max_bytes: c.split_bytes,
        max_duration_us: u64::from(c.split_s) * 1_000_000,
    }
}
