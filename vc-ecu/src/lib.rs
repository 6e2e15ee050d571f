//! `vc-ecu`: the main-ECU (MECU) logic of the velocity-controlled scooter, `no_std`, with
//! time and inputs passed in as values (no HAL types, no globals).
//!
//! # API in one screen
//!
//! ```
//! use vc_ecu::{Inputs, Mecu, MecuConfig, SpeedInput};
//!
//! let mut mecu = Mecu::new(MecuConfig::default()); // Road PI set, VC mode, no class-4 latch
//! let now_us = 0u64; // monotonic microseconds since power-up
//!
//! // Every received CAN frame (11-bit id, DLC payload):
//! # let (id, data) = (0x102u16, [0u8; 8]);
//! let _outcome = mecu.on_frame(now_us, id, &data); // Accepted / Ignored / Rejected(why)
//!
//! // Every captured edge of a speed sensor (32-bit free-running 1 MHz capture counter):
//! mecu.on_wheel_edge(now_us, SpeedInput::FrontA, 123_456);
//!
//! // Every 20 ms:
//! let out = mecu.step(now_us, &Inputs::default());
//! for frame in &out.frames { /* transmit frame.id, frame.payload() */ }
//! let _ = (out.throttle_pct, out.ignition_relay, out.tss_source, out.tss_emulated_hz);
//! // Keep out.class4_latched across a watchdog reset (pass it back in MecuConfig).
//! if mecu.watchdog_may_be_fed(now_us) { /* feed the IWDG */ }
//! ```
//!
//! * Frames in: TPS_Position, TPS_Heartbeat, TVA_Position, TVA_Heartbeat, HMI_Command,
//!   HMI_Heartbeat, MB_Heartbeat (others are `Ignored`, except the MECU's own ids, which are
//!   `Rejected(OwnId)` and fail-safe causes, see [`intrusion`]). E2E checksum, alive counter, DBC
//!   ranges and DBC timeouts are checked; see [`can_protocol`].
//! * Frames out of each `step`: TVA_Command, MECU_State, MECU_Velocity (every step, 20 ms),
//!   MECU_Heartbeat (every 100 ms), encoded with `scooter-bus`.
//! * [`Outputs`] also carries the throttle command (0..100 %), the TVA request, the ignition
//!   relay, the TSS selector and the emulated TSS frequency (Eq. 2; PWM register values from
//!   [`tss_emulation::pwm_setting`]), and [`Status`] diagnostics (speeds, set velocity, PI
//!   internals, class, errors, cruise state).
//! * The TPS's raw channels A/B must agree with GripPosition within
//!   [`TPS_CHANNEL_BOUND_PCT`] (the MECU's own plausibility check; else fail-safe ID 5).
//!
//! # Modules (docs/design.md §3)
//!
//! * [`params`]: every vehicle and controller constant, with its source.
//! * [`wheel_speed`]: Eq. 1, adaptive window, standstill, front cross-check, rear slip/lock.
//! * [`tss_emulation`]: Eq. 2 (the km/h unit quirk), PWM helper.
//! * [`set_velocity`]: grip -> set velocity curve with dead band.
//! * [`velocity_controller`]: adaptive PI, Eqs. 6-10.
//! * [`throttle_map`]: air-charge demand to valve opening (throttle linearisation).
//! * [`cruise`], [`driving_mode`], [`failsafe`], [`can_protocol`], [`intrusion`] (frames with
//!   the MECU's own ids), and [`Mecu`] tying them.
//!
//! Determinism: f32 arithmetic only (+ - * / comparisons, no transcendental functions, no
//! `mul_add`, so no FMA contraction), integer time; the same call sequence gives bit-identical
//! outputs on the host and on the Cortex-M4F. (`scooter-bus` scales signals through f64, which
//! is IEEE-exact in software on the M4F as well.)
#![cfg_attr(not(test), no_std)]

pub mod can_protocol;
pub mod cruise;
pub mod driving_mode;
pub mod failsafe;
pub mod intrusion;
pub mod mecu;
pub mod params;
pub mod reference;
pub mod set_velocity;
pub mod throttle_map;
pub mod tss_emulation;
pub mod velocity_controller;
pub mod wheel_speed;

pub use can_protocol::{RxOutcome, RxReject};
pub use mecu::{
    Inputs, Mecu, MecuConfig, Outputs, Status, SOFTWARE_VERSION, TPS_CHANNEL_BOUND_PCT,
    TPS_CHANNEL_TIME_US,
};
pub use params::PiParamSet;
pub use velocity_controller::IntegratorGate;
pub use wheel_speed::SpeedInput;
