//! A ride with an injected attack, end to end through the binary: `simulate --fault` says what
//! the MECU did, and the box's log shows it in `inspect` (the logged fail-safe changes) and in
//! `report` (a warning naming the class and the error IDs).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mb-host"))
        .args(args)
        .output()
        .expect("mb-host runs")
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_spoofed_tva_command_shows_in_simulate_inspect_and_report() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("s1-spoof-tva");
    let dir_arg = dir.to_str().expect("utf-8 temp path");
    let sim = run(&["simulate", "s1", "--fault", "spoof-tva@30", "-o", dir_arg]);
    assert_eq!(sim.status.code(), Some(0), "{sim:?}");
    let text = stdout(&sim);
    assert!(
        text.contains("fault spoof-tva from 30.0 s: detected after")
            && text.contains("class 4 (error IDs 6), ignition relay open"),
        "{text}"
    );

    let inspect = run(&["inspect", dir_arg]);
    assert_eq!(inspect.status.code(), Some(0), "{inspect:?}");
    let text = stdout(&inspect);
    assert!(text.contains("class 4 error IDs 6"), "{text}");

    let report = run(&["report", dir_arg]);
    assert_eq!(report.status.code(), Some(0), "{report:?}");
    let text = stdout(&report);
    assert!(text.contains("fail-safe class 4, error IDs 6"), "{text}");
}

#[test]
fn a_bad_fault_is_a_usage_error_that_names_the_kinds() {
    let out = run(&["simulate", "s1", "--fault", "tva-stuk", "-o", "unused"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown fault `tva-stuk`") && err.contains("tva-stuck"),
        "{err}"
    );
}
