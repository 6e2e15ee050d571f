//! `mb-sim`: the paper's longitudinal scooter model (Eq. 3-5) with engine, CVT, ignition and
//! fuel, driving the real `vc-ecu` logic in closed loop over a simulated CAN bus, with the real
//! `mb-firmware` acquisition recording the ride from the signals its pins see. See README.md
//! and docs/simulation.md.
//!
//! ```no_run
//! use mb_sim::{scenario, sim, Mode};
//! let s = scenario::by_name("s1", 1).unwrap();
//! let out = sim::run(&sim::SimConfig::new(s, Mode::Vc, 1), &mut mb_sim::recorder::NullSink::default());
//! println!("{:.2} l/100 km", out.summary.l_per_100km());
//! ```

pub mod analysis;
pub mod box_inputs;
pub mod cli;
pub mod engine_controller;
pub mod error;
pub mod fault_table;
pub mod faults;
pub mod measurement_box;
pub mod nodes;
pub mod output;
pub mod params;
pub mod plant;
pub mod powertrain;
pub mod recorder;
pub mod rider;
pub mod road;
pub mod robustness;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod vehicle;

/// Driving mode of a run: the one host-side driving-mode type, shared with the report.
pub use mb_rides::Mode;

pub use error::{MbConfigError, SimError};
