//! The semantic view both the converter and the report rely on: physical quantities with
//! stable names, whatever frame or record they came from.
//!
//! | sample | from |
//! |---|---|
//! | [`Velocity`] | `MECU_Velocity` (set, front = measured, rear) |
//! | [`Throttle`] | `TPS_Position.GripPosition`, `TVA_Command.Position`, `TVA_Position.Position` (latest of each) |
//! | [`EcuState`] | `MECU_State` |
//! | [`EngineSpeed`] | box `EngineSpeed` records (rpm = 60e6 / revolution period) |
//! | [`Injection`] | box `Injection` records (+ latest battery voltage, fuel via [`crate::fuel`]) |
//! | [`Ignition`] | box `Ignition` records (degrees, positive before TDC) |
//! | [`Imu`], [`Attitude`] | box `Imu` records |
//! | [`CrankTooth`], [`Battery`], [`RtcSync`] | the box records of the same name |
//! | [`Event`] | box events, dropped records, load issues; for candump input also bus transitions |

use mb_log::header::Calibration;
use mb_log::record::{EventCode, RecordKind};

use crate::fuel::FuelModel;

use crate::decode::{self, DecodedMessage};
use crate::issue::Issue;
use crate::session::{Record, Session, Timed};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Velocity {
    pub set_kmh: f64,
    /// Front wheel (WSS, Eq. 1).
    pub measured_kmh: f64,
    /// From the transmission-speed sensor.
    pub rear_kmh: f64,
    pub front_valid: bool,
    pub rear_valid: bool,
}

/// Latest known values; `None` until the first frame of that kind.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Throttle {
    pub grip_percent: Option<f64>,
    pub valve_command_percent: Option<f64>,
    pub valve_percent: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcuState {
    /// DBC label of `DrivingMode`: `Original` or `VelocityControl`.
    pub mode: &'static str,
    /// DBC label of `CruiseState`.
    pub cruise: &'static str,
    pub failsafe_class: u8,
    /// Active fail-safe error IDs as a bit mask: bit n-1 = ID n.
    pub errors_mask: u8,
    pub cruise_set_kmh: f64,
    pub tss_emulated: bool,
    pub ignition_relay_closed: bool,
}

impl EcuState {
    /// Active fail-safe error IDs (1..=6).
    pub fn error_ids(&self) -> impl Iterator<Item = u8> + '_ {
        (0..6u8)
            .filter(|b| self.errors_mask & (1 << b) != 0)
            .map(|b| b + 1)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineSpeed {
    pub rpm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// Electrical pulse width, dead time not subtracted.
    pub pulse_us: f64,
    /// Latest battery voltage before the pulse, if the box logged one.
    pub battery_v: Option<f64>,
    /// Injected fuel volume at +15 C, µl (see [`crate::fuel`]); None without calibration.
    pub fuel_ul: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ignition {
    /// Positive = before TDC.
    pub advance_deg: f64,
    /// Coil dwell; None when not measured.
    pub dwell_us: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// ISO 8855 vehicle frame: x forward, y left, z up.
    pub accel_mps2: [f64; 3],
    pub gyro_dps: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Positive = leaning right.
    pub roll_deg: f64,
    /// Positive = nose down.
    pub pitch_deg: f64,
    /// Longitudinal acceleration with gravity removed.
    pub long_accel_mps2: f64,
}

impl Attitude {
    /// Rotation of the vehicle frame in a level frame as a quaternion (x, y, z, w), yaw 0.
    pub fn quaternion(&self) -> [f64; 4] {
        let (r, p) = (
            self.roll_deg.to_radians() / 2.0,
            self.pitch_deg.to_radians() / 2.0,
        );
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        // q = q_pitch(y) * q_roll(x), yaw = 0.
        [sr * cp, cr * sp, -sr * sp, cr * cp]
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankTooth {
    pub tooth: u8,
    pub period_us: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    pub volts: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RtcSync {
    pub unix_us: i64,
    /// `box_rtc`, `gnss`, `host` or `unknown`.
    pub source: &'static str,
}

/// Severity, numbered as `foxglove.Log` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub level: Level,
    /// Stable machine name: `recording_start`, `mode_change`, `failsafe`, `bad_block`, ...
    pub name: &'static str,
    pub message: String,
    /// File (and offset) the event is about, for load issues.
    pub file: Option<String>,
}

impl Event {
    /// True for a load issue that lost data ([`crate::IssueKind::is_data_loss`]): only
    /// [`issue_event`] gives an event a file, and it gives data loss the `Error` level.
    pub fn is_data_loss(&self) -> bool {
        self.file.is_some() && self.level >= Level::Error
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    Velocity(Velocity),
    Throttle(Throttle),
    EcuState(EcuState),
    EngineSpeed(EngineSpeed),
    Injection(Injection),
    Ignition(Ignition),
    Imu(Imu),
    Attitude(Attitude),
    CrankTooth(CrankTooth),
    Battery(Battery),
    RtcSync(RtcSync),
    Event(Event),
}

/// Turns timed records into samples. Keeps the little state it needs (latest throttle values,
/// battery voltage, previous ECU mode and fail-safe class).
#[derive(Debug, Clone, Default)]
pub struct Extractor {
    fuel: Option<FuelModel>,
    bus_events: bool,
    throttle: Throttle,
    battery_mv: Option<u16>,
    last_mode: Option<i64>,
    last_failsafe: Option<(i64, i64)>,
    last_recording_request: Option<i64>,
}

impl Extractor {
    /// `bus_events`: derive mode, fail-safe and recording events from CAN frames (for sources
    /// without the box's own event records, i.e. candump files).
    ///
    /// `calibration`: the log header's; fuel uses the documented defaults overridden by every
    /// value the header knows (see `fuel_model_for_header`). Without a header (or when the
    /// header's values are out of range) `fuel_ul` is None; use [`Extractor::with_fuel_model`]
    /// to supply a model.
    pub fn new(calibration: Option<Calibration>, bus_events: bool) -> Self {
        Self {
            fuel: calibration.and_then(|c| fuel_model_for_header(&c)),
            bus_events,
            ..Self::default()
        }
    }

    /// Uses this fuel model (e.g. from a user's calibration file) for `fuel_ul`.
    pub fn with_fuel_model(mut self, model: FuelModel) -> Self {
        self.fuel = Some(model);
        self
    }

    pub fn for_session(session: &Session) -> Self {
        Self::new(
            session.file_header().map(|h| h.calibration),
            session.is_candump(),
        )
    }

    /// Samples of one record (decodes CAN frames itself).
    pub fn feed(&mut self, timed: &Timed, out: &mut impl FnMut(Sample)) {
        match &timed.record {
            Record::Can(frame) => {
                if let Some(msg) = decode::decode(frame) {
                    self.feed_message(&msg, out);
                }
            }
            _ => self.feed_record(&timed.record, out),
        }
    }

    /// Samples of a decoded CAN message (for callers that decoded it already).
    pub fn feed_message(&mut self, msg: &DecodedMessage, out: &mut impl FnMut(Sample)) {
        let v = |name| msg.value(name).unwrap_or(0.0);
        match msg.name() {
            "MECU_Velocity" => out(Sample::Velocity(Velocity {
                set_kmh: v("SetVelocity"),
                measured_kmh: v("FrontVelocity"),
                rear_kmh: v("RearVelocity"),
                front_valid: msg.raw("FrontValid") == Some(1),
                rear_valid: msg.raw("RearValid") == Some(1),
            })),
            "TPS_Position" => {
                self.throttle.grip_percent = msg.value("GripPosition");
                out(Sample::Throttle(self.throttle));
            }
            "TVA_Command" => {
                self.throttle.valve_command_percent = msg.value("Position");
                out(Sample::Throttle(self.throttle));
            }
            "TVA_Position" => {
                self.throttle.valve_percent = msg.value("Position");
                out(Sample::Throttle(self.throttle));
            }
            "MECU_State" => {
                let label = |name: &str| {
                    msg.signals
                        .get(name)
                        .and_then(|s| s.label())
                        .unwrap_or("Unknown")
                };
                let state = EcuState {
                    mode: label("DrivingMode"),
                    cruise: label("CruiseState"),
                    failsafe_class: msg.raw("FailSafeClass").unwrap_or(0).clamp(0, 255) as u8,
                    errors_mask: msg.raw("ActiveErrors").unwrap_or(0).clamp(0, 63) as u8,
                    cruise_set_kmh: v("CruiseSetSpeed"),
                    tss_emulated: msg.raw("TssSource") == Some(1),
                    ignition_relay_closed: msg.raw("IgnitionRelay") == Some(1),
                };
                if self.bus_events {
                    self.bus_state_events(msg, &state, out);
                }
                out(Sample::EcuState(state));
            }
            "HMI_Command" if self.bus_events => {
                let request = msg.raw("RecordingRequest").unwrap_or(0);
                if self.last_recording_request == Some(0) && request != 0 {
                    out(event(
                        Level::Info,
                        if request == 1 {
                            "recording_request_start"
                        } else {
                            "recording_request_stop"
                        },
                        format!(
                            "HMI requests recording {}",
                            if request == 1 { "start" } else { "stop" }
                        ),
                    ));
                }
                self.last_recording_request = Some(request);
            }
            _ => {}
        }
    }

    fn bus_state_events(
        &mut self,
        msg: &DecodedMessage,
        state: &EcuState,
        out: &mut impl FnMut(Sample),
    ) {
        let mode = msg.raw("DrivingMode").unwrap_or(0);
        if self.last_mode.is_some_and(|m| m != mode) {
            out(event(
                Level::Info,
                "mode_change",
                format!("driving mode {}", state.mode),
            ));
        }
        self.last_mode = Some(mode);
        let fs = (
            i64::from(state.failsafe_class),
            i64::from(state.errors_mask),
        );
        if self.last_failsafe.is_some_and(|f| f != fs) {
            out(failsafe_event(state.failsafe_class, state.errors_mask));
        }
        self.last_failsafe = Some(fs);
    }

    /// Samples of a non-CAN record.
    pub fn feed_record(&mut self, record: &Record, out: &mut impl FnMut(Sample)) {
        match record {
            Record::Can(_) => {}
            Record::Issue(issue) => out(issue_event(issue)),
            Record::Box(kind) => match *kind {
                RecordKind::Can(_) | RecordKind::Dropped(_) => {}
                RecordKind::CrankTooth(c) => out(Sample::CrankTooth(CrankTooth {
                    tooth: c.tooth,
                    period_us: c.period_us,
                })),
                RecordKind::EngineSpeed(e) => out(Sample::EngineSpeed(EngineSpeed {
                    rpm: if e.rev_period_us == 0 {
                        0.0
                    } else {
                        60e6 / f64::from(e.rev_period_us)
                    },
                })),
                RecordKind::Injection(i) => {
                    let pulse_us = f64::from(i.width_us);
                    out(Sample::Injection(Injection {
                        pulse_us,
                        battery_v: self.battery_mv.map(|mv| f64::from(mv) / 1000.0),
                        fuel_ul: self.fuel_ul(i.width_us),
                    }))
                }
                RecordKind::Ignition(i) => out(Sample::Ignition(Ignition {
                    advance_deg: f64::from(i.advance_ddeg) / 10.0,
                    dwell_us: (i.dwell_us != 0).then_some(f64::from(i.dwell_us)),
                })),
                RecordKind::Imu(m) => {
                    let f = |raw: [i16; 3], scale: f64| raw.map(|x| f64::from(x) * scale);
                    out(Sample::Imu(Imu {
                        accel_mps2: f(m.accel_cms2, 0.01),
                        gyro_dps: f(m.gyro_ddps, 0.1),
                    }));
                    out(Sample::Attitude(Attitude {
                        roll_deg: f64::from(m.roll_cdeg) / 100.0,
                        pitch_deg: f64::from(m.pitch_cdeg) / 100.0,
                        long_accel_mps2: f64::from(m.long_accel_cms2) / 100.0,
                    }));
                }
                RecordKind::Battery(b) => {
                    self.battery_mv = Some(b.millivolts);
                    out(Sample::Battery(Battery {
                        volts: f64::from(b.millivolts) / 1000.0,
                    }))
                }
                RecordKind::RtcSync(s) => out(Sample::RtcSync(RtcSync {
                    unix_us: s.unix_us,
                    source: match s.source {
                        mb_log::record::rtc_source::BOX_RTC => "box_rtc",
                        mb_log::record::rtc_source::GNSS => "gnss",
                        mb_log::record::rtc_source::HOST => "host",
                        _ => "unknown",
                    },
                })),
                RecordKind::Event(e) => out(box_event(&e)),
            },
        }
    }

    /// Fuel of one injection pulse, through [`crate::fuel`] (the report's model).
    fn fuel_ul(&self, width_us: u32) -> Option<f64> {
        let model = self.fuel.as_ref()?;
        let battery_v = self
            .battery_mv
            .map_or(model.default_battery_v(), |mv| f64::from(mv) / 1000.0);
        Some(model.volume_ul(f64::from(width_us), battery_v))
    }
}

/// The fuel model for a log: the documented defaults overridden by every value the header
/// records (`FuelModel::from_log_header`), the same rule the report uses, so the converter's
/// `fuel_ul` and the report's fuel agree. None when the header's values are out of range.
fn fuel_model_for_header(header: &Calibration) -> Option<FuelModel> {
    FuelModel::from_log_header(header).ok()
}

fn event(level: Level, name: &'static str, message: String) -> Sample {
    Sample::Event(Event {
        level,
        name,
        message,
        file: None,
    })
}

fn failsafe_event(class: u8, mask: u8) -> Sample {
    let ids: Vec<String> = (0..6u8)
        .filter(|b| mask & (1 << b) != 0)
        .map(|b| (b + 1).to_string())
        .collect();
    let level = match class {
        0 | 1 => Level::Warning,
        2 | 3 => Level::Error,
        _ => Level::Fatal,
    };
    let level = if class == 0 { Level::Info } else { level };
    event(
        level,
        "failsafe",
        format!(
            "fail-safe class {class}{}",
            if ids.is_empty() {
                String::new()
            } else {
                format!(", error IDs {}", ids.join(", "))
            }
        ),
    )
}

fn driving_mode_label(raw: u32) -> &'static str {
    decode::messages()
        .find(|m| m.name == "MECU_State")
        .and_then(|m| m.signal("DrivingMode"))
        .and_then(|s| s.label(i64::from(raw)))
        .unwrap_or("Unknown")
}

/// A box event record as an event sample.
pub fn box_event(e: &mb_log::record::Event) -> Sample {
    let (a0, a1) = (e.arg0, e.arg1);
    match e.code {
        EventCode::RecordingStart => event(
            Level::Info,
            "recording_start",
            format!(
                "recording started ({})",
                match a0 {
                    0 => "power-on",
                    1 => "HMI command",
                    2 => "config",
                    _ => "unknown trigger",
                }
            ),
        ),
        EventCode::RecordingStop => event(
            Level::Info,
            "recording_stop",
            format!(
                "recording stopped ({})",
                match a0 {
                    1 => "HMI command",
                    2 => "card full",
                    3 => "supply low",
                    4 => "split",
                    5 => "config",
                    _ => "unknown reason",
                }
            ),
        ),
        EventCode::ModeChange => event(
            Level::Info,
            "mode_change",
            format!(
                "driving mode {} (was {})",
                driving_mode_label(a0),
                driving_mode_label(a1)
            ),
        ),
        EventCode::FailSafe => failsafe_event(a0.min(255) as u8, a1.min(255) as u8),
        EventCode::ConfigError => event(
            Level::Error,
            "config_error",
            format!("config error {a1} at line {a0}"),
        ),
        EventCode::CardError => event(
            Level::Error,
            "card_error",
            format!("SD card error {a0} (detail {a1})"),
        ),
        EventCode::CardStall => event(
            Level::Warning,
            "card_stall",
            format!("SD card stalled {:.1} ms", f64::from(a0) / 1000.0),
        ),
        EventCode::Marker => event(Level::Info, "marker", format!("marker {a0}")),
        EventCode::HmiCommand => event(
            Level::Debug,
            "hmi_command",
            format!("HMI command {a0} value {a1}"),
        ),
        EventCode::Cruise => event(
            Level::Info,
            "cruise",
            format!(
                "cruise state {a0}, set speed {:.2} km/h",
                f64::from(a1) / 100.0
            ),
        ),
        EventCode::Split => event(
            Level::Debug,
            "split",
            format!("recording continues in split {a0}"),
        ),
        EventCode::Other(code) => event(Level::Info, "other", format!("event {code} ({a0}, {a1})")),
    }
}

/// A load issue as an event sample.
pub fn issue_event(issue: &Issue) -> Sample {
    use crate::issue::IssueKind::*;
    let name = match issue.kind {
        BadBlock => "bad_block",
        Truncated => "truncated",
        DroppedRecords => "dropped_records",
        Gap => "gap",
        ClockStep => "clock_step",
        LateRecord => "late_record",
        BadLine => "bad_line",
        NotALog => "not_a_log",
        EmptyFile => "empty_file",
        Duplicate => "duplicate",
        ReadError => "read_error",
        ConfigError => "config_error",
    };
    let file = match issue.offset {
        Some(o) => format!("{}@{o}", issue.file),
        None => issue.file.clone(),
    };
    Sample::Event(Event {
        level: if issue.kind.is_data_loss() {
            Level::Error
        } else {
            Level::Warning
        },
        name,
        message: issue.to_string(),
        file: Some(file),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::IssueKind;

    #[test]
    fn issue_events_are_data_loss_exactly_when_the_issue_is() {
        use IssueKind::*;
        for kind in [
            BadBlock,
            Truncated,
            DroppedRecords,
            Gap,
            ClockStep,
            LateRecord,
            BadLine,
            NotALog,
            EmptyFile,
            Duplicate,
            ReadError,
            ConfigError,
        ] {
            let Sample::Event(e) = issue_event(&Issue::new(kind, "a.mbl", "x")) else {
                panic!("an issue is an event");
            };
            assert_eq!(e.is_data_loss(), kind.is_data_loss(), "{kind:?}");
        }
        let Sample::Event(card) = event(Level::Error, "card_error", "card".into()) else {
            panic!("an event");
        };
        assert!(!card.is_data_loss(), "box events are not load issues");
    }
}
