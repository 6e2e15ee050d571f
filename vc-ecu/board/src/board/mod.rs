//! Bare-metal part of the binary (STM32G431KB). The pin map is in the crate README.

mod clocks;
mod control;
mod input_capture;
mod log;
mod persist;
mod tss_out;

use embassy_executor::Spawner;
use embassy_stm32::can::filter::{ExtendedFilter, StandardFilter};
use embassy_stm32::can::{self, CanConfigurator};
use embassy_stm32::gpio::{Input, Level, Output, Pull, Speed};
use embassy_stm32::wdg::IndependentWatchdog;
use embassy_stm32::{bind_interrupts, peripherals};

/// Bus bit rate (docs/design.md §2; the DBC documents the same).
const CAN_BITRATE: u32 = 500_000;
/// Five missed 20 ms cycles reset the MCU.
const WATCHDOG_TIMEOUT_US: u32 = 100_000;

bind_interrupts!(struct Irqs {
    FDCAN1_IT0 => can::IT0InterruptHandler<peripherals::FDCAN1>;
    FDCAN1_IT1 => can::IT1InterruptHandler<peripherals::FDCAN1>;
    TIM2 => input_capture::CaptureHandler;
});

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let p = embassy_stm32::init(clocks::config());

    // Safe state first: relay open (engine off) and original TSS until the logic decides.
    let ignition_relay = Output::new(p.PB0, Level::Low, Speed::Low);
    let tss_select = Output::new(p.PB7, Level::Low, Speed::Low);
    log::info!("vc-ecu-board {=str}: boot", env!("CARGO_PKG_VERSION"));

    let mut can = CanConfigurator::new(p.FDCAN1, p.PA11, p.PA12, Irqs);
    can.set_bitrate(CAN_BITRATE);
    // Mask filters only (FilterType::Range has swapped bounds in embassy-stm32 0.6.0): every
    // standard id into FIFO 0, the logic picks by id; extended ids are not on this bus.
    can.properties().set_standard_filter(
        can::filter::StandardFilterSlot::_0,
        StandardFilter::accept_all_into_fifo0(),
    );
    can.properties().set_extended_filter(
        can::filter::ExtendedFilterSlot::_0,
        ExtendedFilter::reject_all(),
    );
    let can = can.into_normal_mode();

    let _input_capture = input_capture::start(p.TIM2, p.PA0, p.PA1, p.PA9);

    let tss_pwm = tss_out::TssPwm::new(p.TIM3, p.PA6);
    let brake_switch = Input::new(p.PB6, Pull::Down);

    let watchdog = IndependentWatchdog::new(p.IWDG, WATCHDOG_TIMEOUT_US);

    control::run(control::Io {
        can,
        tss_pwm,
        tss_select,
        ignition_relay,
        brake_switch,
        watchdog,
    })
    .await
}
