//! `mb-report`: fuel and CO2 report, original-vs-VC comparison, lifecycle CO2, polars tables
//! and plots for measurement-box rides.
//!
//! Rides are loaded through `mb-rides` (sessions, absolute time, semantic samples); fuel per
//! injection comes from `mb_rides::fuel`, the same model the converter and the simulator use.
//! See README.md for the metrics, the eco-score and the calibration keys.

pub mod analysis;
pub mod cli;
pub mod compare;
pub mod eco;
pub mod error;
pub mod lifecycle;
pub mod plots;
pub mod report;
pub mod stats;
pub mod tables;

pub use cli::{
    run, run_compare, run_lifecycle, run_report, Command, CompareArgs, LifecycleArgs, ReportArgs,
};
pub use error::Error;
