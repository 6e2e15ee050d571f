//! The `convert`, `inspect` and `export` subcommands (arguments and entry points); `mb-host`'s
//! main dispatches here, prints the returned error and picks the exit status.
//!
//! Each command returns [`Outcome::DataLost`] when it completed but input data was lost (bad
//! blocks, truncation, gaps, dropped records, bad candump lines: each reported on stderr with
//! file and byte offset), and a [`ConvertError`] when it failed (an input missing or not a log,
//! the output not writable).

use std::path::PathBuf;

use clap::Args;
use mb_rides::Outcome;

use crate::convert::{ConvertError, ConvertOptions};
use crate::encoding::Encoding;

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Log files, folders (the card's tree) and SD-card images, in any mix; candump logs too.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output MCAP file (with --per-session: output directory).
    #[arg(short, long)]
    pub output: PathBuf,
    /// One MCAP file per session, named after device and session, in the --output directory.
    #[arg(long)]
    pub per_session: bool,
    /// zstd level (0 = zstd's default, 3).
    #[arg(long, default_value_t = 0)]
    pub zstd_level: u32,
    /// zstd threads (0 = compress on the converting thread; any other value = one worker thread
    /// compressing a chunk while the next fills; default: a worker when there is more than one
    /// core).
    #[arg(long)]
    pub zstd_threads: Option<u32>,
    /// Message encoding: json (JSON schemas; readable anywhere) or protobuf (generated
    /// descriptors, Foxglove's own for its well-known schemas; smaller and faster to write).
    /// Same topics and values either way.
    #[arg(long, value_enum, default_value_t = Encoding::Json)]
    pub encoding: Encoding,
    /// Leave out /hmi/dashboard, the HMI's screen as the rider saw it (rendered by the HMI's
    /// own code from the logged frames, 5 PNG images per second; the slowest topic to write).
    #[arg(long)]
    pub no_dashboard: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Log files, folders and SD-card images, in any mix; candump logs too.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Log files, folders and SD-card images, in any mix; CAN logs of other tools too
    /// (candump, ASC, BLF, TRC, GVRET CSV), recognised by content.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The log format to write. Every format keeps absolute time (BLF, ASC and TRC as a start
    /// date plus offsets); direction, remote, error and CAN FD frames where the format has them.
    #[arg(long, value_enum, default_value_t = ExportFormat::Candump)]
    pub format: ExportFormat,
    /// Same as `--format candump`.
    #[arg(long, hide = true, conflicts_with = "format")]
    pub candump: bool,
    /// Output file (`-` = stdout; not for blf, which writes its header last).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// The formats `mb-host export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// can-utils `candump -L` log (canplayer, SavvyCAN, python-can); microseconds
    Candump,
    /// Vector ASCII log (CANalyzer, CANoe, python-can); start date plus microseconds
    Asc,
    /// Vector binary log (CANalyzer, CANoe, python-can); start date plus nanoseconds
    Blf,
    /// PEAK trace 2.1 (PCAN-View, PCAN-Explorer, python-can); start date plus microseconds
    Trc,
    /// SavvyCAN native CSV (GVRET); microseconds since 1970 (no remote or error frames)
    Gvret,
}

impl From<ExportFormat> for mb_rides::mb_formats::Format {
    fn from(f: ExportFormat) -> Self {
        use mb_rides::mb_formats::Format;
        match f {
            ExportFormat::Candump => Format::Candump,
            ExportFormat::Asc => Format::Asc,
            ExportFormat::Blf => Format::Blf,
            ExportFormat::Trc => Format::Trc,
            ExportFormat::Gvret => Format::Gvret,
        }
    }
}

fn print_issue(issue: &mb_rides::Issue) {
    eprintln!("warning: {issue}");
}

pub fn run_convert(args: ConvertArgs) -> Result<Outcome, ConvertError> {
    let options = ConvertOptions {
        per_session: args.per_session,
        progress: !args.quiet,
        compression_level: args.zstd_level,
        compression_threads: args.zstd_threads,
        encoding: args.encoding,
        dashboard: !args.no_dashboard,
        ..ConvertOptions::new(args.output)
    };
    let summary = crate::convert(&args.inputs, &options, &mut print_issue)?;
    let outcome = summary.outcome();
    let outputs: Vec<String> = summary
        .outputs
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    eprintln!(
        "{} session(s), {} records -> {} messages on {} topics: {}{}",
        summary.sessions,
        summary.records,
        summary.messages,
        summary.messages_per_topic.len(),
        outputs.join(", "),
        if outcome.data_lost() {
            format!(" (data lost: {} issue(s), see above)", summary.issues.len())
        } else {
            String::new()
        }
    );
    Ok(outcome)
}

pub fn run_inspect(args: InspectArgs) -> Result<Outcome, ConvertError> {
    let report = crate::inspect(&args.inputs)?;
    if args.json {
        let text = serde_json::to_string_pretty(&report).map_err(ConvertError::Json)?;
        println!("{text}");
    } else {
        print!("{}", crate::render_text(&report));
    }
    Ok(report.outcome())
}

pub fn run_export(args: ExportArgs) -> Result<Outcome, ConvertError> {
    let format = mb_rides::mb_formats::Format::from(args.format);
    let summary = crate::export::export(&args.inputs, format, &args.output, &mut print_issue)?;
    if summary.skipped > 0 {
        eprintln!(
            "warning: {} remote or error frame(s) not written: {format} has none",
            summary.skipped
        );
    }
    if args.output.as_os_str() != "-" {
        eprintln!(
            "{} CAN frames -> {} ({format})",
            summary.frames,
            args.output.display()
        );
    }
    Ok(summary.outcome())
}
