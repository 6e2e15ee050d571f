//! `mb-host`: the command-line front of the host toolkit. Each subcommand lives in its own
//! crate under `mb-host/` (ripgrep-style: a thin CLI over small focused crates); this file
//! only parses arguments and dispatches.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "mb-host", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Logs, folders and SD-card images (and candump logs) to MCAP for Foxglove.
    Convert(mb_convert::ConvertArgs),
    /// Sessions, splits, time span, record counts, CAN ids and rates, gaps, damage, config.
    Inspect(mb_convert::InspectArgs),
    /// CAN frames of any input as a can-utils candump log.
    Export(mb_convert::ExportArgs),
    // report, compare, lifecycle: mb_report::Command (the same enum examples/report.rs uses).
    #[command(flatten)]
    Report(mb_report::Command),
    /// Simulate a ride (the paper's scenarios, the road cycle) with the real vc-ecu code in the
    /// loop; writes measurement-box logs.
    Simulate(mb_sim::cli::SimulateArgs),
    /// Record a SocketCAN interface into the box's log format and session/split layout.
    Capture(mb_capture::CaptureArgs),
    /// Send a recorded log onto a SocketCAN interface with its original timing.
    Replay(mb_capture::ReplayArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Convert(args) => mb_convert::run_convert(args),
        Command::Inspect(args) => mb_convert::run_inspect(args),
        Command::Export(args) => mb_convert::run_export(args),
        Command::Report(command) => mb_report::run(command),
        Command::Simulate(args) => mb_sim::cli::run_simulate(args),
        Command::Capture(args) => mb_capture::run_capture(args),
        Command::Replay(args) => mb_capture::run_replay(args),
    }
}
