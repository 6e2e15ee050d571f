//! `mb-host report|compare|lifecycle` without building the whole mb-host binary:
//! `cargo run -p mb-report --example report -- report sample-logs/`. The subcommands and their
//! dispatch are `mb_report::Command` / `mb_report::run`, the same ones `mb-host` flattens in.

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: mb_report::Command,
}

/// As `mb-host`'s main: the error with its source chain, the exit status from the one table.
fn main() -> std::process::ExitCode {
    let result = mb_report::run(Cli::parse().command);
    if let Err(e) = &result {
        eprintln!("error: {}", mb_rides::ErrorChain(e));
    }
    mb_rides::ExitStatus::of(&result).into()
}
