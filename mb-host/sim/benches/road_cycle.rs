//! Speed of the simulator on the 50.4 km road cycle, as a factor of real time (target >= 200x on
//! one core), with both firmwares in the loop: the MECU every 20 ms, the measurement box's
//! acquisition on every crank tooth, injector and coil edge, every IMU sample (1 kHz), ADC
//! reading, bus frame and millisecond poll. The baseline is the ride's own simulated duration
//! (real time); the same run also times the ride with the box's recording written to files, so
//! the card's cost shows as a ratio against the run that discards the blocks.
//!
//! `cargo bench -p mb-sim --bench road_cycle`

use std::time::Instant;

use mb_sim::output::run_to_dir;
use mb_sim::recorder::NullSink;
use mb_sim::scenario;
use mb_sim::sim::{run, SimConfig};
use mb_sim::Mode;

fn main() {
    let mode = match std::env::args().nth(1).as_deref() {
        Some("original") => Mode::Original,
        _ => Mode::Vc,
    };
    let Some(s) = scenario::by_name("road-cycle", 1) else {
        return;
    };
    let mut cfg = SimConfig::new(s, mode, 1);
    cfg.sample_period_us = 0;

    let t = Instant::now();
    let out = run(&cfg, &mut NullSink::default());
    let wall = t.elapsed().as_secs_f64();
    let ride = out.summary.duration_s;
    println!(
        "road-cycle {}: {:.0} s of riding ({:.1} km) simulated in {:.2} s: {:.0} sim-s per wall-s, {:.0}x real time (box blocks discarded; {} records)",
        mode.name(),
        ride,
        out.summary.distance_m / 1000.0,
        wall,
        ride / wall,
        ride / wall,
        out.summary.records
    );
    println!(
        "  target 200x real time: {}",
        if ride / wall >= 200.0 {
            "met"
        } else {
            "NOT met"
        }
    );

    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("out");
    let t = Instant::now();
    match run_to_dir(&cfg, &dir) {
        Ok((out, files)) => {
            let wall_log = t.elapsed().as_secs_f64();
            let bytes: u64 = files
                .iter()
                .filter_map(|f| std::fs::metadata(f).ok())
                .map(|m| m.len())
                .sum();
            println!(
                "  with the recording written ({} files, {:.1} MB, {} records): {:.2} s: {:.0}x real time ({:.2}x the no-logging time)",
                files.len(),
                bytes as f64 / 1e6,
                out.summary.records,
                wall_log,
                out.summary.duration_s / wall_log,
                wall_log / wall
            );
        }
        Err(e) => eprintln!("  logging run failed: {e}"),
    }
}
