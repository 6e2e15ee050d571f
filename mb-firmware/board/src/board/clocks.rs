//! Clock tree: 24 MHz HSE crystal -> PLL -> 170 MHz SYSCLK (boost mode), PLL1_Q = 85 MHz for
//! FDCAN; LSE 32.768 kHz crystal (kept running from VBAT) for the RTC.

use embassy_stm32::rcc::{
    mux, Hse, HseMode, LsConfig, Pll, PllMul, PllPreDiv, PllQDiv, PllRDiv, PllSource, Sysclk,
};
use embassy_stm32::time::Hertz;
use embassy_stm32::Config;

/// HSE crystal of the NUCLEO-G474RE; change here for a board with another crystal.
pub const HSE_FREQ: Hertz = Hertz::mhz(24);

pub fn config() -> Config {
    let mut config = Config::default();
    config.rcc.hse = Some(Hse {
        freq: HSE_FREQ,
        mode: HseMode::Oscillator,
    });
    // 24 MHz / 6 = 4 MHz PLL input; x85 = 340 MHz VCO; /2 = 170 MHz SYSCLK; /4 = 85 MHz FDCAN.
    config.rcc.pll = Some(Pll {
        source: PllSource::HSE,
        prediv: PllPreDiv::DIV6,
        mul: PllMul::MUL85,
        divp: None,
        divq: Some(PllQDiv::DIV4),
        divr: Some(PllRDiv::DIV2),
    });
    config.rcc.sys = Sysclk::PLL1_R;
    config.rcc.boost = true;
    // docs/design.md §8: embassy-stm32 0.6 does not pick the FDCAN kernel clock by itself.
    config.rcc.mux.fdcansel = mux::Fdcansel::PLL1_Q;
    // UTC survives power cuts: RTC on the LSE crystal, backed by the coin cell on VBAT.
    config.rcc.ls = LsConfig::default_lse();
    config
}
