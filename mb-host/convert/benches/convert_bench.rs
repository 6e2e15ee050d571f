//! Conversion throughput against its floor, in one run.
//!
//! 1. Writes a synthetic ride in the box's format (mb_test_support::synth, streamed to split
//!    files of 64 MiB; not timed). Size: env `MB_BENCH_MB` (default 24 MB; the README's figures
//!    are measured with `MB_BENCH_MB=200`).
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
//! 7. Per topic, the JSON encoding alone (whole input only, after the worker pass): up to
//!    200 000 messages of the topic from the same ride, encoded by the topic's direct writer
//!    (`Message::encode`, `CanLayout::encode`) and by serde_json from the same message type;
//!    the difference times the topic's message count is what serde would add to the conversion.
//!
//! Run: `cargo bench -p mb-convert --bench convert_bench` (`MB_BENCH_MB=200` for the full size).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use mb_convert::topics::{self, Message, WithMessage};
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
    /// Per topic: encoding with the direct writer and with serde (whole input only).
    encoding: Vec<TopicCost>,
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

    // Pass 5: per topic, the direct writer against serde_json (whole input only).
    let encoding = if worker_pass {
        encoding_costs(&rides, &summary.messages_per_topic)
    } else {
        Vec::new()
    };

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
        encoding,
        output_bytes,
        level,
    }
}

/// One topic's JSON encoding: its messages in the conversion, and the time per message of the
/// direct writer and of serde_json for the same message values.
struct TopicCost {
    topic: String,
    messages: u64,
    fast_ns: f64,
    serde_ns: f64,
}

/// Messages of each topic kept for [`encoding_costs`].
const PER_TOPIC: usize = 200_000;

/// The ride's messages, up to [`PER_TOPIC`] per topic, as the conversion makes them.
#[derive(Default)]
struct Collected {
    samples: BTreeMap<&'static str, Vec<(u64, mb_rides::Sample)>>,
    attitudes: Vec<mb_rides::semantic::Attitude>,
    frames: Vec<mb_rides::HostFrame>,
    can: BTreeMap<String, Vec<mb_rides::decode::DecodedMessage>>,
}

impl Collected {
    fn sample(&mut self, t: u64, sample: mb_rides::Sample) {
        if let mb_rides::Sample::Attitude(a) = &sample {
            if self.attitudes.len() < PER_TOPIC {
                self.attitudes.push(*a);
            }
        }
        let list = self
            .samples
            .entry(topics::sample_topic(&sample))
            .or_default();
        if list.len() < PER_TOPIC {
            list.push((t, sample));
        }
    }
}

/// Appends serde_json's encoding of a sample's message.
struct Serde<'o>(&'o mut Vec<u8>);

impl WithMessage for Serde<'_> {
    type Out = ();
    fn with<M: Message>(self, message: &M) {
        topics::serde_payload(self.0, message);
    }
}

/// Time per item of the direct writer and of serde_json over `items`, best of five rounds each,
/// the two taking turns (so that both see the same machine); the buffer is reused, as the
/// writer's chunk buffer is.
fn per_item<T>(
    items: &[T],
    mut fast: impl FnMut(&mut Vec<u8>, &T),
    mut serde: impl FnMut(&mut Vec<u8>, &T),
) -> (f64, f64) {
    let mut buf = Vec::with_capacity(4096);
    let mut round = |encode: &mut dyn FnMut(&mut Vec<u8>, &T)| {
        let t = Instant::now();
        for item in items {
            buf.clear();
            encode(&mut buf, item);
        }
        std::hint::black_box(&buf);
        t.elapsed().as_secs_f64() * 1e9 / items.len().max(1) as f64
    };
    let (mut best_fast, mut best_serde) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        best_fast = best_fast.min(round(&mut fast));
        best_serde = best_serde.min(round(&mut serde));
    }
    (best_fast, best_serde)
}

fn encoding_costs(rides: &mb_rides::Rides, counts: &BTreeMap<String, u64>) -> Vec<TopicCost> {
    let mut c = Collected::default();
    for session in &rides.sessions {
        let mut extractor = Extractor::for_session(session);
        for timed in session.records() {
            let t = timed.time_ns;
            match &timed.record {
                Record::Can(frame) => {
                    if c.frames.len() < PER_TOPIC {
                        c.frames.push(frame.clone());
                    }
                    if let Some(msg) = mb_rides::decode::decode(frame) {
                        extractor.feed_message(&msg, &mut |s| c.sample(t, s));
                        let list = c
                            .can
                            .entry(topics::can_message_topic(msg.spec))
                            .or_default();
                        if list.len() < PER_TOPIC {
                            list.push(msg);
                        }
                    }
                }
                r => {
                    let mut kept = Vec::new();
                    extractor.feed_record(r, &mut |s| kept.push(s));
                    for s in kept {
                        c.sample(t, s);
                    }
                }
            }
        }
    }
    let count = |topic: &str| counts.get(topic).copied().unwrap_or(0);
    let mut costs = Vec::new();
    let mut add = |topic: &str, (fast_ns, serde_ns): (f64, f64)| {
        costs.push(TopicCost {
            topic: topic.to_string(),
            messages: count(topic),
            fast_ns,
            serde_ns,
        })
    };
    let frames = &c.frames;
    add(
        topics::CAN_RAW,
        per_item(frames, topics::encode_can_raw, |b, f| {
            topics::serde_payload(b, &topics::messages::CanRaw::from(f))
        }),
    );
    for (topic, samples) in &c.samples {
        add(
            topic,
            per_item(
                samples,
                |b, (t, s)| {
                    topics::encode_sample(b, *t, s);
                },
                |b, (t, s)| topics::with_message(*t, s, Serde(b)),
            ),
        );
    }
    add(
        topics::IMU_EULER,
        per_item(&c.attitudes, topics::encode_euler, |b, a| {
            topics::serde_payload(b, &topics::messages::ImuEuler::from(a))
        }),
    );
    for (topic, msgs) in &c.can {
        let layout = topics::CanLayout::new(msgs[0].spec);
        add(
            topic,
            per_item(
                msgs,
                |b, m| layout.encode(b, m),
                |b, m| topics::serde_payload(b, &topics::CanSignals(m)),
            ),
        );
    }
    costs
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
    println!("  JSON encoding per topic: direct writer vs serde_json, same message values");
    println!(
        "    {:<28} {:>9} {:>9} {:>9} {:>7} {:>10}",
        "topic", "messages", "fast ns", "serde ns", "serde/", "serde adds"
    );
    let mut added = 0.0;
    for c in &full.encoding {
        let extra = (c.serde_ns - c.fast_ns) * c.messages as f64 / 1e9;
        added += extra;
        println!(
            "    {:<28} {:>9} {:>9.1} {:>9.1} {:>6.2}x {:>8.3} s",
            c.topic,
            c.messages,
            c.fast_ns,
            c.serde_ns,
            c.serde_ns / c.fast_ns.max(1e-9),
            extra
        );
    }
    println!(
        "    serde everywhere would add {:.3} s to the {:.3} s conversion ({:.2} x floor -> {:.2} x)",
        added,
        secs,
        secs / floor,
        (secs + added) / floor
    );
}
