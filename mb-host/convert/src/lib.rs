//! `mb-convert`: measurement-box rides (and candump logs) to MCAP that Foxglove opens, ride
//! inspection, and candump export. Loading is `mb-rides`; this crate only writes.
//!
//! - [`convert`]: MCAP with zstd chunks, message and chunk indexes, statistics, CRCs, messages
//!   in log-time order; topics in [`topics`]; a damaged input gives
//!   [`mb_rides::Outcome::DataLost`] (`mb-host` maps it to its exit status).
//! - [`inspect`]: sessions, splits, time span, counts, CAN ids and rates, gaps, damage.
//! - [`export`]: `candump -L` text.

pub mod cli;
pub mod convert;
pub mod dashboard;
pub mod encoding;
pub mod export;
pub mod inspect;
pub mod json;
pub mod mcap_out;
pub mod protobuf;
pub mod topics;

pub use cli::{run_convert, run_export, run_inspect, ConvertArgs, ExportArgs, InspectArgs};
pub use convert::{
    convert, convert_rides, convert_rides_tapped, ConvertError, ConvertOptions, ConvertSummary,
    Tapped,
};
pub use export::{export_candump, write_candump, ExportSummary};
pub use inspect::{inspect, inspect_rides, render_text, InspectReport};
