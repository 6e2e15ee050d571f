//! Clock tree: 24 MHz HSE crystal (STM32H7B3I-DK) -> PLL1 -> 200 MHz SYSCLK, PLL1_Q = 50 MHz
//! for FDCAN (a crystal-derived CAN clock: the HSI's tolerance is too loose for 500 kbit/s);
//! PLL3_R = 9.6 MHz LTDC pixel clock, 480x272 at about 60 Hz with the panel timings of
//! `display.rs`.

use embassy_stm32::rcc::{
    mux, Hse, HseMode, Pll, PllDiv, PllMul, PllPreDiv, PllSource, SupplyConfig, Sysclk,
    VoltageScale,
};
use embassy_stm32::rcc::{AHBPrescaler, APBPrescaler};
use embassy_stm32::time::Hertz;
use embassy_stm32::Config;

/// HSE crystal of the STM32H7B3I-DK; change here for a board with another crystal.
pub const HSE_FREQ: Hertz = Hertz::mhz(24);

pub fn config() -> Config {
    let mut config = Config::default();
    config.rcc.hse = Some(Hse {
        freq: HSE_FREQ,
        mode: HseMode::Oscillator,
    });
    // 24 MHz / 12 = 2 MHz PLL input; x200 = 400 MHz VCO; /2 = 200 MHz SYSCLK; /8 = 50 MHz FDCAN.
    config.rcc.pll1 = Some(Pll {
        source: PllSource::HSE,
        prediv: PllPreDiv::DIV12,
        mul: PllMul::MUL200,
        divp: Some(PllDiv::DIV2),
        divq: Some(PllDiv::DIV8),
        divr: None,
    });
    // 2 MHz x192 = 384 MHz VCO; /40 = 9.6 MHz pixel clock.
    config.rcc.pll3 = Some(Pll {
        source: PllSource::HSE,
        prediv: PllPreDiv::DIV12,
        mul: PllMul::MUL192,
        divp: None,
        divq: None,
        divr: Some(PllDiv::DIV40),
    });
    config.rcc.sys = Sysclk::PLL1_P;
    config.rcc.ahb_pre = AHBPrescaler::DIV2;
    config.rcc.apb1_pre = APBPrescaler::DIV2;
    config.rcc.apb2_pre = APBPrescaler::DIV2;
    config.rcc.apb3_pre = APBPrescaler::DIV2;
    config.rcc.apb4_pre = APBPrescaler::DIV2;
    config.rcc.voltage_scale = VoltageScale::Scale1;
    // The STM32H7B3LIH6Q of the DK runs its core supply from the internal SMPS.
    config.rcc.supply_config = SupplyConfig::DirectSMPS;
    config.rcc.mux.fdcansel = mux::Fdcansel::PLL1_Q;
    config
}
