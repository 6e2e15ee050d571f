//! Shared by the engine tests and the bench: runs tests/fleet_sql.py (schemas/fleet.sql on
//! DataFusion or Spark) and compares its rows with `mb-host fleet --json`'s.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Interpreter: env MB_PYTHON, else <workspace>/.venv/bin/python, else python3.
pub fn python() -> PathBuf {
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

/// The repository's SQL file.
pub fn sql_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schemas/fleet.sql")
}

/// One engine's output for several datasets (one engine session).
pub struct EngineRun {
    /// Rows and query seconds per dataset, in the order given.
    pub results: Vec<(Vec<Value>, f64)>,
    pub peak_rss_bytes: u64,
}

/// Runs schemas/fleet.sql on `engine` over `datasets`; None when the engine is not installed
/// outside CI (a loud skip). Under CI a missing engine fails.
pub fn run_sql(engine: &str, datasets: &[&Path]) -> Option<EngineRun> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fleet_sql.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(engine)
        .arg(sql_file())
        .args(datasets)
        .output()
        .expect("python interpreter");
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        if std::env::var_os("CI").is_some() {
            panic!("{engine} unavailable in CI: {why}");
        }
        eprintln!("SKIPPED: {engine} unavailable: {why}");
        return None;
    }
    assert!(
        out.status.success(),
        "{engine} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("engine JSON");
    let results = v["results"]
        .as_array()
        .expect("results")
        .iter()
        .map(|r| {
            (
                r["rows"].as_array().expect("rows").clone(),
                r["seconds"].as_f64().expect("seconds"),
            )
        })
        .collect();
    Some(EngineRun {
        results,
        peak_rss_bytes: v["peak_rss_bytes"].as_u64().expect("peak RSS"),
    })
}

/// Asserts that two row lists hold the same keys and values: text and integers exactly,
/// floats to relative 1e-9, nulls as nulls.
pub fn assert_rows_equal(engine: &str, sql: &[Value], fleet: &[Value]) {
    assert_eq!(sql.len(), fleet.len(), "{engine}: row count");
    for (i, (s, f)) in sql.iter().zip(fleet).enumerate() {
        let (s, f) = (s.as_object().unwrap(), f.as_object().unwrap());
        let mut sk: Vec<_> = s.keys().collect();
        let mut fk: Vec<_> = f.keys().collect();
        sk.sort();
        fk.sort();
        assert_eq!(sk, fk, "{engine}: columns of row {i}");
        for (k, sv) in s {
            let fv = &f[k];
            match (sv, fv) {
                (Value::Number(a), Value::Number(b)) if a.is_f64() || b.is_f64() => {
                    let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                    let rel = (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
                    assert!(
                        rel <= 1e-9 || a == b,
                        "{engine}: row {i} {k}: sql {a} vs fleet {b} (relative {rel:e})"
                    );
                }
                _ => assert_eq!(sv, fv, "{engine}: row {i} {k}"),
            }
        }
    }
}
