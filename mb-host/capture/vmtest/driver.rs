//! `mb-capture-vmtest`: the real-kernel tests of `mb-host capture` / `replay`, run on a vcan
//! interface (inside the QEMU VM that `vmtest/run.sh` boots, or directly on a host with vcan).
//!
//! ```text
//! mb-capture-vmtest all --mb-host PATH --iface vcan0 --work DIR --sample LOG [--sample LOG]...
//! ```
//!
//! Each test prints `VMTEST <name>: PASS|FAIL <details>`; the last line is
//! `VMTEST SUMMARY: passed=N failed=M` and the exit code is 0 only if all passed. The load
//! sender runs in this process (a thread) so the tests know exactly what was sent when.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use mb_capture::capture::host_event;
use mb_capture::replay::{self, Item, Scheduler};
use mb_capture::socket::{self, Sender, CAN_EFF_FLAG};
use mb_rides::mb_log::{CanFrame, Direction, EventCode, RecordKind};
use mb_rides::{Record, Session};

type TestResult = Result<String, String>;
type Test = Box<dyn Fn(&Config) -> TestResult>;

struct Config {
    mb_host: PathBuf,
    iface: String,
    work: PathBuf,
    samples: Vec<PathBuf>,
    load_seconds: f64,
    /// Bound on |captured interval - recorded interval| for the replay round trip, µs.
    timing_bound_us: u64,
    only: Vec<String>,
    /// Also replay a synthetic scooter ride in the box's own format (mb-rides synth) this long.
    synth_seconds: f64,
}

fn parse_args() -> Result<Config, String> {
    let mut args = std::env::args().skip(1);
    let cmd = args.next().unwrap_or_default();
    if cmd != "all" {
        return Err(
            "usage: mb-capture-vmtest all --mb-host PATH --iface IFACE --work DIR \
                    --sample LOG... [--synth-seconds S] [--load-seconds S] [--timing-bound-us US] \
                    [--only NAME,...]"
                .into(),
        );
    }
    let mut c = Config {
        mb_host: PathBuf::from("mb-host"),
        iface: "vcan0".into(),
        work: std::env::temp_dir().join("mb-vmtest"),
        samples: vec![],
        load_seconds: 10.0,
        timing_bound_us: 20_000,
        only: vec![],
        synth_seconds: 0.0,
    };
    while let Some(a) = args.next() {
        let mut v = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--mb-host" => c.mb_host = v()?.into(),
            "--iface" => c.iface = v()?,
            "--work" => c.work = v()?.into(),
            "--sample" => c.samples.push(v()?.into()),
            "--load-seconds" => c.load_seconds = v()?.parse().map_err(|e| format!("{e}"))?,
            "--timing-bound-us" => c.timing_bound_us = v()?.parse().map_err(|e| format!("{e}"))?,
            "--only" => c.only = v()?.split(',').map(str::to_owned).collect(),
            "--synth-seconds" => c.synth_seconds = v()?.parse().map_err(|e| format!("{e}"))?,
            other => return Err(format!("unknown option {other}")),
        }
    }
    Ok(c)
}

fn sh(cmd: &str, args: &[&str]) -> Result<(), String> {
    let out = Command::new(cmd)
        .args(args)
        .output()
        .map_err(|e| format!("{cmd}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{cmd} {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// A running `mb-host capture`.
struct Capture {
    child: Child,
    dir: PathBuf,
}

impl Capture {
    fn start(c: &Config, name: &str, extra: &[&str]) -> Result<Self, String> {
        let dir = c.work.join(name);
        let _ = std::fs::remove_dir_all(&dir);
        let child = Command::new(&c.mb_host)
            .args(["capture", "--iface", &c.iface, "-o"])
            .arg(&dir)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("starting {}: {e}", c.mb_host.display()))?;
        let first = mb_capture::sink::split_path(&dir, 1, 0);
        // The file exists once the socket is bound and the header is written.
        let t0 = Instant::now();
        while !first.exists() {
            if t0.elapsed() > Duration::from_secs(20) {
                return Err(format!(
                    "capture did not create {} in 20 s",
                    first.display()
                ));
            }
            thread::sleep(Duration::from_millis(10));
        }
        Ok(Self { child, dir })
    }

    fn signal(&self, sig: &str) -> Result<(), String> {
        sh("kill", &["-s", sig, &self.child.id().to_string()])
    }

    /// Wait for exit; (exit code or None if killed by a signal, stdout, stderr).
    fn wait(self) -> Result<(Option<i32>, String, String, PathBuf), String> {
        let out = self
            .child
            .wait_with_output()
            .map_err(|e| format!("waiting for capture: {e}"))?;
        Ok((
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
            self.dir,
        ))
    }
}

/// What a capture folder decodes to.
#[derive(Default)]
struct Decoded {
    frames: Vec<(u64, CanFrame)>,
    dropped: u64,
    events: Vec<(u64, EventCode, u32, u32)>,
    issues: Vec<String>,
    data_loss_issues: usize,
    rtc_syncs: usize,
}

fn only_session(path: &Path) -> Result<Session, String> {
    let rides = mb_rides::discover(&[path]).map_err(|e| format!("{}: {e}", path.display()))?;
    let n = rides.sessions.len();
    rides
        .sessions
        .into_iter()
        .next()
        .filter(|_| n == 1)
        .ok_or(format!("{}: {n} sessions, expected 1", path.display()))
}

fn decode(dir: &Path) -> Result<Decoded, String> {
    let session = only_session(dir)?;
    let mut d = Decoded::default();
    for t in session.records() {
        match &t.record {
            Record::Can(_) => {
                if let Some(Item::Frame(f)) = replay::item(&t) {
                    d.frames.push((f.t_us, f.frame));
                } else {
                    d.issues.push("error or FD frame in a vcan capture".into());
                }
            }
            Record::Box(RecordKind::Event(e)) => {
                d.events
                    .push((t.mono_us.unwrap_or(0), e.code, e.arg0, e.arg1))
            }
            Record::Box(RecordKind::RtcSync(_)) => d.rtc_syncs += 1,
            Record::Box(_) => {}
            Record::Issue(i) => {
                if i.kind == mb_rides::IssueKind::DroppedRecords {
                    d.dropped += i.count.unwrap_or(0);
                } else {
                    if i.kind.is_data_loss() {
                        d.data_loss_issues += 1;
                    }
                    d.issues.push(format!("{i:?}"));
                }
            }
        }
    }
    Ok(d)
}

/// A frame of the load pattern: DLC cycles 0..=8, ids cycle, the sequence number in the data
/// (first 4 bytes when they fit, else the id carries it: DLC < 4 frames use id 0x100 + seq % 256).
fn load_frame(seq: u64) -> CanFrame {
    let dlc = (seq % 9) as u8;
    let mut data = [0u8; 8];
    let s = (seq as u32).to_le_bytes();
    let n = usize::from(dlc.min(4));
    data[..n].copy_from_slice(&s[..n]);
    for (i, b) in data.iter_mut().enumerate().take(usize::from(dlc)).skip(4) {
        *b = (seq as u8).wrapping_add(i as u8);
    }
    let can_id = if seq % 7 == 3 {
        0x1800_0000 | (seq as u32 & 0xFFFF) | CAN_EFF_FLAG
    } else {
        0x100 + (seq as u32 % 0x500)
    };
    socket::frame(can_id, dlc, data)
}

/// Nominal bit length on a 500 kbit/s bus (no stuff bits: a conservative, faster-than-real
/// pace): standard 47 + 8 * DLC bits incl. EOF, extended +20, plus 3 bits interframe space.
fn bus_us(f: &CanFrame) -> u64 {
    let bits = 47 + 8 * u64::from(f.dlc.min(8)) + 3 + if f.extended { 20 } else { 0 };
    bits * 2
}

/// Sends the load pattern in a thread; `sent` counts frames handed to the kernel.
struct Load {
    sent: Arc<AtomicU64>,
    failed_sends: Arc<AtomicU64>,
    handle: thread::JoinHandle<Result<(), String>>,
}

impl Load {
    /// `paced`: at the 500 kbit/s bus rate (full load); else as fast as possible.
    /// `tolerate_errors`: keep going when sends fail (interface down).
    fn start(
        iface: &str,
        seconds: f64,
        paced: bool,
        tolerate_errors: bool,
    ) -> Result<Self, String> {
        let sender = Sender::open(iface).map_err(|e| format!("sender on {iface}: {e}"))?;
        let sent = Arc::new(AtomicU64::new(0));
        let failed_sends = Arc::new(AtomicU64::new(0));
        let (s, fsends) = (Arc::clone(&sent), Arc::clone(&failed_sends));
        let handle = thread::spawn(move || {
            let mut sched = Scheduler::new(1.0);
            let start = Instant::now();
            let end = Duration::from_secs_f64(seconds);
            let mut bus_t = 0u64;
            let mut seq = 0u64;
            while start.elapsed() < end {
                let f = load_frame(seq);
                if paced {
                    let due = start + Duration::from_nanos(sched.due_ns(bus_t));
                    bus_t += bus_us(&f);
                    let now = Instant::now();
                    if due > now {
                        thread::sleep(due - now);
                    }
                }
                match sender.send(
                    &f,
                    Duration::from_millis(if tolerate_errors { 0 } else { 500 }),
                ) {
                    Ok(()) => {
                        seq += 1;
                        s.store(seq, Ordering::Release);
                    }
                    Err(e) if tolerate_errors => {
                        let _ = e;
                        fsends.fetch_add(1, Ordering::Relaxed);
                        thread::sleep(Duration::from_millis(1));
                    }
                    Err(e) => return Err(format!("send {seq}: {e}")),
                }
            }
            Ok(())
        });
        Ok(Self {
            sent,
            failed_sends,
            handle,
        })
    }

    fn sent(&self) -> u64 {
        self.sent.load(Ordering::Acquire)
    }

    fn join(self) -> Result<(u64, u64), String> {
        self.handle
            .join()
            .map_err(|_| "sender thread panicked".to_string())??;
        Ok((
            self.sent.load(Ordering::Acquire),
            self.failed_sends.load(Ordering::Relaxed),
        ))
    }
}

/// The captured frames must be exactly load frames 0..n in order.
fn check_sequence(frames: &[(u64, CanFrame)], n: u64) -> Result<(), String> {
    if frames.len() as u64 != n {
        return Err(format!("{} frames captured, {n} expected", frames.len()));
    }
    for (i, (_, f)) in frames.iter().enumerate() {
        let want = load_frame(i as u64);
        if *f != want {
            return Err(format!("frame {i}: captured {f:?}, sent {want:?}"));
        }
    }
    Ok(())
}

/// The captured frames must be load frames in sent order, possibly with holes; returns the
/// number of holes (frames missing between captured ones).
fn check_subsequence(frames: &[(u64, CanFrame)], sent: u64) -> Result<u64, String> {
    let mut next = 0u64;
    let mut missing = 0;
    for (i, (_, f)) in frames.iter().enumerate() {
        let start = next;
        while next < sent && load_frame(next) != *f {
            next += 1;
        }
        if next == sent {
            return Err(format!(
                "captured frame {i} ({f:?}) is not among the frames sent after {start}"
            ));
        }
        missing += next - start;
        next += 1;
    }
    Ok(missing)
}

fn sleep_s(s: f64) {
    thread::sleep(Duration::from_secs_f64(s));
}

// ---------------------------------------------------------------------------------------------

fn test_missing_interface(c: &Config) -> TestResult {
    let dir = c.work.join("missing");
    let out = Command::new(&c.mb_host)
        .args(["capture", "--iface", "nosuchcan0", "-o"])
        .arg(&dir)
        .args(["--duration", "1"])
        .output()
        .map_err(|e| e.to_string())?;
    let err = String::from_utf8_lossy(&out.stderr);
    let want = "error: CAN interface `nosuchcan0` not found";
    if out.status.code() != Some(1) || !err.contains(want) {
        return Err(format!("exit {:?}, stderr: {err}", out.status.code()));
    }
    if dir.exists() {
        return Err("output folder created for a missing interface".into());
    }
    // Down interface: its own message.
    sh("ip", &["link", "add", "dev", "vcandown0", "type", "vcan"])?;
    let out = Command::new(&c.mb_host)
        .args(["capture", "--iface", "vcandown0", "-o"])
        .arg(&dir)
        .output()
        .map_err(|e| e.to_string())?;
    let _ = sh("ip", &["link", "del", "vcandown0"]);
    let err2 = String::from_utf8_lossy(&out.stderr);
    if out.status.code() != Some(1) || !err2.contains("`vcandown0` is down") {
        return Err(format!(
            "down interface: exit {:?}, stderr: {err2}",
            out.status.code()
        ));
    }
    // Replay has the same check.
    let out = Command::new(&c.mb_host)
        .args(["replay", "--iface", "nosuchcan0"])
        .args(&c.samples[..1])
        .output()
        .map_err(|e| e.to_string())?;
    let err3 = String::from_utf8_lossy(&out.stderr);
    if out.status.code() != Some(1) || !err3.contains(want) {
        return Err(format!(
            "replay: exit {:?}, stderr: {err3}",
            out.status.code()
        ));
    }
    Ok(format!(
        "exit 1, `{}`",
        err.lines().next().unwrap_or("").trim()
    ))
}

fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted.get(i).copied().unwrap_or(0)
}

fn test_replay_roundtrip(c: &Config, sample: &Path) -> TestResult {
    let session = only_session(sample)?;
    // The capture receives every replayed frame, whichever way the box logged it.
    let original: Vec<(u64, CanFrame)> = replay::items(&session)
        .filter_map(|i| match i {
            Item::Frame(f) => Some((
                f.t_us,
                CanFrame {
                    direction: Direction::Rx,
                    ..f.frame
                },
            )),
            Item::Skipped(_) => None,
        })
        .collect();
    let name = format!(
        "roundtrip-{}",
        sample.file_stem().and_then(|s| s.to_str()).unwrap_or("x")
    );
    let cap = Capture::start(c, &name, &["--timestamps", "software"])?;
    let out = Command::new(&c.mb_host)
        .args(["replay", "--iface", &c.iface])
        .arg(sample)
        .output()
        .map_err(|e| e.to_string())?;
    let replay_out = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        let _ = cap.signal("INT");
        return Err(format!(
            "replay failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    sleep_s(0.3);
    cap.signal("INT")?;
    let (code, _, stderr, dir) = cap.wait()?;
    if code != Some(0) {
        return Err(format!("capture exit {code:?}: {stderr}"));
    }
    let d = decode(&dir)?;
    if !d.issues.is_empty() || d.dropped != 0 {
        return Err(format!("issues {:?}, dropped {}", d.issues, d.dropped));
    }
    if d.frames.len() != original.len() {
        return Err(format!(
            "{} frames captured, {} replayed",
            d.frames.len(),
            original.len()
        ));
    }
    for (i, ((_, a), (_, b))) in d.frames.iter().zip(&original).enumerate() {
        if a != b {
            return Err(format!("frame {i}: captured {a:?}, recorded {b:?}"));
        }
    }
    // Timing: each captured frame's offset from the first vs the recorded offset.
    let (c0, o0) = (d.frames[0].0, original[0].0);
    let mut errs: Vec<u64> = d
        .frames
        .iter()
        .zip(&original)
        .map(|((ct, _), (ot, _))| {
            (i128::from(ct - c0) - i128::from(ot.saturating_sub(o0))).unsigned_abs() as u64
        })
        .collect();
    if let Some(i) = errs.iter().position(|&e| e > 5_000) {
        let lo = i.saturating_sub(3);
        let around: Vec<String> = (lo..(i + 3).min(errs.len()))
            .map(|k| {
                format!(
                    "#{k}: rec +{} cap +{}",
                    original[k].0 - o0,
                    d.frames[k].0 - c0
                )
            })
            .collect();
        println!(
            "VMTEST diag first error > 5 ms at frame {i}: {}",
            around.join(", ")
        );
    }
    let along: Vec<String> = [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0]
        .iter()
        .map(|q| {
            let i = ((errs.len() - 1) as f64 * q) as usize;
            format!("{}", errs.get(i).copied().unwrap_or(0))
        })
        .collect();
    errs.sort_unstable();
    let worst = errs.last().copied().unwrap_or(0);
    let summary = replay_out
        .lines()
        .find(|l| l.starts_with("replay-summary"))
        .unwrap_or("")
        .to_owned();
    let detail = format!(
        "{} frames identical and in order; timing error |captured - recorded| p50 {} us, p99 {} us, \
         max {} us (bound {} us); along the log (0..100 %): {} us; {summary}",
        original.len(),
        percentile(&errs, 0.5),
        percentile(&errs, 0.99),
        worst,
        c.timing_bound_us,
        along.join(" ")
    );
    if worst > c.timing_bound_us {
        return Err(detail);
    }
    Ok(detail)
}

/// Where the kernel's software receive timestamp is taken on this kernel: compares it with the
/// send time (a frame every 2 ms, receiver in this process). Diagnostic, always passes unless
/// the socket path fails.
fn test_timestamp_path(c: &Config) -> TestResult {
    use mb_capture::clock;
    use mb_capture::socket::{Receiver, TimestampMode};
    let mut rx = Receiver::open(
        &c.iface,
        &[],
        TimestampMode::Software,
        1 << 20,
        Duration::from_millis(100),
    )
    .map_err(|e| e.to_string())?;
    let tx = Sender::open(&c.iface).map_err(|e| e.to_string())?;
    let (mut stamp_minus_send, mut read_minus_send) = (vec![], vec![]);
    for i in 0..500u64 {
        let f = load_frame(i);
        let sent = clock::mono_ns();
        tx.send(&f, Duration::from_secs(1))
            .map_err(|e| e.to_string())?;
        let r = rx
            .recv()
            .map_err(|e| e.to_string())?
            .ok_or("no frame within 100 ms")?;
        let read = clock::mono_ns();
        let stamp = clock::realtime_ns_to_mono_us(r.software_ns.ok_or("no timestamp")?) * 1000;
        stamp_minus_send.push(stamp as i64 - sent as i64);
        read_minus_send.push(read as i64 - sent as i64);
        thread::sleep(Duration::from_millis(2));
    }
    stamp_minus_send.sort_unstable();
    read_minus_send.sort_unstable();
    let q = |v: &[i64], p: f64| v[((v.len() - 1) as f64 * p) as usize] / 1000;
    Ok(format!(
        "kernel timestamp - send time: p1 {} p50 {} p99 {} us; read - send: p50 {} p99 {} us",
        q(&stamp_minus_send, 0.01),
        q(&stamp_minus_send, 0.5),
        q(&stamp_minus_send, 0.99),
        q(&read_minus_send, 0.5),
        q(&read_minus_send, 0.99)
    ))
}

fn test_full_load(c: &Config) -> TestResult {
    let cap = Capture::start(c, "fullload", &[])?;
    let started = Instant::now();
    let load = Load::start(&c.iface, c.load_seconds, true, false)?;
    let (sent, _) = load.join()?;
    let secs = started.elapsed().as_secs_f64();
    sleep_s(0.5);
    cap.signal("INT")?;
    let (code, stdout, stderr, dir) = cap.wait()?;
    if code != Some(0) {
        return Err(format!("capture exit {code:?}: {stderr}"));
    }
    let d = decode(&dir)?;
    if !d.issues.is_empty() || d.dropped != 0 {
        return Err(format!("issues {:?}, dropped {}", d.issues, d.dropped));
    }
    check_sequence(&d.frames, sent)?;
    let stopped = d.events.iter().any(|e| e.1 == EventCode::RecordingStop);
    if !stopped {
        return Err("no RecordingStop event after SIGINT".into());
    }
    if d.rtc_syncs < (c.load_seconds as usize) {
        return Err(format!("only {} RTC-sync records", d.rtc_syncs));
    }
    Ok(format!(
        "{sent} frames in {secs:.1} s ({:.0} frames/s, 500 kbit/s bus pace), all captured in order, \
         0 dropped, clean SIGINT stop, {} RTC syncs; {}",
        sent as f64 / secs,
        d.rtc_syncs,
        stdout.trim()
    ))
}

/// `/proc/net/softnet_stat` drops (column 2, all CPUs): frames the kernel lost before any
/// socket (netdev backlog), invisible to SO_RXQ_OVFL.
fn backlog_drops() -> u64 {
    std::fs::read_to_string("/proc/net/softnet_stat")
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.split_whitespace().nth(1))
        .filter_map(|h| u64::from_str_radix(h, 16).ok())
        .sum()
}

fn test_overflow_accounting(c: &Config) -> TestResult {
    // A tiny receive queue and an unpaced flood: the kernel must drop, and every drop must be
    // in the log (captured + logged drops + backlog drops = sent).
    let cap = Capture::start(c, "overflow", &["--rcvbuf", "1"])?;
    let backlog0 = backlog_drops();
    let load = Load::start(&c.iface, 3.0, false, false)?;
    let (sent, _) = load.join()?;
    sleep_s(0.5);
    // The kernel reports the counter with the next frame received: send one marker.
    let marker = socket::frame(0x7FF, 1, [0xAA, 0, 0, 0, 0, 0, 0, 0]);
    Sender::open(&c.iface)
        .and_then(|s| s.send(&marker, Duration::from_secs(1)))
        .map_err(|e| e.to_string())?;
    sleep_s(0.5);
    let backlog = backlog_drops() - backlog0;
    cap.signal("TERM")?;
    let (code, _, stderr, dir) = cap.wait()?;
    if code != Some(0) {
        return Err(format!("capture exit {code:?} after SIGTERM: {stderr}"));
    }
    let d = decode(&dir)?;
    let captured = d.frames.len() as u64 - 1;
    let detail = format!(
        "sent {sent}, captured {captured}, logged as dropped (SO_RXQ_OVFL) {}, netdev backlog drops {backlog}",
        d.dropped
    );
    if captured + d.dropped + backlog != sent || d.dropped == 0 {
        return Err(detail);
    }
    // What was captured is in order (a subsequence of the sent pattern).
    check_subsequence(&d.frames[..d.frames.len() - 1], sent)
        .map_err(|e| format!("{detail}; {e}"))?;
    Ok(detail)
}

fn test_kill9(c: &Config) -> TestResult {
    let cap = Capture::start(c, "kill9", &[])?;
    let load = Load::start(&c.iface, 4.0, true, false)?;
    sleep_s(2.5);
    let sent_at_kill = load.sent();
    cap.signal("KILL")?;
    let killed_at = Instant::now();
    let (sent, _) = load.join()?;
    let (code, _, _, dir) = cap.wait()?;
    if code.is_some() {
        return Err(format!("capture exited with {code:?}, not killed"));
    }
    let _ = killed_at;
    let d = decode(&dir)?;
    let n = d.frames.len() as u64;
    check_sequence(&d.frames, n)
        .map_err(|e| format!("{e}; logged drops {}, issues {:?}", d.dropped, d.issues))?;
    let lost = sent_at_kill.saturating_sub(n);
    let rate = sent as f64 / 4.0;
    let lost_ms = lost as f64 / rate * 1000.0;
    let conv = convert_check(c, &dir)?;
    let detail = format!(
        "{n} frames in the file, {sent_at_kill} sent before the kill: lost the last {lost} \
         ({lost_ms:.0} ms at {rate:.0} frames/s; bound 1000 ms); issues {:?}; {conv}",
        d.issues
    );
    if lost_ms > 1000.0 || d.data_loss_issues > 1 {
        return Err(detail);
    }
    Ok(detail)
}

/// `mb-host convert` on a capture folder, when this mb-host has the subcommand; else the
/// mb-rides decode done by the caller is the check.
fn convert_check(c: &Config, dir: &Path) -> Result<String, String> {
    let help = Command::new(&c.mb_host)
        .arg("--help")
        .output()
        .map_err(|e| e.to_string())?;
    let help = String::from_utf8_lossy(&help.stdout);
    let has = |sub: &str| help.lines().any(|l| l.trim_start().starts_with(sub));
    if has("convert") {
        let out_file = dir.with_extension("mcap");
        let out = Command::new(&c.mb_host)
            .arg("convert")
            .arg(dir)
            .arg("-o")
            .arg(&out_file)
            .output()
            .map_err(|e| e.to_string())?;
        if !out.status.success() {
            return Err(format!(
                "mb-host convert failed: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let size = std::fs::metadata(&out_file).map(|m| m.len()).unwrap_or(0);
        return Ok(format!("mb-host convert: ok ({size} bytes MCAP)"));
    }
    Ok("decoded with mb-rides (this mb-host has no convert subcommand)".into())
}

fn test_sigint_converts(c: &Config) -> TestResult {
    let cap = Capture::start(c, "sigint", &[])?;
    let load = Load::start(&c.iface, 2.0, true, false)?;
    sleep_s(1.0);
    // Ctrl-C in the middle of traffic.
    cap.signal("INT")?;
    let (code, _, stderr, dir) = cap.wait()?;
    let (sent, _) = load.join()?;
    if code != Some(0) {
        return Err(format!("exit {code:?}: {stderr}"));
    }
    let d = decode(&dir)?;
    if !d.issues.is_empty() {
        return Err(format!("issues after a clean stop: {:?}", d.issues));
    }
    let n = d.frames.len() as u64;
    check_sequence(&d.frames, n)?;
    if !d.events.iter().any(|e| e.1 == EventCode::RecordingStop) {
        return Err("no RecordingStop event".into());
    }
    let conv = convert_check(c, &dir)?;
    Ok(format!(
        "{n} of {sent} frames before Ctrl-C, in order, no decode issues, stop event present; {conv}"
    ))
}

fn test_interface_gap(c: &Config) -> TestResult {
    let cap = Capture::start(c, "gap", &[])?;
    let load = Load::start(&c.iface, 4.0, true, true)?;
    sleep_s(1.0);
    sh("ip", &["link", "set", &c.iface, "down"])?;
    sleep_s(1.0);
    sh("ip", &["link", "set", &c.iface, "up"])?;
    let (sent, failed) = load.join()?;
    sleep_s(0.5);
    cap.signal("INT")?;
    let (code, _, stderr, dir) = cap.wait()?;
    if code != Some(0) {
        return Err(format!("exit {code:?}: {stderr}"));
    }
    let d = decode(&dir)?;
    let lost = d
        .events
        .iter()
        .find(|e| e.1 == EventCode::Other(host_event::INTERFACE_LOST));
    let back = d
        .events
        .iter()
        .find(|e| e.1 == EventCode::Other(host_event::INTERFACE_BACK));
    let (Some(lost), Some(back)) = (lost, back) else {
        return Err(format!("events: {:?}; stderr {stderr}", d.events));
    };
    let after = d.frames.iter().filter(|(t, _)| *t > back.0).count();
    let detail = format!(
        "lost event (errno {}), back after {} ms; {after} frames after the gap, {} in all of \
         {sent} sent ({failed} sends refused while down)",
        lost.2,
        back.2,
        d.frames.len()
    );
    if after == 0 {
        return Err(detail);
    }
    // Frames the kernel accepted just before the link went down may never be delivered.
    let missing = check_subsequence(&d.frames, sent).map_err(|e| format!("{detail}: {e}"))?;
    let detail = format!(
        "{detail}; {missing} accepted sends not delivered around the down transition, logged drops {}",
        d.dropped
    );
    // The kernel flushes what is queued for the device when it goes down (measured 0-206
    // frames): allow up to 0.1 s of traffic at the 500 kbit/s pace.
    if missing > 600 || d.data_loss_issues > 0 {
        return Err(detail);
    }
    Ok(detail)
}

/// Replay a scooter log with `--loop --rewrite-e2e`: every captured E2E frame verifies and
/// each message's alive counter advances by exactly 1 (mod 16), across the loop restarts.
fn test_e2e_rewrite_loop(c: &Config, sample: &Path) -> TestResult {
    use mb_rides::scooter_bus::{e2e, meta};
    let cap = Capture::start(c, "e2e-loop", &[])?;
    let mut child = Command::new(&c.mb_host)
        .args([
            "replay",
            "--iface",
            &c.iface,
            "--loop",
            "--rewrite-e2e",
            "--speed",
            "4",
        ])
        .arg(sample)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    // Several loops of the sample at 4x speed.
    let loop_s = c.synth_seconds / 4.0;
    sleep_s(loop_s * 2.5 + 0.5);
    sh("kill", &["-s", "INT", &child.id().to_string()])?;
    let status = child.wait().map_err(|e| e.to_string())?;
    sleep_s(0.3);
    cap.signal("INT")?;
    let (code, _, stderr, dir) = cap.wait()?;
    if !status.success() || code != Some(0) {
        return Err(format!("replay {status:?}, capture {code:?}: {stderr}"));
    }
    let d = decode(&dir)?;
    let mut last: Vec<Option<u8>> = vec![None; meta::MESSAGES.len()];
    let (mut checked, mut ids) = (0u64, std::collections::BTreeSet::new());
    for (i, (_, f)) in d.frames.iter().enumerate() {
        let Some(k) = meta::MESSAGES
            .iter()
            .position(|m| m.e2e && u32::from(m.id) == f.id && !f.extended)
        else {
            continue;
        };
        let spec = meta::MESSAGES[k];
        let data = &f.data[..f.data_len()];
        if !e2e::verify(spec.id, data) {
            return Err(format!("frame {i} ({}): CRC fails", spec.name));
        }
        let ctr = e2e::counter(data);
        if let Some(prev) = last[k] {
            if ctr != (prev + 1) % 16 {
                return Err(format!(
                    "frame {i} ({}): counter {prev} -> {ctr}",
                    spec.name
                ));
            }
        }
        last[k] = Some(ctr);
        checked += 1;
        ids.insert(spec.name);
    }
    if checked == 0 {
        return Err("no E2E frames captured".into());
    }
    Ok(format!(
        "{checked} E2E frames of {} messages over ~2.5 loops: every CRC valid, every counter +1",
        ids.len()
    ))
}

/// `mb-capture-vmtest capture|replay ...` runs the same entry points `mb-host capture|replay`
/// dispatch to (same argument structs, same code), so the tests can run without building the
/// whole `mb-host` (polars and all) statically: `run.sh` with `VMTEST_MB_HOST=driver`.
#[derive(clap::Parser)]
enum MultiCall {
    Capture(mb_capture::CaptureArgs),
    Replay(mb_capture::ReplayArgs),
}

fn main() -> ExitCode {
    if matches!(
        std::env::args().nth(1).as_deref(),
        Some("capture" | "replay" | "--help")
    ) {
        use clap::{CommandFactory, Parser};
        // As `mb-host`'s main: usage errors from clap (exit 2), errors printed with their
        // source chain, the exit status from mb-host's one table.
        let result = match MultiCall::parse() {
            MultiCall::Capture(a) => match a.check() {
                Ok(()) => mb_capture::run_capture(a),
                Err(e) => MultiCall::command()
                    .error(clap::error::ErrorKind::ValueValidation, e)
                    .exit(),
            },
            MultiCall::Replay(a) => mb_capture::run_replay(a),
        };
        if let Err(e) = &result {
            eprintln!("error: {}", mb_rides::ErrorChain(e));
        }
        return mb_rides::ExitStatus::of(&result).into();
    }
    let mut c = match parse_args() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let _ = std::fs::create_dir_all(&c.work);
    let mut synth_sample = None;
    if c.synth_seconds > 0.0 {
        let dir = c.work.join("synth-sample");
        let _ = std::fs::remove_dir_all(&dir);
        let opts = mb_test_support::synth::SynthOptions {
            duration_s: c.synth_seconds,
            rtc_sync_every_s: 1.0,
            ..Default::default()
        };
        match mb_test_support::synth::write_session(&opts, &dir) {
            Ok(w) => {
                println!(
                    "VMTEST synth sample: {} records in {} file(s), {} bytes",
                    w.records,
                    w.files.len(),
                    w.bytes
                );
                c.samples.push(dir.clone());
                synth_sample = Some(dir);
            }
            Err(e) => {
                println!("VMTEST synth sample: FAIL {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if c.samples.is_empty() {
        eprintln!("no --sample and no --synth-seconds");
        return ExitCode::from(2);
    }
    let mut tests: Vec<(String, Test)> =
        vec![("missing_interface".into(), Box::new(test_missing_interface))];
    for s in c.samples.clone() {
        let name = format!(
            "replay_roundtrip[{}]",
            s.file_name().and_then(|n| n.to_str()).unwrap_or("?")
        );
        tests.push((
            name,
            Box::new(move |c: &Config| test_replay_roundtrip(c, &s)),
        ));
    }
    tests.push(("timestamp_path".into(), Box::new(test_timestamp_path)));
    tests.push(("full_load_capture".into(), Box::new(test_full_load)));
    tests.push((
        "overflow_accounting".into(),
        Box::new(test_overflow_accounting),
    ));
    tests.push(("sigint_converts".into(), Box::new(test_sigint_converts)));
    tests.push(("kill9_converts".into(), Box::new(test_kill9)));
    tests.push(("interface_gap".into(), Box::new(test_interface_gap)));
    if let Some(s) = synth_sample {
        tests.push((
            "e2e_rewrite_loop".into(),
            Box::new(move |c: &Config| test_e2e_rewrite_loop(c, &s)),
        ));
    }
    let (mut passed, mut failed) = (0, 0);
    for (name, test) in &tests {
        if !c.only.is_empty() && !c.only.iter().any(|o| name.starts_with(o.as_str())) {
            continue;
        }
        let t0 = Instant::now();
        let r = test(&c);
        let secs = t0.elapsed().as_secs_f64();
        match r {
            Ok(d) => {
                passed += 1;
                println!("VMTEST {name}: PASS ({secs:.1} s) {d}");
            }
            Err(e) => {
                failed += 1;
                println!("VMTEST {name}: FAIL ({secs:.1} s) {e}");
            }
        }
    }
    println!("VMTEST SUMMARY: passed={passed} failed={failed}");
    if failed == 0 && passed > 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
