//! Python `cantools` as an oracle: it loads the DBC strictly without warnings and decodes
//! frames produced by the Rust codec to the values the Rust structs held.
//!
//! Interpreter: env `MB_PYTHON`, else `<workspace>/.venv/bin/python`, else `python3`.
//! Without cantools the test fails when `CI` is set and is skipped (loudly) otherwise.

mod common;

use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::TestRunner;
use scooter_bus::{meta, Message};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("MB_PYTHON") {
        return p.into();
    }
    let venv = manifest_dir().join("../../.venv/bin/python");
    if venv.exists() {
        return venv;
    }
    "python3".into()
}

/// Some(interpreter) when cantools imports; None (after a loud note) when the test may skip.
fn python_with_cantools() -> Option<PathBuf> {
    let py = python();
    let ok = Command::new(&py)
        .args(["-c", "import cantools"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if ok {
        return Some(py);
    }
    let msg = format!("{} cannot import cantools", py.display());
    if std::env::var_os("CI").is_some() {
        panic!("{msg} (CI is set: the cantools oracle is required)");
    }
    eprintln!("SKIPPED: cantools oracle: {msg}; create the venv: python3 -m venv .venv && .venv/bin/pip install cantools");
    None
}

fn frames_file(messages: &[Message]) -> String {
    let mut out = String::new();
    for m in messages {
        let f = m.encode();
        let hex: String = f.payload().iter().map(|b| format!("{b:02x}")).collect();
        write!(out, "{:03x} {hex}", f.id).unwrap();
        for (name, value) in common::expected_signals(m) {
            write!(out, " {name}={value:?}").unwrap();
        }
        out.push('\n');
    }
    out
}

fn run_oracle(py: &Path, frames: &str, tag: &str) -> std::process::Output {
    let dir = tempfile::Builder::new()
        .prefix(&format!("scooter-bus-cantools-{tag}-"))
        .tempdir()
        .unwrap();
    let path = dir.path().join("frames.txt");
    std::fs::write(&path, frames).unwrap();
    Command::new(py)
        .arg(manifest_dir().join("tests/cantools_check.py"))
        .arg(manifest_dir().join("../scooter.dbc"))
        .arg(&path)
        .output()
        .expect("run python")
}

fn random_messages(n: usize) -> Vec<Message> {
    let mut runner = TestRunner::deterministic();
    let strategy = common::arb_message();
    let mut v: Vec<Message> = (0..n)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect();
    // Edge values: all-default frames of every message.
    for spec in meta::MESSAGES {
        v.push(scooter_bus::decode_frame(spec.id, &zero_frame(spec)).unwrap());
    }
    v
}

fn zero_frame(spec: &meta::MessageSpec) -> [u8; 8] {
    let mut d = [0u8; 8];
    if spec.e2e {
        scooter_bus::e2e::fill_checksum(spec.id, &mut d);
    }
    d
}

#[test]
fn cantools_loads_the_dbc_and_agrees_with_the_codec() {
    let Some(py) = python_with_cantools() else {
        return;
    };
    let messages = random_messages(1500);
    let ids: BTreeSet<u16> = messages.iter().map(|m| m.id()).collect();
    assert_eq!(ids.len(), meta::MESSAGES.len(), "every message sampled");
    let out = run_oracle(&py, &frames_file(&messages), "ok");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "cantools oracle failed:\n{stdout}\n{stderr}"
    );
    assert!(
        stderr.trim().is_empty(),
        "python printed to stderr:\n{stderr}"
    );
    assert_eq!(stdout.trim(), format!("OK {} frames", messages.len()));
}

#[test]
fn cantools_oracle_catches_a_wrong_value() {
    let Some(py) = python_with_cantools() else {
        return;
    };
    // The oracle must be able to fail: claim a different grip position than encoded.
    let m: Message = scooter_bus::TpsPosition {
        grip_position_pct: 40.0,
        ..Default::default()
    }
    .into();
    let lie = frames_file(&[m]).replace("GripPosition=40.0", "GripPosition=40.5");
    let out = run_oracle(&py, &lie, "bad");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        !out.status.success(),
        "oracle accepted a wrong value:\n{stdout}"
    );
    assert!(stdout.contains("GripPosition"), "{stdout}");
}
