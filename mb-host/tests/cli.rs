//! The `mb-host` binary's error edge: one exit-status table for every command (`mb-host
//! --help`): 0 done, 1 failed (the message names the file), 2 usage error, 3 done but data lost.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mb_host(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mb-host"))
        .args(args)
        .output()
        .expect("mb-host runs")
}

fn run(args: &[&str]) -> Output {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    mb_host(&args)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// One split of the bundled sample logs (written by `mb-host simulate all`).
fn sample_split() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-logs/s1-vc");
    let session = std::fs::read_dir(&dir)
        .expect("sample-logs/s1-vc")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.is_dir())
        .expect("a session folder");
    session.join("00000001.MBL")
}

#[test]
fn help_documents_the_exit_status_table() {
    let out = run(&["--help"]);
    assert_eq!(out.status.code(), Some(0));
    let help = String::from_utf8_lossy(&out.stdout);
    for line in [
        "0  done",
        "1  failed",
        "2  usage error",
        "3  done, but input data was lost",
    ] {
        assert!(help.contains(line), "`{line}` missing from --help:\n{help}");
    }
}

#[test]
fn bad_arguments_are_usage_errors_with_status_2() {
    for args in [
        &["convert", "--no-such-option", "x", "-o", "y"][..],
        &["simulate", "s1", "--mode", "fast", "-o", "out"],
        &["simulate", "s9", "-o", "out"],
        &["report", "--co2", "diesel", "ride.mbl"],
        &["lifecycle", "--life-km=-5"],
        &["replay", "--iface", "vcan0", "--speed", "0", "ride.mbl"],
        &["capture", "--iface", "vcan0", "-o", "out", "--duration=-1"],
    ] {
        let out = run(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains("--help"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn too_many_capture_filters_is_a_usage_error() {
    // The measurement box's CAN selection holds 16 rules.
    let filters: Vec<String> = (0..17).map(|i| format!("{:X}", 0x100 + i)).collect();
    let list = filters.join(",");
    let out = run(&[
        "capture", "--iface", "vcan0", "-o", "out", "--filter", &list,
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("17 filter entries"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_missing_input_fails_with_status_1_and_names_the_path() {
    // Paths inside a fresh temporary folder: certain not to exist on any machine.
    let tmp = tempfile::tempdir().expect("temp dir");
    let ride = tmp.path().join("absent").join("ride.mbl");
    for command in ["inspect", "report"] {
        let out = mb_host(&[command.as_ref(), ride.as_os_str()]);
        assert_eq!(out.status.code(), Some(1), "{command}: {}", stderr(&out));
        let err = stderr(&out);
        let expected = format!("error: reading {}: ", ride.display());
        assert!(err.starts_with(&expected), "{command}: {err}");
        // The OS error comes last in the chain, once.
        assert_eq!(err.matches("No such file").count(), 1, "{command}: {err}");
    }
    let out_dir = tmp.path().join("out");
    let params = tmp.path().join("absent").join("params.toml");
    let out = mb_host(&[
        "simulate".as_ref(),
        "s1".as_ref(),
        "-o".as_ref(),
        out_dir.as_os_str(),
        "--params".as_ref(),
        params.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let expected = format!("error: reading {}: ", params.display());
    assert!(stderr(&out).starts_with(&expected), "{}", stderr(&out));
}

#[test]
fn a_damaged_log_completes_with_status_3() {
    let original = sample_split();
    let intact = mb_host(&["inspect".as_ref(), original.as_os_str()]);
    assert_eq!(intact.status.code(), Some(0), "{}", stderr(&intact));

    let tmp = tempfile::tempdir().expect("temp dir");
    let mut bytes = std::fs::read(&original).expect("sample split");
    // Flip bytes inside a block in the middle (its CRC fails) and cut the tail (truncation).
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0xA5;
    }
    bytes.truncate(bytes.len() - 1000);
    let damaged = tmp.path().join("damaged.mbl");
    std::fs::write(&damaged, &bytes).expect("write the damaged copy");

    let out = mb_host(&["inspect".as_ref(), damaged.as_os_str()]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    let mcap = tmp.path().join("damaged.mcap");
    let out = mb_host(&[
        "convert".as_ref(),
        "-q".as_ref(),
        damaged.as_os_str(),
        "-o".as_ref(),
        mcap.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("damaged.mbl"), "{}", stderr(&out));
    assert!(mcap.exists(), "the intact part is converted");
    let csv = tmp.path().join("damaged.candump");
    let out = mb_host(&[
        "export".as_ref(),
        "--candump".as_ref(),
        damaged.as_os_str(),
        "-o".as_ref(),
        csv.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    // The report covers what was intact, and says data was lost the same way.
    let out = mb_host(&["report".as_ref(), damaged.as_os_str()]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
}
