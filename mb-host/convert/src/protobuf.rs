//! Protobuf encoding of the topics, from the same one definition per topic as the JSON
//! encoding: nothing here names a topic's fields.
//!
//! - The descriptor of a topic's message is generated at run time from the topic's JSON schema
//!   ([`crate::topics::schema_of`] for the fixed topics, [`crate::topics::can_message_schema`]
//!   for a DBC message), so a field added to a message type, or a DBC message, has its
//!   protobuf form with no further code. Run time rather than build time (prost-build): the
//!   schemas are derived at run time from Rust types and from the DBC, so there is no `.proto`
//!   source to build from. Fields are numbered 1.. in their schema order (serde's order);
//!   `proto2` syntax, every scalar `optional`, so a value the JSON leaves out is absent here too.
//! - Foxglove's well-known schemas (`foxglove.*`) are Foxglove's own descriptors, as the
//!   `foxglove` SDK ships them, so Foxglove and every protobuf reader see the standard types.
//! - The payload is written by a serde [`Serializer`] driven by the descriptor ([`Layout`]):
//!   the message types' own `Serialize` impls, no second description of any message.

use std::sync::Arc;

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
use serde::ser::{self, Impossible, Serialize};
use serde_json::Value;

/// Why a schema has no protobuf form, or a value does not fit its descriptor.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtoError {
    #[error("schema {schema}: property {property}: {reason}")]
    Schema {
        schema: String,
        property: String,
        reason: &'static str,
    },
    #[error("schema {0}: not in the well-known descriptor set")]
    WellKnown(String),
    #[error("protobuf descriptor: {0}")]
    Descriptor(String),
    #[error("protobuf encoding: {0}")]
    Encode(String),
}

impl ser::Error for ProtoError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        ProtoError::Encode(msg.to_string())
    }
}

/// A topic's protobuf schema: the MCAP schema record's data (a serialized
/// `google.protobuf.FileDescriptorSet`) and the layout the encoder writes by.
#[derive(Debug, Clone)]
pub struct ProtoSchema {
    pub descriptor_set: Vec<u8>,
    pub layout: Arc<Layout>,
}

impl ProtoSchema {
    /// The protobuf schema of a topic whose JSON schema is `schema` and MCAP schema name `name`.
    pub fn from_json_schema(name: &str, schema: &Value) -> Result<Self, ProtoError> {
        if let Some(data) = well_known(name) {
            let set = FileDescriptorSet::decode(data)
                .map_err(|e| ProtoError::Descriptor(format!("{name}: {e}")))?;
            let layout = Layout::of(&set, name)?;
            return Ok(Self {
                descriptor_set: data.to_vec(),
                layout: Arc::new(layout),
            });
        }
        let set = descriptor_set(name, schema)?;
        let layout = Layout::of(&set, name)?;
        Ok(Self {
            descriptor_set: set.encode_to_vec(),
            layout: Arc::new(layout),
        })
    }
}

/// Foxglove's descriptor set for a well-known schema name.
fn well_known(name: &str) -> Option<&'static [u8]> {
    use foxglove::messages as fx;
    use foxglove::Encode as _;
    let schema = match name {
        "foxglove.Log" => fx::Log::get_schema(),
        "foxglove.FrameTransform" => fx::FrameTransform::get_schema(),
        "foxglove.CompressedImage" => fx::CompressedImage::get_schema(),
        "foxglove.RawImage" => fx::RawImage::get_schema(),
        "foxglove.LocationFix" => fx::LocationFix::get_schema(),
        _ => None,
    }?;
    match schema.data {
        std::borrow::Cow::Borrowed(data) => Some(data),
        std::borrow::Cow::Owned(_) => None,
    }
}

// ---------------------------------------------------------------------------------------------
// Descriptors from JSON schemas

/// `package.Message` -> (package, message).
fn split_name(full: &str) -> (&str, &str) {
    full.rsplit_once('.').unwrap_or(("", full))
}

/// A one-file descriptor set with the message `full_name` generated from `schema`.
pub fn descriptor_set(full_name: &str, schema: &Value) -> Result<FileDescriptorSet, ProtoError> {
    let (package, message) = split_name(full_name);
    let root = message_descriptor(full_name, message, schema)?;
    let file = FileDescriptorProto {
        name: Some(format!("{}.proto", full_name.replace('.', "/"))),
        package: (!package.is_empty()).then(|| package.to_string()),
        message_type: vec![root],
        syntax: Some("proto2".into()),
        ..Default::default()
    };
    Ok(FileDescriptorSet { file: vec![file] })
}

/// `accel_mps2` -> `AccelMps2`: the nested message type of an object property.
fn type_name_of(property: &str) -> String {
    property
        .split('_')
        .map(|part| {
            let mut c = part.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

fn message_descriptor(
    full_name: &str,
    name: &str,
    schema: &Value,
) -> Result<DescriptorProto, ProtoError> {
    let mut message = DescriptorProto {
        name: Some(name.to_string()),
        ..Default::default()
    };
    let empty = serde_json::Map::new();
    let properties = schema
        .get("properties")
        .and_then(Value::as_object)
        .unwrap_or(&empty);
    for (i, (property, field_schema)) in properties.iter().enumerate() {
        let number = i32::try_from(i + 1).unwrap_or(i32::MAX);
        let error = |reason| ProtoError::Schema {
            schema: full_name.to_string(),
            property: property.clone(),
            reason,
        };
        let (label, item) = match field_schema.get("type").and_then(Value::as_str) {
            Some("array") => (
                Label::Repeated,
                field_schema
                    .get("items")
                    .ok_or_else(|| error("array without items"))?,
            ),
            _ => (Label::Optional, field_schema),
        };
        let mut field = FieldDescriptorProto {
            name: Some(property.clone()),
            json_name: Some(property.clone()),
            number: Some(number),
            label: Some(label as i32),
            ..Default::default()
        };
        let kind = match item.get("type").and_then(Value::as_str) {
            Some("boolean") => Type::Bool,
            Some("number") => Type::Double,
            Some("integer") => {
                let unsigned = item
                    .get("minimum")
                    .and_then(Value::as_f64)
                    .is_some_and(|m| m >= 0.0);
                if unsigned {
                    Type::Uint64
                } else {
                    Type::Sint64
                }
            }
            Some("string")
                if item.get("contentEncoding").and_then(Value::as_str) == Some("base64") =>
            {
                Type::Bytes
            }
            Some("string") => Type::String,
            Some("object") => {
                let nested = type_name_of(property);
                let full = format!("{full_name}.{nested}");
                message
                    .nested_type
                    .push(message_descriptor(&full, &nested, item)?);
                field.type_name = Some(format!(".{full}"));
                Type::Message
            }
            Some(_) => return Err(error("type has no protobuf form")),
            None => return Err(error("no single `type`")),
        };
        field.r#type = Some(kind as i32);
        message.field.push(field);
    }
    Ok(message)
}

// ---------------------------------------------------------------------------------------------
// Layout: what the encoder needs of a descriptor

/// How a field's value is written on the wire.
#[derive(Debug, Clone)]
pub enum Kind {
    Bool,
    /// uint32/uint64/int32/int64/enum: varint (negative values as 64-bit two's complement).
    Varint,
    /// sint32/sint64: zigzag varint.
    ZigZag,
    Fixed32,
    Fixed64,
    Float,
    Double,
    String,
    Bytes,
    Message(Arc<Layout>),
}

#[derive(Debug, Clone)]
pub struct Field {
    pub name: String,
    pub number: u32,
    pub kind: Kind,
}

/// A message type's fields, in declaration order.
#[derive(Debug, Clone, Default)]
pub struct Layout {
    pub fields: Vec<Field>,
}

/// Foxglove's JSON `time` is `{sec, nsec}`; its protobuf form is `google.protobuf.Timestamp`
/// `{seconds, nanos}`.
fn protobuf_field_name(json_name: &str) -> &str {
    match json_name {
        "sec" => "seconds",
        "nsec" => "nanos",
        other => other,
    }
}

impl Layout {
    /// The layout of message `full_name` (`package.Message`) in `set`.
    pub fn of(set: &FileDescriptorSet, full_name: &str) -> Result<Layout, ProtoError> {
        Self::resolve(set, &format!(".{full_name}"), 0)
    }

    fn resolve(set: &FileDescriptorSet, type_name: &str, depth: u32) -> Result<Layout, ProtoError> {
        if depth > 16 {
            return Err(ProtoError::Descriptor(format!(
                "{type_name}: nested more than 16 deep"
            )));
        }
        let message = find_message(set, type_name)
            .ok_or_else(|| ProtoError::Descriptor(format!("{type_name} not in the set")))?;
        let mut fields = Vec::with_capacity(message.field.len());
        for f in &message.field {
            let kind = match f.r#type() {
                Type::Bool => Kind::Bool,
                Type::Uint32 | Type::Uint64 | Type::Int32 | Type::Int64 | Type::Enum => {
                    Kind::Varint
                }
                Type::Sint32 | Type::Sint64 => Kind::ZigZag,
                Type::Fixed32 | Type::Sfixed32 => Kind::Fixed32,
                Type::Fixed64 | Type::Sfixed64 => Kind::Fixed64,
                Type::Float => Kind::Float,
                Type::Double => Kind::Double,
                Type::String => Kind::String,
                Type::Bytes => Kind::Bytes,
                Type::Message => {
                    Kind::Message(Arc::new(Self::resolve(set, f.type_name(), depth + 1)?))
                }
                Type::Group => {
                    return Err(ProtoError::Descriptor(format!(
                        "{type_name}.{}: groups are not supported",
                        f.name()
                    )))
                }
            };
            fields.push(Field {
                name: f.name().to_string(),
                number: u32::try_from(f.number()).unwrap_or(0),
                kind,
            });
        }
        Ok(Layout { fields })
    }

    /// The field a serde field name writes to (`hint`: the index to try first, since fields
    /// usually arrive in declaration order).
    fn field(&self, json_name: &str, hint: usize) -> Option<(usize, &Field)> {
        let name = protobuf_field_name(json_name);
        if let Some(f) = self.fields.get(hint).filter(|f| f.name == name) {
            return Some((hint, f));
        }
        self.fields.iter().enumerate().find(|(_, f)| f.name == name)
    }
}

/// The message `.package.Outer.Inner` in the set.
fn find_message<'s>(set: &'s FileDescriptorSet, type_name: &str) -> Option<&'s DescriptorProto> {
    let name = type_name.strip_prefix('.').unwrap_or(type_name);
    for file in &set.file {
        let rest = match file.package() {
            "" => Some(name),
            package => name.strip_prefix(package).and_then(|r| r.strip_prefix('.')),
        };
        let Some(rest) = rest else { continue };
        let mut parts = rest.split('.');
        let Some(first) = parts.next() else { continue };
        let mut current = file.message_type.iter().find(|m| m.name() == first);
        for part in parts {
            current = current.and_then(|m| m.nested_type.iter().find(|n| n.name() == part));
        }
        if current.is_some() {
            return current;
        }
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Wire encoding

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

const WIRE_VARINT: u32 = 0;
const WIRE_I64: u32 = 1;
const WIRE_LEN: u32 = 2;
const WIRE_I32: u32 = 5;

fn put_tag(out: &mut Vec<u8>, number: u32, wire: u32) {
    put_varint(out, u64::from(number) << 3 | u64::from(wire));
}

fn put_len_delimited(out: &mut Vec<u8>, number: u32, bytes: &[u8]) {
    put_tag(out, number, WIRE_LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// Appends the protobuf encoding of `value` by `layout`.
pub fn encode<T: Serialize + ?Sized>(
    out: &mut Vec<u8>,
    layout: &Layout,
    value: &T,
) -> Result<(), ProtoError> {
    value.serialize(MessageSerializer { layout, out })
}

/// Serializes a struct or map as a message with `layout`.
struct MessageSerializer<'a> {
    layout: &'a Layout,
    out: &'a mut Vec<u8>,
}

/// Serializes one field's value.
struct FieldSerializer<'a> {
    field: &'a Field,
    out: &'a mut Vec<u8>,
}

/// Fields of a message being written (struct or map form).
pub struct Fields<'a> {
    layout: &'a Layout,
    out: &'a mut Vec<u8>,
    next: usize,
}

impl Fields<'_> {
    fn write<T: Serialize + ?Sized>(&mut self, name: &str, value: &T) -> Result<(), ProtoError> {
        let Some((i, field)) = self.layout.field(name, self.next) else {
            return Err(ProtoError::Encode(format!(
                "no field {name} in the descriptor"
            )));
        };
        self.next = i + 1;
        value.serialize(FieldSerializer {
            field,
            out: self.out,
        })
    }

    fn write_at<T: Serialize + ?Sized>(
        &mut self,
        index: usize,
        value: &T,
    ) -> Result<(), ProtoError> {
        let Some(field) = self.layout.fields.get(index) else {
            return Err(ProtoError::Encode(format!(
                "no field {index} in the descriptor"
            )));
        };
        self.next = index + 1;
        value.serialize(FieldSerializer {
            field,
            out: self.out,
        })
    }
}

fn not_a_message<T>(what: &str) -> Result<T, ProtoError> {
    Err(ProtoError::Encode(format!("{what} is not a message")))
}

macro_rules! reject {
    ($($method:ident($($ty:ty),*)),* $(,)?) => {
        $(fn $method(self, $(_: $ty),*) -> Result<(), ProtoError> {
            not_a_message(stringify!($method))
        })*
    };
}

impl<'a> ser::Serializer for MessageSerializer<'a> {
    type Ok = ();
    type Error = ProtoError;
    type SerializeSeq = Impossible<(), ProtoError>;
    type SerializeTuple = Impossible<(), ProtoError>;
    type SerializeTupleStruct = Impossible<(), ProtoError>;
    type SerializeTupleVariant = Impossible<(), ProtoError>;
    type SerializeMap = MapFields<'a>;
    type SerializeStruct = Fields<'a>;
    type SerializeStructVariant = Impossible<(), ProtoError>;

    fn is_human_readable(&self) -> bool {
        false
    }

    reject!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );

    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), ProtoError> {
        value.serialize(self)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), ProtoError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), ProtoError> {
        not_a_message("a newtype variant")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, ProtoError> {
        not_a_message("a sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ProtoError> {
        not_a_message("a tuple")
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ProtoError> {
        not_a_message("a tuple struct")
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ProtoError> {
        not_a_message("a tuple variant")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<MapFields<'a>, ProtoError> {
        Ok(MapFields {
            fields: Fields {
                layout: self.layout,
                out: self.out,
                next: 0,
            },
            key: None,
        })
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Fields<'a>, ProtoError> {
        Ok(Fields {
            layout: self.layout,
            out: self.out,
            next: 0,
        })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ProtoError> {
        not_a_message("a struct variant")
    }
}

impl ser::SerializeStruct for Fields<'_> {
    type Ok = ();
    type Error = ProtoError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), ProtoError> {
        self.write(key, value)
    }
    fn end(self) -> Result<(), ProtoError> {
        Ok(())
    }
}

/// A map written as a message: its keys are field names (`/can/<Message>` signals).
pub struct MapFields<'a> {
    fields: Fields<'a>,
    key: Option<usize>,
}

impl MapFields<'_> {
    fn key_index<K: Serialize + ?Sized>(&self, key: &K) -> Result<usize, ProtoError> {
        key.serialize(KeyName {
            layout: self.fields.layout,
            hint: self.fields.next,
        })
    }
}

impl ser::SerializeMap for MapFields<'_> {
    type Ok = ();
    type Error = ProtoError;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), ProtoError> {
        self.key = Some(self.key_index(key)?);
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), ProtoError> {
        let index = self
            .key
            .take()
            .ok_or_else(|| ProtoError::Encode("map value without a key".into()))?;
        self.fields.write_at(index, value)
    }
    fn serialize_entry<K: Serialize + ?Sized, V: Serialize + ?Sized>(
        &mut self,
        key: &K,
        value: &V,
    ) -> Result<(), ProtoError> {
        let index = self.key_index(key)?;
        self.fields.write_at(index, value)
    }
    fn end(self) -> Result<(), ProtoError> {
        Ok(())
    }
}

/// Looks a string map key up as a field name: the field's index.
struct KeyName<'l> {
    layout: &'l Layout,
    hint: usize,
}

fn key_error<T>() -> Result<T, ProtoError> {
    Err(ProtoError::Encode("a map key that is not a string".into()))
}

macro_rules! reject_key {
    ($($method:ident($($ty:ty),*)),* $(,)?) => {
        $(fn $method(self, $(_: $ty),*) -> Result<usize, ProtoError> {
            key_error()
        })*
    };
}

impl ser::Serializer for KeyName<'_> {
    type Ok = usize;
    type Error = ProtoError;
    type SerializeSeq = Impossible<usize, ProtoError>;
    type SerializeTuple = Impossible<usize, ProtoError>;
    type SerializeTupleStruct = Impossible<usize, ProtoError>;
    type SerializeTupleVariant = Impossible<usize, ProtoError>;
    type SerializeMap = Impossible<usize, ProtoError>;
    type SerializeStruct = Impossible<usize, ProtoError>;
    type SerializeStructVariant = Impossible<usize, ProtoError>;

    fn serialize_str(self, v: &str) -> Result<usize, ProtoError> {
        self.layout
            .field(v, self.hint)
            .map(|(i, _)| i)
            .ok_or_else(|| ProtoError::Encode(format!("no field {v} in the descriptor")))
    }
    reject_key!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<usize, ProtoError> {
        v.serialize(self)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<usize, ProtoError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<usize, ProtoError> {
        key_error()
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, ProtoError> {
        key_error()
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ProtoError> {
        key_error()
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ProtoError> {
        key_error()
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ProtoError> {
        key_error()
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ProtoError> {
        key_error()
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, ProtoError> {
        key_error()
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ProtoError> {
        key_error()
    }
}

// ---------------------------------------------------------------------------------------------
// Field values

impl<'a> FieldSerializer<'a> {
    fn mismatch(&self, what: &str) -> ProtoError {
        ProtoError::Encode(format!(
            "field {}: {what} does not fit {:?}",
            self.field.name, self.field.kind
        ))
    }

    fn unsigned(self, v: u64) -> Result<(), ProtoError> {
        let n = self.field.number;
        match self.field.kind {
            Kind::Varint => {
                put_tag(self.out, n, WIRE_VARINT);
                put_varint(self.out, v);
            }
            Kind::ZigZag => match i64::try_from(v) {
                Ok(s) => return self.signed(s),
                Err(_) => return Err(self.mismatch("an integer above i64::MAX")),
            },
            Kind::Fixed32 => {
                let v = u32::try_from(v).map_err(|_| self.mismatch("an integer above u32"))?;
                put_tag(self.out, n, WIRE_I32);
                self.out.extend_from_slice(&v.to_le_bytes());
            }
            Kind::Fixed64 => {
                put_tag(self.out, n, WIRE_I64);
                self.out.extend_from_slice(&v.to_le_bytes());
            }
            Kind::Double | Kind::Float => return self.float(v as f64),
            _ => return Err(self.mismatch("an integer")),
        }
        Ok(())
    }

    fn signed(self, v: i64) -> Result<(), ProtoError> {
        let n = self.field.number;
        match self.field.kind {
            Kind::Varint => {
                put_tag(self.out, n, WIRE_VARINT);
                put_varint(self.out, v as u64);
            }
            Kind::ZigZag => {
                put_tag(self.out, n, WIRE_VARINT);
                put_varint(self.out, ((v << 1) ^ (v >> 63)) as u64);
            }
            Kind::Double | Kind::Float => return self.float(v as f64),
            _ => match u64::try_from(v) {
                Ok(u) => return self.unsigned(u),
                Err(_) => return Err(self.mismatch("a negative integer")),
            },
        }
        Ok(())
    }

    fn float(self, v: f64) -> Result<(), ProtoError> {
        let n = self.field.number;
        match self.field.kind {
            Kind::Double => {
                put_tag(self.out, n, WIRE_I64);
                self.out.extend_from_slice(&v.to_le_bytes());
            }
            Kind::Float => {
                put_tag(self.out, n, WIRE_I32);
                self.out.extend_from_slice(&(v as f32).to_le_bytes());
            }
            _ => return Err(self.mismatch("a float")),
        }
        Ok(())
    }

    fn text(self, v: &[u8], what: &str) -> Result<(), ProtoError> {
        match self.field.kind {
            Kind::String | Kind::Bytes => {
                put_len_delimited(self.out, self.field.number, v);
                Ok(())
            }
            _ => Err(self.mismatch(what)),
        }
    }

    fn nested(self) -> Result<NestedMessage<'a>, ProtoError> {
        let field: &'a Field = self.field;
        let Kind::Message(layout) = &field.kind else {
            return Err(self.mismatch("a message"));
        };
        Ok(NestedMessage {
            number: field.number,
            layout,
            out: self.out,
            buf: Vec::new(),
            next: 0,
        })
    }
}

impl<'a> ser::Serializer for FieldSerializer<'a> {
    type Ok = ();
    type Error = ProtoError;
    type SerializeSeq = Repeated<'a>;
    type SerializeTuple = Impossible<(), ProtoError>;
    type SerializeTupleStruct = Impossible<(), ProtoError>;
    type SerializeTupleVariant = Impossible<(), ProtoError>;
    type SerializeMap = Impossible<(), ProtoError>;
    type SerializeStruct = NestedMessage<'a>;
    type SerializeStructVariant = Impossible<(), ProtoError>;

    fn is_human_readable(&self) -> bool {
        false
    }

    fn serialize_bool(self, v: bool) -> Result<(), ProtoError> {
        match self.field.kind {
            Kind::Bool => {
                put_tag(self.out, self.field.number, WIRE_VARINT);
                self.out.push(u8::from(v));
                Ok(())
            }
            _ => Err(self.mismatch("a bool")),
        }
    }
    fn serialize_i8(self, v: i8) -> Result<(), ProtoError> {
        self.signed(v.into())
    }
    fn serialize_i16(self, v: i16) -> Result<(), ProtoError> {
        self.signed(v.into())
    }
    fn serialize_i32(self, v: i32) -> Result<(), ProtoError> {
        self.signed(v.into())
    }
    fn serialize_i64(self, v: i64) -> Result<(), ProtoError> {
        self.signed(v)
    }
    fn serialize_u8(self, v: u8) -> Result<(), ProtoError> {
        self.unsigned(v.into())
    }
    fn serialize_u16(self, v: u16) -> Result<(), ProtoError> {
        self.unsigned(v.into())
    }
    fn serialize_u32(self, v: u32) -> Result<(), ProtoError> {
        self.unsigned(v.into())
    }
    fn serialize_u64(self, v: u64) -> Result<(), ProtoError> {
        self.unsigned(v)
    }
    fn serialize_f32(self, v: f32) -> Result<(), ProtoError> {
        self.float(v.into())
    }
    fn serialize_f64(self, v: f64) -> Result<(), ProtoError> {
        self.float(v)
    }
    fn serialize_char(self, v: char) -> Result<(), ProtoError> {
        let mut buf = [0u8; 4];
        self.text(v.encode_utf8(&mut buf).as_bytes(), "a char")
    }
    fn serialize_str(self, v: &str) -> Result<(), ProtoError> {
        self.text(v.as_bytes(), "a string")
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), ProtoError> {
        self.text(v, "bytes")
    }
    fn serialize_none(self) -> Result<(), ProtoError> {
        // Absent, as the JSON leaves it out.
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), ProtoError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), ProtoError> {
        Err(self.mismatch("a unit"))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), ProtoError> {
        Err(self.mismatch("a unit struct"))
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), ProtoError> {
        // An enum is its serde name, as in the JSON.
        self.text(variant.as_bytes(), "an enum variant")
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), ProtoError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), ProtoError> {
        Err(self.mismatch("a newtype variant"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Repeated<'a>, ProtoError> {
        Ok(Repeated {
            field: self.field,
            out: self.out,
        })
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ProtoError> {
        Err(self.mismatch("a tuple"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ProtoError> {
        Err(self.mismatch("a tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ProtoError> {
        Err(self.mismatch("a tuple variant"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ProtoError> {
        Err(self.mismatch("a map"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<NestedMessage<'a>, ProtoError> {
        self.nested()
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ProtoError> {
        Err(self.mismatch("a struct variant"))
    }
}

/// A repeated field: each element written as the field, unpacked (proto2's default; every
/// reader also accepts it for packed fields).
pub struct Repeated<'a> {
    field: &'a Field,
    out: &'a mut Vec<u8>,
}

impl ser::SerializeSeq for Repeated<'_> {
    type Ok = ();
    type Error = ProtoError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), ProtoError> {
        value.serialize(FieldSerializer {
            field: self.field,
            out: self.out,
        })
    }
    fn end(self) -> Result<(), ProtoError> {
        Ok(())
    }
}

/// A nested message: encoded into its own buffer, then written length-delimited.
pub struct NestedMessage<'a> {
    number: u32,
    layout: &'a Layout,
    out: &'a mut Vec<u8>,
    buf: Vec<u8>,
    next: usize,
}

impl ser::SerializeStruct for NestedMessage<'_> {
    type Ok = ();
    type Error = ProtoError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), ProtoError> {
        let mut fields = Fields {
            layout: self.layout,
            out: &mut self.buf,
            next: self.next,
        };
        fields.write(key, value)?;
        self.next = fields.next;
        Ok(())
    }
    fn end(self) -> Result<(), ProtoError> {
        put_len_delimited(self.out, self.number, &self.buf);
        Ok(())
    }
}
