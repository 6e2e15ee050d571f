//! DBC decoding of CAN frames through `scooter-bus`'s generic signal table (which a
//! scooter-bus test checks against schemas/scooter.dbc).

use scooter_bus::meta::{self, MessageSpec, SignalValue, Signals};

use crate::frame::HostFrame;

/// A frame decoded against the DBC.
#[derive(Debug, Clone)]
pub struct DecodedMessage {
    pub spec: &'static MessageSpec,
    pub signals: SignalValues,
}

impl DecodedMessage {
    pub fn name(&self) -> &'static str {
        self.spec.name
    }

    /// Physical value of a signal by DBC name.
    pub fn value(&self, signal: &str) -> Option<f64> {
        self.signals.get(signal).map(|s| s.value)
    }

    /// Raw value of a signal by DBC name (for enumerations and bit fields).
    pub fn raw(&self, signal: &str) -> Option<i64> {
        self.signals.get(signal).map(|s| s.raw)
    }
}

/// The signal values of one frame, in DBC order. They are computed from the frame's data bytes
/// as they are read (a shift and a mask each), so decoding a frame allocates nothing.
#[derive(Clone)]
pub struct SignalValues {
    /// Not advanced itself: each reader iterates a clone.
    values: Signals,
    /// The frame's data, zero-padded as `values` has it, for looking up single signals.
    data: [u8; 8],
}

impl SignalValues {
    pub fn iter(&self) -> Signals {
        self.values.clone()
    }

    pub fn len(&self) -> usize {
        self.values.message().signals.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A signal's value by DBC name (computed for that signal only; as [`Signals`] does).
    pub fn get(&self, signal: &str) -> Option<SignalValue> {
        let spec = self.values.message().signal(signal)?;
        let raw = spec.raw(&self.data);
        Some(SignalValue {
            spec,
            raw,
            value: spec.to_physical(raw),
        })
    }
}

impl IntoIterator for &SignalValues {
    type Item = SignalValue;
    type IntoIter = Signals;

    fn into_iter(self) -> Signals {
        self.iter()
    }
}

/// A list of the values, as the `Vec` this type replaced printed it.
impl std::fmt::Debug for SignalValues {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// The DBC message a frame belongs to, if any: standard-id data frames only.
pub fn message_spec(frame: &HostFrame) -> Option<&'static MessageSpec> {
    if frame.extended || frame.rtr || frame.error || frame.fd {
        return None;
    }
    meta::message_by_id(u16::try_from(frame.id).ok()?)
}

/// Decodes a frame into message name and physical signal values. `None` for frames the DBC
/// does not describe or that are too short for their message.
pub fn decode(frame: &HostFrame) -> Option<DecodedMessage> {
    let spec = message_spec(frame)?;
    let payload = frame.payload();
    let values = spec.decode_signals(payload).ok()?;
    let mut data = [0u8; 8];
    // decode_signals checked that the payload has the message's length (at most 8).
    data.get_mut(..payload.len())?.copy_from_slice(payload);
    Some(DecodedMessage {
        spec,
        signals: SignalValues { values, data },
    })
}

/// Every DBC message (for building one channel per message up front).
pub fn messages() -> impl Iterator<Item = &'static MessageSpec> {
    meta::MESSAGES.iter().copied()
}

/// The DBC text itself, for embedding as an attachment.
pub const DBC_TEXT: &str = include_str!("../../../schemas/scooter.dbc");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signal_lookup_matches_iteration_for_every_message() {
        for spec in messages() {
            let data: Vec<u8> = (0..spec.len).map(|i| 0x5A ^ i.wrapping_mul(37)).collect();
            let frame = HostFrame::classic(u32::from(spec.id), false, &data);
            let msg = decode(&frame).expect("DBC message decodes");
            let all: Vec<SignalValue> = msg.signals.iter().collect();
            assert_eq!(all.len(), spec.signals.len(), "{}", spec.name);
            assert_eq!(msg.signals.len(), all.len());
            let direct: Vec<SignalValue> = spec.decode_signals(&data).unwrap().collect();
            assert_eq!(all, direct, "{}", spec.name);
            assert_eq!(format!("{:?}", msg.signals), format!("{direct:?}"));
            for s in &all {
                assert_eq!(msg.signals.get(s.spec.name), Some(*s), "{}", s.spec.name);
                assert_eq!(msg.raw(s.spec.name), Some(s.raw));
            }
            assert_eq!(msg.value("NoSuchSignal"), None);
        }
    }
}
