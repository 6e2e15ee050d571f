//! The recording: written through mb-firmware's Recorder in the card layout, read back by the
//! host's loader (mb-rides), measured fuel equal to the simulated fuel, and the bundled
//! sample-logs/ byte-identical to a fresh regeneration.

use std::fs;
use std::path::{Path, PathBuf};

use mb_rides::semantic::Sample;
use mb_sim::output::{run_to_dir, write_sample_logs};
use mb_sim::scenario;
use mb_sim::sim::SimConfig;
use mb_sim::Mode;

/// An output folder not made yet, inside a temporary folder removed with the guard.
fn temp_dir(tag: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::Builder::new()
        .prefix(&format!("mb-sim-{tag}-"))
        .tempdir()
        .unwrap_or_else(|e| panic!("{e}"));
    let dir = tmp.path().join("out");
    (tmp, dir)
}

#[test]
fn host_reads_back_the_simulated_fuel_and_frames() {
    let (_tmp, dir) = temp_dir("readback");
    let s = scenario::by_name("s1", 7).unwrap_or_else(|| panic!("s1"));
    let cfg = SimConfig::new(s, Mode::Original, 7);
    let (out, files) = run_to_dir(&cfg, &dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(files, vec![dir.join("00000001").join("00000001.MBL")]);

    let rides = mb_rides::discover(&[&dir]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rides.sessions.len(), 1);
    let session = &rides.sessions[0];
    let (mut fuel_ul, mut injections, mut velocities) = (0.0, 0u64, 0u64);
    for (_, sample) in session.samples() {
        match sample {
            Sample::Injection(i) => {
                injections += 1;
                fuel_ul += i.fuel_ul.unwrap_or(0.0);
            }
            Sample::Velocity(_) => velocities += 1,
            _ => {}
        }
    }
    let fuel_ml = fuel_ul / 1000.0;
    assert!(injections > 1000, "{injections}");
    assert!(velocities > 1000, "{velocities}");
    let rel = (fuel_ml - out.summary.recorded_fuel_ml).abs() / out.summary.recorded_fuel_ml;
    assert!(
        rel < 0.005,
        "host {fuel_ml} ml vs simulated {} ml",
        out.summary.recorded_fuel_ml
    );
}

fn files_below(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(rel) = p.strip_prefix(root) {
                out.push(rel.to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn sample_logs_regenerate_byte_identical() {
    let bundled = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs");
    let (_tmp, fresh) = temp_dir("samples");
    write_sample_logs(&fresh).unwrap_or_else(|e| panic!("{e}"));
    let generated = files_below(&fresh);
    assert!(generated.len() >= 11, "{generated:?}");
    for rel in &generated {
        let a = fs::read(fresh.join(rel)).unwrap_or_default();
        let b = fs::read(bundled.join(rel))
            .unwrap_or_else(|e| panic!("sample-logs/{}: {e}", rel.display()));
        assert!(
            a == b,
            "sample-logs/{} differs from a fresh `mb-host simulate all`",
            rel.display()
        );
    }
}

#[test]
fn trace_lists_every_controller_input_and_step() {
    let s = scenario::by_name("s1", 1).unwrap_or_else(|| panic!("s1"));
    let mut cfg = SimConfig::new(s, Mode::Vc, 1);
    cfg.trace = true;
    let out = mb_sim::sim::run(&cfg, &mut mb_sim::recorder::NullSink::default());
    let (_tmp, dir) = temp_dir("trace");
    let path = dir.join("s1.csv");
    mb_sim::output::write_trace(&path, &out.trace).unwrap_or_else(|e| panic!("{e}"));
    let text = fs::read_to_string(&path).unwrap_or_default();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(mb_sim::sim::TraceEvent::CSV_HEADER));
    let (mut steps, mut frames, mut edges) = (0usize, 0usize, 0usize);
    let mut last_t = 0u64;
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 7, "{line}");
        let t: u64 = fields[0].parse().unwrap_or_else(|_| panic!("{line}"));
        assert!(t + 1000 >= last_t, "time order: {line}");
        last_t = last_t.max(t);
        match fields[1] {
            "step" => steps += 1,
            "frame" => frames += 1,
            "edge" => edges += 1,
            k => panic!("kind {k}"),
        }
    }
    // 42 s at 20 ms; TPS alone sends 100 frames/s; thousands of wheel edges.
    assert_eq!(steps, 2100);
    assert!(frames > 4200, "{frames}");
    assert!(edges > 10_000, "{edges}");
}
