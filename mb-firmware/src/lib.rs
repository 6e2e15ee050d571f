//! Measurement-box firmware logic (`no_std`, sans-io): acquisition (every input -> mb-log
//! records), CAN selection, engine timing (crank, injection, ignition), IMU attitude, time
//! keeping, the RAM block queue and the SD-card logger. Time and inputs are passed in as
//! values; the board binary (`mb-firmware/board`) owns the peripherals.
//!
//! Names: [`acquisition`] is the box's input side ([`acquisition::Acquisition`]: inputs ->
//! records -> [`recorder`] -> [`queue`]); [`selection`] is which CAN frames it keeps
//! ([`selection::CanSelection`], configured by the card's `can = ...` lines); "input capture"
//! is only the board's timer peripheral that timestamps engine edges. "Capture" on the host
//! (`mb-host capture`, crate `mb-capture`) is recording a SocketCAN bus.
#![cfg_attr(not(test), no_std)]

pub mod acquisition;
pub mod config;
pub mod engine;
pub mod imu;
pub mod logger;
pub mod queue;
pub mod recorder;
pub mod selection;
pub mod time;
