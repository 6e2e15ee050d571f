//! The SD writer task (thread mode, lowest priority): `mb_firmware::logger::Logger` over the
//! SPI card. It may block for as long as the card stalls; acquisition runs on the interrupt
//! executor and meets this task only through the lock-free block queue ([`super::shared`]).

use core::cell::Cell;

use embassy_futures::select::select;
use embassy_futures::yield_now;
use embassy_stm32::gpio::Output;
use embassy_stm32::mode::Blocking;
use embassy_stm32::rtc::RtcTimeProvider;
use embassy_stm32::spi::{self, Spi};
use embassy_stm32::time::Hertz;
use embassy_time::{Delay, Duration, Instant, Timer};
use embedded_hal_bus::spi::ExclusiveDevice;
use embedded_sdmmc::{
    Block, BlockCount, BlockDevice, BlockIdx, SdCard, SdCardError, TimeSource, Timestamp,
};
use heapless::spsc::Consumer;
use mb_firmware::acquisition::LoggerView;
use mb_firmware::logger::{Logger, Step};
use mb_firmware::queue::QueuedBlock;

use super::log::WriterLog;
use super::shared::{self, WriterState, BLOCKS_QUEUED, CONFIG};

/// SD cards initialise at no more than 400 kHz.
pub const SD_INIT_HZ: u32 = 400_000;
/// SPI clock once the card is initialised.
const SD_FAST_HZ: u32 = 20_000_000;
/// With nothing to write, poll the logger at least this often (flush deadlines, retries).
const IDLE_POLL: Duration = Duration::from_millis(10);

pub type SdSpi = ExclusiveDevice<Spi<'static, Blocking, spi::mode::Master>, Output<'static>, Delay>;

/// The SPI card as a block device that (re)initialises at 400 kHz and then runs fast; any
/// error marks the card for re-initialisation, so a removed and re-inserted card comes back.
pub struct SdBlockDevice {
    card: SdCard<SdSpi, Delay>,
    ready: Cell<bool>,
}

impl SdBlockDevice {
    pub fn new(spi: SdSpi) -> Self {
        Self {
            card: SdCard::new(spi, Delay),
            ready: Cell::new(false),
        }
    }

    fn set_clock(&self, hz: u32) {
        self.card.spi(|dev| {
            let mut config = spi::Config::default();
            config.frequency = Hertz(hz);
            // Only the frequency changes; the configuration is valid for this peripheral.
            let _ = dev.bus_mut().set_config(&config);
        });
    }

    fn ensure_ready(&self) -> Result<(), SdCardError> {
        if self.ready.get() {
            return Ok(());
        }
        self.set_clock(SD_INIT_HZ);
        self.card.mark_card_uninit();
        self.card.num_bytes()?;
        self.set_clock(SD_FAST_HZ);
        self.ready.set(true);
        Ok(())
    }

    fn checked<T>(&self, result: Result<T, SdCardError>) -> Result<T, SdCardError> {
        if result.is_err() {
            self.ready.set(false);
        }
        result
    }
}

impl BlockDevice for SdBlockDevice {
    type Error = SdCardError;

    fn read(&self, blocks: &mut [Block], start_block_idx: BlockIdx) -> Result<(), Self::Error> {
        self.checked(self.ensure_ready())?;
        self.checked(self.card.read(blocks, start_block_idx))
    }

    fn write(&self, blocks: &[Block], start_block_idx: BlockIdx) -> Result<(), Self::Error> {
        self.checked(self.ensure_ready())?;
        self.checked(self.card.write(blocks, start_block_idx))
    }

    fn num_blocks(&self) -> Result<BlockCount, Self::Error> {
        self.checked(self.ensure_ready())?;
        self.checked(self.card.num_blocks())
    }
}

/// FAT timestamps from the RTC (UTC).
pub struct RtcClock(pub RtcTimeProvider);

impl TimeSource for RtcClock {
    fn get_timestamp(&self) -> Timestamp {
        self.0
            .now()
            .ok()
            .and_then(|t| {
                Timestamp::from_calendar(
                    t.year(),
                    t.month(),
                    t.day(),
                    t.hour(),
                    t.minute(),
                    t.second(),
                )
                .ok()
            })
            // RTC not set (or out of FAT's range): FAT's epoch, 1980-01-01.
            .unwrap_or(Timestamp {
                year_since_1970: 10,
                zero_indexed_month: 0,
                zero_indexed_day: 0,
                hours: 0,
                minutes: 0,
                seconds: 0,
            })
    }
}

#[embassy_executor::task]
pub async fn sd_writer(
    device: SdBlockDevice,
    clock: RtcClock,
    mut queue: Consumer<'static, QueuedBlock>,
) -> ! {
    let mut logger = Logger::new(device, clock);
    let mut longest_write_us = 0;
    let mut log = WriterLog::new();
    loop {
        let started = Instant::now().as_micros();
        publish(&logger, Some(started), longest_write_us);
        let step = logger.poll(started, &mut queue);
        let took = Instant::now().as_micros().saturating_sub(started);
        if matches!(step, Step::Wrote | Step::Flushed) {
            longest_write_us = longest_write_us.max(took);
        }
        log.update(step, logger.card(), logger.free_bytes(), took);
        publish(&logger, None, longest_write_us);
        if let Some(load) = logger.take_config() {
            // The channel holds one: a second mount before acquisition took the first is rare,
            // and then the older result is stale anyway.
            CONFIG.clear();
            let _ = CONFIG.try_send(load);
        }
        match step {
            // More work is likely waiting: let the other thread-mode tasks run, then go on.
            Step::Wrote
            | Step::Flushed
            | Step::Opened { .. }
            | Step::Closed
            | Step::Discarded
            | Step::Mounted => yield_now().await,
            Step::Idle | Step::MountFailed | Step::Failed => {
                select(BLOCKS_QUEUED.wait(), Timer::after(IDLE_POLL)).await;
            }
        }
    }
}

fn publish(logger: &Logger<SdBlockDevice, RtcClock>, busy_since_us: Option<u64>, longest: u64) {
    let view = LoggerView {
        card: logger.card(),
        next_session: logger.next_session(),
        free_bytes: logger.free_bytes(),
        // The acquisition side derives the stall from `busy_since_us`.
        stalled_for_us: 0,
        longest_write_us: longest,
    };
    shared::publish_writer_state(WriterState {
        view,
        busy_since_us,
    });
}
