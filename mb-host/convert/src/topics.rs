//! MCAP topics: names, JSON schemas and message encoding.
//!
//! Every channel uses message encoding `json` and schema encoding `jsonschema`. Two topics use
//! Foxglove's well-known schemas (named exactly `foxglove.Log` and `foxglove.FrameTransform`,
//! with the fields Foxglove's JSON schema definitions give them); the others are this project's
//! own, named `mb.<Topic>`. `bytes` fields are base64 strings (`contentEncoding: base64`), as
//! Foxglove's JSON rules require.

use base64::Engine as _;
use serde_json::{json, Value};

use mb_rides::scooter_bus::meta::MessageSpec;
use mb_rides::semantic;
use mb_rides::HostFrame;

use crate::json::{self, Obj};

pub const CAN_RAW: &str = "/can/raw";
pub const VELOCITY: &str = "/vehicle/velocity";
pub const THROTTLE: &str = "/vehicle/throttle";
pub const ENGINE_SPEED: &str = "/engine/speed";
pub const INJECTION: &str = "/engine/injection";
pub const IGNITION: &str = "/engine/ignition";
pub const CRANK_TOOTH: &str = "/engine/crank_tooth";
pub const IMU_RAW: &str = "/imu/raw";
pub const IMU_ATTITUDE: &str = "/imu/attitude";
pub const IMU_EULER: &str = "/imu/euler";
pub const ECU_STATE: &str = "/ecu/state";
pub const BATTERY: &str = "/power/battery";
pub const RTC_SYNC: &str = "/time/rtc_sync";
pub const EVENTS: &str = "/events";

/// Every fixed topic.
pub const FIXED: [&str; 14] = [
    CAN_RAW,
    VELOCITY,
    THROTTLE,
    ENGINE_SPEED,
    INJECTION,
    IGNITION,
    CRANK_TOOTH,
    IMU_RAW,
    IMU_ATTITUDE,
    IMU_EULER,
    ECU_STATE,
    BATTERY,
    RTC_SYNC,
    EVENTS,
];

/// Topic of a semantic sample (the one [`encode_sample`] writes).
pub fn sample_topic(sample: &semantic::Sample) -> &'static str {
    use semantic::Sample as S;
    match sample {
        S::Velocity(_) => VELOCITY,
        S::Throttle(_) => THROTTLE,
        S::EcuState(_) => ECU_STATE,
        S::EngineSpeed(_) => ENGINE_SPEED,
        S::Injection(_) => INJECTION,
        S::Ignition(_) => IGNITION,
        S::CrankTooth(_) => CRANK_TOOTH,
        S::Imu(_) => IMU_RAW,
        S::Attitude(_) => IMU_ATTITUDE,
        S::Battery(_) => BATTERY,
        S::RtcSync(_) => RTC_SYNC,
        S::Event(_) => EVENTS,
    }
}

/// Topic of a decoded DBC message.
pub fn can_message_topic(spec: &MessageSpec) -> String {
    format!("/can/{}", spec.name)
}

/// Frame ids of `/imu/attitude`.
pub const LEVEL_FRAME: &str = "level";
pub const VEHICLE_FRAME: &str = "scooter";

fn time_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        }
    })
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn nullable_number(description: &str) -> Value {
    json!({"type": ["number", "null"], "description": description})
}

fn vector3(description: &str, unit: &str) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "x": number(&format!("x (forward), {unit}")),
            "y": number(&format!("y (left), {unit}")),
            "z": number(&format!("z (up), {unit}"))
        },
        "required": ["x", "y", "z"]
    })
}

fn object(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required
    })
}

/// (schema name, JSON schema) of a fixed topic.
pub fn schema(topic: &str) -> Option<(&'static str, Value)> {
    Some(match topic {
        CAN_RAW => (
            "mb.CanFrame",
            object(
                "mb.CanFrame",
                "One CAN frame as captured (fields after ROS can_msgs/Frame, plus CAN FD flags)",
                json!({
                    "id": {"type": "integer", "minimum": 0, "maximum": 536_870_911,
                           "description": "11- or 29-bit identifier without flag bits"},
                    "extended": {"type": "boolean", "description": "29-bit identifier"},
                    "rtr": {"type": "boolean", "description": "remote transmission request"},
                    "error": {"type": "boolean", "description": "error frame"},
                    "fd": {"type": "boolean", "description": "CAN FD frame"},
                    "brs": {"type": "boolean", "description": "CAN FD bit-rate switch"},
                    "esi": {"type": "boolean", "description": "CAN FD error state indicator"},
                    "dlc": {"type": "integer", "minimum": 0, "maximum": 15, "description": "DLC code"},
                    "data": {"type": "string", "contentEncoding": "base64",
                             "description": "payload bytes, base64"},
                    "direction": {"enum": ["rx", "tx", "unknown"],
                                  "description": "relative to the measurement box"},
                    "interface": {"type": "string", "description": "bus interface name"}
                }),
            ),
        ),
        VELOCITY => (
            "mb.Velocity",
            object(
                "mb.Velocity",
                "Velocities from MECU_Velocity",
                json!({
                    "set_kmh": number("set velocity the controller tracks, km/h"),
                    "measured_kmh": number("front wheel (WSS, Eq. 1), km/h"),
                    "rear_kmh": number("rear, from the transmission-speed sensor, km/h"),
                    "front_valid": {"type": "boolean"},
                    "rear_valid": {"type": "boolean"}
                }),
            ),
        ),
        THROTTLE => (
            "mb.Throttle",
            object(
                "mb.Throttle",
                "Latest grip position, valve command and valve position (null until first seen)",
                json!({
                    "grip_percent": nullable_number("TPS_Position.GripPosition, %"),
                    "valve_command_percent": nullable_number("TVA_Command.Position, %"),
                    "valve_percent": nullable_number("TVA_Position.Position, %")
                }),
            ),
        ),
        ENGINE_SPEED => (
            "mb.EngineSpeed",
            object(
                "mb.EngineSpeed",
                "Engine speed per crank revolution",
                json!({"rpm": number("revolutions per minute, 0 = stopped")}),
            ),
        ),
        INJECTION => (
            "mb.Injection",
            object(
                "mb.Injection",
                "One injection pulse",
                json!({
                    "pulse_us": number("electrical pulse width, us (dead time not subtracted)"),
                    "fuel_ul": nullable_number("injected fuel at +15 C, ul (mb_rides::fuel)"),
                    "battery_v": nullable_number("latest battery voltage, V")
                }),
            ),
        ),
        IGNITION => (
            "mb.Ignition",
            object(
                "mb.Ignition",
                "One ignition event",
                json!({
                    "advance_deg": number("spark angle, degrees, positive before TDC"),
                    "dwell_us": nullable_number("coil dwell, us (null: not measured)")
                }),
            ),
        ),
        CRANK_TOOTH => (
            "mb.CrankTooth",
            object(
                "mb.CrankTooth",
                "One crank trigger-wheel tooth edge",
                json!({
                    "tooth": {"type": "integer", "minimum": 0, "description": "0 = first after the gap"},
                    "period_us": {"type": "integer", "minimum": 0, "description": "since previous edge, us"}
                }),
            ),
        ),
        IMU_RAW => (
            "mb.Imu",
            object(
                "mb.Imu",
                "6-axis IMU sample, ISO 8855 vehicle frame",
                json!({
                    "accel_mps2": vector3("acceleration", "m/s^2"),
                    "gyro_dps": vector3("angular rate", "deg/s")
                }),
            ),
        ),
        IMU_EULER => (
            "mb.Attitude",
            object(
                "mb.Attitude",
                "Complementary-filtered attitude in degrees (for plots)",
                json!({
                    "roll_deg": number("positive = leaning right"),
                    "pitch_deg": number("positive = nose down"),
                    "long_accel_mps2": number("longitudinal acceleration, gravity removed")
                }),
            ),
        ),
        IMU_ATTITUDE => (
            "foxglove.FrameTransform",
            json!({
                "title": "foxglove.FrameTransform",
                "description": "A transform between two reference frames in 3D space",
                "type": "object",
                "properties": {
                    "timestamp": time_schema("Timestamp of transform"),
                    "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                    "translation": {
                        "title": "foxglove.Vector3",
                        "description": "Translation component of the transform",
                        "type": "object",
                        "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}
                        }
                    },
                    "rotation": {
                        "title": "foxglove.Quaternion",
                        "description": "Rotation component of the transform",
                        "type": "object",
                        "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"},
                            "z": {"type": "number"}, "w": {"type": "number"}
                        }
                    }
                }
            }),
        ),
        ECU_STATE => (
            "mb.EcuState",
            object(
                "mb.EcuState",
                "Main ECU state from MECU_State",
                json!({
                    "mode": {"type": "string", "description": "Original or VelocityControl"},
                    "cruise": {"type": "string", "description": "cruise-control state"},
                    "failsafe_class": {"type": "integer", "minimum": 0, "maximum": 7},
                    "errors": {"type": "array", "items": {"type": "integer", "minimum": 1, "maximum": 6},
                               "description": "active fail-safe error IDs"},
                    "cruise_set_kmh": number("stored cruise set speed, km/h"),
                    "tss_emulated": {"type": "boolean"},
                    "ignition_relay_closed": {"type": "boolean"}
                }),
            ),
        ),
        BATTERY => (
            "mb.Battery",
            object(
                "mb.Battery",
                "Supply voltage",
                json!({"volts": number("V")}),
            ),
        ),
        RTC_SYNC => (
            "mb.RtcSync",
            object(
                "mb.RtcSync",
                "UTC from a clock source against the box's monotonic clock",
                json!({
                    "unix_us": {"type": "integer", "description": "UTC, us since 1970"},
                    "source": {"enum": ["box_rtc", "gnss", "host", "unknown"]}
                }),
            ),
        ),
        EVENTS => (
            "foxglove.Log",
            json!({
                "title": "foxglove.Log",
                "description": "A log message",
                "type": "object",
                "properties": {
                    "timestamp": time_schema("Timestamp of log message"),
                    "level": {
                        "title": "foxglove.LogLevel",
                        "description": "Log level",
                        "oneOf": [
                            {"title": "UNKNOWN", "const": 0},
                            {"title": "DEBUG", "const": 1},
                            {"title": "INFO", "const": 2},
                            {"title": "WARNING", "const": 3},
                            {"title": "ERROR", "const": 4},
                            {"title": "FATAL", "const": 5}
                        ]
                    },
                    "message": {"type": "string", "description": "Log message"},
                    "name": {"type": "string", "description": "Process or node name"},
                    "file": {"type": "string", "description": "Filename"},
                    "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"}
                }
            }),
        ),
        _ => return None,
    })
}

/// Schema of a decoded DBC message: one number per signal, in physical units.
pub fn can_message_schema(spec: &MessageSpec) -> (String, Value) {
    let mut props = serde_json::Map::new();
    for s in spec.signals {
        let mut description = if s.unit.is_empty() {
            s.name.to_string()
        } else {
            format!("{} [{}]", s.name, s.unit)
        };
        if !s.choices.is_empty() {
            let names: Vec<String> = s.choices.iter().map(|(v, n)| format!("{v}={n}")).collect();
            description.push_str(&format!(" ({})", names.join(", ")));
        }
        props.insert(s.name.to_string(), number(&description));
    }
    let name = format!("scooter.{}", spec.name);
    (
        name.clone(),
        object(
            &name,
            &format!("DBC message {} (0x{:03X})", spec.name, spec.id),
            Value::Object(props),
        ),
    )
}

const CAN_RAW_FLAGS: [&str; 6] = ["extended", "rtr", "error", "fd", "brs", "esi"];

/// `"extended":false,"rtr":false,...` for every combination of the six flags (bit i = flag i).
fn can_raw_flags() -> &'static [Vec<u8>] {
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

/// Writes a `/can/raw` message.
pub fn encode_can_raw(out: &mut Vec<u8>, frame: &HostFrame) {
    // Base64 of at most 64 payload bytes: 88 characters.
    let mut b64 = [0u8; 96];
    let n = base64::engine::general_purpose::STANDARD
        .encode_slice(frame.payload(), &mut b64)
        .unwrap_or(0);
    let mut o = Obj::new(out);
    o.u64("id", u64::from(frame.id));
    // The six flags as one pre-written piece: a /can/raw message per frame makes this the
    // busiest topic, and six key/value writes cost more than the rest of the message.
    let flags = [
        frame.extended,
        frame.rtr,
        frame.error,
        frame.fd,
        frame.brs,
        frame.esi,
    ];
    let bits = flags
        .iter()
        .enumerate()
        .fold(0usize, |acc, (i, &f)| acc | (usize::from(f) << i));
    if let Some(piece) = can_raw_flags().get(bits) {
        o.raw_pairs(piece);
    }
    o.u64("dlc", u64::from(frame.dlc()));
    // Base64 characters need no escaping.
    let w = o.key("data");
    w.push(b'"');
    w.extend_from_slice(b64.get(..n).unwrap_or_default());
    w.push(b'"');
    o.str(
        "direction",
        frame.direction.map_or("unknown", |d| d.as_str()),
    )
    .str("interface", frame.interface_or("can0"));
    o.end();
}

/// The factor [`round_to_scale`] rounds with for a signal scale: `10^decimals` for scales
/// between 0 and 1, None otherwise (no rounding).
pub fn scale_factor(scale: f64) -> Option<f64> {
    scale_decimals(scale).map(|d| 10f64.powi(d as i32))
}

/// The decimals a signal scale between 0 and 1 resolves (`0.01` -> 2), None otherwise.
fn scale_decimals(scale: f64) -> Option<u32> {
    if !(scale.is_finite() && scale > 0.0 && scale < 1.0) {
        return None;
    }
    Some((-scale.log10()).ceil().clamp(0.0, 9.0) as u32)
}

/// Rounds with a factor from [`scale_factor`].
#[inline]
fn round_with(value: f64, factor: Option<f64>) -> f64 {
    let Some(factor) = factor else {
        return value;
    };
    let rounded = (value * factor).round() / factor;
    if rounded.is_finite() {
        rounded
    } else {
        value
    }
}

/// Rounds a physical value to its signal's resolution so `0.01 * 4501` prints as `45.01`.
pub fn round_to_scale(value: f64, scale: f64) -> f64 {
    round_with(value, scale_factor(scale))
}

/// How a DBC message's signals are written, worked out once per message type: each signal's
/// encoded key and rounding factor (see [`scale_factor`]).
pub struct CanLayout {
    keys: Vec<Vec<u8>>,
    /// Per signal: rounding factor `10^decimals` and `decimals`, or None (no rounding).
    scales: Vec<Option<(f64, u32)>>,
}

impl CanLayout {
    pub fn new(spec: &MessageSpec) -> Self {
        Self {
            keys: spec
                .signals
                .iter()
                .map(|s| json::key_bytes(s.name))
                .collect(),
            scales: spec
                .signals
                .iter()
                .map(|s| scale_decimals(s.scale).map(|d| (10f64.powi(d as i32), d)))
                .collect(),
        }
    }

    /// Writes a `/can/<Message>` message of this type: `{"Signal": value, ...}`, each value
    /// rounded to its signal's resolution (as [`round_to_scale`]).
    pub fn encode(&self, out: &mut Vec<u8>, msg: &mb_rides::decode::DecodedMessage) {
        let mut o = Obj::new(out);
        for (i, s) in msg.signals.iter().enumerate() {
            match (self.keys.get(i), self.scales.get(i)) {
                (Some(key), Some(&Some((factor, decimals)))) => {
                    let out = o.raw_key(key);
                    // The rounded value is k / 10^decimals: written from k when it can be
                    // (`as` saturates, NaN becomes 0: scaled_decimal turns both down).
                    let k = (s.value * factor).round() as i64;
                    if !json::scaled_decimal(out, k, decimals) {
                        json::f64_value(out, round_with(s.value, Some(factor)));
                    }
                }
                (Some(key), Some(None)) => json::f64_value(o.raw_key(key), s.value),
                // A message of another type than the layout's: still correct, just slower.
                _ => json::f64_value(
                    o.raw_key(&json::key_bytes(s.spec.name)),
                    round_to_scale(s.value, s.spec.scale),
                ),
            }
        }
        o.end();
    }
}

fn xyz(o: &mut Obj<'_>, key: &str, v: [f64; 3]) {
    o.obj(key, |o| {
        o.f64("x", v[0]).f64("y", v[1]).f64("z", v[2]);
    });
}

/// Writes the message of a semantic sample; returns its topic.
pub fn encode_sample(out: &mut Vec<u8>, time_ns: u64, sample: &semantic::Sample) -> &'static str {
    use semantic::Sample as S;
    let mut o = Obj::new(out);
    let topic = match sample {
        S::Velocity(v) => {
            o.f64("set_kmh", v.set_kmh)
                .f64("measured_kmh", v.measured_kmh)
                .f64("rear_kmh", v.rear_kmh)
                .bool("front_valid", v.front_valid)
                .bool("rear_valid", v.rear_valid);
            VELOCITY
        }
        S::Throttle(t) => {
            o.opt_f64("grip_percent", t.grip_percent)
                .opt_f64("valve_command_percent", t.valve_command_percent)
                .opt_f64("valve_percent", t.valve_percent);
            THROTTLE
        }
        S::EcuState(s) => {
            o.str("mode", s.mode)
                .str("cruise", s.cruise)
                .u64("failsafe_class", u64::from(s.failsafe_class));
            let w = o.key("errors");
            w.push(b'[');
            for (i, id) in s.error_ids().enumerate() {
                if i > 0 {
                    w.push(b',');
                }
                w.extend_from_slice(itoa::Buffer::new().format(id).as_bytes());
            }
            w.push(b']');
            o.f64("cruise_set_kmh", s.cruise_set_kmh)
                .bool("tss_emulated", s.tss_emulated)
                .bool("ignition_relay_closed", s.ignition_relay_closed);
            ECU_STATE
        }
        S::EngineSpeed(e) => {
            o.f64("rpm", e.rpm);
            ENGINE_SPEED
        }
        S::Injection(i) => {
            o.f64("pulse_us", i.pulse_us)
                .opt_f64("fuel_ul", i.fuel_ul)
                .opt_f64("battery_v", i.battery_v);
            INJECTION
        }
        S::Ignition(i) => {
            o.f64("advance_deg", i.advance_deg)
                .opt_f64("dwell_us", i.dwell_us);
            IGNITION
        }
        S::CrankTooth(c) => {
            o.u64("tooth", u64::from(c.tooth))
                .u64("period_us", u64::from(c.period_us));
            CRANK_TOOTH
        }
        S::Imu(m) => {
            xyz(&mut o, "accel_mps2", m.accel_mps2);
            xyz(&mut o, "gyro_dps", m.gyro_dps);
            IMU_RAW
        }
        S::Attitude(a) => {
            // The caller also writes `/imu/euler` (encode_euler) for the same sample.
            let q = a.quaternion();
            o.time("timestamp", time_ns)
                .str("parent_frame_id", LEVEL_FRAME)
                .str("child_frame_id", VEHICLE_FRAME);
            xyz(&mut o, "translation", [0.0; 3]);
            o.obj("rotation", |r| {
                r.f64("x", q[0])
                    .f64("y", q[1])
                    .f64("z", q[2])
                    .f64("w", q[3]);
            });
            IMU_ATTITUDE
        }
        S::Battery(b) => {
            o.f64("volts", b.volts);
            BATTERY
        }
        S::RtcSync(s) => {
            o.i64("unix_us", s.unix_us).str("source", s.source);
            RTC_SYNC
        }
        S::Event(e) => {
            o.time("timestamp", time_ns)
                .u64("level", e.level as u64)
                .str("message", &e.message)
                .str("name", e.name)
                .str("file", e.file.as_deref().unwrap_or(""))
                .u64("line", 0);
            EVENTS
        }
    };
    o.end();
    topic
}

/// `/imu/euler` for an attitude sample.
pub fn encode_euler(out: &mut Vec<u8>, a: &semantic::Attitude) {
    let mut o = Obj::new(out);
    o.f64("roll_deg", a.roll_deg)
        .f64("pitch_deg", a.pitch_deg)
        .f64("long_accel_mps2", a.long_accel_mps2);
    o.end();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(out: &[u8]) -> Value {
        serde_json::from_slice(out)
            .unwrap_or_else(|e| panic!("invalid JSON {:?}: {e}", String::from_utf8_lossy(out)))
    }

    #[test]
    fn can_raw_writes_every_flag_combination() {
        for bits in 0..64u8 {
            let flag = |i: u8| bits & (1 << i) != 0;
            let mut frame = HostFrame {
                id: 0x123,
                extended: flag(0),
                rtr: flag(1),
                error: flag(2),
                fd: flag(3),
                brs: flag(4),
                esi: flag(5),
                len: 2,
                ..HostFrame::default()
            };
            frame.data[..2].copy_from_slice(&[0xAB, 0xCD]);
            let mut out = Vec::new();
            encode_can_raw(&mut out, &frame);
            let v = parse(&out);
            for (i, name) in CAN_RAW_FLAGS.iter().enumerate() {
                assert_eq!(v[*name], json!(flag(i as u8)), "{name} in {v}");
            }
            assert_eq!(v["id"], json!(0x123));
            let want = base64::engine::general_purpose::STANDARD.encode(frame.payload());
            assert_eq!(v["data"], json!(want));
            if bits == 0 {
                assert_eq!(want, "q80=");
            }
        }
    }

    #[test]
    fn can_layout_writes_every_dbc_signal_rounded_to_its_scale() {
        for spec in mb_rides::decode::messages() {
            let mut frame = HostFrame {
                id: u32::from(spec.id),
                len: 8,
                ..HostFrame::default()
            };
            // Varied bytes so that scaled signals get fractional values.
            for (i, b) in frame.data[..8].iter_mut().enumerate() {
                *b = 0x35u8.wrapping_mul(i as u8 + 3);
            }
            let Some(msg) = mb_rides::decode::decode(&frame) else {
                continue;
            };
            let mut out = Vec::new();
            CanLayout::new(spec).encode(&mut out, &msg);
            let v = parse(&out);
            let fields = v.as_object().map_or(0, |o| o.len());
            assert_eq!(fields, msg.signals.len(), "{}: {v}", spec.name);
            for s in &msg.signals {
                let want = round_to_scale(s.value, s.spec.scale);
                assert_eq!(
                    v[s.spec.name].as_f64(),
                    Some(want),
                    "{}.{}",
                    spec.name,
                    s.spec.name
                );
            }
        }
    }
}
