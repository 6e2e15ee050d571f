//! `mb-host export --parquet DIR` and `mb-host fleet DIR`: arguments and the commands' output.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use mb_report::report::AnalysisSettings;
use mb_rides::Outcome;

use crate::error::{Error, Result};
use crate::export::export_parquet;
use crate::fleet::{fleet, render_text};

/// `mb-host export --parquet DIR`: mb-host flattens this next to mb-convert's export arguments
/// (whose inputs it uses) and dispatches on it.
#[derive(Debug, Args)]
pub struct ParquetArgs {
    /// Instead of CAN frames: analyse the inputs' rides as `report` does and write them into
    /// the fleet dataset DIR (created if missing): tables rides, cycles and samples,
    /// Hive-partitioned box=<id>/date=<yyyy-mm-dd>/mode=<mode>/, one Parquet file per ride and
    /// table. A ride exported again replaces its files; new rides are added. Read it with
    /// `mb-host fleet DIR` or any engine (schemas/fleet-dataset.md, schemas/fleet.sql).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["candump", "format", "output"])]
    pub parquet: Option<PathBuf>,
}

/// `mb-host fleet`.
#[derive(Debug, Args)]
pub struct FleetArgs {
    /// A fleet dataset folder written by `mb-host export --parquet`.
    pub dir: PathBuf,
    /// Machine-readable JSON (the same columns as schemas/fleet.sql's result).
    #[arg(long)]
    pub json: bool,
}

/// `mb-host export --parquet DIR INPUT...`.
pub fn run_export_parquet(dir: &Path, inputs: &[PathBuf]) -> Result<Outcome> {
    let summary = export_parquet(inputs, dir, &AnalysisSettings::default())?;
    eprintln!(
        "{} ride(s) added, {} replaced -> {} ({} rides, {} cycles, {} samples rows)",
        summary.added,
        summary.replaced,
        dir.display(),
        summary.rows[0],
        summary.rows[1],
        summary.rows[2]
    );
    Ok(summary.outcome())
}

/// `mb-host fleet`.
pub fn run_fleet(args: FleetArgs) -> Result<Outcome> {
    let report = fleet(&args.dir)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &report).map_err(Error::Json)?;
        writeln!(out).map_err(Error::Stdout)?;
    } else {
        write!(out, "{}", render_text(&report)).map_err(Error::Stdout)?;
    }
    Ok(Outcome::Complete)
}
