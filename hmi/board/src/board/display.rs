//! The LCD: LTDC layer 1 in RGB565 over the whole 480x272 panel, scanned out of one frame
//! buffer in AXI SRAM that the loop redraws in place. Panel timings of the RK043FN48H (the
//! STM32H7B3I-DK's 4.3" panel, from ST's board support package).

use embassy_stm32::gpio::{Level, Output, Speed};
use embassy_stm32::ltdc::{
    self, Ltdc, LtdcConfiguration, LtdcLayer, LtdcLayerConfig, PixelFormat, PolarityActive,
    PolarityEdge,
};
use embassy_stm32::peripherals::LTDC;
use static_cell::ConstStaticCell;

use hmi::{HEIGHT, PIXELS, WIDTH};

/// The frame buffer (255 KiB), zero-initialised in .bss so it never passes through the stack.
static FRAME: ConstStaticCell<[u16; PIXELS]> = ConstStaticCell::new([0; PIXELS]);

const PANEL: LtdcConfiguration = LtdcConfiguration {
    active_width: WIDTH as u16,
    active_height: HEIGHT as u16,
    h_back_porch: 43,
    h_front_porch: 8,
    v_back_porch: 12,
    v_front_porch: 4,
    h_sync: 1,
    v_sync: 10,
    h_sync_polarity: PolarityActive::ActiveLow,
    v_sync_polarity: PolarityActive::ActiveLow,
    data_enable_polarity: PolarityActive::ActiveLow,
    pixel_clock_polarity: PolarityEdge::FallingEdge,
};

pub struct Display<'d> {
    _ltdc: Ltdc<'d, LTDC>,
    _enable: Output<'d>,
    _backlight: Output<'d>,
    pub frame: &'static mut [u16; PIXELS],
}

impl<'d> Display<'d> {
    /// Starts scanning out the (black) frame buffer, then turns the panel and backlight on.
    pub fn start(
        mut ltdc: Ltdc<'d, LTDC>,
        enable: embassy_stm32::Peri<'d, impl embassy_stm32::gpio::Pin>,
        backlight: embassy_stm32::Peri<'d, impl embassy_stm32::gpio::Pin>,
    ) -> Self {
        let frame = FRAME.take();
        ltdc.init(&PANEL);
        ltdc.init_layer(
            &LtdcLayerConfig {
                layer: LtdcLayer::Layer1,
                pixel_format: PixelFormat::RGB565,
                window_x0: 0,
                window_x1: WIDTH as u16,
                window_y0: 0,
                window_y1: HEIGHT as u16,
            },
            None,
        );
        // The layer's start address; the buffer stays put, so no reload per frame.
        let _ = embassy_futures::block_on(
            ltdc.set_buffer(LtdcLayer::Layer1, frame.as_ptr() as *const ()),
        );
        Self {
            _ltdc: ltdc,
            _enable: Output::new(enable, Level::High, Speed::Low),
            _backlight: Output::new(backlight, Level::High, Speed::Low),
            frame,
        }
    }
}

pub use ltdc::InterruptHandler;
