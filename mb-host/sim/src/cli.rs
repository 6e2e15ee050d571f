//! `mb-host simulate`: clap arguments and the command's entry point. Errors are returned;
//! `mb-host` prints them and picks the exit status.

use std::path::PathBuf;

use mb_rides::Outcome;

use crate::error::SimError;
use crate::output::{simulate, SimulateRequest};
use crate::scenario;
use crate::Mode;

/// The scenario names `simulate` accepts: [`scenario::NAMES`] and `all`.
fn scenario_names() -> Vec<&'static str> {
    let mut names = scenario::NAMES.to_vec();
    names.push("all");
    names
}

/// Arguments of `mb-host simulate`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    /// step-test, s1, s2, s3, road-cycle, or `all` (the sample-log set into the output directory).
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(scenario_names()))]
    pub scenario: String,
    /// Driving mode.
    #[arg(long, value_enum, default_value_t = Mode::Vc)]
    pub mode: Mode,
    /// Output directory; the ride is written in the card's layout below it
    /// (DIR/00000001/00000001.MBL, ...).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Seed of every random stream (sensor noise, road cycle).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// TOML file overriding model parameters (any subset; see docs/simulation.md).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Measurement-box card config (MBCONFIG.TXT format) instead of the default rates.
    #[arg(long = "mb-config")]
    pub mb_config: Option<PathBuf>,
    /// Write the vc-ecu controller's input/output sequence to this CSV file.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Use the paper's simulation-tuned PI parameters instead of the road-tuned ones.
    #[arg(long)]
    pub pi_sim: bool,
}

/// Run the command; prints a summary on stdout. A simulation loses no data, so the outcome is
/// always [`Outcome::Complete`].
pub fn run_simulate(args: SimulateArgs) -> Result<Outcome, SimError> {
    let req = SimulateRequest {
        scenario: args.scenario,
        mode: args.mode,
        out_dir: args.out,
        seed: args.seed,
        params: args.params,
        mb_config: args.mb_config,
        trace: args.trace,
        pi_sim: args.pi_sim,
    };
    println!("{}", simulate(&req)?);
    Ok(Outcome::Complete)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: SimulateArgs,
    }

    #[test]
    fn parses_the_documented_command_line() {
        let cli = Cli::try_parse_from([
            "simulate", "s2", "--mode", "original", "-o", "out", "--seed", "7", "--params",
            "p.toml", "--trace", "t.csv",
        ])
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cli.args.scenario, "s2");
        assert_eq!(cli.args.mode, Mode::Original);
        assert_eq!(cli.args.out, PathBuf::from("out"));
        assert_eq!(cli.args.seed, 7);
        assert_eq!(cli.args.params, Some(PathBuf::from("p.toml")));
        assert_eq!(cli.args.trace, Some(PathBuf::from("t.csv")));
        assert!(Cli::try_parse_from(["simulate", "s1", "--mode", "fast", "-o", "x"]).is_err());
        assert!(Cli::try_parse_from(["simulate", "s9", "-o", "x"]).is_err());
        let all =
            Cli::try_parse_from(["simulate", "all", "-o", "x"]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(all.args.mode, Mode::Vc, "the default mode");
        assert!(
            Cli::try_parse_from(["simulate", "s1"]).is_err(),
            "-o is required"
        );
    }
}
