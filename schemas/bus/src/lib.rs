//! `scooter-bus`: typed, `no_std` codec for every message of the scooter's CAN bus.
//!
//! The bus is described once, in `schemas/scooter.dbc` (classic CAN, 500 kbit/s, 11-bit ids,
//! little-endian signals). This crate mirrors it:
//! - [`messages`]: one struct per message with physical-unit fields, `encode`/`decode`;
//! - [`Message`] / [`decode_frame`]: decode any frame by id;
//! - [`e2e`]: CRC-8/SAE-J1850 checksum and 4-bit alive counter of safety-relevant messages,
//!   with [`e2e::AliveCounterMonitor`] for receivers;
//! - [`meta`]: a static table of every message and signal, and [`meta::signals`] for generic
//!   decoding to `(name, physical value)` on hosts.
//!
//! Tests check the table against the DBC (parsed with `can-dbc`) and the encodings against
//! Python `cantools`.
//!
//! [`Frame`] is one message of this bus as the ECUs send it (11-bit id, up to 8 bytes). A frame
//! as logged, with any id, RTR/error flags and its direction, is `mb_log::CanFrame`; the host
//! tools read any source (also CAN FD, with the interface) as `mb_rides::HostFrame`.
#![cfg_attr(not(test), no_std)]

pub mod e2e;
pub mod enums;
pub mod messages;
pub mod meta;

pub use enums::*;
pub use messages::{
    HmiCommand, HmiHeartbeat, HmiRtcSet, MbEngine, MbHeartbeat, MbStats, MbStatus, MecuHeartbeat,
    MecuState, MecuVelocity, TpsHeartbeat, TpsPosition, TvaCommand, TvaHeartbeat, TvaPosition,
};
pub use meta::{message_by_id, signals, MessageSpec, SignalSpec, MESSAGES};

/// Bus bit rate (classic CAN), as in the DBC's `Baudrate` attribute.
pub const BITRATE: u32 = 500_000;

/// A classic CAN data frame with an 11-bit id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Frame {
    pub id: u16,
    /// DLC, 0..=8.
    pub len: u8,
    /// Payload; bytes at and after `len` are zero.
    pub data: [u8; 8],
}

impl Frame {
    /// The payload's first `len` bytes.
    pub fn payload(&self) -> &[u8] {
        let len = usize::from(self.len).min(self.data.len());
        self.data.get(..len).unwrap_or(&[])
    }
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// No message with this id in the DBC.
    UnknownId { id: u16 },
    /// The payload length differs from the DBC's DLC.
    Length {
        message: &'static str,
        expected: u8,
        actual: usize,
    },
    /// The E2E checksum in byte 0 is wrong (corruption, or a frame of another message).
    Checksum {
        message: &'static str,
        expected: u8,
        actual: u8,
    },
    /// A signal's raw value is outside its DBC `[min|max]`.
    OutOfRange {
        message: &'static str,
        signal: &'static str,
        raw: i64,
    },
    /// A signal's raw value has no entry in its value table.
    InvalidEnum {
        message: &'static str,
        signal: &'static str,
        raw: i64,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::UnknownId { id } => write!(f, "unknown CAN id 0x{id:03X}"),
            DecodeError::Length {
                message,
                expected,
                actual,
            } => write!(f, "{message}: length {actual}, expected {expected}"),
            DecodeError::Checksum {
                message,
                expected,
                actual,
            } => write!(
                f,
                "{message}: checksum 0x{actual:02X}, expected 0x{expected:02X}"
            ),
            DecodeError::OutOfRange {
                message,
                signal,
                raw,
            } => write!(f, "{message}.{signal}: raw value {raw} out of range"),
            DecodeError::InvalidEnum {
                message,
                signal,
                raw,
            } => write!(f, "{message}.{signal}: raw value {raw} not in value table"),
        }
    }
}

impl core::error::Error for DecodeError {}

/// Common interface of the message structs (each also has inherent `encode`/`decode`).
pub trait BusMessage: Sized {
    /// The message's DBC description (id, length, timing, signals).
    const SPEC: &'static MessageSpec;
    fn encode(&self) -> Frame;
    fn decode(data: &[u8]) -> Result<Self, DecodeError>;
}

/// Checks the length against the spec and copies the payload into a zero-padded buffer.
pub(crate) fn payload(spec: &MessageSpec, data: &[u8]) -> Result<[u8; 8], DecodeError> {
    let mut padded = [0u8; 8];
    match padded.get_mut(..data.len()) {
        Some(dst) if data.len() == usize::from(spec.len) => dst.copy_from_slice(data),
        _ => {
            return Err(DecodeError::Length {
                message: spec.name,
                expected: spec.len,
                actual: data.len(),
            })
        }
    }
    Ok(padded)
}

macro_rules! message_enum {
    ($($variant:ident),+ $(,)?) => {
        /// Any message of the bus.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum Message {
            $($variant($variant),)+
        }

        impl Message {
            /// The message's DBC description.
            pub fn spec(&self) -> &'static MessageSpec {
                match self {
                    $(Message::$variant(_) => $variant::SPEC,)+
                }
            }

            pub fn id(&self) -> u16 {
                self.spec().id
            }

            pub fn encode(&self) -> Frame {
                match self {
                    $(Message::$variant(m) => m.encode(),)+
                }
            }
        }

        $(impl From<$variant> for Message {
            fn from(m: $variant) -> Self {
                Message::$variant(m)
            }
        })+

        /// Decodes a frame by id (length, checksum and ranges checked).
        pub fn decode_frame(id: u16, data: &[u8]) -> Result<Message, DecodeError> {
            $(if id == $variant::ID {
                return $variant::decode(data).map(Message::$variant);
            })+
            Err(DecodeError::UnknownId { id })
        }
    };
}

message_enum!(
    TvaCommand,
    TpsPosition,
    TvaPosition,
    MecuState,
    MecuVelocity,
    HmiCommand,
    TpsHeartbeat,
    TvaHeartbeat,
    MecuHeartbeat,
    HmiHeartbeat,
    MbHeartbeat,
    MbStatus,
    MbStats,
    MbEngine,
    HmiRtcSet,
);
