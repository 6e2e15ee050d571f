//! The full robustness matrix without building `mb-host`: the same arguments, table and files
//! as `mb-host simulate robustness` (docs/simulation.md, "Robustness"; the table there is this
//! example's output).
//!
//! `cargo run --release -p mb-sim --example robustness_matrix [-- --seeds 10 --first-seed 11 -o DIR]`
use clap::Parser;
use mb_sim::cli::{run_robustness, RobustnessArgs};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: RobustnessArgs,
}

fn main() -> std::process::ExitCode {
    match run_robustness(Cli::parse().args) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
