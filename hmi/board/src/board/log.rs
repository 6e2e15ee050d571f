//! Log lines over RTT, with the `defmt` cargo feature only.
//!
//! The macros, the logger and the panic handler come from `board_log` (with the `defmt`
//! feature: defmt-rtt and panic-probe; without it: nothing logged, panic-halt). This board
//! logs its boot and every joystick push with what the HMI made of it.

// The logger, the panic handler and the two macros are shared by every board (board_log).
use board_log as _;
#[allow(unused_imports)]
pub(crate) use board_log::{info, warning};
