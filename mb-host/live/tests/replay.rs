//! `live --replay` against `convert` of the same ride: a real Foxglove WebSocket client
//! (Python `websockets`, foxglove.websocket.v1) subscribes to every channel and receives, per
//! topic, exactly the messages (log time and value) the JSON MCAP holds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use mb_convert::{convert, ConvertOptions};
use mb_live::publish::Publisher;
use mb_live::server::Server;
use mb_live::source::Replay;
use mb_live::LiveOptions;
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

/// Per topic, (log_time, JSON value) of every message of a JSON MCAP.
fn mcap_messages(path: &Path) -> BTreeMap<String, Vec<(u64, Value)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let value = serde_json::from_slice(&m.data).unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, value));
    }
    out
}

#[test]
fn a_websocket_client_receives_the_mcap_messages_of_a_replayed_ride() {
    let ride = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs/s1-vc");
    let dir = tempfile::tempdir().unwrap();
    let mcap_path = dir.path().join("ride.mcap");
    let options = ConvertOptions {
        progress: false,
        compression_threads: Some(0),
        ..ConvertOptions::new(&mcap_path)
    };
    convert(&[&ride], &options, &mut |_| {}).unwrap();
    let mut expected = mcap_messages(&mcap_path);
    // The HMI's rendered screen is convert's alone: live does not render it.
    expected.remove("/hmi/dashboard");

    let server = Server::start(&LiveOptions {
        backlog: 1 << 20,
        ..LiveOptions::new("127.0.0.1:0".parse().unwrap())
    })
    .unwrap();
    let port = server.port();
    let mut publisher = Publisher::new(server).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let replay = Replay {
        inputs: vec![ride],
        speed: 20.0,
        looped: false,
        wait_for_client: true,
    };
    let player = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let summary = replay.run(&mut publisher, &stop).unwrap();
            (summary, publisher)
        })
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ws_client.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(format!("ws://127.0.0.1:{port}"))
        .arg("3")
        .output()
        .expect("python interpreter");
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let (summary, publisher) = player.join().unwrap();
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        assert!(
            std::env::var_os("CI").is_none(),
            "websocket client unavailable in CI: {why}"
        );
        eprintln!("SKIPPED: websocket client unavailable: {why}");
        return;
    }
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(summary.records > 0);
    let received: BTreeMap<String, Vec<(u64, Value)>> =
        serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        received.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (topic, messages) in &expected {
        let got = &received[topic];
        assert_eq!(got.len(), messages.len(), "{topic}: message count");
        for (i, (want, have)) in messages.iter().zip(got).enumerate() {
            assert_eq!(want, have, "{topic} #{i}");
        }
    }
    assert_eq!(
        publisher.server.published(),
        expected.values().map(|v| v.len() as u64).sum::<u64>()
    );
}
