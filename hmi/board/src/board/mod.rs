//! Bare-metal part of the binary (STM32H7B3LI). The pin map is in hmi/README.md.

mod clocks;
mod display;
mod log;
mod ui;

use embassy_executor::Spawner;
use embassy_stm32::can::filter::{ExtendedFilter, StandardFilter};
use embassy_stm32::can::{self, CanConfigurator};
use embassy_stm32::gpio::{Input, Pull};
use embassy_stm32::ltdc::Ltdc;
use embassy_stm32::{bind_interrupts, peripherals};

/// Bus bit rate (docs/design.md §2; the DBC documents the same).
const CAN_BITRATE: u32 = scooter_bus::BITRATE;

bind_interrupts!(struct Irqs {
    FDCAN1_IT0 => can::IT0InterruptHandler<peripherals::FDCAN1>;
    FDCAN1_IT1 => can::IT1InterruptHandler<peripherals::FDCAN1>;
    LTDC => display::InterruptHandler<peripherals::LTDC>;
});

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let p = embassy_stm32::init(clocks::config());
    log::info!("hmi-board {=str}: boot", env!("CARGO_PKG_VERSION"));

    // RK043FN48H on the STM32H7B3I-DK: RGB888 on ports I, J and K.
    let ltdc = Ltdc::new_with_pins(
        p.LTDC, Irqs, p.PI14, p.PI12, p.PI13, // clock, hsync, vsync
        p.PJ12, p.PJ13, p.PJ14, p.PJ15, p.PK3, p.PK4, p.PK5, p.PK6, // blue 0..7
        p.PJ7, p.PJ8, p.PJ9, p.PJ10, p.PJ11, p.PK0, p.PK1, p.PK2, // green 0..7
        p.PI15, p.PJ0, p.PJ1, p.PJ2, p.PJ3, p.PJ4, p.PJ5, p.PJ6, // red 0..7
    );
    let display = display::Display::start(ltdc, p.PA2, p.PA1);

    let mut can = CanConfigurator::new(p.FDCAN1, p.PH14, p.PH13, Irqs);
    can.set_bitrate(CAN_BITRATE);
    // Every standard id into FIFO 0, the logic picks by id; extended ids are not on this bus.
    can.properties().set_standard_filter(
        can::filter::StandardFilterSlot::_0,
        StandardFilter::accept_all_into_fifo0(),
    );
    can.properties().set_extended_filter(
        can::filter::ExtendedFilterSlot::_0,
        ExtendedFilter::reject_all(),
    );
    let can = can.into_normal_mode();

    // The joystick's contacts close to ground; the brake-light switch is high when braking.
    let joystick = ui::JoystickPins {
        up: Input::new(p.PG2, Pull::Up),
        down: Input::new(p.PG3, Pull::Up),
        left: Input::new(p.PH2, Pull::Up),
        right: Input::new(p.PH3, Pull::Up),
        press: Input::new(p.PG6, Pull::Up),
    };
    let brake = Input::new(p.PB6, Pull::Down);

    ui::run(ui::Io {
        can,
        display,
        joystick,
        brake,
    })
    .await
}
