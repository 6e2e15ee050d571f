//! `mb-capture`: `mb-host capture` and `mb-host replay` over Linux SocketCAN.
//!
//! - [`capture`]: frames of a CAN interface, with kernel (or adapter hardware) receive
//!   timestamps, into the measurement box's own log format (`mb-log`) and card layout
//!   (`DIR/<session>/<split>.MBL`), through the box's own recorder (`mb_firmware::recorder`).
//!   Host clock as RTC (header + RTC-sync records), kernel drop counter (`SO_RXQ_OVFL`) as
//!   dropped-record records, error frames and interface gaps as events, flushed several times a
//!   second and synced every second.
//! - [`replay`]: any log `mb-rides` loads back onto a bus, drift-free against the monotonic
//!   clock, with optional id filter, speed, loop and E2E (alive counter + CRC) rewriting.
//! - [`filter`], [`clock`], [`sink`], [`socket`]: the pieces, socket-free ones unit-tested.
//!
//! Frames are the log codec's `mb_log::CanFrame` throughout: [`socket`] turns `struct can_frame`
//! bytes into one and back, capture logs it as it is, replay gets it from a loaded ride's
//! `mb_rides::HostFrame` (`CanFrame::try_from`, classic frames only).
//!
//! The real-kernel tests (vcan under QEMU) are in `vmtest/` (see README.md).

pub mod capture;
pub mod cli;
pub mod clock;
pub mod filter;
pub mod replay;
pub mod sink;
pub mod socket;

pub use cli::{run_capture, run_replay, CaptureArgs, ReplayArgs};
