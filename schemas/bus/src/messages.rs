//! One struct per DBC message, with physical-unit fields.
//!
//! Field types follow one rule: quantities with a unit and a fractional scale are `f32` in
//! that unit (the suffix names it); counts, times in whole units and ids are integers;
//! value tables are enums; 1-bit flags are `bool`. Encoding rounds to the nearest step and
//! saturates to the DBC range; decoding rejects wrong length, bad checksum, out-of-range
//! values and values missing from a value table.

use crate::enums::*;
use crate::meta::{MessageSpec, Node, SignalSpec};
use crate::{e2e, BusMessage, DecodeError, Frame};

/// Byte 0 of every E2E-protected message.
pub const CRC: SignalSpec = SignalSpec::unsigned("Crc", 0, 8, 1.0, 0.0, 255.0, "");
/// Bits 8..12 of every E2E-protected message.
pub const COUNTER: SignalSpec = SignalSpec::unsigned("Counter", 8, 4, 1.0, 0.0, 15.0, "");

const fn flag(
    name: &'static str,
    start: u8,
    choices: &'static [(u32, &'static str)],
) -> SignalSpec {
    SignalSpec::enumerated(name, start, 1, choices)
}

/// How a field's type is packed into and read back from its signal: the rounding, saturation
/// and range rules of the typed codec, once per type. Each message's `encode`/`decode` (made
/// by [`codec!`]) is this, field by field, in the order its struct lists them.
trait Field: Sized {
    /// Writes the value into `data`, rounded to the nearest step and saturated to the signal's
    /// range (NaN -> minimum).
    fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]);

    /// Reads the value, rejecting raw values outside the range or the value table.
    fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError>;
}

/// Writes a raw value saturated to the signal's range.
fn insert_saturated(signal: &SignalSpec, data: &mut [u8; 8], raw: i64) {
    signal.insert_raw(data, raw.clamp(signal.raw_min(), signal.raw_max()));
}

impl Field for f32 {
    fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]) {
        signal.insert_physical(data, f64::from(*self));
    }

    fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError> {
        Ok(signal.to_physical(frame.raw(signal)?) as f32)
    }
}

impl Field for bool {
    fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]) {
        insert_saturated(signal, data, i64::from(*self));
    }

    fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError> {
        Ok(frame.raw(signal)? != 0)
    }
}

/// Counts, whole units and ids.
macro_rules! integer_fields {
    ($($t:ty),+) => {$(
        impl Field for $t {
            fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]) {
                insert_saturated(signal, data, i64::from(*self));
            }

            fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError> {
                let raw = frame.raw(signal)?;
                <$t>::try_from(raw).map_err(|_| frame.out_of_range(signal, raw))
            }
        }
    )+};
}

integer_fields!(u8, u16, u32);

/// Value tables: written as their raw value, read through `from_raw` (a raw value missing
/// from the table is `InvalidEnum`).
macro_rules! enum_fields {
    ($($t:ident),+ $(,)?) => {$(
        impl Field for $t {
            fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]) {
                insert_saturated(signal, data, i64::from(self.raw()));
            }

            fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError> {
                frame.choice(signal, $t::from_raw)
            }
        }
    )+};
}

enum_fields!(
    TvaRequest,
    TpsStatus,
    TvaStatus,
    TvaError,
    DrivingMode,
    TssSource,
    IgnitionRelay,
    FailSafeClass,
    CruiseState,
    DrivingModeRequest,
    CruiseRequest,
    RecordingRequest,
    NodeState,
    RecordingState,
    CardState,
);

impl Field for ActiveErrors {
    fn write(&self, signal: &SignalSpec, data: &mut [u8; 8]) {
        insert_saturated(signal, data, i64::from(self.bits()));
    }

    fn read(signal: &SignalSpec, frame: &Reader) -> Result<Self, DecodeError> {
        let bits = u8::read(signal, frame)?;
        ActiveErrors::from_bits(bits).ok_or_else(|| frame.out_of_range(signal, i64::from(bits)))
    }
}

/// A received payload, its length and (if protected) checksum checked, plus the message name
/// for errors.
struct Reader {
    name: &'static str,
    data: [u8; 8],
}

impl Reader {
    fn new(spec: &'static MessageSpec, data: &[u8]) -> Result<Self, DecodeError> {
        let data = crate::payload(spec, data)?;
        if spec.e2e {
            let frame = data.get(..usize::from(spec.len)).unwrap_or(&data);
            let expected = e2e::checksum(spec.id, frame);
            if data[0] != expected {
                return Err(DecodeError::Checksum {
                    message: spec.name,
                    expected,
                    actual: data[0],
                });
            }
        }
        Ok(Self {
            name: spec.name,
            data,
        })
    }

    /// Raw value of `signal`, checked against its range.
    fn raw(&self, signal: &SignalSpec) -> Result<i64, DecodeError> {
        signal.checked_raw(self.name, &self.data)
    }

    fn choice<E>(
        &self,
        signal: &SignalSpec,
        from_raw: fn(i64) -> Option<E>,
    ) -> Result<E, DecodeError> {
        let raw = signal.raw(&self.data);
        from_raw(raw).ok_or(DecodeError::InvalidEnum {
            message: self.name,
            signal: signal.name,
            raw,
        })
    }

    fn out_of_range(&self, signal: &SignalSpec, raw: i64) -> DecodeError {
        DecodeError::OutOfRange {
            message: self.name,
            signal: signal.name,
            raw,
        }
    }

    fn counter(&self) -> u8 {
        e2e::counter(&self.data)
    }
}

/// The frame of `spec` with payload `data`; a protected message's checksum is filled in here,
/// over the finished payload (counter included).
fn finish(spec: &MessageSpec, mut data: [u8; 8]) -> Frame {
    if spec.e2e {
        if let Some(payload) = data.get_mut(..usize::from(spec.len)) {
            e2e::fill_checksum(spec.id, payload);
        }
    }
    Frame {
        id: spec.id,
        len: spec.len,
        data,
    }
}

/// The typed codec of one message: `SPEC`, `ID`, `encode`, `decode` and the [`BusMessage`]
/// impl, from the list of the struct's fields and their signals (constants of the module
/// `$signals`), each packed through [`Field`].
///
/// `protected` messages (DBC `E2EProtected`, checked at compile time) also have a `counter`
/// field: `encode` writes it after the fields and then the CRC; `decode` checks the CRC first.
macro_rules! codec {
    (protected $ty:ident: $spec:ident, $signals:ident { $($field:ident: $signal:ident),+ $(,)? }) => {
        const _: () = assert!($spec.e2e, concat!(stringify!($spec), " is not E2E-protected"));
        codec!(@impl $ty, $spec, $signals, [counter] { $($field: $signal),+ });
    };
    (plain $ty:ident: $spec:ident, $signals:ident { $($field:ident: $signal:ident),+ $(,)? }) => {
        const _: () = assert!(!$spec.e2e, concat!(stringify!($spec), " is E2E-protected"));
        codec!(@impl $ty, $spec, $signals, [] { $($field: $signal),+ });
    };
    (@impl $ty:ident, $spec:ident, $signals:ident, [$($counter:ident)?] {
        $($field:ident: $signal:ident),+
    }) => {
        impl $ty {
            /// This message's DBC description.
            pub const SPEC: &'static MessageSpec = &$spec;
            pub const ID: u16 = $spec.id;

            /// Encodes to a frame (values rounded and saturated to the DBC ranges).
            pub fn encode(&self) -> Frame {
                use $signals::*;
                let mut data = [0u8; 8];
                $(Field::write(&self.$field, &$signal, &mut data);)+
                $(e2e::set_counter(&mut data, self.$counter);)?
                finish(&$spec, data)
            }

            /// Decodes a payload, checking length, checksum (if protected) and ranges.
            pub fn decode(data: &[u8]) -> Result<Self, DecodeError> {
                use $signals::*;
                let frame = Reader::new(&$spec, data)?;
                Ok(Self {
                    $($counter: frame.counter(),)?
                    $($field: Field::read(&$signal, &frame)?,)+
                })
            }
        }

        impl BusMessage for $ty {
            const SPEC: &'static MessageSpec = &$spec;
            fn encode(&self) -> Frame {
                $ty::encode(self)
            }
            fn decode(data: &[u8]) -> Result<Self, DecodeError> {
                $ty::decode(data)
            }
        }
    };
}

// ---------------------------------------------------------------- TVA_Command 0x101

pub mod tva_command {
    use super::*;
    pub const REQUEST: SignalSpec = SignalSpec::enumerated("Request", 12, 2, TvaRequest::CHOICES);
    pub const POSITION: SignalSpec =
        SignalSpec::unsigned("Position", 16, 16, 0.01, 0.0, 100.0, "%");
}

pub static TVA_COMMAND: MessageSpec = MessageSpec {
    name: "TVA_Command",
    id: 0x101,
    len: 8,
    sender: Node::Mecu,
    receivers: &[Node::Tva, Node::Mb],
    cycle_time_ms: Some(20),
    rx_timeout_ms: Some(100),
    e2e: true,
    signals: &[CRC, COUNTER, tva_command::REQUEST, tva_command::POSITION],
};

/// Throttle-valve position command (MECU -> TVA), every control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TvaCommand {
    pub counter: u8,
    pub request: TvaRequest,
    /// Commanded opening, 0 = idle stop .. 100 = wide open.
    pub position_pct: f32,
}

codec! {
    protected TvaCommand: TVA_COMMAND, tva_command {
        request: REQUEST,
        position_pct: POSITION,
    }
}

// ---------------------------------------------------------------- TPS_Position 0x102

pub mod tps_position {
    use super::*;
    pub const STATUS: SignalSpec = SignalSpec::enumerated("Status", 12, 3, TpsStatus::CHOICES);
    pub const CALIBRATION_REQUIRED: SignalSpec = flag("CalibrationRequired", 15, NO_YES);
    pub const GRIP_POSITION: SignalSpec =
        SignalSpec::unsigned("GripPosition", 16, 16, 0.01, 0.0, 100.0, "%");
    pub const CHANNEL_A: SignalSpec =
        SignalSpec::signed("ChannelA", 32, 16, 0.01, -50.0, 150.0, "%");
    pub const CHANNEL_B: SignalSpec =
        SignalSpec::signed("ChannelB", 48, 16, 0.01, -50.0, 150.0, "%");
}

pub static TPS_POSITION: MessageSpec = MessageSpec {
    name: "TPS_Position",
    id: 0x102,
    len: 8,
    sender: Node::Tps,
    receivers: &[Node::Mecu, Node::Mb],
    cycle_time_ms: Some(10),
    rx_timeout_ms: Some(50),
    e2e: true,
    signals: &[
        CRC,
        COUNTER,
        tps_position::STATUS,
        tps_position::CALIBRATION_REQUIRED,
        tps_position::GRIP_POSITION,
        tps_position::CHANNEL_A,
        tps_position::CHANNEL_B,
    ],
};

/// Throttle-grip position after the TPS's two-channel plausibility check (TPS -> MECU).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TpsPosition {
    pub counter: u8,
    pub status: TpsStatus,
    /// Fail-safe ID 1.
    pub calibration_required: bool,
    /// Plausibility-checked grip, 0 = released .. 100 = fully open; valid when `status` is Ok.
    pub grip_position_pct: f32,
    /// Raw calibrated grip of AMR channel A (-50..150).
    pub channel_a_pct: f32,
    /// Raw calibrated grip of AMR channel B (-50..150).
    pub channel_b_pct: f32,
}

codec! {
    protected TpsPosition: TPS_POSITION, tps_position {
        status: STATUS,
        calibration_required: CALIBRATION_REQUIRED,
        grip_position_pct: GRIP_POSITION,
        channel_a_pct: CHANNEL_A,
        channel_b_pct: CHANNEL_B,
    }
}

// ---------------------------------------------------------------- TVA_Position 0x103

pub mod tva_position {
    use super::*;
    pub const STATUS: SignalSpec = SignalSpec::enumerated("Status", 12, 3, TvaStatus::CHOICES);
    pub const CALIBRATION_REQUIRED: SignalSpec = flag("CalibrationRequired", 15, NO_YES);
    pub const POSITION: SignalSpec =
        SignalSpec::unsigned("Position", 16, 16, 0.01, 0.0, 100.0, "%");
    pub const ERROR_CODE: SignalSpec =
        SignalSpec::enumerated("ErrorCode", 32, 8, TvaError::CHOICES);
}

pub static TVA_POSITION: MessageSpec = MessageSpec {
    name: "TVA_Position",
    id: 0x103,
    len: 8,
    sender: Node::Tva,
    receivers: &[Node::Mecu, Node::Mb],
    cycle_time_ms: Some(10),
    rx_timeout_ms: Some(50),
    e2e: true,
    signals: &[
        CRC,
        COUNTER,
        tva_position::STATUS,
        tva_position::CALIBRATION_REQUIRED,
        tva_position::POSITION,
        tva_position::ERROR_CODE,
    ],
};

/// Measured throttle-valve position and actuator status (TVA -> MECU).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TvaPosition {
    pub counter: u8,
    pub status: TvaStatus,
    /// Fail-safe ID 2.
    pub calibration_required: bool,
    /// Measured opening (Hall sensor), 0..100.
    pub position_pct: f32,
    /// Anything but `TvaError::None` is fail-safe ID 6.
    pub error: TvaError,
}

codec! {
    protected TvaPosition: TVA_POSITION, tva_position {
        status: STATUS,
        calibration_required: CALIBRATION_REQUIRED,
        position_pct: POSITION,
        error: ERROR_CODE,
    }
}

// ---------------------------------------------------------------- MECU_State 0x110

pub mod mecu_state {
    use super::*;
    pub const DRIVING_MODE: SignalSpec =
        SignalSpec::enumerated("DrivingMode", 12, 2, DrivingMode::CHOICES);
    pub const TSS_SOURCE: SignalSpec = flag("TssSource", 14, TssSource::CHOICES);
    pub const IGNITION_RELAY: SignalSpec = flag("IgnitionRelay", 15, IgnitionRelay::CHOICES);
    pub const FAIL_SAFE_CLASS: SignalSpec =
        SignalSpec::enumerated("FailSafeClass", 16, 3, FailSafeClass::CHOICES);
    pub const CRUISE_STATE: SignalSpec =
        SignalSpec::enumerated("CruiseState", 19, 3, CruiseState::CHOICES);
    pub const ACTIVE_ERRORS: SignalSpec =
        SignalSpec::unsigned("ActiveErrors", 24, 6, 1.0, 0.0, 63.0, "");
    pub const CRUISE_SET_SPEED: SignalSpec =
        SignalSpec::unsigned("CruiseSetSpeed", 32, 16, 0.01, 0.0, 100.0, "km/h");
    pub const TSS_FREQUENCY: SignalSpec =
        SignalSpec::unsigned("TssFrequency", 48, 16, 0.1, 0.0, 6000.0, "Hz");
}

pub static MECU_STATE: MessageSpec = MessageSpec {
    name: "MECU_State",
    id: 0x110,
    len: 8,
    sender: Node::Mecu,
    receivers: &[Node::Hmi, Node::Mb],
    cycle_time_ms: Some(20),
    rx_timeout_ms: Some(200),
    e2e: true,
    signals: &[
        CRC,
        COUNTER,
        mecu_state::DRIVING_MODE,
        mecu_state::TSS_SOURCE,
        mecu_state::IGNITION_RELAY,
        mecu_state::FAIL_SAFE_CLASS,
        mecu_state::CRUISE_STATE,
        mecu_state::ACTIVE_ERRORS,
        mecu_state::CRUISE_SET_SPEED,
        mecu_state::TSS_FREQUENCY,
    ],
};

/// Main-ECU state: driving mode, cruise control, fail-safe (MECU -> HMI, MB).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MecuState {
    pub counter: u8,
    pub driving_mode: DrivingMode,
    pub tss_source: TssSource,
    pub ignition_relay: IgnitionRelay,
    pub fail_safe_class: FailSafeClass,
    pub cruise_state: CruiseState,
    pub active_errors: ActiveErrors,
    /// Stored cruise set speed, 0 = none.
    pub cruise_set_speed_kmh: f32,
    /// Frequency of the TSS signal fed to the engine controller.
    pub tss_frequency_hz: f32,
}

codec! {
    protected MecuState: MECU_STATE, mecu_state {
        driving_mode: DRIVING_MODE,
        tss_source: TSS_SOURCE,
        ignition_relay: IGNITION_RELAY,
        fail_safe_class: FAIL_SAFE_CLASS,
        cruise_state: CRUISE_STATE,
        active_errors: ACTIVE_ERRORS,
        cruise_set_speed_kmh: CRUISE_SET_SPEED,
        tss_frequency_hz: TSS_FREQUENCY,
    }
}

// ---------------------------------------------------------------- MECU_Velocity 0x111

pub mod mecu_velocity {
    use super::*;
    pub const FRONT_VALID: SignalSpec = flag("FrontValid", 12, INVALID_VALID);
    pub const REAR_VALID: SignalSpec = flag("RearValid", 13, INVALID_VALID);
    pub const SET_VELOCITY: SignalSpec =
        SignalSpec::unsigned("SetVelocity", 16, 16, 0.01, 0.0, 100.0, "km/h");
    pub const FRONT_VELOCITY: SignalSpec =
        SignalSpec::unsigned("FrontVelocity", 32, 16, 0.01, 0.0, 160.0, "km/h");
    pub const REAR_VELOCITY: SignalSpec =
        SignalSpec::unsigned("RearVelocity", 48, 16, 0.01, 0.0, 160.0, "km/h");
}

pub static MECU_VELOCITY: MessageSpec = MessageSpec {
    name: "MECU_Velocity",
    id: 0x111,
    len: 8,
    sender: Node::Mecu,
    receivers: &[Node::Hmi, Node::Mb],
    cycle_time_ms: Some(20),
    rx_timeout_ms: Some(200),
    e2e: true,
    signals: &[
        CRC,
        COUNTER,
        mecu_velocity::FRONT_VALID,
        mecu_velocity::REAR_VALID,
        mecu_velocity::SET_VELOCITY,
        mecu_velocity::FRONT_VELOCITY,
        mecu_velocity::REAR_VELOCITY,
    ],
};

/// Set and measured velocities (MECU -> HMI, MB).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MecuVelocity {
    pub counter: u8,
    /// Both wheel-speed sensors agree.
    pub front_valid: bool,
    pub rear_valid: bool,
    /// Set velocity the controller tracks (grip or cruise).
    pub set_velocity_kmh: f32,
    /// Front wheel (WSS, Eq. 1).
    pub front_velocity_kmh: f32,
    /// Rear, from the transmission-speed sensor.
    pub rear_velocity_kmh: f32,
}

codec! {
    protected MecuVelocity: MECU_VELOCITY, mecu_velocity {
        front_valid: FRONT_VALID,
        rear_valid: REAR_VALID,
        set_velocity_kmh: SET_VELOCITY,
        front_velocity_kmh: FRONT_VELOCITY,
        rear_velocity_kmh: REAR_VELOCITY,
    }
}

// ---------------------------------------------------------------- HMI_Command 0x120

pub mod hmi_command {
    use super::*;
    pub const DRIVING_MODE_REQUEST: SignalSpec =
        SignalSpec::enumerated("DrivingModeRequest", 12, 2, DrivingModeRequest::CHOICES);
    pub const CRUISE_REQUEST: SignalSpec =
        SignalSpec::enumerated("CruiseRequest", 16, 3, CruiseRequest::CHOICES);
    pub const RECORDING_REQUEST: SignalSpec =
        SignalSpec::enumerated("RecordingRequest", 19, 2, RecordingRequest::CHOICES);
    pub const BRAKE_ACTIVE: SignalSpec = flag("BrakeActive", 21, RELEASED_APPLIED);
}

pub static HMI_COMMAND: MessageSpec = MessageSpec {
    name: "HMI_Command",
    id: 0x120,
    len: 8,
    sender: Node::Hmi,
    receivers: &[Node::Mecu, Node::Mb],
    cycle_time_ms: Some(50),
    rx_timeout_ms: Some(250),
    e2e: true,
    signals: &[
        CRC,
        COUNTER,
        hmi_command::DRIVING_MODE_REQUEST,
        hmi_command::CRUISE_REQUEST,
        hmi_command::RECORDING_REQUEST,
        hmi_command::BRAKE_ACTIVE,
    ],
};

/// Rider requests (HMI -> MECU, MB). Cruise and recording requests are edge-triggered: the
/// HMI holds one for at least 3 frames, and receivers act on the change from `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HmiCommand {
    pub counter: u8,
    pub driving_mode_request: DrivingModeRequest,
    pub cruise_request: CruiseRequest,
    pub recording_request: RecordingRequest,
    /// Brake-light switch; cancels cruise control.
    pub brake_active: bool,
}

codec! {
    protected HmiCommand: HMI_COMMAND, hmi_command {
        driving_mode_request: DRIVING_MODE_REQUEST,
        cruise_request: CRUISE_REQUEST,
        recording_request: RECORDING_REQUEST,
        brake_active: BRAKE_ACTIVE,
    }
}

// ---------------------------------------------------------------- heartbeats 0x181..0x185

pub mod heartbeat {
    use super::*;
    pub const NODE_STATE: SignalSpec =
        SignalSpec::enumerated("NodeState", 12, 4, NodeState::CHOICES);
    pub const UPTIME: SignalSpec = SignalSpec::unsigned("Uptime", 16, 16, 1.0, 0.0, 65535.0, "s");
    pub const SOFTWARE_MAJOR: SignalSpec =
        SignalSpec::unsigned("SoftwareMajor", 32, 8, 1.0, 0.0, 255.0, "");
    pub const SOFTWARE_MINOR: SignalSpec =
        SignalSpec::unsigned("SoftwareMinor", 40, 8, 1.0, 0.0, 255.0, "");
    pub const SIGNALS: &[SignalSpec] = &[
        CRC,
        COUNTER,
        NODE_STATE,
        UPTIME,
        SOFTWARE_MAJOR,
        SOFTWARE_MINOR,
    ];
}

macro_rules! heartbeat {
    ($ty:ident, $spec:ident, $name:literal, $id:literal, $node:ident, [$($rx:ident),+]) => {
        pub static $spec: MessageSpec = MessageSpec {
            name: $name,
            id: $id,
            len: 8,
            sender: Node::$node,
            receivers: &[$(Node::$rx),+],
            cycle_time_ms: Some(100),
            rx_timeout_ms: Some(500),
            e2e: true,
            signals: heartbeat::SIGNALS,
        };

        #[doc = concat!("Heartbeat of the ", stringify!($node), " node, every 100 ms.")]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub struct $ty {
            pub counter: u8,
            pub node_state: NodeState,
            /// Seconds since power-up, saturating at 65535.
            pub uptime_s: u16,
            pub software_major: u8,
            pub software_minor: u8,
        }

        codec! {
            protected $ty: $spec, heartbeat {
                node_state: NODE_STATE,
                uptime_s: UPTIME,
                software_major: SOFTWARE_MAJOR,
                software_minor: SOFTWARE_MINOR,
            }
        }
    };
}

heartbeat!(
    TpsHeartbeat,
    TPS_HEARTBEAT,
    "TPS_Heartbeat",
    0x181,
    Tps,
    [Mecu, Mb]
);
heartbeat!(
    TvaHeartbeat,
    TVA_HEARTBEAT,
    "TVA_Heartbeat",
    0x182,
    Tva,
    [Mecu, Mb]
);
heartbeat!(
    MecuHeartbeat,
    MECU_HEARTBEAT,
    "MECU_Heartbeat",
    0x183,
    Mecu,
    [Tps, Tva, Hmi, Mb]
);
heartbeat!(
    HmiHeartbeat,
    HMI_HEARTBEAT,
    "HMI_Heartbeat",
    0x184,
    Hmi,
    [Mecu, Mb]
);
heartbeat!(
    MbHeartbeat,
    MB_HEARTBEAT,
    "MB_Heartbeat",
    0x185,
    Mb,
    [Mecu, Hmi]
);

// ---------------------------------------------------------------- MB_Status 0x300

pub mod mb_status {
    use super::*;
    pub const RECORDING_STATE: SignalSpec =
        SignalSpec::enumerated("RecordingState", 0, 3, RecordingState::CHOICES);
    pub const CARD_STATE: SignalSpec =
        SignalSpec::enumerated("CardState", 3, 3, CardState::CHOICES);
    pub const SESSION: SignalSpec = SignalSpec::unsigned("Session", 8, 16, 1.0, 0.0, 65535.0, "");
    pub const SPLIT: SignalSpec = SignalSpec::unsigned("Split", 24, 16, 1.0, 0.0, 65535.0, "");
    pub const FREE_SPACE: SignalSpec =
        SignalSpec::unsigned("FreeSpace", 40, 24, 1.0, 0.0, 16_777_215.0, "MiB");
}

pub static MB_STATUS: MessageSpec = MessageSpec {
    name: "MB_Status",
    id: 0x300,
    len: 8,
    sender: Node::Mb,
    receivers: &[Node::Hmi],
    cycle_time_ms: Some(200),
    rx_timeout_ms: Some(1000),
    e2e: false,
    signals: &[
        mb_status::RECORDING_STATE,
        mb_status::CARD_STATE,
        mb_status::SESSION,
        mb_status::SPLIT,
        mb_status::FREE_SPACE,
    ],
};

/// Measurement-box recording and card status (MB -> HMI).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MbStatus {
    pub recording_state: RecordingState,
    pub card_state: CardState,
    /// Session counter of the current or last recording.
    pub session: u16,
    /// Split (file within the session) of the current or last recording.
    pub split: u16,
    /// Free card space, saturating at 16777215 MiB; 0 without a card.
    pub free_space_mib: u32,
}

codec! {
    plain MbStatus: MB_STATUS, mb_status {
        recording_state: RECORDING_STATE,
        card_state: CARD_STATE,
        session: SESSION,
        split: SPLIT,
        free_space_mib: FREE_SPACE,
    }
}

// ---------------------------------------------------------------- MB_Stats 0x301

pub mod mb_stats {
    use super::*;
    pub const DROPPED_RECORDS: SignalSpec =
        SignalSpec::unsigned("DroppedRecords", 0, 32, 1.0, 0.0, 4_294_967_295.0, "");
    pub const LONGEST_WRITE_STALL: SignalSpec =
        SignalSpec::unsigned("LongestWriteStall", 32, 16, 1.0, 0.0, 65535.0, "ms");
    pub const QUEUE_FILL: SignalSpec =
        SignalSpec::unsigned("QueueFill", 48, 8, 1.0, 0.0, 100.0, "%");
}

pub static MB_STATS: MessageSpec = MessageSpec {
    name: "MB_Stats",
    id: 0x301,
    len: 8,
    sender: Node::Mb,
    receivers: &[Node::Hmi],
    cycle_time_ms: Some(1000),
    rx_timeout_ms: Some(3000),
    e2e: false,
    signals: &[
        mb_stats::DROPPED_RECORDS,
        mb_stats::LONGEST_WRITE_STALL,
        mb_stats::QUEUE_FILL,
    ],
};

/// Logger statistics of the current recording (MB -> HMI).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MbStats {
    /// Records dropped because the queue was full, saturating.
    pub dropped_records: u32,
    /// Longest SD write stall, saturating.
    pub longest_write_stall_ms: u16,
    /// Record-queue fill level 0..100.
    pub queue_fill_pct: u8,
}

codec! {
    plain MbStats: MB_STATS, mb_stats {
        dropped_records: DROPPED_RECORDS,
        longest_write_stall_ms: LONGEST_WRITE_STALL,
        queue_fill_pct: QUEUE_FILL,
    }
}

// ---------------------------------------------------------------- MB_Engine 0x302

pub mod mb_engine {
    use super::*;
    pub const ENGINE_SPEED: SignalSpec =
        SignalSpec::unsigned("EngineSpeed", 0, 16, 1.0, 0.0, 16000.0, "rpm");
    pub const INJECTION_TIME: SignalSpec =
        SignalSpec::unsigned("InjectionTime", 16, 16, 0.001, 0.0, 50.0, "ms");
    pub const FUEL_RATE: SignalSpec =
        SignalSpec::unsigned("FuelRate", 32, 16, 0.001, 0.0, 20.0, "l/h");
    pub const IGNITION_ADVANCE: SignalSpec =
        SignalSpec::signed("IgnitionAdvance", 48, 16, 0.01, -90.0, 90.0, "deg");
}

pub static MB_ENGINE: MessageSpec = MessageSpec {
    name: "MB_Engine",
    id: 0x302,
    len: 8,
    sender: Node::Mb,
    receivers: &[Node::Hmi],
    cycle_time_ms: Some(100),
    rx_timeout_ms: Some(500),
    e2e: false,
    signals: &[
        mb_engine::ENGINE_SPEED,
        mb_engine::INJECTION_TIME,
        mb_engine::FUEL_RATE,
        mb_engine::IGNITION_ADVANCE,
    ],
};

/// Engine signals measured by the MB, for the HMI display (MB -> HMI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MbEngine {
    /// Crankshaft speed, 0 = stopped (whole rpm).
    pub engine_speed_rpm: u16,
    /// Last injection pulse width (electrical, dead time included).
    pub injection_time_ms: f32,
    /// Injected fuel volume flow over the last period, volume at +15 C.
    pub fuel_rate_l_per_h: f32,
    /// Ignition angle relative to TDC, positive = before TDC.
    pub ignition_advance_deg: f32,
}

codec! {
    plain MbEngine: MB_ENGINE, mb_engine {
        engine_speed_rpm: ENGINE_SPEED,
        injection_time_ms: INJECTION_TIME,
        fuel_rate_l_per_h: FUEL_RATE,
        ignition_advance_deg: IGNITION_ADVANCE,
    }
}

// ---------------------------------------------------------------- HMI_RtcSet 0x310

pub mod hmi_rtc_set {
    use super::*;
    pub const UNIX_TIME: SignalSpec =
        SignalSpec::unsigned("UnixTime", 0, 32, 1.0, 0.0, 4_294_967_295.0, "s");
    pub const MILLISECONDS: SignalSpec =
        SignalSpec::unsigned("Milliseconds", 32, 10, 1.0, 0.0, 999.0, "ms");
}

pub static HMI_RTC_SET: MessageSpec = MessageSpec {
    name: "HMI_RtcSet",
    id: 0x310,
    len: 8,
    sender: Node::Hmi,
    receivers: &[Node::Mb, Node::Mecu],
    cycle_time_ms: None,
    rx_timeout_ms: None,
    e2e: false,
    signals: &[hmi_rtc_set::UNIX_TIME, hmi_rtc_set::MILLISECONDS],
};

/// Sets the measurement-box RTC to UTC (HMI -> MB), event-driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HmiRtcSet {
    /// Seconds since 1970-01-01 00:00:00 UTC.
    pub unix_time_s: u32,
    /// Milliseconds within the second, 0..=999.
    pub milliseconds: u16,
}

codec! {
    plain HmiRtcSet: HMI_RTC_SET, hmi_rtc_set {
        unix_time_s: UNIX_TIME,
        milliseconds: MILLISECONDS,
    }
}
