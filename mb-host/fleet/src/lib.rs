//! `mb-fleet`: a season of rides from many scooters as a dataset any engine reads.
//!
//! - [`export`]: `mb-host export --parquet DIR`, rides analysed by mb-report written as a
//!   Hive-partitioned Parquet dataset of three tables (layout in [`dataset`], columns in
//!   `schemas/fleet-dataset.md`).
//! - [`fleet`]: `mb-host fleet DIR`, per box, month and mode distance, fuel, l/100 km, CO2 and
//!   the VC saving with its Welch interval ([`welch`]), one partition in memory at a time.
//! - `schemas/fleet.sql`: the same aggregation for DataFusion, Spark or Ballista.

pub mod cli;
pub mod dataset;
pub mod error;
pub mod export;
pub mod fleet;
pub mod samples;
pub mod synth;
pub mod welch;

pub use cli::{run_export_parquet, run_fleet, FleetArgs, ParquetArgs};
pub use error::Error;
