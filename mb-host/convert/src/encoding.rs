//! The message encoding of a conversion or a live session: JSON (the default) or protobuf,
//! both from each topic's one definition (its message type in [`crate::topics::messages`], or
//! its DBC message). A channel's [`Codec`] is made once from the topic's schema and writes
//! every message of the channel.

use std::sync::Arc;

use serde::Serialize;
use serde_json::Value;

use mb_rides::decode::DecodedMessage;
use mb_rides::semantic;
use mb_rides::HostFrame;

use crate::protobuf::{self, Layout, ProtoError, ProtoSchema};
use crate::topics::{self, messages, CanLayout, CanSignals, Message, WithMessage};

/// Message encoding of the MCAP channels (or the live WebSocket channels).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Encoding {
    /// JSON messages with JSON schemas: readable anywhere, larger and slower to write.
    #[default]
    Json,
    /// Protobuf messages with protobuf descriptors (Foxglove's own for its well-known
    /// schemas): smaller and faster; Foxglove, Rerun and protobuf readers decode them.
    Protobuf,
}

impl Encoding {
    /// The MCAP channel's `message_encoding`.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Encoding::Json => "json",
            Encoding::Protobuf => "protobuf",
        }
    }

    /// The MCAP schema's `encoding`.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Json => "jsonschema",
            Encoding::Protobuf => "protobuf",
        }
    }
}

/// A channel's schema in its encoding: what the MCAP schema record (or the WebSocket
/// advertisement) carries, and the channel's codec.
#[derive(Debug, Clone)]
pub struct ChannelSchema {
    pub name: String,
    pub encoding: Encoding,
    /// The JSON schema text, or the serialized `FileDescriptorSet`.
    pub data: Vec<u8>,
    pub codec: Codec,
}

impl ChannelSchema {
    /// The schema of a topic whose JSON schema (its one definition's derived form) is `schema`.
    pub fn new(encoding: Encoding, name: &str, schema: &Value) -> Result<Self, ProtoError> {
        let (data, codec) = match encoding {
            Encoding::Json => (serde_json::to_vec(schema).unwrap_or_default(), Codec::Json),
            Encoding::Protobuf => {
                let proto = ProtoSchema::from_json_schema(name, schema)?;
                (proto.descriptor_set, Codec::Protobuf(proto.layout))
            }
        };
        Ok(Self {
            name: name.to_string(),
            encoding,
            data,
            codec,
        })
    }

    /// The schema of a fixed topic.
    pub fn fixed(encoding: Encoding, topic: &str) -> Option<Result<Self, ProtoError>> {
        let (name, schema) = topics::schema(topic)?;
        Some(Self::new(encoding, name, &schema))
    }

    /// The schema of a DBC message's `/can/<Message>` topic.
    pub fn can_message(
        encoding: Encoding,
        spec: &mb_rides::scooter_bus::meta::MessageSpec,
    ) -> Result<Self, ProtoError> {
        let (name, schema) = topics::can_message_schema(spec);
        Self::new(encoding, &name, &schema)
    }
}

/// Writes a channel's messages.
#[derive(Debug, Clone)]
pub enum Codec {
    /// Each message type's JSON writer ([`Message::encode`]).
    Json,
    /// The descriptor-driven protobuf serializer.
    Protobuf(Arc<Layout>),
}

impl Codec {
    /// Appends a fixed topic's message.
    pub fn message<M: Message>(&self, out: &mut Vec<u8>, message: &M) {
        match self {
            Codec::Json => message.encode(out),
            Codec::Protobuf(layout) => proto(out, layout, message),
        }
    }

    /// Appends a `/can/raw` message.
    pub fn can_raw(&self, out: &mut Vec<u8>, frame: &HostFrame) {
        self.message(out, &messages::CanRaw::from(frame));
    }

    /// Appends a `/can/<Message>` message (`layout`: the message type's JSON layout).
    pub fn can_message(&self, out: &mut Vec<u8>, layout: &CanLayout, msg: &DecodedMessage) {
        match self {
            Codec::Json => layout.encode(out, msg),
            Codec::Protobuf(proto_layout) => proto(out, proto_layout, &CanSignals(msg)),
        }
    }

    /// Appends a semantic sample's message; returns its topic.
    pub fn sample(
        &self,
        out: &mut Vec<u8>,
        time_ns: u64,
        sample: &semantic::Sample,
    ) -> &'static str {
        struct Write<'c, 'o>(&'c Codec, &'o mut Vec<u8>);
        impl WithMessage for Write<'_, '_> {
            type Out = &'static str;
            fn with<M: Message>(self, message: &M) -> &'static str {
                self.0.message(self.1, message);
                M::TOPIC
            }
        }
        topics::with_message(time_ns, sample, Write(self, out))
    }

    /// Appends the `/imu/euler` message of an attitude sample.
    pub fn euler(&self, out: &mut Vec<u8>, attitude: &semantic::Attitude) {
        self.message(out, &messages::ImuEuler::from(attitude));
    }
}

/// Protobuf encoding of a message whose descriptor was generated from its own type (or is
/// Foxglove's for the same fields): it cannot fail for the topics' types (the unit tests encode
/// every fixed topic and every DBC message and decode them back).
fn proto<T: Serialize + ?Sized>(out: &mut Vec<u8>, layout: &Layout, value: &T) {
    let start = out.len();
    let written = protobuf::encode(out, layout, value);
    debug_assert!(written.is_ok(), "{written:?}");
    if written.is_err() {
        out.truncate(start);
    }
}
