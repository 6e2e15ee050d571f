//! `mb-host export --parquet DIR` and `mb-host fleet DIR [--json]` through the binary: the
//! export's exit status follows the table (3 for a damaged log, whose intact part is
//! exported), `fleet --json` reads what export wrote, and `export --candump` still works.

use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mb-host"))
        .args(args)
        .output()
        .expect("mb-host runs")
}

fn sample(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sample-logs")
        .join(name)
}

#[test]
fn export_parquet_then_fleet_json() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("fleet");
    let out = run(&[
        "export".as_ref(),
        "--parquet".as_ref(),
        data.as_os_str(),
        sample("s1-original").as_os_str(),
        sample("s1-vc").as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("2 ride(s) added, 0 replaced"), "{err}");

    let out = run(&["fleet".as_ref(), data.as_os_str(), "--json".as_ref()]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let rows = v["rows"].as_array().unwrap();
    let modes: Vec<&str> = rows
        .iter()
        .map(|r| r["driving_mode"].as_str().unwrap())
        .collect();
    assert_eq!(modes, ["original", "vc"]);
    assert!(rows
        .iter()
        .all(|r| r["rides"] == 1 && r["fuel_l"].as_f64().unwrap() > 0.0));

    let out = run(&["fleet".as_ref(), data.as_os_str()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("l/100km") && text.contains("VC saving"),
        "{text}"
    );
}

#[test]
fn a_damaged_log_exports_what_is_intact_with_status_3() {
    let dir = tempfile::tempdir().unwrap();
    let session = std::fs::read_dir(sample("s1-vc"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.is_dir())
        .unwrap();
    let mut bytes = std::fs::read(session.join("00000001.MBL")).unwrap();
    bytes.truncate(bytes.len() - 1000);
    let log = dir.path().join("damaged.MBL");
    std::fs::write(&log, bytes).unwrap();
    let data = dir.path().join("fleet");
    let out = run(&[
        "export".as_ref(),
        "--parquet".as_ref(),
        data.as_os_str(),
        log.as_os_str(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run(&["fleet".as_ref(), data.as_os_str(), "--json".as_ref()]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["rows"][0]["rides"], 1);
}

#[test]
fn parquet_and_candump_are_exclusive_and_candump_still_works() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(&[
        "export".as_ref(),
        "--parquet".as_ref(),
        dir.path().as_os_str(),
        "--candump".as_ref(),
        sample("s1-vc").as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let log = dir.path().join("ride.log");
    let out = run(&[
        "export".as_ref(),
        "--candump".as_ref(),
        sample("s1-vc").as_os_str(),
        "-o".as_ref(),
        log.as_os_str(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::metadata(&log).unwrap().len() > 0);
}
