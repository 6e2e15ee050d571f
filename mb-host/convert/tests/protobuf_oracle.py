"""Protobuf MCAP against JSON MCAP of the same ride, with the official readers.

  protobuf_oracle.py JSON.mcap PROTOBUF.mcap

Reads both files with `mcap` (CRCs validated), decodes every protobuf message with
`mcap-protobuf-support`'s decoder (the descriptors from the file's schema records), turns it into
the JSON message's form (bytes as base64, google.protobuf.Timestamp as {sec, nsec}, absent fields
absent) and compares it with the JSON message at the same position of the same topic. Prints a
JSON summary on stdout. Exit status 3: a Python module is missing.
"""

import base64
import json
import sys


def need(modules):
    missing = []
    for name in modules:
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        print("missing python modules: " + ", ".join(missing), file=sys.stderr)
        sys.exit(3)


def repeated(field):
    """Whether a field is repeated (protobuf >= 5 has `is_repeated`; older ones `label`)."""
    if hasattr(field, "is_repeated"):
        return field.is_repeated
    return field.label == field.LABEL_REPEATED


def as_json_form(message):
    """A decoded protobuf message as the JSON encoding writes the same value."""
    from google.protobuf.descriptor import FieldDescriptor

    if message.DESCRIPTOR.full_name == "google.protobuf.Timestamp":
        return {"sec": message.seconds, "nsec": message.nanos}
    # Every field that is set; a field without presence (proto3's scalars, in Foxglove's
    # schemas) reads as its default when zero, so it is always taken.
    fields = [
        (f, getattr(message, f.name))
        for f in message.DESCRIPTOR.fields
        if repeated(f)
        or not f.has_presence
        or message.HasField(f.name)
    ]
    out = {}
    for field, value in fields:
        def one(v):
            if field.type == FieldDescriptor.TYPE_MESSAGE:
                return as_json_form(v)
            if field.type == FieldDescriptor.TYPE_BYTES:
                return base64.b64encode(v).decode("ascii")
            return v
        if repeated(field):
            out[field.name] = [one(v) for v in value]
        else:
            out[field.name] = one(value)
    return out


def main(json_path, proto_path):
    need(["mcap", "mcap_protobuf"])
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    by_topic = {}
    with open(json_path, "rb") as f:
        for _, channel, message in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False):
            by_topic.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))

    compared = 0
    mismatches = []
    counts = {}
    encodings = set()
    schema_encodings = set()
    with open(proto_path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            encodings.add(channel.message_encoding)
            schema_encodings.add(schema.encoding)
            topic = channel.topic
            i = counts.get(topic, 0)
            counts[topic] = i + 1
            expected = by_topic.get(topic, [])
            if i >= len(expected):
                mismatches.append(f"{topic} #{i}: not in the JSON file")
                continue
            log_time, want = expected[i]
            got = as_json_form(decoded)
            if message.log_time != log_time or got != want:
                if len(mismatches) < 20:
                    mismatches.append(f"{topic} #{i}: {got} != {want}")
                else:
                    mismatches.append("...")
            compared += 1
    json_counts = {t: len(v) for t, v in by_topic.items()}
    print(json.dumps({
        "compared": compared,
        "mismatches": mismatches,
        "counts": counts,
        "json_counts": json_counts,
        "message_encodings": sorted(encodings),
        "schema_encodings": sorted(schema_encodings),
    }))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
