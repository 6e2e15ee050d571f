//! Log lines over RTT, with the `defmt` cargo feature only.
//!
//! With the feature (`cargo xtask flash`), `defmt-rtt` is the global logger, `panic-probe` the
//! panic handler (it prints the panic message through defmt before it stops the core), and
//! every line carries the `embassy_time` uptime in microseconds; `probe-rs run` shows the lines
//! as they come. Without it (the release image `cargo xtask cross` measures), `panic-halt` is
//! the panic handler and [`info!`] / [`warning!`] expand to nothing: no format string, logger or
//! RTT buffer is in the image. Their arguments are still type-checked (taken by reference and
//! dropped), so a log line cannot break only one of the two builds.
//!
//! The level filter is defmt's `DEFMT_LOG` at build time; `cargo xtask flash` sets `info`.

#[cfg(feature = "defmt")]
use embassy_stm32::can::enums::BusErrorMode;
use embassy_stm32::can::Properties;
use scooter_bus::{ActiveErrors, FailSafeClass};

#[cfg(feature = "defmt")]
use defmt_rtt as _;
#[cfg(not(feature = "defmt"))]
use panic_halt as _;
#[cfg(feature = "defmt")]
use panic_probe as _;

#[cfg(feature = "defmt")]
defmt::timestamp!("{=u64:us}", embassy_time::Instant::now().as_micros());

/// `defmt::info!` with the feature, nothing without it.
#[cfg(feature = "defmt")]
macro_rules! info {
    ($($arg:tt)*) => { defmt::info!($($arg)*) };
}

/// `defmt::info!` with the feature, nothing without it.
#[cfg(not(feature = "defmt"))]
#[allow(unused_macros)]
macro_rules! info {
    ($fmt:literal $(, $arg:expr)* $(,)?) => {{ $( let _ = &$arg; )* }};
}

/// `defmt::warn!` with the feature, nothing without it.
#[cfg(feature = "defmt")]
macro_rules! warning {
    ($($arg:tt)*) => { defmt::warn!($($arg)*) };
}

/// `defmt::warn!` with the feature, nothing without it.
#[cfg(not(feature = "defmt"))]
#[allow(unused_macros)]
macro_rules! warning {
    ($fmt:literal $(, $arg:expr)* $(,)?) => {{ $( let _ = &$arg; )* }};
}

// Without the feature, some of them are used only in code that the feature leaves out.
#[allow(unused_imports)]
pub(crate) use {info, warning};

/// Logs the fail-safe class whenever it changes (the first step logs it too). Without the
/// feature it holds and does nothing.
pub struct FailSafeLog {
    #[cfg(feature = "defmt")]
    last: Option<FailSafeClass>,
}

impl FailSafeLog {
    pub const fn new() -> Self {
        Self {
            #[cfg(feature = "defmt")]
            last: None,
        }
    }

    pub fn update(&mut self, class: FailSafeClass, errors: ActiveErrors) {
        #[cfg(feature = "defmt")]
        {
            if self.last == Some(class) {
                return;
            }
            let from = self.last.map_or("-", FailSafeClass::name);
            self.last = Some(class);
            if class == FailSafeClass::None {
                info!("fail-safe: {=str} -> {=str}", from, class.name());
            } else {
                warning!(
                    "fail-safe: {=str} -> {=str}, active errors {=u8:#b}",
                    from,
                    class.name(),
                    errors.bits()
                );
            }
        }
        #[cfg(not(feature = "defmt"))]
        let _ = (class, errors);
    }
}

/// Logs the CAN controller's bus state (error active, error passive, bus off) whenever it
/// changes. Without the feature it reads nothing: reading FDCAN_PSR clears its last-error
/// code, which `Can::read` reports as an `Err` that the control loop ignores anyway.
pub struct CanBusLog {
    #[cfg(feature = "defmt")]
    last: Option<core::mem::Discriminant<BusErrorMode>>,
}

impl CanBusLog {
    pub const fn new() -> Self {
        Self {
            #[cfg(feature = "defmt")]
            last: None,
        }
    }

    pub fn update(&mut self, can: &Properties) {
        #[cfg(feature = "defmt")]
        {
            let mode = can.bus_error_mode();
            let now = Some(core::mem::discriminant(&mode));
            if self.last == now {
                return;
            }
            self.last = now;
            let (tec, rec) = (can.tx_error_count(), can.rx_error_count());
            match mode {
                BusErrorMode::ErrorActive => info!("CAN: error active"),
                BusErrorMode::ErrorPassive => {
                    warning!("CAN: error passive (TEC {=u8}, REC {=u8})", tec, rec)
                }
                BusErrorMode::BusOff => warning!("CAN: bus off (TEC {=u8}, REC {=u8})", tec, rec),
            }
        }
        #[cfg(not(feature = "defmt"))]
        let _ = can;
    }
}
