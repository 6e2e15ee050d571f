//! Conversion throughput against its floor, in one run.
//!
//! 1. Writes a synthetic ride in the box's format (mb_rides::synth, streamed to split files of
//!    64 MiB; not timed). Size: env `MB_BENCH_MB` (default 24 MB; the README's figures are
//!    measured with `MB_BENCH_MB=200`).
//! 2. Converts it to MCAP on one thread (zstd on the converting thread, the writer's level),
//!    timing the whole conversion. The writer reports how long its zstd calls on the chunks took
//!    (the chunks hold the message records: payload plus MCAP framing, schemas, channels).
//! 3. In the same run, the floor: the conversion runs a second time and the very message payload
//!    bytes the writer received (tapped) are cut into chunks of the writer's chunk size and
//!    compressed with zstd alone at the same level (one reused context, as the writer uses),
//!    timed alone.
//! 4. For the breakdown, a third pass reads and decodes the input exactly as the conversion does
//!    (records in log-time order, DBC decoding, semantic samples) without encoding or writing.
//! 5. For comparison (not the target, which is one core): the conversion once more with the
//!    writer's zstd on its worker thread, as the CLI does by default on 2+ cores.
//! 6. Peak RSS (VmHWM) after converting a quarter of the input and after the whole input (each
//!    taken before the worker pass, which only the whole input gets): equal
//!    figures show that memory does not grow with the input.
//!
//! Run: `cargo bench -p mb-convert --bench convert_bench` (`MB_BENCH_MB=200` for the full size).

use std::path::Path;
use std::time::{Duration, Instant};

use mb_convert::{convert_rides_tapped, ConvertOptions};
use mb_rides::semantic::Extractor;
use mb_rides::Record;
use mb_test_support::synth::{write_session, SynthOptions};

fn vm_hwm_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

struct Run {
    input_bytes: u64,
    messages: u64,
    message_bytes: u64,
    chunk_bytes: u64,
    convert: Duration,
    writer_zstd: Duration,
    floor: Duration,
    floor_compressed: u64,
    decode: Duration,
    with_worker: Option<Duration>,
    /// VmHWM after the one-thread passes (before the worker pass).
    hwm_kb: Option<u64>,
    output_bytes: u64,
    level: i32,
}

fn run(dir: &Path, mb: f64, worker_pass: bool) -> Run {
    let logs = dir.join(format!("logs-{mb}"));
    // The synthetic ride writes ~14.1 kB of log per second: duration for the wanted size.
    let seconds = mb * 1e6 / 14_100.0;
    let written = write_session(
        &SynthOptions {
            duration_s: seconds,
            split_bytes: 64 << 20,
            ..SynthOptions::default()
        },
        &logs,
    )
    .expect("write synthetic ride");
    let rides = mb_rides::discover(&[&logs]).expect("discover");
    let out = dir.join(format!("bench-{mb}.mcap"));
    let options = ConvertOptions {
        progress: false,
        compression_threads: Some(0),
        ..ConvertOptions::new(&out)
    };
    let level = mb_convert::convert::zstd_level(options.compression_level);

    // Pass 1: the conversion alone, timed.
    let t0 = Instant::now();
    let summary =
        convert_rides_tapped(&rides, &options, &mut |_| {}, &mut |_| {}).expect("convert");
    let convert_time = t0.elapsed();
    let output_bytes = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);

    // Pass 2: the same conversion again, its message payloads tapped into the floor: chunks of
    // the writer's chunk size, zstd at the writer's level, one reused context; timed alone.
    let chunk = options.chunk_size as usize;
    let mut ctx = zstd::bulk::Compressor::new(level).expect("zstd");
    let mut pending: Vec<u8> = Vec::with_capacity(chunk + 4096);
    let mut zbuf: Vec<u8> = Vec::new();
    let mut floor = Duration::ZERO;
    let mut floor_compressed = 0u64;
    let mut compress = |buf: &mut Vec<u8>, floor: &mut Duration| {
        zbuf.clear();
        zbuf.reserve(zstd::zstd_safe::compress_bound(buf.len()));
        let t = Instant::now();
        let n = ctx.compress_to_buffer(&buf[..], &mut zbuf).expect("zstd");
        *floor += t.elapsed();
        floor_compressed += n as u64;
        buf.clear();
    };
    let _ = convert_rides_tapped(&rides, &options, &mut |_| {}, &mut |msg| {
        pending.extend_from_slice(msg.data);
        if pending.len() >= chunk {
            compress(&mut pending, &mut floor);
        }
    })
    .expect("convert");
    if !pending.is_empty() {
        compress(&mut pending, &mut floor);
    }

    // Pass 3: reading and decoding alone (what the conversion does before encoding).
    let t = Instant::now();
    let mut samples = 0u64;
    for session in &rides.sessions {
        let mut extractor = Extractor::for_session(session);
        for timed in session.records() {
            match &timed.record {
                Record::Can(frame) => {
                    if let Some(msg) = mb_rides::decode::decode(frame) {
                        extractor.feed_message(&msg, &mut |_| samples += 1);
                    }
                }
                r => extractor.feed_record(r, &mut |_| samples += 1),
            }
        }
    }
    let decode = t.elapsed();
    std::hint::black_box(samples);

    let hwm_kb = vm_hwm_kb();

    // Pass 4: the conversion with the zstd worker thread (two cores), after the peak RSS of the
    // one-thread passes was taken.
    let with_worker = worker_pass.then(|| {
        let worker_options = ConvertOptions {
            compression_threads: Some(1),
            ..options.clone()
        };
        let t = Instant::now();
        let _ = convert_rides_tapped(&rides, &worker_options, &mut |_| {}, &mut |_| {})
            .expect("convert with the worker");
        t.elapsed()
    });

    // Free the disk before the next, larger run.
    let _ = std::fs::remove_dir_all(&logs);
    let _ = std::fs::remove_file(&out);
    assert_eq!(summary.input_bytes, written.bytes);
    Run {
        input_bytes: written.bytes,
        messages: summary.messages,
        message_bytes: summary.message_bytes,
        chunk_bytes: summary.writer.chunk_bytes,
        convert: convert_time,
        writer_zstd: summary.writer.zstd,
        floor,
        floor_compressed,
        decode,
        with_worker,
        hwm_kb,
        output_bytes,
        level,
    }
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` would too: only run as a bench.
    let mb: f64 = std::env::var("MB_BENCH_MB")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24.0);
    let dir = tempfile::tempdir().expect("bench dir");

    let quarter = run(dir.path(), mb / 4.0, false);
    let full = run(dir.path(), mb, true);
    let (hwm_quarter, hwm_full) = (quarter.hwm_kb, full.hwm_kb);
    drop(dir);

    let secs = full.convert.as_secs_f64();
    let floor = full.floor.as_secs_f64().max(1e-9);
    println!(
        "convert_bench: synthetic box log, one thread, zstd level {}, {} KiB chunks",
        full.level,
        ConvertOptions::new("x").chunk_size / 1024
    );
    println!(
        "  input            {:>10.1} MB  ({} messages, {:.1} MB of JSON payload, {:.1} MB of chunk records, MCAP {:.1} MB)",
        full.input_bytes as f64 / 1e6,
        full.messages,
        full.message_bytes as f64 / 1e6,
        full.chunk_bytes as f64 / 1e6,
        full.output_bytes as f64 / 1e6
    );
    println!("  conversion       {:>10.3} s", secs);
    println!(
        "  throughput       {:>10.0} messages/s  {:>8.1} input MB/s",
        full.messages as f64 / secs,
        full.input_bytes as f64 / 1e6 / secs
    );
    println!(
        "  zstd alone       {:>10.3} s   (floor: the same payload bytes, same level, same chunk size; {:.1} MB out)",
        floor,
        full.floor_compressed as f64 / 1e6
    );
    println!(
        "  ratio            {:>10.2} x   conversion / zstd floor (target <= 2.00)",
        secs / floor
    );
    println!(
        "  ratio (records)  {:>10.2} x   conversion / the writer's zstd on its chunk records (payload + the 31-byte MCAP framing of each message)",
        secs / full.writer_zstd.as_secs_f64().max(1e-9)
    );
    println!("  breakdown of the conversion:");
    println!(
        "    read + decode  {:>10.3} s   ({:.2} x floor; log-time order, DBC decoding, semantic samples, no output)",
        full.decode.as_secs_f64(),
        full.decode.as_secs_f64() / floor
    );
    println!(
        "    writer zstd    {:>10.3} s   ({:.2} x floor; the chunks: payload + MCAP framing)",
        full.writer_zstd.as_secs_f64(),
        full.writer_zstd.as_secs_f64() / floor
    );
    let rest = secs - full.decode.as_secs_f64() - full.writer_zstd.as_secs_f64();
    println!(
        "    the rest       {:>10.3} s   ({:.2} x floor; JSON encoding, records, indexes, CRCs, file writes)",
        rest,
        rest / floor
    );
    if let Some(with_worker) = full.with_worker {
        println!(
            "  with the zstd worker thread (2 cores, the CLI default there): {:.3} s, {:.2} x floor",
            with_worker.as_secs_f64(),
            with_worker.as_secs_f64() / floor
        );
    }
    let kb = |v: Option<u64>| {
        v.map_or("n/a".to_string(), |k| {
            format!("{:.1} MB", k as f64 / 1024.0)
        })
    };
    println!(
        "  peak RSS (VmHWM) {:>10} after {:.1} MB input, {} after {:.1} MB input",
        kb(hwm_quarter),
        quarter.input_bytes as f64 / 1e6,
        kb(hwm_full),
        full.input_bytes as f64 / 1e6
    );
}
