//! The message type of every fixed topic. Each is the one definition of its topic's payload:
//! serde writes its fields as the JSON message, schemars derives the JSON schema from the same
//! fields (field docs become the descriptions, `range` attributes the bounds).
//!
//! [`CanRaw`] and [`Throttle`] also have a direct writer ([`Message::encode`]), which the tests
//! hold byte-identical to serde_json's bytes for the same value: they are the busiest fixed
//! topics, and the convert bench's per-topic table shows serde_json adding more than 0.5 % to
//! the conversion for each of them (for every other fixed topic it adds less).
//!
//! Numbers come from integer raw values (log records, DBC signals), so they are finite; a
//! non-finite one would be written as `null`, as serde_json writes it, and would not match its
//! schema.

use std::borrow::Cow;

use base64::Engine as _;
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::{Serialize, Serializer};

use mb_rides::semantic;
use mb_rides::HostFrame;

use super::Message;
use crate::json::Obj;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// One CAN frame as captured (fields after ROS can_msgs/Frame, plus CAN FD flags)
pub struct CanRaw<'a> {
    /// 11- or 29-bit identifier without flag bits
    #[schemars(range(max = 0x1FFF_FFFF))]
    pub id: u32,
    /// 29-bit identifier
    pub extended: bool,
    /// remote transmission request
    pub rtr: bool,
    /// error frame
    pub error: bool,
    /// CAN FD frame
    pub fd: bool,
    /// CAN FD bit-rate switch
    pub brs: bool,
    /// CAN FD error state indicator
    pub esi: bool,
    /// DLC code
    #[schemars(range(max = 15))]
    pub dlc: u8,
    /// payload bytes, base64
    pub data: Base64<'a>,
    /// relative to the measurement box
    pub direction: Direction,
    /// bus interface name
    pub interface: &'a str,
}

impl<'a> From<&'a HostFrame> for CanRaw<'a> {
    fn from(frame: &'a HostFrame) -> Self {
        Self {
            id: frame.id,
            extended: frame.extended,
            rtr: frame.rtr,
            error: frame.error,
            fd: frame.fd,
            brs: frame.brs,
            esi: frame.esi,
            dlc: frame.dlc(),
            data: Base64(frame.payload()),
            direction: match frame.direction {
                Some(mb_rides::Direction::Rx) => Direction::Rx,
                Some(mb_rides::Direction::Tx) => Direction::Tx,
                None => Direction::Unknown,
            },
            interface: frame.interface_or("can0"),
        }
    }
}

/// The six flags of a `/can/raw` message in their field order (bit i = flag i).
const CAN_RAW_FLAGS: [&str; 6] = ["extended", "rtr", "error", "fd", "brs", "esi"];

/// `"extended":false,"rtr":false,...` for every combination of the six flags.
fn can_raw_flag_pieces() -> &'static [Vec<u8>] {
    static PIECES: std::sync::OnceLock<Vec<Vec<u8>>> = std::sync::OnceLock::new();
    PIECES.get_or_init(|| {
        (0..1usize << CAN_RAW_FLAGS.len())
            .map(|bits| {
                let pairs: Vec<String> = CAN_RAW_FLAGS
                    .iter()
                    .enumerate()
                    .map(|(i, name)| format!("\"{name}\":{}", bits & (1 << i) != 0))
                    .collect();
                pairs.join(",").into_bytes()
            })
            .collect()
    })
}

impl Message for CanRaw<'_> {
    const TOPIC: &'static str = super::CAN_RAW;
    const SCHEMA_NAME: &'static str = "mb.CanFrame";

    fn encode(&self, out: &mut Vec<u8>) {
        let mut o = Obj::new(out);
        o.u64("id", u64::from(self.id));
        // The six flags as one pre-written piece: a /can/raw message per frame makes this the
        // busiest topic, and six key/value writes cost more than the rest of the message.
        let flags = [
            self.extended,
            self.rtr,
            self.error,
            self.fd,
            self.brs,
            self.esi,
        ];
        let bits = flags
            .iter()
            .enumerate()
            .fold(0usize, |acc, (i, &f)| acc | (usize::from(f) << i));
        if let Some(piece) = can_raw_flag_pieces().get(bits) {
            o.raw_pairs(piece);
        }
        o.u64("dlc", u64::from(self.dlc));
        self.data.encode(o.key("data"));
        o.str("direction", self.direction.as_str())
            .str("interface", self.interface);
        o.end();
    }
}

/// Bytes as a base64 string (`contentEncoding: base64`), as Foxglove's JSON rules want `bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Base64<'a>(pub &'a [u8]);

impl Base64<'_> {
    /// Calls `f` with the base64 text: on the stack for up to 64 bytes (a CAN FD payload,
    /// 88 characters), allocated beyond.
    fn with_text<R>(&self, f: impl FnOnce(&str) -> R) -> R {
        let engine = &base64::engine::general_purpose::STANDARD;
        let mut buf = [0u8; 96];
        match engine.encode_slice(self.0, &mut buf) {
            // Base64 output is ASCII.
            Ok(n) => f(std::str::from_utf8(buf.get(..n).unwrap_or_default()).unwrap_or_default()),
            Err(_) => f(&engine.encode(self.0)),
        }
    }

    /// Writes the base64 string, quoted (base64 characters need no escaping).
    fn encode(&self, out: &mut Vec<u8>) {
        self.with_text(|text| {
            out.push(b'"');
            out.extend_from_slice(text.as_bytes());
            out.push(b'"');
        });
    }
}

impl Serialize for Base64<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        // Binary encodings (protobuf `bytes`) take the bytes themselves.
        if !serializer.is_human_readable() {
            return serializer.serialize_bytes(self.0);
        }
        self.with_text(|text| serializer.serialize_str(text))
    }
}

impl JsonSchema for Base64<'_> {
    fn schema_name() -> Cow<'static, str> {
        "Base64".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "string", "contentEncoding": "base64"})
    }
}

/// Direction of a CAN frame relative to the measurement box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    Rx,
    Tx,
    Unknown,
}

impl Direction {
    /// The serialised name.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Rx => "rx",
            Direction::Tx => "tx",
            Direction::Unknown => "unknown",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Velocities from MECU_Velocity
pub struct Velocity {
    /// set velocity the controller tracks, km/h
    pub set_kmh: f64,
    /// front wheel (WSS, Eq. 1), km/h
    pub measured_kmh: f64,
    /// rear, from the transmission-speed sensor, km/h
    pub rear_kmh: f64,
    /// the front wheel-speed sensor reading is valid
    pub front_valid: bool,
    /// the transmission-speed sensor reading is valid
    pub rear_valid: bool,
}

impl From<&semantic::Velocity> for Velocity {
    fn from(v: &semantic::Velocity) -> Self {
        Self {
            set_kmh: v.set_kmh,
            measured_kmh: v.measured_kmh,
            rear_kmh: v.rear_kmh,
            front_valid: v.front_valid,
            rear_valid: v.rear_valid,
        }
    }
}

impl Message for Velocity {
    const TOPIC: &'static str = super::VELOCITY;
    const SCHEMA_NAME: &'static str = "mb.Velocity";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Latest grip position, valve command and valve position (each absent until first seen)
pub struct Throttle {
    /// TPS_Position.GripPosition, %
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grip_percent: Option<f64>,
    /// TVA_Command.Position, %
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valve_command_percent: Option<f64>,
    /// TVA_Position.Position, %
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valve_percent: Option<f64>,
}

impl From<&semantic::Throttle> for Throttle {
    fn from(t: &semantic::Throttle) -> Self {
        Self {
            grip_percent: t.grip_percent,
            valve_command_percent: t.valve_command_percent,
            valve_percent: t.valve_percent,
        }
    }
}

impl Message for Throttle {
    const TOPIC: &'static str = super::THROTTLE;
    const SCHEMA_NAME: &'static str = "mb.Throttle";

    fn encode(&self, out: &mut Vec<u8>) {
        let mut o = Obj::new(out);
        o.opt_f64("grip_percent", self.grip_percent)
            .opt_f64("valve_command_percent", self.valve_command_percent)
            .opt_f64("valve_percent", self.valve_percent);
        o.end();
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Main ECU state from MECU_State
pub struct EcuState {
    /// Original or VelocityControl
    pub mode: &'static str,
    /// cruise-control state
    pub cruise: &'static str,
    /// fail-safe class
    #[schemars(range(max = 7))]
    pub failsafe_class: u8,
    /// active fail-safe error IDs
    pub errors: ErrorIds,
    /// stored cruise set speed, km/h
    pub cruise_set_kmh: f64,
    /// the transmission-speed signal is emulated
    pub tss_emulated: bool,
    /// the ignition relay is closed
    pub ignition_relay_closed: bool,
}

impl From<&semantic::EcuState> for EcuState {
    fn from(s: &semantic::EcuState) -> Self {
        Self {
            mode: s.mode,
            cruise: s.cruise,
            failsafe_class: s.failsafe_class,
            errors: ErrorIds(s.errors_mask),
            cruise_set_kmh: s.cruise_set_kmh,
            tss_emulated: s.tss_emulated,
            ignition_relay_closed: s.ignition_relay_closed,
        }
    }
}

impl Message for EcuState {
    const TOPIC: &'static str = super::ECU_STATE;
    const SCHEMA_NAME: &'static str = "mb.EcuState";
}

/// Fail-safe error IDs 1..=6 as a bit mask (bit n-1 = ID n), written as an array of the IDs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorIds(pub u8);

impl ErrorIds {
    pub fn iter(self) -> impl Iterator<Item = u8> {
        (0..6u8)
            .filter(move |b| self.0 & (1 << b) != 0)
            .map(|b| b + 1)
    }
}

impl Serialize for ErrorIds {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

impl JsonSchema for ErrorIds {
    fn schema_name() -> Cow<'static, str> {
        "ErrorIds".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": {"type": "integer", "minimum": 1, "maximum": 6}
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Engine speed per crank revolution
pub struct EngineSpeed {
    /// revolutions per minute, 0 = stopped
    pub rpm: f64,
}

impl From<&semantic::EngineSpeed> for EngineSpeed {
    fn from(e: &semantic::EngineSpeed) -> Self {
        Self { rpm: e.rpm }
    }
}

impl Message for EngineSpeed {
    const TOPIC: &'static str = super::ENGINE_SPEED;
    const SCHEMA_NAME: &'static str = "mb.EngineSpeed";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// One injection pulse
pub struct Injection {
    /// electrical pulse width, us (dead time not subtracted)
    pub pulse_us: f64,
    /// injected fuel at +15 C, ul (mb_rides::fuel; absent without a fuel calibration)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fuel_ul: Option<f64>,
    /// latest battery voltage, V (absent until the first battery record)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_v: Option<f64>,
}

impl From<&semantic::Injection> for Injection {
    fn from(i: &semantic::Injection) -> Self {
        Self {
            pulse_us: i.pulse_us,
            fuel_ul: i.fuel_ul,
            battery_v: i.battery_v,
        }
    }
}

impl Message for Injection {
    const TOPIC: &'static str = super::INJECTION;
    const SCHEMA_NAME: &'static str = "mb.Injection";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// One ignition event
pub struct Ignition {
    /// spark angle, degrees, positive before TDC
    pub advance_deg: f64,
    /// coil dwell, us (absent: not measured)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dwell_us: Option<f64>,
}

impl From<&semantic::Ignition> for Ignition {
    fn from(i: &semantic::Ignition) -> Self {
        Self {
            advance_deg: i.advance_deg,
            dwell_us: i.dwell_us,
        }
    }
}

impl Message for Ignition {
    const TOPIC: &'static str = super::IGNITION;
    const SCHEMA_NAME: &'static str = "mb.Ignition";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// One crank trigger-wheel tooth edge
pub struct CrankTooth {
    /// 0 = first after the gap
    pub tooth: u8,
    /// since previous edge, us
    pub period_us: u32,
}

impl From<&semantic::CrankTooth> for CrankTooth {
    fn from(c: &semantic::CrankTooth) -> Self {
        Self {
            tooth: c.tooth,
            period_us: c.period_us,
        }
    }
}

impl Message for CrankTooth {
    const TOPIC: &'static str = super::CRANK_TOOTH;
    const SCHEMA_NAME: &'static str = "mb.CrankTooth";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// 6-axis IMU sample, ISO 8855 vehicle frame
pub struct ImuRaw {
    /// acceleration, m/s^2
    pub accel_mps2: Xyz,
    /// angular rate, deg/s
    pub gyro_dps: Xyz,
}

/// A vector in the ISO 8855 vehicle frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct Xyz {
    /// x (forward)
    pub x: f64,
    /// y (left)
    pub y: f64,
    /// z (up)
    pub z: f64,
}

impl From<[f64; 3]> for Xyz {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

impl From<&semantic::Imu> for ImuRaw {
    fn from(m: &semantic::Imu) -> Self {
        Self {
            accel_mps2: m.accel_mps2.into(),
            gyro_dps: m.gyro_dps.into(),
        }
    }
}

impl Message for ImuRaw {
    const TOPIC: &'static str = super::IMU_RAW;
    const SCHEMA_NAME: &'static str = "mb.Imu";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Complementary-filtered attitude in degrees (for plots)
pub struct ImuEuler {
    /// positive = leaning right
    pub roll_deg: f64,
    /// positive = nose down
    pub pitch_deg: f64,
    /// longitudinal acceleration, gravity removed
    pub long_accel_mps2: f64,
}

impl From<&semantic::Attitude> for ImuEuler {
    fn from(a: &semantic::Attitude) -> Self {
        Self {
            roll_deg: a.roll_deg,
            pitch_deg: a.pitch_deg,
            long_accel_mps2: a.long_accel_mps2,
        }
    }
}

impl Message for ImuEuler {
    const TOPIC: &'static str = super::IMU_EULER;
    const SCHEMA_NAME: &'static str = "mb.Attitude";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// Supply voltage
pub struct Battery {
    /// V
    pub volts: f64,
}

impl From<&semantic::Battery> for Battery {
    fn from(b: &semantic::Battery) -> Self {
        Self { volts: b.volts }
    }
}

impl Message for Battery {
    const TOPIC: &'static str = super::BATTERY;
    const SCHEMA_NAME: &'static str = "mb.Battery";
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// UTC from a clock source against the box's monotonic clock
pub struct RtcSync {
    /// UTC, us since 1970
    pub unix_us: i64,
    /// where the UTC reading came from
    pub source: ClockSource,
}

/// The clock source of an RTC-sync record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ClockSource {
    BoxRtc,
    Gnss,
    Host,
    Unknown,
}

impl ClockSource {
    /// From the sample's label (`box_rtc`, `gnss`, `host`; anything else is `unknown`).
    pub fn from_label(label: &str) -> Self {
        match label {
            "box_rtc" => Self::BoxRtc,
            "gnss" => Self::Gnss,
            "host" => Self::Host,
            _ => Self::Unknown,
        }
    }
}

impl From<&semantic::RtcSync> for RtcSync {
    fn from(s: &semantic::RtcSync) -> Self {
        Self {
            unix_us: s.unix_us,
            source: ClockSource::from_label(s.source),
        }
    }
}

impl Message for RtcSync {
    const TOPIC: &'static str = super::RTC_SYNC;
    const SCHEMA_NAME: &'static str = "mb.RtcSync";
}

// Foxglove's well-known `foxglove.FrameTransform` (its fields and descriptions as Foxglove
// defines them): the `scooter` frame in the `level` frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// A transform between two reference frames in 3D space
pub struct FrameTransform {
    /// Timestamp of transform
    pub timestamp: Time,
    /// Name of the parent frame
    pub parent_frame_id: &'static str,
    /// Name of the child frame
    pub child_frame_id: &'static str,
    /// Translation component of the transform
    pub translation: Vector3,
    /// Rotation component of the transform
    pub rotation: Quaternion,
}

impl FrameTransform {
    /// The attitude as the rotation of the vehicle frame in the level frame, at `time_ns`.
    pub fn of(time_ns: u64, a: &semantic::Attitude) -> Self {
        let [x, y, z, w] = a.quaternion();
        Self {
            timestamp: Time::from_ns(time_ns),
            parent_frame_id: super::LEVEL_FRAME,
            child_frame_id: super::VEHICLE_FRAME,
            translation: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            rotation: Quaternion { x, y, z, w },
        }
    }
}

impl Message for FrameTransform {
    const TOPIC: &'static str = super::IMU_ATTITUDE;
    const SCHEMA_NAME: &'static str = "foxglove.FrameTransform";
}

// Foxglove's well-known `foxglove.CompressedImage` (its fields and descriptions as Foxglove
// defines them): the HMI's dashboard as a PNG.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// A compressed image
pub struct CompressedImage<'a> {
    /// Timestamp of image
    pub timestamp: Time,
    /// Frame of reference for the image. The origin of the frame is the optical center of the camera. +x points to the right in the image, +y points down, and +z points into the plane of the image.
    pub frame_id: &'a str,
    /// Compressed image data
    pub data: Base64<'a>,
    /// Image format
    ///
    /// Supported values: `webp`, `jpeg`, `png`, `avif`
    pub format: &'a str,
}

impl<'a> CompressedImage<'a> {
    /// The dashboard PNG `png` at `time_ns`.
    pub fn dashboard(time_ns: u64, png: &'a [u8]) -> Self {
        Self {
            timestamp: Time::from_ns(time_ns),
            frame_id: super::DASHBOARD_FRAME,
            data: Base64(png),
            format: "png",
        }
    }
}

impl Message for CompressedImage<'_> {
    const TOPIC: &'static str = super::HMI_DASHBOARD;
    const SCHEMA_NAME: &'static str = "foxglove.CompressedImage";
}

/// Foxglove's `time`: seconds and nanoseconds since 1970.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[schemars(title = "time")]
pub struct Time {
    pub sec: u64,
    #[schemars(range(max = 999_999_999))]
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Foxglove's `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "foxglove.Vector3")]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// Foxglove's `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "foxglove.Quaternion")]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

// Foxglove's well-known `foxglove.Log` (its fields and descriptions as Foxglove defines them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
/// A log message
pub struct Log<'a> {
    /// Timestamp of log message
    pub timestamp: Time,
    /// Log level
    pub level: LogLevel,
    /// Log message
    pub message: &'a str,
    /// Process or node name
    pub name: &'a str,
    /// Filename
    pub file: &'a str,
    /// Line number in the file
    pub line: u32,
}

impl<'a> Log<'a> {
    /// An event at `time_ns`: its machine name as the node name, the file it is about (or "").
    pub fn of(time_ns: u64, e: &'a semantic::Event) -> Self {
        Self {
            timestamp: Time::from_ns(time_ns),
            level: LogLevel(e.level as u8),
            message: &e.message,
            name: e.name,
            file: e.file.as_deref().unwrap_or(""),
            line: 0,
        }
    }
}

impl Message for Log<'_> {
    const TOPIC: &'static str = super::EVENTS;
    const SCHEMA_NAME: &'static str = "foxglove.Log";
}

/// A `foxglove.LogLevel` number (the numbering of [`semantic::Level`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogLevel(pub u8);

impl Serialize for LogLevel {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u8(self.0)
    }
}

impl JsonSchema for LogLevel {
    fn schema_name() -> Cow<'static, str> {
        "foxglove.LogLevel".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "title": "foxglove.LogLevel",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "DEBUG", "const": 1},
                {"title": "INFO", "const": 2},
                {"title": "WARNING", "const": 3},
                {"title": "ERROR", "const": 4},
                {"title": "FATAL", "const": 5}
            ]
        })
    }
}
