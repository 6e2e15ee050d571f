//! `mb-host`: the command-line front of the host toolkit. Each subcommand lives in its own
//! crate under `mb-host/` (ripgrep-style: a thin CLI over small focused crates); this file
//! parses arguments, dispatches, and is the one place that prints a command's error (with its
//! source chain) and picks the exit status, from one table for every command
//! ([`mb_rides::ExitStatus`], printed by `--help`).

use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::{CommandFactory, Parser, Subcommand};
use mb_rides::{ErrorChain, ExitStatus, Outcome};

#[derive(Parser)]
#[command(name = "mb-host", version, about, long_about = None, after_help = ExitStatus::HELP)]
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
    /// Serve the bus and the ride to Foxglove as they happen (Foxglove WebSocket): from a
    /// SocketCAN interface (--iface) or recorded logs at their timing (--replay); the topics of
    /// `convert`, in JSON or protobuf.
    Live(mb_live::LiveArgs),
}

/// A failed command's error, whatever crate it came from.
type Failure = Box<dyn std::error::Error + Send + Sync + 'static>;

fn run(command: Command) -> Result<Outcome, Failure> {
    Ok(match command {
        Command::Convert(args) => mb_convert::run_convert(args)?,
        Command::Inspect(args) => mb_convert::run_inspect(args)?,
        Command::Export(args) => mb_convert::run_export(args)?,
        Command::Report(command) => mb_report::run(command)?,
        Command::Simulate(args) => mb_sim::cli::run_simulate(args)?,
        Command::Capture(args) => {
            if let Err(e) = args.check() {
                // What clap cannot check one value at a time is still a usage error.
                Cli::command().error(ErrorKind::ValueValidation, e).exit();
            }
            mb_capture::run_capture(args)?
        }
        Command::Replay(args) => mb_capture::run_replay(args)?,
        Command::Live(args) => mb_live::run_live(args)?,
    })
}

/// Prints the error of a failed command (`error: outer: inner: ...`) and maps the result to
/// the exit status.
fn finish(result: &Result<Outcome, Failure>) -> ExitStatus {
    if let Err(e) = result {
        eprintln!("error: {}", ErrorChain(e.as_ref()));
    }
    ExitStatus::of(result)
}

fn main() -> ExitCode {
    // clap prints usage errors itself and exits with its own status, 2 (ExitStatus::Usage).
    let cli = Cli::parse();
    finish(&run(cli.command)).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cli_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn usage_errors_exit_with_the_tables_usage_status() {
        let err = Cli::try_parse_from(["mb-host", "convert", "--no-such-option"])
            .err()
            .expect("a usage error");
        assert_eq!(err.exit_code(), i32::from(ExitStatus::Usage.code()));
        let err = Cli::try_parse_from(["mb-host", "simulate", "s1", "--mode", "fast", "-o", "x"])
            .err()
            .expect("not a mode");
        assert_eq!(err.exit_code(), i32::from(ExitStatus::Usage.code()));
    }

    #[test]
    fn results_map_to_the_table() {
        assert_eq!(finish(&Ok(Outcome::Complete)), ExitStatus::Success);
        assert_eq!(finish(&Ok(Outcome::DataLost)), ExitStatus::DataLost);
        let failed: Result<Outcome, Failure> = Err(Box::new(std::io::Error::other("x")));
        assert_eq!(finish(&failed), ExitStatus::Error);
    }

    #[test]
    fn help_shows_the_exit_status_table() {
        let help = Cli::command().render_help().to_string();
        assert!(help.contains("Exit status (every command):"), "{help}");
        assert!(help.contains("3  done, but input data was lost"), "{help}");
    }
}
