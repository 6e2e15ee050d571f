//! Log lines over RTT, with the `defmt` cargo feature only.
//!
//! The macros, the logger and the panic handler come from `board_log` (with the `defmt`
//! feature: defmt-rtt and panic-probe; without it: nothing logged, panic-halt). This module
//! holds what this board logs.
//!
//! The level filter is defmt's `DEFMT_LOG` at build time; `cargo xtask flash` sets `info`.

#[cfg(feature = "defmt")]
use embassy_stm32::can::enums::BusErrorMode;
use embassy_stm32::can::Properties;
use scooter_bus::{ActiveErrors, FailSafeClass};

// The logger, the panic handler and the two macros are shared by every board (board_log).
use board_log as _;
// Without the feature, some of them are used only in code that the feature leaves out.
#[allow(unused_imports)]
pub(crate) use board_log::{info, warning};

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
