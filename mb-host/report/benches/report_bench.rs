//! Bench: `report` over a 1-hour synthetic ride log against reading the same log without
//! analysis, in the same run. Time and peak memory (VmHWM) of each job are measured in a fresh
//! child process (this binary re-executed), so one job's allocations don't hide the other's:
//! each child's VmHWM covers only its own job (plus the same small process baseline for every
//! job), and the parent, which generated the log, measures nothing itself. Three rounds,
//! interleaved; time = best of 3, peak memory = highest of 3. The memory ratio is of whole
//! process peaks (what a user sees); an `idle` child (started, nothing read) gives the process
//! baseline, and the increments above it are printed too, since both jobs stream the log and
//! their own memory is small against that baseline.
//!
//! Run: `cargo bench -p mb-report --bench report_bench` (env `MB_BENCH_MINUTES` to change the
//! ride length, default 60).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use mb_report::report::{self, AnalysisSettings};
use mb_test_support::state_synth::{urban_rural, SynthRide};
use scooter_bus::enums::DrivingMode;

const CHILD_ENV: &str = "MB_REPORT_BENCH_CHILD";

/// This process's peak resident set (VmHWM), KiB; the bench needs it (Linux /proc).
fn peak_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        .expect("VmHWM in /proc/self/status")
}

fn child(job: &str, path: &Path) {
    let start = Instant::now();
    let mut count = 0u64;
    match job {
        // The process baseline: this binary started, nothing read.
        "idle" => {}
        "records" => {
            let rides = mb_rides::discover(&[path]).expect("discover");
            for s in &rides.sessions {
                count += s.records().count() as u64;
            }
        }
        "samples" => {
            let rides = mb_rides::discover(&[path]).expect("discover");
            for s in &rides.sessions {
                count += s.samples().count() as u64;
            }
        }
        "report" => {
            let rides = report::analyze_inputs(&[path.to_path_buf()], &AnalysisSettings::default())
                .expect("report");
            let built = report::build_report(&rides);
            count = built.rides.iter().map(|r| r.injections).sum();
            std::hint::black_box(report::render_text(&built));
        }
        _ => panic!("unknown job {job}"),
    }
    let secs = start.elapsed().as_secs_f64();
    println!("{secs} {} {count}", peak_rss_kib());
}

fn run(job: &str, path: &Path) -> (f64, u64, u64) {
    let out = Command::new(std::env::current_exe().expect("exe"))
        .env(CHILD_ENV, job)
        .arg(path)
        .output()
        .expect("spawn child");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("");
    let mut it = line.split_whitespace();
    let secs: f64 = it.next().and_then(|v| v.parse().ok()).unwrap_or_else(|| {
        panic!(
            "child {job}: {text} {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let kib = it.next().and_then(|v| v.parse().ok()).unwrap_or(0);
    let count = it.next().and_then(|v| v.parse().ok()).unwrap_or(0);
    (secs, kib, count)
}

fn generate(minutes: f64, path: &PathBuf) -> u64 {
    let ride = SynthRide::new(minutes * 60.0, DrivingMode::VelocityControl, 1);
    let header = ride.header();
    let blocks = mb_log::encode_header(&header, b"").expect("header");
    let mut writer = blocks.data_writer();
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
    for b in blocks {
        file.write_all(&b).expect("write");
    }
    let mut records = 0u64;
    ride.for_each_record(urban_rural(DrivingMode::VelocityControl), |r| {
        records += 1;
        if let Some(b) = writer.push(&r).expect("encode") {
            file.write_all(&b).expect("write");
        }
    });
    if let Some(b) = writer.flush() {
        file.write_all(&b).expect("write");
    }
    file.flush().expect("flush");
    records
}

fn main() {
    if let Ok(job) = std::env::var(CHILD_ENV) {
        let path = std::env::args().nth(1).map(PathBuf::from).expect("path");
        child(&job, &path);
        return;
    }
    let minutes: f64 = std::env::var("MB_BENCH_MINUTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60.0);
    let profile = if cfg!(debug_assertions) {
        "DEV profile (debug assertions, opt-level 1): figures not representative; use cargo bench"
    } else {
        "optimised (bench/release)"
    };
    println!("mb-report report_bench: build {profile}");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("ride-1h.mb");
    let t = Instant::now();
    let records = generate(minutes, &path);
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "log: {minutes} min synthetic ride, {records} records, {:.1} MB (generated in {:.1} s)",
        size as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );
    let jobs = ["idle", "records", "samples", "report"];
    let mut best: Vec<(f64, u64, u64)> = vec![(f64::INFINITY, 0, 0); jobs.len()];
    for _round in 0..3 {
        for (i, job) in jobs.iter().enumerate() {
            let (s, kib, n) = run(job, &path);
            best[i].0 = best[i].0.min(s);
            best[i].1 = best[i].1.max(kib);
            best[i].2 = n;
        }
    }
    for (job, (s, kib, n)) in jobs.iter().zip(&best) {
        println!(
            "{job:<8} time {s:8.3} s (best of 3)  peak RSS {:7.1} MiB (highest of 3)  ({n} items)",
            *kib as f64 / 1024.0
        );
    }
    let (idle, read, samples, rep) = (best[0], best[1], best[2], best[3]);
    let time_ratio = rep.0 / read.0;
    let memory_ratio = rep.1 as f64 / read.1.max(1) as f64;
    let above = |kib: u64| kib.saturating_sub(idle.1) as f64 / 1024.0;
    println!(
        "above the process baseline ({:.1} MiB): plain read +{:.2} MiB, report +{:.2} MiB",
        idle.1 as f64 / 1024.0,
        above(read.1),
        above(rep.1)
    );
    println!(
        "report / semantic read (samples): time {:.2}x  peak memory {:.2}x",
        rep.0 / samples.0,
        rep.1 as f64 / samples.1.max(1) as f64
    );
    let verdict = |x: f64| if x < 2.0 { "met" } else { "NOT MET" };
    println!(
        "RESULT report / plain read (records): time {time_ratio:.2}x ({}), peak memory \
         {memory_ratio:.2}x ({}); target < 2x; {minutes} min log, {profile}",
        verdict(time_ratio),
        verdict(memory_ratio),
    );
}
