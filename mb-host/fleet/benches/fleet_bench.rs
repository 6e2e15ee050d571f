//! Fleet scale: synthetic rides written straight into a dataset (mb-report's analysis on
//! synthetic signals, the export's writer; no `simulate`, no log files), then the time and
//! peak RSS of the fleet aggregation (`mb-host fleet`'s code, in a fresh process) and of
//! schemas/fleet.sql on DataFusion, at 250, 500 and 1,000 rides of the same growing dataset.
//!
//!     cargo bench -p mb-fleet --bench fleet_bench
//!
//! Rides last 30 min on average (1,000 rides > 500 ride-hours) over 8 boxes and 6 months.
//! Growth is reported as ratios against the 250-ride step of the same run (linear = the
//! ride ratio); the targets are 60 s and 1 GiB at 1,000 rides on a 2-core machine.
//! `MB_FLEET_BENCH_RIDES=40` runs a short version.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use mb_fleet::dataset::DatasetWriter;
use mb_fleet::fleet::fleet;
use mb_fleet::synth;

const CHILD: &str = "MB_FLEET_BENCH_CHILD";
const TARGET_S: f64 = 60.0;
const TARGET_BYTES: f64 = 1024.0 * 1024.0 * 1024.0;

/// Peak resident set of this process (VmHWM), bytes.
fn peak_rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// In the child process: aggregate the dataset, print seconds, peak RSS and the rows.
fn child(dir: &Path) {
    let start = Instant::now();
    let report = fleet(dir).expect("fleet");
    let seconds = start.elapsed().as_secs_f64();
    let out = serde_json::json!({
        "seconds": seconds,
        "peak_rss_bytes": peak_rss_bytes(),
        "rows": serde_json::to_value(&report).unwrap()["rows"],
    });
    println!("{out}");
}

struct Measure {
    seconds: f64,
    peak_bytes: f64,
}

fn run_fleet_child(dir: &Path) -> (Measure, Vec<serde_json::Value>) {
    let exe = std::env::current_exe().expect("bench executable");
    let out = Command::new(exe).env(CHILD, dir).output().expect("child");
    assert!(
        out.status.success(),
        "fleet child failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("child JSON");
    (
        Measure {
            seconds: v["seconds"].as_f64().unwrap(),
            peak_bytes: v["peak_rss_bytes"].as_f64().unwrap(),
        },
        v["rows"].as_array().unwrap().clone(),
    )
}

fn mib(bytes: f64) -> f64 {
    bytes / 1024.0 / 1024.0
}

fn main() {
    if let Some(dir) = std::env::var_os(CHILD) {
        child(Path::new(&dir));
        return;
    }
    let total: usize = std::env::var("MB_FLEET_BENCH_RIDES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let steps = [total / 4, total / 2, total];
    let rides = synth::season(total, 8, 6, 1800.0);
    let hours: f64 = rides.iter().map(|r| r.duration_s).sum::<f64>() / 3600.0;
    let dir = tempfile::tempdir().expect("temp dir");
    let mut writer = DatasetWriter::open(dir.path()).expect("dataset");
    println!(
        "fleet bench: {total} synthetic rides, {hours:.0} ride-hours, 8 boxes, 6 months, into {}",
        dir.path().display()
    );
    let mut written = 0;
    let mut rows = [0usize; 3];
    let mut baseline: Option<(usize, Measure, Option<Measure>)> = None;
    for &step in &steps {
        let start = Instant::now();
        for ride in &rides[written..step] {
            let (_, r) = synth::write(&mut writer, ride).expect("write ride");
            for (t, n) in rows.iter_mut().zip(r) {
                *t += n;
            }
        }
        let write_s = start.elapsed().as_secs_f64();
        written = step;
        let (fleet_m, fleet_rows) = run_fleet_child(dir.path());
        let df = common::run_sql("datafusion", &[dir.path()]).map(|run| {
            common::assert_rows_equal("datafusion", &run.results[0].0, &fleet_rows);
            Measure {
                seconds: run.results[0].1,
                peak_bytes: run.peak_rss_bytes as f64,
            }
        });
        println!(
            "{step:>5} rides ({} cycles, {} samples rows; wrote {:.1} s): fleet {:.2} s, peak RSS {:.0} MiB{}",
            rows[1],
            rows[2],
            write_s,
            fleet_m.seconds,
            mib(fleet_m.peak_bytes),
            df.as_ref().map_or(String::from("; DataFusion SKIPPED"), |d| format!(
                "; DataFusion {:.2} s, peak RSS {:.0} MiB (same numbers)",
                d.seconds,
                mib(d.peak_bytes)
            ))
        );
        match &baseline {
            None => baseline = Some((step, fleet_m, df)),
            Some((n0, f0, d0)) => {
                let rides_ratio = step as f64 / *n0 as f64;
                print!(
                    "      x{rides_ratio:.1} rides vs {n0}: fleet time x{:.2}, RSS x{:.2}",
                    fleet_m.seconds / f0.seconds,
                    fleet_m.peak_bytes / f0.peak_bytes
                );
                if let (Some(d), Some(d0)) = (&df, d0) {
                    print!(
                        "; DataFusion time x{:.2}, RSS x{:.2}",
                        d.seconds / d0.seconds,
                        d.peak_bytes / d0.peak_bytes
                    );
                }
                println!();
            }
        }
        if step == total {
            let verdict = |m: &Measure| {
                format!(
                    "{:.2} of the 60 s target, {:.2} of the 1 GiB target",
                    m.seconds / TARGET_S,
                    m.peak_bytes / TARGET_BYTES
                )
            };
            println!("at {step} rides: fleet {}", verdict(&fleet_m));
            if let Some(d) = &df {
                println!("at {step} rides: DataFusion {}", verdict(d));
            }
        }
    }
}
