//! Command-line arguments and entry points of `report`, `compare` and `lifecycle`; `mb-host`
//! dispatches here, prints the returned [`Error`] and picks the exit status.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};
use mb_rides::calibration::{default_toml, Calibration, Co2Preset};
use mb_rides::Outcome;

use crate::error::{Error, Result};

use crate::compare;
use crate::lifecycle::{self, LifecycleInputs};
use crate::plots;
use crate::report::{self, AnalysisSettings, AnalyzedRide, RideSummary};
use crate::tables;

/// The subcommands of this crate. `mb-host` (and `examples/report.rs`) flatten this enum into
/// their own subcommands and call [`run`], so both dispatch the same way.
#[derive(Subcommand, Debug, Clone)]
pub enum Command {
    /// Fuel, l/100 km, CO2, time at the limit, ignition advance and eco-score per ride and in total.
    Report(ReportArgs),
    /// Original vs VC rides: the paper's road-test table, saving, spread, binned comparisons.
    Compare(CompareArgs),
    /// Lifecycle CO2 of petrol vs electric scooters (the paper's discussion), break-even distance.
    Lifecycle(LifecycleArgs),
}

/// Runs one of this crate's subcommands. [`Outcome::DataLost`] when an analysed ride's log was
/// damaged (the report covers what was intact).
pub fn run(command: Command) -> Result<Outcome> {
    match command {
        Command::Report(args) => run_report(args),
        Command::Compare(args) => run_compare(args),
        Command::Lifecycle(args) => run_lifecycle(args),
    }
}

/// `mb-host report`.
#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// Log files, folders or SD-card images; every session is a ride.
    #[arg(required_unless_present = "print_calibration")]
    pub inputs: Vec<PathBuf>,
    /// JSON on stdout.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// The per-ride table as CSV on stdout.
    #[arg(long)]
    pub csv: bool,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Print the default calibration file (all keys, with sources) and exit.
    #[arg(long)]
    pub print_calibration: bool,
}

/// Options shared by report and compare.
#[derive(Args, Debug, Clone, Default)]
pub struct CommonArgs {
    /// Calibration TOML (see --print-calibration); default: documented defaults overridden by
    /// each log header's calibration.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// CO2 per litre: a preset (paper 2280, epa 2348, eu-e5 2310, e10 2260) or g/l.
    #[arg(long, value_name = "PRESET|G_PER_L")]
    pub co2: Option<Co2>,
    /// Write tables (CSV + Parquet) and plots (SVG + PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `mb-host compare`.
#[derive(Args, Debug, Clone)]
pub struct CompareArgs {
    /// Rides in original mode (files, folders, card images).
    #[arg(long, required = true, num_args = 1..)]
    pub original: Vec<PathBuf>,
    /// Rides in VC mode.
    #[arg(long, required = true, num_args = 1..)]
    pub vc: Vec<PathBuf>,
    /// JSON on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `mb-host lifecycle`: the paper's figures are the defaults.
#[derive(Args, Debug, Clone)]
pub struct LifecycleArgs {
    /// Measured petrol consumption(s) to add as vehicles, l/100 km (e.g. 1.82 for the VC scooter).
    #[arg(long = "measured-l-per-100km", value_name = "X", value_parser = positive)]
    pub measured: Vec<f64>,
    /// Logs whose consumption per mode is added (like `compare`, mode taken from the log).
    #[arg(long, num_args = 1.., value_name = "INPUT")]
    pub logs: Vec<PathBuf>,
    /// CO2 per litre of petrol, g/l.
    #[arg(long, default_value_t = 2280.0, value_parser = non_negative)]
    pub co2_g_per_litre: f64,
    /// Grid intensity, g CO2/kWh.
    #[arg(long, default_value_t = 226.0, value_parser = non_negative)]
    pub grid_g_per_kwh: f64,
    /// Battery production, kg CO2 per kWh of capacity.
    #[arg(long, default_value_t = 177.0, value_parser = non_negative)]
    pub battery_kg_per_kwh: f64,
    /// Battery capacity, kWh.
    #[arg(long, default_value_t = 4.88, value_parser = non_negative)]
    pub battery_kwh: f64,
    /// E-scooter consumption, kWh/100 km.
    #[arg(long, default_value_t = 4.11, value_parser = non_negative)]
    pub e_kwh_per_100km: f64,
    /// Average petrol scooter, l/100 km (shown; its footprint uses --petrol-g-per-100km).
    #[arg(long, default_value_t = 2.22, value_parser = non_negative)]
    pub petrol_l_per_100km: f64,
    /// Average petrol scooter's emission as stated, g CO2/100 km, used for its row. The paper
    /// states 5143, which is not 2.22 l/100 km x 2280 g/l (5061.6); its 1028.6 kg follows from
    /// 5143.
    #[arg(long, default_value_t = 5143.0, value_parser = non_negative)]
    pub petrol_g_per_100km: f64,
    /// Service life, km.
    #[arg(long, default_value_t = 20000.0, value_parser = non_negative)]
    pub life_km: f64,
    /// JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--co2`: a preset or a number of grams per litre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Co2 {
    /// A named figure.
    Preset(Co2Preset),
    /// g/l as given.
    GramsPerLitre(f64),
}

impl Co2 {
    /// CO2 per litre, g.
    pub fn grams_per_litre(self) -> f64 {
        match self {
            Co2::Preset(p) => p.grams_per_litre(),
            Co2::GramsPerLitre(g) => g,
        }
    }
}

/// A `--co2` value that is neither a preset nor a positive number.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` is not a preset ({}) nor a positive number of g/l", presets().join(", "))]
pub struct Co2Error {
    /// The value given.
    pub text: String,
}

/// The preset names, as on the command line.
fn presets() -> Vec<String> {
    Co2Preset::value_variants()
        .iter()
        .filter_map(|p| p.to_possible_value().map(|v| v.get_name().to_string()))
        .collect()
}

/// `--co2`'s parser (clap uses it): a [`Co2Preset`] name or a positive number of g/l.
impl std::str::FromStr for Co2 {
    type Err = Co2Error;

    fn from_str(text: &str) -> std::result::Result<Co2, Co2Error> {
        if let Ok(p) = <Co2Preset as ValueEnum>::from_str(text, false) {
            return Ok(Co2::Preset(p));
        }
        match text.parse::<f64>() {
            Ok(g) if g.is_finite() && g > 0.0 => Ok(Co2::GramsPerLitre(g)),
            _ => Err(Co2Error {
                text: text.to_string(),
            }),
        }
    }
}

/// clap value parser: a non-negative number.
fn non_negative(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{text}` is not a non-negative number")),
    }
}

/// clap value parser: a positive number.
fn positive(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{text}` is not a positive number")),
    }
}

/// [`Outcome::DataLost`] when any ride's log lost data.
fn outcome_of<'a>(rides: impl IntoIterator<Item = &'a AnalyzedRide>) -> Outcome {
    if rides.into_iter().any(|r| r.acc.data_loss_issues > 0) {
        Outcome::DataLost
    } else {
        Outcome::Complete
    }
}

/// Resolves `--calibration` and `--co2`.
pub fn settings(common: &CommonArgs, keep_series: bool) -> Result<AnalysisSettings> {
    let calibration = match &common.calibration {
        Some(p) => Some(Calibration::from_file(p)?),
        None => None,
    };
    let co2_g_per_litre = common.co2.map(Co2::grams_per_litre);
    if let (Some(g), Some(c)) = (co2_g_per_litre, &calibration) {
        c.clone().with_co2_grams_per_litre(g)?;
    }
    Ok(AnalysisSettings {
        calibration,
        co2_g_per_litre,
        keep_series,
    })
}

fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)
        .map_err(|source| Error::Json { path: None, source })?;
    writeln!(out).map_err(Error::Stdout)?;
    Ok(())
}

fn write_json<T: serde::Serialize>(value: &T, path: &Path) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::to_writer_pretty(std::io::BufWriter::new(file), value).map_err(|source| {
        Error::Json {
            path: Some(path.to_path_buf()),
            source,
        }
    })?;
    Ok(())
}

/// Tables and plots of analysed rides into `dir`; returns the files written.
pub fn export_rides(
    rides: &[AnalyzedRide],
    summaries: &[RideSummary],
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    let mut rides_df = tables::rides_frame(summaries)?;
    written.extend(tables::export(&mut rides_df, dir, "rides")?);
    let mut cycles = tables::cycles_frame(rides)?;
    let mut bands = tables::speed_band_frame(&cycles)?;
    written.extend(tables::export(&mut cycles, dir, "cycles")?);
    written.extend(tables::export(&mut bands, dir, "speed_bands")?);
    for (i, (ride, summary)) in rides.iter().zip(summaries).enumerate() {
        let limit = ride.calibration.vehicle.speed_limit_kmh;
        written.extend(plots::ride_plot(
            ride,
            summary,
            dir,
            &format!("ride-{:02}", i + 1),
            limit,
        )?);
    }
    written.extend(plots::fuel_vs_speed_plot(rides, dir, "fuel-vs-speed")?);
    Ok(written)
}

/// `mb-host report`.
pub fn run_report(args: ReportArgs) -> Result<Outcome> {
    if args.print_calibration {
        print!("{}", default_toml());
        return Ok(Outcome::Complete);
    }
    let settings = settings(&args.common, args.common.out.is_some())?;
    let rides = report::analyze_inputs(&args.inputs, &settings)?;
    let built = report::build_report(&rides);
    if built.rides.iter().all(|r| r.is_partial())
        && built
            .rides
            .iter()
            .all(|r| r.injections == 0 && r.distance_km.is_none())
    {
        return Err(Error::NoData {
            rides: built.rides.len(),
        });
    }
    if let Some(dir) = &args.common.out {
        let mut written = export_rides(&rides, &built.rides, dir)?;
        let json = dir.join("report.json");
        write_json(&built, &json)?;
        written.push(json);
        eprintln!("wrote {} files into {}", written.len(), dir.display());
    }
    if args.json {
        print_json(&built)?;
    } else if args.csv {
        let mut df = tables::rides_frame(&built.rides)?;
        tables::write_csv_to(&mut df, &mut std::io::stdout().lock())?;
    } else {
        print!("{}", report::render_text(&built));
    }
    for r in built.rides.iter().filter(|r| r.is_partial()) {
        eprintln!(
            "warning: {}: PARTIAL report ({})",
            r.file,
            r.warnings.join("; ")
        );
    }
    Ok(outcome_of(&rides))
}

/// `mb-host compare`.
pub fn run_compare(args: CompareArgs) -> Result<Outcome> {
    let settings = settings(&args.common, args.common.out.is_some())?;
    let in_arg = |arg: &'static str| {
        move |e: Error| Error::Argument {
            arg,
            source: Box::new(e),
        }
    };
    let original =
        report::analyze_inputs(&args.original, &settings).map_err(in_arg("--original"))?;
    let vc = report::analyze_inputs(&args.vc, &settings).map_err(in_arg("--vc"))?;
    let comparison = compare::compare(&original, &vc);
    if let Some(dir) = &args.common.out {
        let all: Vec<AnalyzedRide> = original.iter().chain(vc.iter()).cloned().collect();
        let reference = crate::eco::EcoReference::from_rides(original.iter().map(|r| &r.acc));
        let summaries: Vec<RideSummary> = all
            .iter()
            .map(|r| report::summarize(r, reference.as_ref()))
            .collect();
        let mut written = export_rides(&all, &summaries, dir)?;
        written.extend(plots::compare_plot(&comparison, dir, "compare")?);
        let json = dir.join("compare.json");
        write_json(&comparison, &json)?;
        written.push(json);
        eprintln!("wrote {} files into {}", written.len(), dir.display());
    }
    if args.json {
        print_json(&comparison)?;
    } else {
        print!("{}", compare::render_text(&comparison));
    }
    Ok(outcome_of(original.iter().chain(&vc)))
}

/// `mb-host lifecycle`.
pub fn run_lifecycle(args: LifecycleArgs) -> Result<Outcome> {
    let inputs = LifecycleInputs {
        co2_g_per_litre: args.co2_g_per_litre,
        grid_g_per_kwh: args.grid_g_per_kwh,
        battery_kg_per_kwh: args.battery_kg_per_kwh,
        battery_kwh: args.battery_kwh,
        e_kwh_per_100km: args.e_kwh_per_100km,
        petrol_l_per_100km: args.petrol_l_per_100km,
        average_petrol_g_per_100km: args.petrol_g_per_100km,
        life_km: args.life_km,
    };
    // The values are checked by their clap value parsers (non-negative, positive).
    let mut measured: Vec<(String, f64)> = args
        .measured
        .iter()
        .map(|x| (format!("measured ({x} l/100 km)"), *x))
        .collect();
    let mut outcome = Outcome::Complete;
    if !args.logs.is_empty() {
        let settings = AnalysisSettings {
            co2_g_per_litre: Some(inputs.co2_g_per_litre),
            ..Default::default()
        };
        let rides = report::analyze_inputs(&args.logs, &settings)?;
        outcome = outcome_of(&rides);
        let built = report::build_report(&rides);
        for mode in crate::analysis::Mode::ALL {
            let (mut km, mut ml) = (0.0, 0.0);
            for r in built.rides.iter().filter(|r| r.mode == Some(mode)) {
                if let (Some(d), Some(f)) = (r.distance_km, r.fuel_ml) {
                    km += d;
                    ml += f;
                }
            }
            if km >= report::MIN_DISTANCE_KM {
                let l = ml / 1000.0 / km * 100.0;
                measured.push((format!("logged {} rides ({l:.2} l/100 km)", mode.name()), l));
            }
        }
    }
    let table = lifecycle::lifecycle_table(&inputs, &measured);
    if args.json {
        print_json(&table)?;
    } else {
        print!("{}", lifecycle::render_text(&table));
    }
    Ok(outcome)
}
