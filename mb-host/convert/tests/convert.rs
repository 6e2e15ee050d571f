//! mb-convert end to end: synthetic box logs and real candump captures to MCAP, read back with
//! the Rust `mcap` reader and with the official Python reader + jsonschema (oracles), damaged
//! inputs, card images, candump export read by python-can.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use base64::Engine as _;
use mb_convert::{convert, ConvertOptions};
use mb_rides::{discover, Outcome, Record};
use mb_test_support::realworld;
use mb_test_support::synth::{write_session, SynthOptions, Written};
use serde_json::Value;
use tempfile::TempDir;

/// A fresh folder, removed when the test is done.
fn tmpdir(name: &str) -> TempDir {
    tempfile::Builder::new()
        .prefix(&format!("mb-convert-{name}-"))
        .tempdir()
        .unwrap()
}

fn quiet(output: &Path) -> ConvertOptions {
    ConvertOptions {
        progress: false,
        compression_threads: Some(0),
        ..ConvertOptions::new(output)
    }
}

/// Interpreter: env MB_PYTHON, else <workspace>/.venv/bin/python, else python3.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("MB_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// Runs tests/oracle.py; None when a Python module is missing outside CI (a loud skip).
fn oracle(mode: &str, path: &Path) -> Option<Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/oracle.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(mode)
        .arg(path)
        .output()
        .expect("python interpreter");
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        if std::env::var_os("CI").is_some() {
            panic!("python oracle unavailable in CI: {why}");
        }
        eprintln!("SKIPPED: python oracle ({mode}) unavailable: {why}");
        return None;
    }
    assert!(
        out.status.success(),
        "oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("oracle JSON"))
}

struct Msg {
    topic: String,
    log_time: u64,
    data: Vec<u8>,
}

fn read_mcap(path: &Path) -> Vec<Msg> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Msg {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                data: m.data.to_vec(),
            }
        })
        .collect()
}

fn topic_counts(msgs: &[Msg]) -> BTreeMap<String, u64> {
    let mut c = BTreeMap::new();
    for m in msgs {
        *c.entry(m.topic.clone()).or_default() += 1;
    }
    c
}

/// What the topics must hold for a clean synthetic ride: one message per record (two for CAN
/// frames of DBC messages, three for IMU samples).
fn expected_counts(written: &Written) -> BTreeMap<String, u64> {
    let n = |k: &str| written.counts.get(k).copied().unwrap_or(0);
    let mut e = BTreeMap::new();
    let mut put = |t: &str, v: u64| {
        if v > 0 {
            e.insert(t.to_string(), v);
        }
    };
    put("/can/raw", n("can"));
    put("/engine/speed", n("engine_speed"));
    put("/engine/injection", n("injection"));
    put("/engine/ignition", n("ignition"));
    put("/engine/crank_tooth", n("crank_tooth"));
    put("/imu/raw", n("imu"));
    put("/imu/attitude", n("imu"));
    put("/imu/euler", n("imu"));
    put("/power/battery", n("battery"));
    put("/time/rtc_sync", n("rtc_sync"));
    put("/events", n("event"));
    e
}

fn synth(name: &str, opts: SynthOptions) -> (TempDir, Written) {
    let dir = tmpdir(name);
    let logs = dir.path().join("logs");
    let written = write_session(&opts, &logs).unwrap();
    (dir, written)
}

#[test]
fn synthetic_ride_round_trips_through_mcap() {
    let (dir, written) = synth(
        "roundtrip",
        SynthOptions {
            duration_s: 30.0,
            split_bytes: 40 * 1024,
            ..SynthOptions::default()
        },
    );
    let (out, logs) = (dir.path().join("ride.mcap"), dir.path().join("logs"));
    let summary = convert(&[&logs], &quiet(&out), &mut |i| panic!("{i}")).unwrap();
    assert_eq!(summary.outcome(), Outcome::Complete);
    assert!(written.files.len() > 2);

    let msgs = read_mcap(&out);
    let counts = topic_counts(&msgs);
    for (topic, n) in expected_counts(&written) {
        assert_eq!(counts.get(&topic).copied(), Some(n), "{topic}");
    }
    // Every CAN frame of the synthetic ride is a DBC message: per-message topics add up.
    let per_message: u64 = counts
        .iter()
        .filter(|(t, _)| t.starts_with("/can/") && *t != "/can/raw")
        .map(|(_, n)| *n)
        .sum();
    assert_eq!(per_message, written.counts["can"]);
    assert_eq!(counts["/can/MECU_Velocity"], counts["/vehicle/velocity"]);
    assert_eq!(
        counts["/can/TPS_Position"] + counts["/can/TVA_Command"] + counts["/can/TVA_Position"],
        counts["/vehicle/throttle"]
    );
    assert_eq!(counts["/can/MECU_State"], counts["/ecu/state"]);
    assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));

    // Values: compare against the source records, in order.
    let rides = discover(&[&logs]).unwrap();
    let source: Vec<_> = rides.sessions[0].records().collect();
    let src_frames: Vec<_> = source
        .iter()
        .filter_map(|t| match &t.record {
            Record::Can(f) => Some((t.time_ns, f.clone())),
            _ => None,
        })
        .collect();
    let raw: Vec<&Msg> = msgs.iter().filter(|m| m.topic == "/can/raw").collect();
    assert_eq!(raw.len(), src_frames.len());
    for (m, (t, f)) in raw.iter().zip(&src_frames) {
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(m.log_time, *t);
        assert_eq!(v["id"].as_u64(), Some(u64::from(f.id)));
        let data = base64::engine::general_purpose::STANDARD
            .decode(v["data"].as_str().unwrap())
            .unwrap();
        assert_eq!(data, f.payload());
        assert_eq!(v["dlc"].as_u64(), Some(u64::from(f.dlc())));
    }
    let src_pulses: Vec<u32> = source
        .iter()
        .filter_map(|t| match &t.record {
            Record::Box(mb_rides::mb_log::RecordKind::Injection(i)) => Some(i.width_us),
            _ => None,
        })
        .collect();
    let pulses: Vec<f64> = msgs
        .iter()
        .filter(|m| m.topic == "/engine/injection")
        .map(|m| {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            assert!(v["fuel_ul"].as_f64().unwrap() > 0.0);
            v["pulse_us"].as_f64().unwrap()
        })
        .collect();
    assert_eq!(pulses.len(), src_pulses.len());
    for (a, b) in pulses.iter().zip(&src_pulses) {
        assert_eq!(*a, f64::from(*b));
    }
    // A decoded signal in physical units: the synthetic front velocity never exceeds 45.5 km/h.
    let speeds: Vec<f64> = msgs
        .iter()
        .filter(|m| m.topic == "/can/MECU_Velocity")
        .map(|m| {
            serde_json::from_slice::<Value>(&m.data).unwrap()["FrontVelocity"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert!(speeds.iter().cloned().fold(0.0, f64::max) > 40.0);
    assert!(speeds.iter().all(|v| (0.0..=45.6).contains(v)));

    // Metadata and attachments.
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let names: Vec<String> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.clone())
        .collect();
    for want in ["session", "device", "calibration", "mode", "session/split"] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing in {names:?}"
        );
    }
    let attachments: Vec<String> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.clone())
        .collect();
    assert!(attachments.contains(&"scooter.dbc".to_string()));
    assert!(attachments.contains(&"config.txt".to_string()));
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, msgs.len() as u64);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
}

#[test]
fn python_mcap_reader_and_jsonschema_accept_every_message() {
    let (dir, written) = synth(
        "oracle",
        SynthOptions {
            duration_s: 20.0,
            ..SynthOptions::default()
        },
    );
    // Damage one block so /events carries a bad-block message too.
    let file = &written.files[0];
    let mut bytes = std::fs::read(file).unwrap();
    bytes[512 * 30 + 64] ^= 1;
    std::fs::write(file, &bytes).unwrap();
    let out = dir.path().join("ride.mcap");
    let summary = convert(&[dir.path().join("logs")], &quiet(&out), &mut |_| {}).unwrap();
    assert_eq!(summary.outcome(), Outcome::DataLost);
    let Some(report) = oracle("mcap", &out) else {
        return;
    };
    assert_eq!(report["errors"], serde_json::json!([]), "{report}");
    assert_eq!(report["order_violations"], 0);
    let counts = report["counts"].as_object().unwrap();
    let rust_counts = topic_counts(&read_mcap(&out));
    assert_eq!(counts.len(), rust_counts.len());
    for (topic, n) in &rust_counts {
        assert_eq!(counts[topic].as_u64(), Some(*n), "{topic}");
    }
    assert_eq!(report["statistics_message_count"], report["messages"]);
    assert_eq!(report["schemas"]["/events"], "foxglove.Log");
    assert_eq!(
        report["schemas"]["/imu/attitude"],
        "foxglove.FrameTransform"
    );
    assert_eq!(report["compression"], serde_json::json!(["zstd"]));
    // Every fixed topic was validated against its schema except the crank-tooth topic: the
    // generator writes no crank-tooth records (the unit tests validate that topic's payloads).
    for topic in mb_convert::topics::FIXED {
        let absent = topic == mb_convert::topics::CRANK_TOOTH;
        assert_eq!(counts.contains_key(topic), !absent, "{topic}");
    }
    // Events = box event records + the bad block + its sequence gap.
    assert_eq!(
        counts["/events"].as_u64(),
        Some(written.counts["event"] + 2)
    );
}

#[test]
fn candump_captures_convert_and_python_reads_them() {
    // The real captures (not in the repository): none without MB_REALWORLD_DIR.
    let captures = realworld::candumps("candump_captures_convert_and_python_reads_them");
    for (name, src) in captures {
        let lines = std::fs::read_to_string(&src)
            .unwrap()
            .lines()
            .filter(|l| !l.trim().is_empty())
            .count() as u64;
        let dir = tmpdir(&format!("candump-{name}"));
        let out = dir.path().join("capture.mcap");
        let summary = convert(&[&src], &quiet(&out), &mut |i| panic!("{i}")).unwrap();
        assert_eq!(summary.outcome(), Outcome::Complete);
        let counts = topic_counts(&read_mcap(&out));
        assert_eq!(counts.get("/can/raw").copied(), Some(lines), "{name}");
        if let Some(report) = oracle("mcap", &out) {
            assert_eq!(report["errors"], serde_json::json!([]), "{name}: {report}");
            assert_eq!(report["order_violations"], 0, "{name}");
            assert_eq!(report["counts"]["/can/raw"].as_u64(), Some(lines));
        }
    }
}

#[test]
fn candump_export_round_trips_the_real_captures() {
    for (name, src) in realworld::candumps("candump_export_round_trips_the_real_captures") {
        let dir = tmpdir(&format!("export-{name}"));
        let out = dir.path().join("export.log");
        let summary = mb_convert::export_candump(&[&src], &out, &mut |i| panic!("{i}")).unwrap();
        assert_eq!(summary.outcome(), Outcome::Complete);
        // candump -L text in, the same text out (the captures are in time order).
        let original = std::fs::read_to_string(&src).unwrap();
        let exported = std::fs::read_to_string(&out).unwrap();
        let a: Vec<&str> = original.lines().filter(|l| !l.trim().is_empty()).collect();
        let b: Vec<&str> = exported.lines().collect();
        assert_eq!(a.len(), b.len(), "{name}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.trim(), *y, "{name}");
        }
    }
}

#[test]
fn candump_export_of_a_box_log_is_read_by_python_can() {
    let (dir, written) = synth("export-box", SynthOptions::default());
    let out = dir.path().join("ride.log");
    let summary = mb_convert::export_candump(&written.files, &out, &mut |i| panic!("{i}")).unwrap();
    assert_eq!(summary.frames, written.counts["can"]);
    let rides = discover(&written.files).unwrap();
    let frames: Vec<_> = rides.sessions[0]
        .records()
        .filter_map(|t| match t.record {
            Record::Can(f) => Some((t.time_ns, f)),
            _ => None,
        })
        .collect();
    let Some(report) = oracle("candump", &out) else {
        return;
    };
    let read = report.as_array().unwrap();
    assert_eq!(read.len(), frames.len());
    for (py, (t, f)) in read.iter().zip(&frames) {
        assert_eq!(py["id"].as_u64(), Some(u64::from(f.id)));
        assert_eq!(py["ext"].as_bool(), Some(f.extended));
        let hex: String = f.payload().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(py["data"].as_str(), Some(hex.as_str()));
        let py_us = (py["t"].as_f64().unwrap() * 1e6).round() as u64;
        assert_eq!(py_us, t / 1000);
    }
}

/// A way to damage a log file's bytes.
type Damage = Box<dyn Fn(&mut Vec<u8>)>;

/// Damage cases: (name, damage, the `/events` name that must report it).
#[test]
fn damaged_inputs_convert_what_is_intact() {
    let cases: Vec<(&str, Damage, &str)> = vec![
        (
            "truncated",
            Box::new(|b: &mut Vec<u8>| {
                let n = b.len() - 300;
                b.truncate(n)
            }),
            "truncated",
        ),
        (
            "bitflip",
            Box::new(|b: &mut Vec<u8>| b[512 * 20 + 7] ^= 0x80),
            "bad_block",
        ),
        (
            "zerofill",
            Box::new(|b: &mut Vec<u8>| b[512 * 10..512 * 14].fill(0)),
            "bad_block",
        ),
        (
            "garbage",
            Box::new(|b: &mut Vec<u8>| b.extend((0..5000u32).map(|i| (i * 7 + 3) as u8))),
            "bad_block",
        ),
    ];
    for (name, damage, event) in cases {
        let (dir, written) = synth(&format!("damage-{name}"), SynthOptions::default());
        let file = &written.files[0];
        let mut bytes = std::fs::read(file).unwrap();
        damage(&mut bytes);
        std::fs::write(file, &bytes).unwrap();
        let out = dir.path().join("ride.mcap");
        let mut reported = Vec::new();
        let summary = convert(&[file], &quiet(&out), &mut |i| reported.push(i.clone())).unwrap();
        assert_eq!(summary.outcome(), Outcome::DataLost, "{name}");
        assert!(!reported.is_empty(), "{name}");
        for issue in &reported {
            assert!(issue.file.ends_with(".MBL"), "{name}: {issue}");
            assert!(issue.offset.is_some(), "{name}: {issue}");
        }
        let msgs = read_mcap(&out);
        let events: Vec<Value> = msgs
            .iter()
            .filter(|m| m.topic == "/events")
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        assert!(
            events.iter().any(|e| e["name"] == event && e["level"] == 4),
            "{name}: no {event} event"
        );
        // Everything intact is there: at most the damaged blocks' records are missing.
        let raw = topic_counts(&msgs).get("/can/raw").copied().unwrap_or(0);
        let total = written.counts["can"];
        let max_lost = match name {
            "zerofill" => 4 * 30,
            "garbage" => 0,
            _ => 30,
        };
        assert!(
            raw <= total && total - raw <= max_lost,
            "{name}: {raw} of {total}"
        );
        assert!(
            msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time),
            "{name}"
        );
    }
}

#[test]
fn not_a_log_is_a_hard_error() {
    let dir = tmpdir("notalog");
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, "shopping list\n").unwrap();
    let err = convert(&[&path], &quiet(&dir.path().join("x.mcap")), &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("notes.txt"), "{err}");
    assert!(matches!(err, mb_convert::ConvertError::Discover(_)));
}

#[test]
fn card_image_and_per_session_outputs() {
    let dir = tmpdir("card");
    let a = write_session(
        &SynthOptions {
            session: 1,
            duration_s: 10.0,
            split_bytes: 16 * 1024,
            ..SynthOptions::default()
        },
        &dir.path().join("a"),
    )
    .unwrap();
    let b = write_session(
        &SynthOptions {
            session: 2,
            start_unix_us: SynthOptions::default().start_unix_us + 3_600_000_000,
            duration_s: 10.0,
            ..SynthOptions::default()
        },
        &dir.path().join("b"),
    )
    .unwrap();
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for (s, w) in [(1, &a), (2, &b)] {
        for (i, f) in w.files.iter().enumerate() {
            files.push((format!("S{s:04}/{i:05}.MBL"), f.clone()));
        }
    }
    let refs: Vec<(&str, &Path)> = files
        .iter()
        .map(|(x, y)| (x.as_str(), y.as_path()))
        .collect();
    let image = dir.path().join("card.img");
    mb_test_support::card::write_image(&image, &refs).unwrap();

    // One file, both sessions merged in time order.
    let out = dir.path().join("all.mcap");
    let summary = convert(&[&image], &quiet(&out), &mut |i| panic!("{i}")).unwrap();
    assert_eq!(summary.sessions, 2);
    let msgs = read_mcap(&out);
    assert_eq!(
        topic_counts(&msgs)["/can/raw"],
        a.counts["can"] + b.counts["can"]
    );
    assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));

    // One file per session.
    let per = dir.path().join("per-session");
    let options = ConvertOptions {
        per_session: true,
        ..quiet(&per)
    };
    let summary = convert(&[&image], &options, &mut |i| panic!("{i}")).unwrap();
    assert_eq!(summary.outputs.len(), 2);
    let first = read_mcap(&summary.outputs[0]);
    assert_eq!(topic_counts(&first)["/can/raw"], a.counts["can"]);
    assert!(summary.outputs[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .ends_with("-s1.mcap"));
}

#[test]
fn inspect_reports_sessions_counts_rates_and_damage() {
    let (dir, written) = synth(
        "inspect",
        SynthOptions {
            duration_s: 30.0,
            split_bytes: 32 * 1024,
            ..SynthOptions::default()
        },
    );
    let file = &written.files[1];
    let mut bytes = std::fs::read(file).unwrap();
    bytes[512 * 5 + 9] ^= 4;
    std::fs::write(file, &bytes).unwrap();
    let report = mb_convert::inspect(&[dir.path().join("logs")]).unwrap();
    assert_eq!(report.sessions.len(), 1);
    let s = &report.sessions[0];
    assert_eq!(s.splits.len(), written.files.len());
    assert!((s.duration_s - 30.0).abs() < 0.1, "{}", s.duration_s);
    assert_eq!(s.bad_blocks.len(), 1);
    assert_eq!(s.bad_blocks[0].offset, Some(512 * 5));
    assert!(s.bad_blocks[0]
        .file
        .ends_with(&format!("{}", file.file_name().unwrap().to_string_lossy())));
    let velocity = s
        .can_ids
        .iter()
        .find(|c| c.name == Some("MECU_Velocity"))
        .unwrap();
    assert!(
        (velocity.rate_hz - 50.0).abs() < 1.0,
        "{}",
        velocity.rate_hz
    );
    // The flipped block held a few engine-speed records; everything else is counted.
    let engine = s.records["engine_speed"];
    assert!(
        engine <= written.counts["engine_speed"] && engine + 10 >= written.counts["engine_speed"]
    );
    assert_eq!(s.records["issue"], 2, "bad block + sequence gap");
    assert!(s.config.as_deref().unwrap().contains("rate_hz"));
    assert!(s.calibration.as_ref().unwrap()["injector_flow_ug_per_s"] != "0");
    let text = mb_convert::render_text(&report);
    assert!(text.contains("MECU_Velocity") && text.contains("bad block"));
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["sessions"][0]["kind"], "box");
}

#[test]
fn foxglove_layout_paths_exist_in_a_converted_ride() {
    let layout_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../foxglove-layout.json");
    let layout: Value =
        serde_json::from_str(&std::fs::read_to_string(layout_path).unwrap()).unwrap();
    let (dir, _) = synth("layout", SynthOptions::default());
    let out = dir.path().join("ride.mcap");
    convert(&[dir.path().join("logs")], &quiet(&out), &mut |_| {}).unwrap();
    let msgs = read_mcap(&out);
    // The fields each topic's messages carry (a field that is not known yet is left out).
    let mut fields: BTreeMap<String, std::collections::BTreeSet<String>> = BTreeMap::new();
    for m in &msgs {
        let value: Value = serde_json::from_slice(&m.data).unwrap();
        let seen = fields.entry(m.topic.clone()).or_default();
        seen.extend(
            value
                .as_object()
                .into_iter()
                .flatten()
                .map(|(k, _)| k.clone()),
        );
    }
    let mut checked = 0;
    for (panel, config) in layout["configById"].as_object().unwrap() {
        for path in config["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').unwrap();
            let seen = fields
                .get(topic)
                .unwrap_or_else(|| panic!("{panel}: topic {topic} not in the MCAP"));
            assert!(
                seen.contains(field),
                "{panel}: {topic} has no field {field}"
            );
            checked += 1;
        }
        if let Some(topic) = config["topicToRender"].as_str() {
            assert!(fields.contains_key(topic), "{panel}: {topic}");
        }
    }
    assert!(checked >= 12, "{checked}");
    assert!(fields.contains_key("/imu/attitude"));
}

/// The simulator's sample logs (sample-logs/ at the workspace root): each ride converts without
/// loss, the Python reader and jsonschema accept every message, and the message counts equal the
/// record counts of the logs as `mb-log`'s own decoder counts them.
#[test]
fn every_sample_log_converts_and_validates() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs");
    let Ok(entries) = std::fs::read_dir(&root) else {
        eprintln!("SKIPPED: no sample-logs folder at {}", root.display());
        return;
    };
    let mut rides: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    rides.sort();
    assert!(!rides.is_empty(), "sample-logs has no ride folders");
    let dir = tmpdir("sample-logs");
    for ride in rides {
        let name = ride.file_name().unwrap().to_string_lossy().into_owned();
        let out = dir.path().join(format!("{name}.mcap"));
        let summary = convert(&[&ride], &quiet(&out), &mut |i| panic!("{name}: {i}")).unwrap();
        assert_eq!(summary.outcome(), Outcome::Complete, "{name}");

        // Independent record counts: mb-log's decoder over every .MBL file of the ride.
        let mut expected: BTreeMap<&str, u64> = BTreeMap::new();
        let mut stack = vec![ride.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                    continue;
                }
                let log = mb_log::decode_all(&std::fs::read(&p).unwrap());
                assert!(log.issues.is_empty(), "{}: {:?}", p.display(), log.issues);
                for r in log.records() {
                    use mb_log::RecordKind as K;
                    let topic = match r.kind {
                        K::Can(_) => "/can/raw",
                        K::CrankTooth(_) => "/engine/crank_tooth",
                        K::EngineSpeed(_) => "/engine/speed",
                        K::Injection(_) => "/engine/injection",
                        K::Ignition(_) => "/engine/ignition",
                        K::Imu(_) => "/imu/raw",
                        K::Battery(_) => "/power/battery",
                        K::RtcSync(_) => "/time/rtc_sync",
                        K::Event(_) | K::Dropped(_) => "/events",
                    };
                    *expected.entry(topic).or_default() += 1;
                }
            }
        }
        let counts = topic_counts(&read_mcap(&out));
        for (topic, n) in &expected {
            assert_eq!(counts.get(*topic).copied(), Some(*n), "{name}: {topic}");
        }
        if let Some(imu) = expected.get("/imu/raw") {
            assert_eq!(counts.get("/imu/attitude"), Some(imu), "{name}");
        }
        if let Some(report) = oracle("mcap", &out) {
            assert_eq!(report["errors"], serde_json::json!([]), "{name}: {report}");
            assert_eq!(report["order_violations"], 0, "{name}");
            assert_eq!(
                report["statistics_message_count"], report["messages"],
                "{name}"
            );
        }
    }
}
