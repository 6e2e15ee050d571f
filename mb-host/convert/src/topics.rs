//! MCAP topics: names, message types, JSON schemas and message encoding.
//!
//! Every channel uses message encoding `json` and schema encoding `jsonschema`. Each fixed topic
//! is one Rust type in [`messages`]: serde writes its payload, schemars derives its JSON schema
//! ([`schema_of`]), and [`Message::encode`] writes the same bytes as serde (faster, for the
//! busy topics). Three topics use Foxglove's well-known schemas (named exactly `foxglove.Log`,
//! `foxglove.FrameTransform` and `foxglove.CompressedImage`, with the fields Foxglove's JSON
//! schema definitions give them); the
//! others are this project's own, named `mb.<Topic>`. `bytes` fields are base64 strings
//! (`contentEncoding: base64`), as Foxglove's JSON rules require. A `/can/<Message>` topic's
//! schema and payload both come from the DBC message's spec ([`CanLayout`]).
//!
//! The schemas are shaped for Foxglove's JSON-schema reader, which takes each field's type from
//! its `type` keyword: every property has one `type` (or a `oneOf` of numeric constants, for
//! enumerations), subschemas are inline (it resolves no `$ref`), and a field that may be
//! missing is left out of the message instead of being written as `null`.

use schemars::generate::{Contract, SchemaSettings};
use schemars::transform::{RecursiveTransform, Transform as _};
use schemars::Schema;
use serde::ser::SerializeMap as _;
use serde::{Serialize, Serializer};
use serde_json::{json, Value};

use mb_rides::decode::DecodedMessage;
use mb_rides::scooter_bus::meta::{MessageSpec, SignalSpec};
use mb_rides::semantic;
use mb_rides::HostFrame;

use crate::json::{self, Obj};

pub mod messages;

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
pub const HMI_DASHBOARD: &str = "/hmi/dashboard";

/// Frame ids of `/imu/attitude`.
pub const LEVEL_FRAME: &str = "level";
pub const VEHICLE_FRAME: &str = "scooter";
/// Frame id of `/hmi/dashboard`.
pub const DASHBOARD_FRAME: &str = "hmi";

/// The message type of a fixed topic: the one definition of its payload and its schema.
pub trait Message: Serialize + schemars::JsonSchema {
    /// The topic that carries it.
    const TOPIC: &'static str;
    /// The MCAP schema name, also the JSON schema's title.
    const SCHEMA_NAME: &'static str;

    /// Appends the JSON payload: the bytes serde_json writes for `self`. The busiest topics
    /// override it with a direct writer (the tests hold both byte-identical).
    fn encode(&self, out: &mut Vec<u8>) {
        serde_payload(out, self);
    }
}

/// Appends serde_json's encoding of `value` (writing into a `Vec` cannot fail, and no
/// `Serialize` impl of a message returns an error).
pub fn serde_payload<T: Serialize + ?Sized>(out: &mut Vec<u8>, value: &T) {
    let written = serde_json::to_writer(&mut *out, value);
    debug_assert!(written.is_ok(), "{written:?}");
}

/// A fixed topic: its name and its (schema name, JSON schema), by message type.
type FixedTopic = (&'static str, fn() -> (&'static str, Value));

const fn fixed<M: Message>() -> FixedTopic {
    (M::TOPIC, schema_of::<M>)
}

/// Every fixed topic.
const TOPICS: [FixedTopic; 15] = [
    fixed::<messages::CanRaw<'static>>(),
    fixed::<messages::Velocity>(),
    fixed::<messages::Throttle>(),
    fixed::<messages::EngineSpeed>(),
    fixed::<messages::Injection>(),
    fixed::<messages::Ignition>(),
    fixed::<messages::CrankTooth>(),
    fixed::<messages::ImuRaw>(),
    fixed::<messages::FrameTransform>(),
    fixed::<messages::ImuEuler>(),
    fixed::<messages::EcuState>(),
    fixed::<messages::Battery>(),
    fixed::<messages::RtcSync>(),
    fixed::<messages::Log<'static>>(),
    fixed::<messages::CompressedImage<'static>>(),
];

/// Every fixed topic's name.
pub const FIXED: [&str; TOPICS.len()] = {
    let mut names = [""; TOPICS.len()];
    let mut i = 0;
    while i < TOPICS.len() {
        names[i] = TOPICS[i].0;
        i += 1;
    }
    names
};

/// (schema name, JSON schema) of a fixed topic.
pub fn schema(topic: &str) -> Option<(&'static str, Value)> {
    TOPICS
        .iter()
        .find(|(name, _)| *name == topic)
        .map(|(_, schema)| schema())
}

/// (schema name, JSON schema) of a message type: schemars' schema of the type, then the steps
/// below, which make it the schema Foxglove reads.
pub fn schema_of<M: Message>() -> (&'static str, Value) {
    let mut schema = derived::<M>();
    name_root(&mut schema, M::SCHEMA_NAME);
    RecursiveTransform(|s: &mut Schema| {
        drop_storage_format(s);
        absent_not_null(s);
    })
    .transform(&mut schema);
    if is_well_known(M::SCHEMA_NAME) {
        well_known_shape(&mut schema);
    }
    (M::SCHEMA_NAME, schema.to_value())
}

/// schemars' schema of what serde writes for `M` (a `skip_serializing_if` field is not
/// required), JSON Schema 2020-12, every subschema inline.
fn derived<M: schemars::JsonSchema>() -> Schema {
    let mut settings = SchemaSettings::draft2020_12();
    settings.inline_subschemas = true;
    settings.contract = Contract::Serialize;
    settings.into_generator().into_root_schema_for::<M>()
}

/// The root's title is the MCAP schema name.
fn name_root(schema: &mut Schema, name: &str) {
    schema.insert("title".into(), name.into());
}

/// Drops the `format` schemars gives numbers (`double`, `uint8`, ...): it names the Rust
/// storage type, not a property of the message; bounds that matter are `minimum`/`maximum`.
fn drop_storage_format(schema: &mut Schema) {
    let numeric = matches!(
        schema.get("type").and_then(Value::as_str),
        Some("number" | "integer")
    );
    if numeric {
        schema.remove("format");
    }
}

/// An optional property (one serde skips when it is None) has its value's type alone: it is
/// absent rather than `null`, and Foxglove's reader takes no type lists.
fn absent_not_null(schema: &mut Schema) {
    let required: Vec<String> = schema
        .get("required")
        .and_then(Value::as_array)
        .map(|r| {
            r.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let Some(properties) = schema.get_mut("properties").and_then(Value::as_object_mut) else {
        return;
    };
    for (name, property) in properties.iter_mut() {
        if required.contains(name) {
            continue;
        }
        let Some(types) = property.get_mut("type") else {
            continue;
        };
        if let Value::Array(list) = types {
            list.retain(|t| t != "null");
            if let [single] = list.as_slice() {
                *types = single.clone();
            }
        }
    }
}

/// Foxglove's well-known schemas are those named `foxglove.*`.
fn is_well_known(name: &str) -> bool {
    name.starts_with("foxglove.")
}

/// The shape of Foxglove's own definitions: no `$schema`, no `required` lists.
fn well_known_shape(schema: &mut Schema) {
    schema.remove("$schema");
    RecursiveTransform(|s: &mut Schema| {
        s.remove("required");
    })
    .transform(schema);
}

/// Topic of a semantic sample (the one [`encode_sample`] writes).
pub fn sample_topic(sample: &semantic::Sample) -> &'static str {
    struct Topic;
    impl WithMessage for Topic {
        type Out = &'static str;
        fn with<M: Message>(self, _: &M) -> &'static str {
            M::TOPIC
        }
    }
    with_message(0, sample, Topic)
}

/// Writes the message of a semantic sample; returns its topic.
pub fn encode_sample(out: &mut Vec<u8>, time_ns: u64, sample: &semantic::Sample) -> &'static str {
    struct Encode<'o>(&'o mut Vec<u8>);
    impl WithMessage for Encode<'_> {
        type Out = &'static str;
        fn with<M: Message>(self, message: &M) -> &'static str {
            message.encode(self.0);
            M::TOPIC
        }
    }
    with_message(time_ns, sample, Encode(out))
}

/// `/imu/euler` for an attitude sample (the caller writes it beside the sample's
/// `/imu/attitude`).
pub fn encode_euler(out: &mut Vec<u8>, a: &semantic::Attitude) {
    messages::ImuEuler::from(a).encode(out);
}

/// Writes a `/can/raw` message.
pub fn encode_can_raw(out: &mut Vec<u8>, frame: &HostFrame) {
    messages::CanRaw::from(frame).encode(out);
}

/// What to do with the message of a sample, whatever its type.
pub trait WithMessage {
    type Out;
    fn with<M: Message>(self, message: &M) -> Self::Out;
}

/// Calls `f` with the message of a semantic sample at `time_ns`: the one place that says which
/// message type a sample becomes.
pub fn with_message<F: WithMessage>(time_ns: u64, sample: &semantic::Sample, f: F) -> F::Out {
    use messages as m;
    use semantic::Sample as S;
    match sample {
        S::Velocity(v) => f.with(&m::Velocity::from(v)),
        S::Throttle(t) => f.with(&m::Throttle::from(t)),
        S::EcuState(s) => f.with(&m::EcuState::from(s)),
        S::EngineSpeed(e) => f.with(&m::EngineSpeed::from(e)),
        S::Injection(i) => f.with(&m::Injection::from(i)),
        S::Ignition(i) => f.with(&m::Ignition::from(i)),
        S::CrankTooth(c) => f.with(&m::CrankTooth::from(c)),
        S::Imu(i) => f.with(&m::ImuRaw::from(i)),
        S::Attitude(a) => f.with(&m::FrameTransform::of(time_ns, a)),
        S::Battery(b) => f.with(&m::Battery::from(b)),
        S::RtcSync(s) => f.with(&m::RtcSync::from(s)),
        S::Event(e) => f.with(&m::Log::of(time_ns, e)),
    }
}

/// Topic of a decoded DBC message.
pub fn can_message_topic(spec: &MessageSpec) -> String {
    format!("/can/{}", spec.name)
}

/// (schema name, JSON schema) of a decoded DBC message: one number per signal, in physical
/// units, every signal required; the same envelope as the derived `mb.*` schemas.
pub fn can_message_schema(spec: &MessageSpec) -> (String, Value) {
    let name = format!("scooter.{}", spec.name);
    let properties: serde_json::Map<String, Value> = spec
        .signals
        .iter()
        .map(|s| {
            let schema = json!({"type": "number", "description": signal_description(s)});
            (s.name.to_string(), schema)
        })
        .collect();
    let required: Vec<&str> = spec.signals.iter().map(|s| s.name).collect();
    let schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "description": format!("DBC message {} (0x{:03X})", spec.name, spec.id),
        "type": "object",
        "properties": properties,
        "required": required
    });
    (name, schema)
}

/// `Name [unit] (value=label, ...)`.
fn signal_description(s: &SignalSpec) -> String {
    let mut description = if s.unit.is_empty() {
        s.name.to_string()
    } else {
        format!("{} [{}]", s.name, s.unit)
    };
    if !s.choices.is_empty() {
        let names: Vec<String> = s.choices.iter().map(|(v, n)| format!("{v}={n}")).collect();
        description.push_str(&format!(" ({})", names.join(", ")));
    }
    description
}

/// A `/can/<Message>` payload as serde writes it: `{"Signal": value, ...}`, each value rounded
/// to its signal's resolution ([`round_to_scale`]). [`CanLayout::encode`] writes the same bytes.
pub struct CanSignals<'a>(pub &'a DecodedMessage);

impl Serialize for CanSignals<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        for s in self.0.signals.iter() {
            map.serialize_entry(s.spec.name, &round_to_scale(s.value, s.spec.scale))?;
        }
        map.end()
    }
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

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::sync::OnceLock;

    use base64::Engine as _;
    use proptest::prelude::*;
    use proptest::strategy::ValueTree as _;

    use super::*;
    use mb_rides::semantic::{Level, Sample};

    fn parse(out: &[u8]) -> Value {
        serde_json::from_slice(out)
            .unwrap_or_else(|e| panic!("invalid JSON {:?}: {e}", String::from_utf8_lossy(out)))
    }

    /// A validator per fixed topic, from its derived schema.
    fn validator(topic: &str) -> &'static jsonschema::Validator {
        static VALIDATORS: OnceLock<HashMap<&'static str, jsonschema::Validator>> = OnceLock::new();
        let all = VALIDATORS.get_or_init(|| {
            FIXED
                .iter()
                .map(|&t| {
                    let (_, doc) = schema(t).unwrap();
                    (t, jsonschema::draft202012::new(&doc).unwrap())
                })
                .collect()
        });
        &all[topic]
    }

    /// Every key of `payload` (nested objects too) is a property of `schema`.
    fn keys_declared(payload: &Value, schema: &Value, path: &str) -> Result<(), String> {
        let Some(object) = payload.as_object() else {
            return Ok(());
        };
        for (key, value) in object {
            let property = &schema["properties"][key];
            if property.is_null() {
                return Err(format!("{path}.{key} is not in the schema"));
            }
            keys_declared(value, property, &format!("{path}.{key}"))?;
        }
        Ok(())
    }

    /// A `null` anywhere: what serde_json writes for a non-finite number.
    fn has_null(value: &Value) -> bool {
        match value {
            Value::Null => true,
            Value::Array(a) => a.iter().any(has_null),
            Value::Object(o) => o.values().any(has_null),
            _ => false,
        }
    }

    /// `payload` is valid for its schema and declares no key the schema lacks.
    fn conforms(
        validator: &jsonschema::Validator,
        schema: &Value,
        payload: &[u8],
    ) -> Result<(), String> {
        let value = parse(payload);
        if let Some(e) = validator.iter_errors(&value).next() {
            return Err(format!("{value}: {e}"));
        }
        keys_declared(&value, schema, "")
    }

    /// Checks one message: the direct writer writes serde_json's bytes, and, when every number
    /// in it is finite, the payload conforms to the topic's derived schema.
    struct Check;

    impl WithMessage for Check {
        type Out = Result<&'static str, TestCaseError>;
        fn with<M: Message>(self, message: &M) -> Self::Out {
            let mut fast = Vec::new();
            message.encode(&mut fast);
            let serde = serde_json::to_vec(message).unwrap();
            prop_assert_eq!(
                String::from_utf8_lossy(&fast),
                String::from_utf8_lossy(&serde),
                "{}",
                M::TOPIC
            );
            let value = parse(&serde);
            if !has_null(&value) {
                let (_, doc) = schema(M::TOPIC).unwrap();
                conforms(validator(M::TOPIC), &doc, &serde)
                    .map_err(|e| TestCaseError::fail(format!("{}: {e}", M::TOPIC)))?;
            }
            Ok(M::TOPIC)
        }
    }

    /// Finite numbers and edge values most of the time, non-finite ones sometimes.
    fn number() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
            2 => prop::sample::select(vec![
                0.0, -0.0, 1.0, 45.01, 0.1 + 0.2, 1e21, 1e-7, -123456.789, f64::MAX,
                f64::MIN_POSITIVE, 5e-324, 1e15, 1e16,
            ]),
            1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
        ]
    }

    fn opt_number() -> impl Strategy<Value = Option<f64>> {
        prop::option::of(number())
    }

    fn text() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<String>(),
            Just(String::new()),
            Just("quote \" backslash \\ ctl \u{1}\u{1f}\n\r\t\u{8}\u{c} é ✓ \u{7f}".to_string()),
        ]
    }

    fn label() -> impl Strategy<Value = &'static str> {
        prop::sample::select(vec![
            "Original",
            "VelocityControl",
            "Off",
            "",
            "with \"quote\"",
        ])
    }

    fn sample() -> impl Strategy<Value = Sample> {
        use semantic as s;
        let level = prop::sample::select(vec![
            Level::Debug,
            Level::Info,
            Level::Warning,
            Level::Error,
            Level::Fatal,
        ]);
        prop_oneof![
            (number(), number(), number(), any::<bool>(), any::<bool>()).prop_map(
                |(set_kmh, measured_kmh, rear_kmh, front_valid, rear_valid)| {
                    Sample::Velocity(s::Velocity {
                        set_kmh,
                        measured_kmh,
                        rear_kmh,
                        front_valid,
                        rear_valid,
                    })
                }
            ),
            (opt_number(), opt_number(), opt_number()).prop_map(|(g, c, v)| {
                Sample::Throttle(s::Throttle {
                    grip_percent: g,
                    valve_command_percent: c,
                    valve_percent: v,
                })
            }),
            (
                label(),
                label(),
                0..=7u8,
                0..64u8,
                number(),
                any::<bool>(),
                any::<bool>()
            )
                .prop_map(
                    |(mode, cruise, failsafe_class, errors_mask, kmh, tss, relay)| {
                        Sample::EcuState(s::EcuState {
                            mode,
                            cruise,
                            failsafe_class,
                            errors_mask,
                            cruise_set_kmh: kmh,
                            tss_emulated: tss,
                            ignition_relay_closed: relay,
                        })
                    }
                ),
            number().prop_map(|rpm| Sample::EngineSpeed(s::EngineSpeed { rpm })),
            (number(), opt_number(), opt_number()).prop_map(|(pulse_us, battery_v, fuel_ul)| {
                Sample::Injection(s::Injection {
                    pulse_us,
                    battery_v,
                    fuel_ul,
                })
            }),
            (number(), opt_number()).prop_map(|(advance_deg, dwell_us)| {
                Sample::Ignition(s::Ignition {
                    advance_deg,
                    dwell_us,
                })
            }),
            (any::<u8>(), any::<u32>()).prop_map(|(tooth, period_us)| {
                Sample::CrankTooth(s::CrankTooth { tooth, period_us })
            }),
            (
                prop::array::uniform3(number()),
                prop::array::uniform3(number())
            )
                .prop_map(|(accel_mps2, gyro_dps)| Sample::Imu(s::Imu {
                    accel_mps2,
                    gyro_dps
                })),
            (number(), number(), number()).prop_map(|(roll_deg, pitch_deg, long_accel_mps2)| {
                Sample::Attitude(s::Attitude {
                    roll_deg,
                    pitch_deg,
                    long_accel_mps2,
                })
            }),
            number().prop_map(|volts| Sample::Battery(s::Battery { volts })),
            (
                any::<i64>(),
                prop::sample::select(vec!["box_rtc", "gnss", "host", "unknown"])
            )
                .prop_map(|(unix_us, source)| Sample::RtcSync(s::RtcSync { unix_us, source })),
            (
                level,
                prop::sample::select(vec!["recording_start", "bad_block", "failsafe"]),
                text(),
                prop::option::of(text())
            )
                .prop_map(|(level, name, message, file)| {
                    Sample::Event(s::Event {
                        level,
                        name,
                        message,
                        file,
                    })
                }),
        ]
    }

    fn can_frame() -> impl Strategy<Value = HostFrame> {
        (
            0..=0x1FFF_FFFFu32,
            prop::array::uniform6(any::<bool>()),
            0..=64u8,
            prop::option::of(9..=15u8),
            prop::array::uniform32(any::<u8>()),
            prop::option::of(any::<bool>()),
            "[a-z0-9\"\\\\ ]{0,15}",
        )
            .prop_map(|(id, f, len, raw_dlc, bytes, direction, interface)| {
                let mut frame = HostFrame {
                    id,
                    extended: f[0],
                    rtr: f[1],
                    error: f[2],
                    fd: f[3],
                    brs: f[4],
                    esi: f[5],
                    len,
                    raw_dlc,
                    direction: direction.map(|rx| {
                        if rx {
                            mb_rides::Direction::Rx
                        } else {
                            mb_rides::Direction::Tx
                        }
                    }),
                    interface: mb_rides::frame::Interface::new(&interface).unwrap_or_default(),
                    ..HostFrame::default()
                };
                for (i, b) in frame.data.iter_mut().enumerate() {
                    *b = bytes[i % 32].wrapping_add(i as u8);
                }
                frame
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn every_sample_message_is_what_serde_writes_and_conforms(
            t in any::<u64>(),
            sample in sample(),
        ) {
            let topic = with_message(t, &sample, Check)?;
            prop_assert_eq!(topic, sample_topic(&sample));
            if let Sample::Attitude(a) = &sample {
                Check.with(&messages::ImuEuler::from(a))?;
            }
        }

        #[test]
        fn can_raw_is_what_serde_writes_and_conforms(frame in can_frame()) {
            Check.with(&messages::CanRaw::from(&frame))?;
        }

        #[test]
        fn can_messages_are_what_serde_writes_and_conform(
            which in any::<prop::sample::Index>(),
            data in prop::array::uniform8(any::<u8>()),
        ) {
            let specs: Vec<_> = mb_rides::decode::messages().collect();
            let spec = specs[which.index(specs.len())];
            let frame = HostFrame::classic(u32::from(spec.id), false, &data);
            let msg = mb_rides::decode::decode(&frame).unwrap();
            let mut fast = Vec::new();
            CanLayout::new(spec).encode(&mut fast, &msg);
            let serde = serde_json::to_vec(&CanSignals(&msg)).unwrap();
            prop_assert_eq!(String::from_utf8_lossy(&fast), String::from_utf8_lossy(&serde));
            let (_, doc) = can_message_schema(spec);
            let validator = jsonschema::draft202012::new(&doc).unwrap();
            conforms(&validator, &doc, &serde).map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn every_fixed_topic_has_a_sample_or_frame_that_writes_it() {
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        // Topics written outside the sample path (the dashboard by its renderer, tested in
        // dashboard.rs).
        let mut seen: Vec<&str> = vec![CAN_RAW, IMU_EULER, HMI_DASHBOARD];
        for _ in 0..2000 {
            let s = sample().new_tree(&mut runner).unwrap().current();
            seen.push(sample_topic(&s));
        }
        for topic in FIXED {
            assert!(seen.contains(&topic), "{topic}");
        }
    }

    /// What Foxglove's JSON-schema reader accepts (it builds the field list of every topic from
    /// the schema and drops a topic whose schema it cannot read): an object with properties,
    /// each with one `type` it knows (base64 strings outside arrays only) or a `oneOf` of
    /// numeric constants.
    fn foxglove_reads(schema: &Value, path: &str) -> Result<(), String> {
        if schema["type"] != "object" {
            return Err(format!("{path}: type {} is not \"object\"", schema["type"]));
        }
        let properties = schema["properties"]
            .as_object()
            .ok_or(format!("{path}: no properties"))?;
        for (name, field) in properties {
            let path = format!("{path}.{name}");
            if let Some(alternatives) = field["oneOf"].as_array() {
                if alternatives.iter().all(|a| a["const"].is_number()) {
                    continue;
                }
                return Err(format!("{path}: oneOf of non-numbers"));
            }
            match field["type"].as_str() {
                Some("boolean" | "number" | "integer") => {}
                Some("string") => match field.get("contentEncoding") {
                    None => {}
                    Some(e) if e == "base64" => {}
                    Some(e) => return Err(format!("{path}: contentEncoding {e}")),
                },
                Some("object") => foxglove_reads(field, &path)?,
                Some("array") => match field["items"]["type"].as_str() {
                    Some("boolean" | "number" | "integer") => {}
                    Some("string") if field["items"].get("contentEncoding").is_none() => {}
                    Some("object") => foxglove_reads(&field["items"], &path)?,
                    _ => return Err(format!("{path}: items {}", field["items"])),
                },
                _ => return Err(format!("{path}: type {}", field["type"])),
            }
        }
        Ok(())
    }

    #[test]
    fn foxglove_reads_every_schema() {
        for topic in FIXED {
            let (name, doc) = schema(topic).unwrap();
            foxglove_reads(&doc, name).unwrap();
            assert_eq!(doc["title"], name, "{topic}");
        }
        for spec in mb_rides::decode::messages() {
            let (name, doc) = can_message_schema(spec);
            foxglove_reads(&doc, &name).unwrap();
        }
    }

    #[test]
    fn schema_names_are_stable() {
        let names: Vec<(&str, &str)> = FIXED.iter().map(|&t| (t, schema(t).unwrap().0)).collect();
        assert_eq!(
            names,
            [
                (CAN_RAW, "mb.CanFrame"),
                (VELOCITY, "mb.Velocity"),
                (THROTTLE, "mb.Throttle"),
                (ENGINE_SPEED, "mb.EngineSpeed"),
                (INJECTION, "mb.Injection"),
                (IGNITION, "mb.Ignition"),
                (CRANK_TOOTH, "mb.CrankTooth"),
                (IMU_RAW, "mb.Imu"),
                (IMU_ATTITUDE, "foxglove.FrameTransform"),
                (IMU_EULER, "mb.Attitude"),
                (ECU_STATE, "mb.EcuState"),
                (BATTERY, "mb.Battery"),
                (RTC_SYNC, "mb.RtcSync"),
                (EVENTS, "foxglove.Log"),
                (HMI_DASHBOARD, "foxglove.CompressedImage"),
            ]
        );
        assert!(schema("/no/such/topic").is_none());
    }

    #[test]
    fn dashboard_image_has_foxgloves_compressed_image_fields() {
        let (_, doc) = schema(HMI_DASHBOARD).unwrap();
        let properties = doc["properties"].as_object().unwrap();
        let mut fields: Vec<&str> = properties.keys().map(String::as_str).collect();
        fields.sort_unstable();
        assert_eq!(fields, ["data", "format", "frame_id", "timestamp"]);
        assert_eq!(properties["data"]["contentEncoding"], "base64");
        assert_eq!(properties["timestamp"]["title"], "time");
        let mut payload = Vec::new();
        let image = messages::CompressedImage::dashboard(1_500_000_000, b"\x89PNG");
        image.encode(&mut payload);
        let v: Value = serde_json::from_slice(&payload).unwrap();
        assert_eq!(
            v,
            json!({"timestamp": {"sec": 1, "nsec": 500_000_000}, "frame_id": "hmi",
                   "data": "iVBORw==", "format": "png"})
        );
    }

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

    /// The two well-known schemas are Foxglove's definitions, keyword for keyword.
    #[test]
    fn well_known_schemas_are_foxgloves_definitions() {
        let number = json!({"type": "number"});
        assert_eq!(
            schema(IMU_ATTITUDE).unwrap().1,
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
                        "properties": {"x": number, "y": number, "z": number}
                    },
                    "rotation": {
                        "title": "foxglove.Quaternion",
                        "description": "Rotation component of the transform",
                        "type": "object",
                        "properties": {"x": number, "y": number, "z": number, "w": number}
                    }
                }
            })
        );
        assert_eq!(
            schema(EVENTS).unwrap().1,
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
            })
        );
    }

    /// An `mb.*` schema: JSON Schema 2020-12, every property described, and required unless
    /// the message leaves it out when unknown.
    #[test]
    fn own_schemas_describe_every_field() {
        for topic in FIXED {
            let (name, doc) = schema(topic).unwrap();
            if is_well_known(name) {
                continue;
            }
            assert_eq!(
                doc["$schema"],
                "https://json-schema.org/draft/2020-12/schema"
            );
            assert!(doc["description"].is_string(), "{name}");
            let properties = doc["properties"].as_object().unwrap();
            for (field, property) in properties {
                assert!(property["description"].is_string(), "{name}.{field}");
            }
            let none = Vec::new();
            let required = doc["required"].as_array().unwrap_or(&none);
            let optional: Vec<&String> = properties
                .keys()
                .filter(|k| !required.contains(&Value::from(k.as_str())))
                .collect();
            let want: &[&str] = match topic {
                THROTTLE => &["grip_percent", "valve_command_percent", "valve_percent"],
                INJECTION => &["battery_v", "fuel_ul"],
                IGNITION => &["dwell_us"],
                _ => &[],
            };
            assert_eq!(optional, want, "{name}");
        }
        let (_, doc) = schema(CAN_RAW).unwrap();
        assert_eq!(doc["properties"]["data"]["contentEncoding"], "base64");
        assert_eq!(
            doc["properties"]["direction"]["enum"],
            json!(["rx", "tx", "unknown"])
        );
        assert_eq!(doc["properties"]["id"]["maximum"], 536_870_911);
    }

    /// Every path the Foxglove layout plots is a field of its topic's schema.
    #[test]
    fn layout_paths_are_schema_fields() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../foxglove-layout.json");
        let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut checked = 0;
        for (panel, config) in layout["configById"].as_object().unwrap() {
            for p in config["paths"].as_array().into_iter().flatten() {
                let value = p["value"].as_str().unwrap();
                let (topic, field) = value.split_once('.').unwrap();
                let (_, doc) = schema(topic).unwrap_or_else(|| panic!("{panel}: {topic}"));
                assert!(
                    doc["properties"][field].is_object(),
                    "{panel}: {topic} has no field {field}"
                );
                checked += 1;
            }
            if let Some(topic) = config["topicToRender"].as_str() {
                assert!(FIXED.contains(&topic), "{panel}: {topic}");
            }
        }
        assert!(checked >= 12, "{checked}");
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
            let names = ["extended", "rtr", "error", "fd", "brs", "esi"];
            for (i, name) in names.iter().enumerate() {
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
