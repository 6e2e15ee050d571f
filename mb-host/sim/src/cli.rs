//! `mb-host simulate`: clap arguments and the command's entry point. Errors are returned;
//! `mb-host` prints them and picks the exit status.

use std::path::PathBuf;

use mb_rides::Outcome;

use vc_ecu::params::PiParamSet;

use crate::error::SimError;
use crate::fault_table;
use crate::faults::FaultSpec;
use crate::output::{simulate, SimulateRequest};
use crate::params::SimParams;
use crate::robustness::{self, Matrix, RobustnessOptions};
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
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SimulateArgs {
    /// Instead of one ride: `robustness`, the controller over a matrix of plants.
    #[command(subcommand)]
    pub command: Option<SimulateCommand>,
    /// step-test, s1, s2, s3, road-cycle, or `all` (the sample-log set into the output directory).
    #[arg(required = true, value_parser = clap::builder::PossibleValuesParser::new(scenario_names()))]
    pub scenario: Option<String>,
    /// Driving mode.
    #[arg(long, value_enum, default_value_t = Mode::Vc)]
    pub mode: Mode,
    /// Output directory; the ride is written in the card's layout below it
    /// (DIR/00000001/00000001.MBL, ...).
    #[arg(short = 'o', long = "out", required = true)]
    pub out: Option<PathBuf>,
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
    /// Inject a fault or attack, KIND[@START_S[+DURATION_S]][:ARG] (repeatable): from START_S
    /// after power-up (default 0) for DURATION_S (default: to the end). Faults: tps-disagree[:PCT],
    /// tps-silent, tva-silent, hmi-silent, tva-stuck[:PCT], tva-slow[:FACTOR], wss-disagree,
    /// wss-loss, tss-loss, can-corrupt[:SHARE], bus-off. Attacks: spoof-tps[:PCT],
    /// spoof-tva[:PCT], replay[:SECONDS], flood, fuzz[:FRAMES_PER_S]. E.g.
    /// `--fault spoof-tva@30:100 --fault can-corrupt@10+5:0.1`; docs/safety.md says what each
    /// does and what the MECU does about it.
    #[arg(long = "fault", value_name = "KIND[@START_S[+DURATION_S]][:ARG]",
          value_parser = clap::builder::ValueParser::new(parse_fault))]
    pub faults: Vec<FaultSpec>,
}

fn parse_fault(text: &str) -> Result<FaultSpec, crate::faults::FaultSpecError> {
    text.parse()
}

/// Subcommands of `mb-host simulate`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum SimulateCommand {
    /// The step test and S1-S3 over a matrix of plants that differ from the MECU's calibration
    /// (seeds x rider mass x wind x butterfly); prints per scenario the worst overshoot,
    /// settling error, highest speed and S1's time to 44 km/h against original mode, each with
    /// the case that set it, and fails (exit status 1) when the controller requirement does not
    /// hold over the whole matrix.
    Robustness(RobustnessArgs),
    /// Every fault and attack (see `--fault`), one run each: S1 in velocity control, the
    /// fault from 30 s (at the limit) to the end. Prints the table of docs/safety.md
    /// (detection time, class, error IDs, action, highest speed after) and fails (exit status
    /// 1) when a row exceeds 46 km/h or is detected later than its documented bound.
    Faults(FaultsArgs),
}

/// Arguments of `mb-host simulate faults`.
#[derive(clap::Args, Debug, Clone)]
pub struct FaultsArgs {
    /// Seed of every random stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// `simulate faults`: run every kind, print the table, fail on a violated row.
pub fn run_fault_table(args: FaultsArgs) -> Result<Outcome, SimError> {
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let outcomes = fault_table::run_all(args.seed, threads);
    print!("{}", fault_table::table(&outcomes));
    let violations: Vec<String> = outcomes.iter().filter_map(fault_table::violation).collect();
    for v in &violations {
        println!("  {v}");
    }
    if violations.is_empty() {
        Ok(Outcome::Complete)
    } else {
        Err(SimError::FaultRequirementFailed {
            violations: violations.len(),
            runs: outcomes.len(),
        })
    }
}

/// Arguments of `mb-host simulate robustness`. The default is the full matrix (10 seeds x
/// rider 60/80/110 kg x wind -4/0/+4 m/s x butterfly -15/0/+15 %, 270 cases); the axis
/// options choose a smaller (or another) one, e.g. `--seeds 2 --rider-kg 110 --wind 4`.
#[derive(clap::Args, Debug, Clone)]
pub struct RobustnessArgs {
    /// Also write robustness.csv (every case and scenario) and robustness.json (summary,
    /// violations, every case) into this directory.
    #[arg(short = 'o', long = "out")]
    pub out: Option<PathBuf>,
    /// How many seeds (sensor noise and tooth errors), counted from --first-seed.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// The first seed (pick another range to check seeds the controller was not developed on).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Rider masses, kg, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [60.0, 80.0, 110.0])]
    pub rider_kg: Vec<f64>,
    /// Head winds, m/s, comma-separated (negative: tail wind).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = [-4.0, 0.0, 4.0])]
    pub wind: Vec<f64>,
    /// Butterfly flow area against the calibrated one, %, comma-separated (negative: leaner).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = [-15.0, 0.0, 15.0])]
    pub butterfly: Vec<f64>,
    /// TOML file with the plant every case starts from (any subset; see docs/simulation.md).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Use the paper's simulation-tuned PI parameters instead of the road-tuned ones.
    #[arg(long)]
    pub pi_sim: bool,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Run the command; prints a summary on stdout. A simulation loses no data, so the outcome is
/// always [`Outcome::Complete`].
pub fn run_simulate(args: SimulateArgs) -> Result<Outcome, SimError> {
    match args.command {
        Some(SimulateCommand::Robustness(r)) => return run_robustness(r),
        Some(SimulateCommand::Faults(f)) => return run_fault_table(f),
        None => {}
    }
    // clap requires both without a subcommand.
    let (Some(scenario), Some(out_dir)) = (args.scenario, args.out) else {
        return Err(SimError::UnknownScenario {
            name: String::new(),
        });
    };
    let req = SimulateRequest {
        scenario,
        mode: args.mode,
        out_dir,
        seed: args.seed,
        params: args.params,
        mb_config: args.mb_config,
        trace: args.trace,
        pi_sim: args.pi_sim,
        faults: args.faults,
    };
    println!("{}", simulate(&req)?);
    Ok(Outcome::Complete)
}

/// `simulate robustness`: run the matrix, print the table, write the files, and fail when the
/// requirement does not hold.
pub fn run_robustness(args: RobustnessArgs) -> Result<Outcome, SimError> {
    let base = match &args.params {
        Some(path) => SimParams::from_file(path)?,
        None => SimParams::default(),
    };
    let mut matrix = Matrix::full(args.first_seed, args.seeds);
    matrix.rider_kg = args.rider_kg;
    matrix.head_wind_m_s = args.wind;
    matrix.butterfly_pct = args.butterfly;
    let opts = RobustnessOptions {
        matrix,
        base,
        pi_set: if args.pi_sim {
            PiParamSet::Sim
        } else {
            PiParamSet::Road
        },
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from)),
    };
    let results = robustness::run_matrix(&opts);
    println!("{}", robustness::table(&results));
    if let Some(dir) = &args.out {
        write(dir, "robustness.csv", &robustness::csv(&results))?;
        write(dir, "robustness.json", &robustness::json(&results))?;
        println!("wrote {}", dir.display());
    }
    let violations = robustness::violations(&results);
    if violations.is_empty() {
        return Ok(Outcome::Complete);
    }
    const SHOWN: usize = 10;
    for v in violations.iter().take(SHOWN) {
        println!("  {v}");
    }
    if violations.len() > SHOWN {
        println!("  ... and {} more", violations.len() - SHOWN);
    }
    Err(SimError::RequirementFailed {
        violations: violations.len(),
        cases: results.len(),
    })
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> Result<(), SimError> {
    let path = dir.join(name);
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|source| SimError::Write { path, source })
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
        assert_eq!(cli.args.scenario.as_deref(), Some("s2"));
        assert_eq!(cli.args.mode, Mode::Original);
        assert_eq!(cli.args.out, Some(PathBuf::from("out")));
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

    #[test]
    fn the_arguments_are_well_formed() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn robustness_is_a_subcommand_with_a_smaller_matrix_on_request() {
        let cli = Cli::try_parse_from(["simulate", "robustness"]).unwrap_or_else(|e| panic!("{e}"));
        let Some(SimulateCommand::Robustness(r)) = cli.args.command else {
            panic!("not the robustness subcommand");
        };
        assert_eq!(r.seeds, 10);
        assert_eq!(r.rider_kg, [60.0, 80.0, 110.0]);
        assert_eq!(r.wind, [-4.0, 0.0, 4.0]);
        assert_eq!(r.butterfly, [-15.0, 0.0, 15.0]);
        assert_eq!(r.out, None);
        let cli = Cli::try_parse_from([
            "simulate",
            "robustness",
            "-o",
            "dir",
            "--seeds",
            "2",
            "--first-seed",
            "11",
            "--wind",
            "-4,4",
            "--butterfly",
            "-15",
            "--threads",
            "1",
        ])
        .unwrap_or_else(|e| panic!("{e}"));
        let Some(SimulateCommand::Robustness(r)) = cli.args.command else {
            panic!("not the robustness subcommand");
        };
        assert_eq!((r.seeds, r.first_seed, r.threads), (2, 11, Some(1)));
        assert_eq!(r.wind, [-4.0, 4.0]);
        assert_eq!(r.butterfly, [-15.0]);
        assert_eq!(r.out, Some(PathBuf::from("dir")));
        assert!(Cli::try_parse_from(["simulate", "robustness", "--seeds", "x"]).is_err());
    }
}
