//! HMI (virtual dashboard) firmware for the STM32H7B3 with a 4.3" 480x272 LCD on the LTDC and a
//! five-way micro joystick on GPIO.
//!
//! All behaviour lives in the host-tested `hmi` crate; this binary only configures the
//! peripherals and moves values between them and the logic. On the host (any target with an OS)
//! it builds as a stub so `cargo test --workspace` stays HAL-free.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

#[cfg(target_os = "none")]
mod board;

#[cfg(not(target_os = "none"))]
fn main() {
    println!("hmi-board is STM32H7B3 firmware: build with `cargo xtask cross --board hmi`");
}
