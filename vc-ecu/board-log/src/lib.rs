//! Log lines over RTT for every board binary, with the `defmt` cargo feature only.
//!
//! With the feature (`cargo xtask flash`), `defmt-rtt` is the global logger, `panic-probe` the
//! panic handler (it prints the panic message through defmt before it stops the core), and
//! every line carries the `embassy_time` uptime in microseconds; `probe-rs run` shows the lines
//! as they come. Without it (the release image `cargo xtask cross` measures), `panic-halt` is
//! the panic handler and [`info!`] / [`warning!`] expand to nothing: no format string, logger or
//! RTT buffer is in the image. Their arguments are still type-checked (taken by reference and
//! dropped), so a log line cannot break only one of the two builds.
//!
//! A board links this crate with `use board_log as _;` (that brings in the logger and the panic
//! handler) and depends on `defmt` itself under its own `defmt` feature, because defmt's macros
//! expand to paths of the calling crate. The level filter is defmt's `DEFMT_LOG` at build time;
//! `cargo xtask flash` sets `info`.
#![no_std]

#[cfg(all(target_os = "none", feature = "defmt"))]
use defmt_rtt as _;
#[cfg(all(target_os = "none", not(feature = "defmt")))]
use panic_halt as _;
#[cfg(all(target_os = "none", feature = "defmt"))]
use panic_probe as _;

#[cfg(all(target_os = "none", feature = "defmt"))]
defmt::timestamp!("{=u64:us}", embassy_time::Instant::now().as_micros());

/// `defmt::info!` with the feature, nothing without it.
#[cfg(feature = "defmt")]
#[macro_export]
macro_rules! info {
    ($($arg:tt)*) => { ::defmt::info!($($arg)*) };
}

/// `defmt::info!` with the feature, nothing without it.
#[cfg(not(feature = "defmt"))]
#[macro_export]
macro_rules! info {
    ($fmt:literal $(, $arg:expr)* $(,)?) => {{ $( let _ = &$arg; )* }};
}

/// `defmt::warn!` with the feature, nothing without it (`warn` is a built-in attribute name).
#[cfg(feature = "defmt")]
#[macro_export]
macro_rules! warning {
    ($($arg:tt)*) => { ::defmt::warn!($($arg)*) };
}

/// `defmt::warn!` with the feature, nothing without it (`warn` is a built-in attribute name).
#[cfg(not(feature = "defmt"))]
#[macro_export]
macro_rules! warning {
    ($fmt:literal $(, $arg:expr)* $(,)?) => {{ $( let _ = &$arg; )* }};
}
