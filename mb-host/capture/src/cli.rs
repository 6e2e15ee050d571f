//! clap arguments and entry points of `mb-host capture` and `mb-host replay`. Errors are
//! returned ([`CaptureError`]: interface missing or down, socket, disk); `mb-host` prints them
//! and picks the exit status. Argument values are checked by clap (usage errors).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use clap::{Args, ValueEnum};
use mb_firmware::recorder::SplitPolicy;
use mb_rides::Outcome;
use signal_hook::consts::{SIGINT, SIGTERM};

use crate::capture::{self, CaptureError, RecordingSetup, RunOptions};
use crate::filter::{self, IdFilter};
use crate::replay::{self, ReplayOptions};
use crate::socket::{iface_error, iface_state, TimestampMode};

/// Record every frame of a SocketCAN interface into the measurement box's log format.
#[derive(Debug, Clone, Args)]
pub struct CaptureArgs {
    /// CAN interface, e.g. can0 (bring it up first: ip link set can0 up type can bitrate 500000).
    #[arg(long)]
    pub iface: String,
    /// Output folder: DIR/<session>/<split>.MBL, the box's card layout; the next free session.
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// Stop after this many seconds (default: until Ctrl-C / SIGTERM).
    #[arg(long, value_name = "S", value_parser = positive_seconds)]
    pub duration: Option<Duration>,
    /// Only these ids: ID[:MASK],... in hex (candump style; 8 digits or > 7FF = extended).
    #[arg(long, value_name = "ID[:MASK],...", value_parser = filter::parse_list)]
    pub filter: Vec<Vec<IdFilter>>,
    /// Start a new split file at this size (MiB).
    #[arg(long, value_name = "MB", default_value_t = 64)]
    pub split_size: u32,
    /// Also split after this many seconds (0 = size only).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub split_time: u64,
    /// Receive timestamps: adapter hardware clock where available, or kernel software.
    #[arg(long, value_enum, default_value_t = TimestampMode::Auto)]
    pub timestamps: TimestampMode,
    /// Bit rate recorded in the header (bit/s; 0 = unknown).
    #[arg(long, default_value_t = 0)]
    pub bitrate: u32,
    /// Socket receive queue (bytes; SO_RCVBUFFORCE when permitted).
    #[arg(long, default_value_t = 8 << 20)]
    pub rcvbuf: usize,
}

/// Send a recorded log onto a SocketCAN interface with its original timing.
#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    /// Box log files, session folders, card images or candump logs (as `mb-host convert`).
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// CAN interface to send on.
    #[arg(long)]
    pub iface: String,
    /// Time scale: 2 = twice as fast.
    #[arg(long, default_value_t = 1.0, value_parser = positive_number)]
    pub speed: f64,
    /// Start over at the end, until Ctrl-C.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Only these ids: ID[:MASK],... in hex.
    #[arg(long, value_name = "ID[:MASK],...", value_parser = filter::parse_list)]
    pub filter: Vec<Vec<IdFilter>>,
    /// Give E2E messages a continuous alive counter and a fresh CRC (so ECUs accept them).
    #[arg(long)]
    pub rewrite_e2e: bool,
    /// Which session, when the input holds several (name or 1-based number).
    #[arg(long)]
    pub session: Option<String>,
    /// Busy-wait the last N µs before each frame (sharper timing, costs CPU).
    #[arg(long, value_name = "US", default_value_t = 0)]
    pub spin_us: u64,
}

/// clap value parser: a positive number.
fn positive_number(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{text}` is not a positive number")),
    }
}

/// clap value parser: a positive number of seconds.
fn positive_seconds(text: &str) -> Result<Duration, String> {
    positive_number(text)
        .and_then(|s| Duration::try_from_secs_f64(s).map_err(|e| format!("`{text}`: {e}")))
}

impl CaptureArgs {
    /// Checks what clap cannot check one value at a time: the `--filter` entries together fit
    /// the box's CAN selection. `mb-host` reports a failure as a usage error.
    pub fn check(&self) -> Result<(), filter::SelectionError> {
        let filters: Vec<IdFilter> = self.filter.iter().flatten().copied().collect();
        filter::selection(&filters).map(|_| ())
    }
}

/// SIGINT/SIGTERM set the flag; a second one while the flag is set exits at once.
fn stop_flag() -> Result<Arc<AtomicBool>, CaptureError> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&flag)))
            .map_err(CaptureError::Signal)?;
    }
    Ok(flag)
}

/// `mb-host capture`: records until the duration has passed or SIGINT/SIGTERM; prints the
/// statistics on stdout.
pub fn run_capture(args: CaptureArgs) -> Result<Outcome, CaptureError> {
    let filters: Vec<IdFilter> = args.filter.into_iter().flatten().collect();
    filter::selection(&filters)?;
    let duration = args.duration;
    let filter_text = filters
        .iter()
        .map(|f| format!("{:X}:{:X}", f.id, f.mask))
        .collect::<Vec<_>>()
        .join(",");
    let ts_text = args
        .timestamps
        .to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default();
    let opts = RunOptions {
        setup: RecordingSetup {
            dir: args.out.clone(),
            header: capture::host_header(&args.iface, args.bitrate),
            config_text: capture::host_config_text(&args.iface, &filter_text, &ts_text),
            split: SplitPolicy {
                max_bytes: args.split_size.clamp(1, 4095).saturating_mul(1 << 20),
                max_duration_us: args.split_time.saturating_mul(1_000_000),
            },
            filters,
        },
        iface: args.iface,
        duration,
        timestamps: args.timestamps,
        rcvbuf: args.rcvbuf,
    };
    let stop = stop_flag()?;
    let s = capture::run(&opts, &stop)?;
    let files: Vec<String> = s.files.iter().map(|p| p.display().to_string()).collect();
    println!(
        "capture: {} frames received, {} logged, {} filtered, {} error frames, {} dropped by the \
         kernel, {} interface gap(s); {} timestamps; files: {}",
        s.frames_received,
        s.frames_logged,
        s.frames_filtered,
        s.error_frames,
        s.kernel_drops,
        s.interface_gaps,
        if s.hardware_timestamps {
            "hardware"
        } else {
            "kernel software"
        },
        files.join(" ")
    );
    Ok(Outcome::Complete)
}

/// `mb-host replay`: sends one session of the input; prints the summary on stdout.
pub fn run_replay(args: ReplayArgs) -> Result<Outcome, CaptureError> {
    if let Some(m) = iface_error(&args.iface, iface_state(&args.iface)) {
        return Err(CaptureError::Interface(m));
    }
    let rides = mb_rides::discover(&args.logs)?;
    let names: Vec<String> = rides.sessions.iter().map(|s| s.name()).collect();
    let chosen = match (&args.session, rides.sessions.len()) {
        (_, 0) => {
            return Err(CaptureError::Session(
                "no session found in the input".to_string(),
            ))
        }
        (None, 1) => rides.sessions.first(),
        (None, _) => {
            return Err(CaptureError::Session(format!(
                "the input holds {} sessions; pick one with --session: {}",
                names.len(),
                names.join(", ")
            )))
        }
        (Some(want), _) => rides.sessions.iter().enumerate().find_map(|(i, s)| {
            (s.name() == *want || want.parse::<usize>().ok() == Some(i + 1)).then_some(s)
        }),
    };
    let Some(session) = chosen else {
        return Err(CaptureError::Session(format!(
            "no session `{}`; sessions: {}",
            args.session.unwrap_or_default(),
            names.join(", ")
        )));
    };
    let opts = ReplayOptions {
        iface: args.iface,
        speed: args.speed,
        looped: args.looped,
        filters: args.filter.into_iter().flatten().collect(),
        rewrite_e2e: args.rewrite_e2e,
        spin: Duration::from_micros(args.spin_us),
    };
    let stop = stop_flag()?;
    eprintln!("replay: session {} on `{}`", session.name(), opts.iface);
    let summary = replay::run(session, &opts, &stop).map_err(|source| CaptureError::Socket {
        action: "replaying on",
        iface: opts.iface.clone(),
        source,
    })?;
    println!("{summary}");
    Ok(Outcome::Complete)
}
