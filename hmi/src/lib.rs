//! The HMI, the scooter's virtual dashboard (STM32H7B3, 4.3" LCD 480x272, a micro joystick in
//! the throttle armature), as `no_std` logic taking time and inputs as values:
//!
//! - [`dashboard`]: the screen state from the bus (`MECU_State`, `MECU_Velocity`, `MB_Engine`,
//!   `MB_Status`, heartbeats), with E2E checks and receive timeouts, and the live eco-score
//!   ([`eco`]);
//! - [`joystick`] and [`command`]: joystick directions to the edge-triggered `HMI_Command`
//!   requests, the heartbeat and `HMI_RtcSet`, every frame built by the `scooter-bus` codec;
//! - [`render`]: the screen drawn with embedded-graphics on any RGB565 target, such as the
//!   LTDC frame buffer ([`framebuffer`]).
//!
//! [`Hmi`] ties them together; the board crate (`hmi/board`) and the simulator's HMI node both
//! run it, and `mb-host convert` renders the dashboard from logged frames with it.
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "png")]
extern crate std;

pub mod command;
pub mod dashboard;
pub mod eco;
pub mod framebuffer;
pub mod joystick;
#[cfg(feature = "png")]
pub mod png;
pub mod render;
pub mod screen;

pub use command::{Hmi, JoystickOutcome};
pub use dashboard::Dashboard;
pub use framebuffer::Framebuffer;
pub use joystick::{Direction, Joystick, JoystickLevels};
pub use screen::Screen;

/// Panel width, pixels.
pub const WIDTH: u32 = 480;
/// Panel height, pixels.
pub const HEIGHT: u32 = 272;
/// Pixels of one frame.
pub const PIXELS: usize = (WIDTH * HEIGHT) as usize;

/// A message's DBC receive timeout, us; an event message (no timeout) never times out.
pub(crate) const fn rx_timeout_us(spec: &scooter_bus::MessageSpec) -> u64 {
    match spec.rx_timeout_ms {
        Some(ms) => ms as u64 * 1000,
        None => u64::MAX,
    }
}
