//! Bare-metal part of the binary (STM32G474RE). The pin map is in the crate README.
//!
//! Two executors: acquisition (CAN, engine input capture, IMU, ADC, RTC, the `mb-firmware`
//! acquisition logic) runs on a high-priority interrupt executor, the SD writer (`mb-firmware`'s
//! logger) in thread mode, so a stalled card never delays acquisition. They share only the
//! lock-free block queue and a snapshot of the writer's state (module `shared`).

mod acquire;
mod clocks;
mod input_capture;
mod log;
mod sd;
mod shared;

use embassy_executor::{InterruptExecutor, Spawner};
use embassy_stm32::adc::{Adc, AdcConfig};
use embassy_stm32::can::filter::{ExtendedFilter, StandardFilter};
use embassy_stm32::can::{self, CanConfigurator};
use embassy_stm32::gpio::{Level, Output, Speed};
use embassy_stm32::interrupt::{self, InterruptExt, Priority};
use embassy_stm32::mode::Blocking;
use embassy_stm32::rtc::{Rtc, RtcConfig};
use embassy_stm32::spi::{self, Spi};
use embassy_stm32::time::Hertz;
use embassy_stm32::wdg::IndependentWatchdog;
use embassy_stm32::{bind_interrupts, peripherals};
use embassy_time::Delay;
use embedded_hal_bus::spi::ExclusiveDevice;
use mb_firmware::imu::{AxisMap, Icm42688};
use mb_log::{Calibration, DeadTimePoint, DeadTimeTable, FileHeader, FirmwareVersion};

/// Bus bit rate (docs/design.md §2; the DBC documents the same).
const CAN_BITRATE: u32 = 500_000;
/// ICM-42688-P SPI clock (the part takes up to 24 MHz).
const IMU_SPI_HZ: u32 = 10_000_000;
/// Acquisition ticks every 1 ms and feeds the watchdog each tick.
const WATCHDOG_TIMEOUT_US: u32 = 100_000;

pub type ImuSpi =
    ExclusiveDevice<Spi<'static, Blocking, spi::mode::Master>, Output<'static>, Delay>;
pub type Imu = Icm42688<ImuSpi>;

bind_interrupts!(struct Irqs {
    FDCAN1_IT0 => can::IT0InterruptHandler<peripherals::FDCAN1>;
    FDCAN1_IT1 => can::IT1InterruptHandler<peripherals::FDCAN1>;
    TIM2 => input_capture::CaptureHandler;
});

static ACQUISITION_EXECUTOR: InterruptExecutor = InterruptExecutor::new();

/// UART5 is unused on this board; its vector runs the acquisition executor.
#[embassy_stm32::interrupt]
unsafe fn UART5() {
    // SAFETY: called only from this interrupt vector, as InterruptExecutor requires.
    unsafe { ACQUISITION_EXECUTOR.on_interrupt() }
}

const fn parse_u8(s: &str) -> u8 {
    let bytes = s.as_bytes();
    let mut value: u8 = 0;
    let mut i = 0;
    while i < bytes.len() {
        value = value * 10 + (bytes[i] - b'0');
        i += 1;
    }
    value
}

const FIRMWARE: FirmwareVersion = FirmwareVersion {
    major: parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    minor: parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
    patch: parse_u8(env!("CARGO_PKG_VERSION_PATCH")),
    build: 0,
};

/// Device id for the file header: the 96-bit MCU unique id folded to 64 bits.
fn device_id() -> u64 {
    let uid = embassy_stm32::uid::uid();
    let mut low = [0u8; 8];
    low.copy_from_slice(&uid[..8]);
    let mut high = [0u8; 4];
    high.copy_from_slice(&uid[8..]);
    u64::from_le_bytes(low) ^ (u64::from(u32::from_le_bytes(high)) << 32)
}

/// What the box knows about the engine, written into every file header. The host can
/// override it (mb-host calibration file); these are the documented starting values: a small
/// port injector (0.75 g/s at 300 kPa) and rusEFI's example dead times (docs/design.md §8).
fn calibration() -> Calibration {
    let dead_time = DeadTimeTable::new(&[
        DeadTimePoint {
            battery_mv: 6000,
            dead_time_us: 3370,
        },
        DeadTimePoint {
            battery_mv: 8000,
            dead_time_us: 1970,
        },
        DeadTimePoint {
            battery_mv: 10000,
            dead_time_us: 1380,
        },
    ])
    .unwrap_or_default();
    Calibration {
        injector_flow_ug_per_s: 750_000,
        injector_ref_pressure_kpa: 300,
        fuel_pressure_kpa: 300,
        fuel_density_15c_g_per_m3: 745_000,
        dead_time,
        crank_teeth_per_rev: 24,
        crank_missing_teeth: 1,
        tdc_after_gap_ddeg: 600,
        can_bitrate: CAN_BITRATE,
        ..Calibration::default()
    }
}

#[embassy_executor::main]
async fn main(spawner: Spawner) {
    let p = embassy_stm32::init(clocks::config());

    let mut can = CanConfigurator::new(p.FDCAN1, p.PA11, p.PA12, Irqs);
    can.set_bitrate(CAN_BITRATE);
    // Mask filters only (FilterType::Range has swapped bounds in embassy-stm32 0.6.0): the box
    // records every frame; the acquisition's configured CAN selection decides what is kept.
    can.properties().set_standard_filter(
        can::filter::StandardFilterSlot::_0,
        StandardFilter::accept_all_into_fifo0(),
    );
    can.properties().set_extended_filter(
        can::filter::ExtendedFilterSlot::_0,
        ExtendedFilter::accept_all_into_fifo0(),
    );
    let can = can.into_normal_mode();

    let input_capture = input_capture::start(p.TIM2, p.PA0, p.PA1, p.PB10);

    let (rtc, rtc_time) = Rtc::new(p.RTC, RtcConfig::default());

    let adc = Adc::new(p.ADC1, AdcConfig::default());

    let mut imu_config = spi::Config::default();
    imu_config.frequency = Hertz(IMU_SPI_HZ);
    imu_config.mode = spi::MODE_3;
    let imu_bus = Spi::new_blocking(p.SPI1, p.PA5, p.PA7, p.PA6, imu_config);
    let imu_cs = Output::new(p.PA4, Level::High, Speed::VeryHigh);
    // Cannot fail: setting an STM32 output pin is infallible.
    let Ok(imu_device) = ExclusiveDevice::new(imu_bus, imu_cs, Delay);
    let imu = Icm42688::init(
        imu_device,
        Delay,
        icm426xx::OutputDataRate::Hz1000,
        AxisMap::IDENTITY,
    )
    .ok();

    let mut sd_config = spi::Config::default();
    sd_config.frequency = Hertz(sd::SD_INIT_HZ);
    let sd_bus = Spi::new_blocking(p.SPI2, p.PB13, p.PB15, p.PB14, sd_config);
    let sd_cs = Output::new(p.PB12, Level::High, Speed::VeryHigh);
    let Ok(sd_device) = ExclusiveDevice::new(sd_bus, sd_cs, Delay);

    let (producer, consumer) = shared::split_queue();
    let template = FileHeader {
        device_id: device_id(),
        firmware: FIRMWARE,
        calibration: calibration(),
        ..FileHeader::default()
    };
    log::info!(
        "mb-firmware-board {=str}: boot, device {=u64:#x}, IMU {=str}",
        env!("CARGO_PKG_VERSION"),
        template.device_id,
        if imu.is_some() {
            "ready"
        } else {
            "not answering"
        }
    );

    interrupt::UART5.set_priority(Priority::P6);
    let acquisition = ACQUISITION_EXECUTOR.start(interrupt::UART5);
    acquisition.spawn(
        acquire::acquire(acquire::Sensors {
            can,
            _input_capture: input_capture,
            imu,
            adc,
            battery_pin: p.PC0,
            rtc,
            rtc_time: rtc_time.clone(),
            watchdog: IndependentWatchdog::new(p.IWDG, WATCHDOG_TIMEOUT_US),
            queue: producer,
            template,
        })
        .expect("acquisition task spawns once"),
    );
    spawner.spawn(
        sd::sd_writer(
            sd::SdBlockDevice::new(sd_device),
            sd::RtcClock(rtc_time),
            consumer,
        )
        .expect("SD task spawns once"),
    );
}
