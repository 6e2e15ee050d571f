//! The `convert`, `inspect` and `export` subcommands (arguments and exit statuses); `mb-host`'s
//! main only dispatches here.
//!
//! Exit statuses (all three commands): 0 = done; 2 = done, but input data was lost (bad blocks,
//! truncation, gaps, dropped records, bad candump lines: each reported on stderr with file and
//! byte offset); 1 = hard failure (an input missing or not a log, output not writable).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::convert::{ConvertOptions, EXIT_DATA_LOSS, EXIT_FAILURE};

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
    /// Log files, folders and SD-card images, in any mix.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Write a can-utils `candump -L` log (the only export format).
    #[arg(long, required = true)]
    pub candump: bool,
    /// Output file (`-` = stdout).
    #[arg(short, long)]
    pub output: PathBuf,
}

fn print_issue(issue: &mb_rides::Issue) {
    eprintln!("warning: {issue}");
}

pub fn run_convert(args: ConvertArgs) -> ExitCode {
    let options = ConvertOptions {
        per_session: args.per_session,
        progress: !args.quiet,
        compression_level: args.zstd_level,
        compression_threads: args.zstd_threads,
        ..ConvertOptions::new(args.output)
    };
    match crate::convert(&args.inputs, &options, &mut print_issue) {
        Ok(summary) => {
            let lost = summary.data_loss();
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
                if lost {
                    format!(" (data lost: {} issue(s), see above)", summary.issues.len())
                } else {
                    String::new()
                }
            );
            ExitCode::from(summary.exit_code())
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

pub fn run_inspect(args: InspectArgs) -> ExitCode {
    match crate::inspect(&args.inputs) {
        Ok(report) => {
            if args.json {
                match serde_json::to_string_pretty(&report) {
                    Ok(text) => println!("{text}"),
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(EXIT_FAILURE);
                    }
                }
            } else {
                print!("{}", crate::render_text(&report));
            }
            if report.data_loss() {
                ExitCode::from(EXIT_DATA_LOSS)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

pub fn run_export(args: ExportArgs) -> ExitCode {
    if !args.candump {
        eprintln!("error: choose an export format (--candump)");
        return ExitCode::from(EXIT_FAILURE);
    }
    match crate::export_candump(&args.inputs, &args.output, &mut print_issue) {
        Ok(summary) => {
            if args.output.as_os_str() != "-" {
                eprintln!("{} CAN frames -> {}", summary.frames, args.output.display());
            }
            ExitCode::from(summary.exit_code())
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}
