//! `mb-host report|compare|lifecycle` without building the whole mb-host binary:
//! `cargo run -p mb-report --example report -- report sample-logs/`. The subcommands and their
//! dispatch are `mb_report::Command` / `mb_report::run`, the same ones `mb-host` flattens in.

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: mb_report::Command,
}

fn main() -> std::process::ExitCode {
    mb_report::run(Cli::parse().command)
}
