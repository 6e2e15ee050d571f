//! `mb-test-support`: what the host crates' tests, benches and examples share, kept out of the
//! libraries' public API. Take it as a `[dev-dependencies]` entry (test programs such as the vcan
//! driver in `mb-host/capture/vmtest` may take it as a normal one; libraries never).
//!
//! - [`synth`]: endless, deterministic rides in the box's log format (every DBC message at its
//!   cycle time, engine, IMU, battery, RTC syncs, events), written as split files.
//! - [`state_synth`]: short logs from a state function of time at the box's record rates (the
//!   report's fuel and comparison tests).
//! - [`card`]: FAT32 SD-card images holding given files.
//! - [`realworld`]: the folder of third-party candump captures (`MB_REALWORLD_DIR`), with the
//!   one skip rule every test uses.

pub mod card;
pub mod realworld;
pub mod state_synth;
pub mod synth;
