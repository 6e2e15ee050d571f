//! `--encoding protobuf` against `--encoding json` of the same rides, checked by the official
//! Python readers (`mcap` + `mcap-protobuf-support`): every protobuf message decodes, with the
//! descriptors from its own file, to the values of the JSON message at the same position of the
//! same topic.

use std::path::{Path, PathBuf};
use std::process::Command;

use mb_convert::encoding::Encoding;
use mb_convert::{convert, ConvertOptions};
use mb_test_support::synth::{write_session, SynthOptions};
use serde_json::Value;

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("MB_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

fn options(output: &Path, encoding: Encoding) -> ConvertOptions {
    ConvertOptions {
        progress: false,
        compression_threads: Some(0),
        encoding,
        ..ConvertOptions::new(output)
    }
}

/// Converts `inputs` both ways and runs tests/protobuf_oracle.py on the pair; None when a
/// Python module is missing outside CI (a loud skip).
fn compare(dir: &Path, inputs: &[PathBuf]) -> Option<Value> {
    let json = dir.join("ride-json.mcap");
    let proto = dir.join("ride-protobuf.mcap");
    let a = convert(inputs, &options(&json, Encoding::Json), &mut |_| {}).unwrap();
    let b = convert(inputs, &options(&proto, Encoding::Protobuf), &mut |_| {}).unwrap();
    assert_eq!(a.messages_per_topic, b.messages_per_topic);
    assert!(
        b.message_bytes < a.message_bytes,
        "protobuf payloads {} B, JSON {} B",
        b.message_bytes,
        a.message_bytes
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/protobuf_oracle.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(&json)
        .arg(&proto)
        .output()
        .expect("python interpreter");
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        if std::env::var_os("CI").is_some() {
            panic!("python protobuf oracle unavailable in CI: {why}");
        }
        eprintln!("SKIPPED: python protobuf oracle unavailable: {why}");
        return None;
    }
    assert!(
        out.status.success(),
        "oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).expect("oracle JSON");
    assert_eq!(report["mismatches"], serde_json::json!([]), "{report}");
    assert_eq!(report["counts"], report["json_counts"], "{report}");
    assert_eq!(report["message_encodings"], serde_json::json!(["protobuf"]));
    assert_eq!(report["schema_encodings"], serde_json::json!(["protobuf"]));
    assert_eq!(report["compared"].as_u64(), Some(a.messages), "{report}");
    Some(report)
}

#[test]
fn protobuf_decodes_to_the_json_values_for_every_message() {
    let dir = tempfile::Builder::new()
        .prefix("mb-convert-protobuf-")
        .tempdir()
        .unwrap();
    let logs = dir.path().join("logs");
    let written = write_session(
        &SynthOptions {
            duration_s: 20.0,
            ..SynthOptions::default()
        },
        &logs,
    )
    .unwrap();
    // Damage one block so /events carries a bad-block message too.
    let file = &written.files[0];
    let mut bytes = std::fs::read(file).unwrap();
    bytes[512 * 30 + 64] ^= 1;
    std::fs::write(file, &bytes).unwrap();
    let Some(report) = compare(dir.path(), &[logs]) else {
        return;
    };
    let counts = report["counts"].as_object().unwrap();
    for topic in [
        "/can/raw",
        "/vehicle/velocity",
        "/vehicle/throttle",
        "/ecu/state",
        "/engine/injection",
        "/imu/attitude",
        "/imu/raw",
        "/events",
    ] {
        assert!(counts.contains_key(topic), "{topic} missing: {report}");
    }
    assert!(
        counts
            .keys()
            .any(|t| t.starts_with("/can/") && t != "/can/raw"),
        "no DBC topic: {report}"
    );
}

#[test]
fn protobuf_decodes_to_the_json_values_for_the_sample_ride() {
    let ride = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs/s1-vc");
    let dir = tempfile::Builder::new()
        .prefix("mb-convert-protobuf-sample-")
        .tempdir()
        .unwrap();
    compare(dir.path(), &[ride]);
}
