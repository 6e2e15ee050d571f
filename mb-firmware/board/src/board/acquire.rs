//! The acquisition loop, on the high-priority interrupt executor so that a blocking SD write
//! (cards stall for hundreds of ms) never delays it. It owns
//! `mb_firmware::acquisition::Acquisition`. Every millisecond it drains the input-capture
//! queues, empties the IMU FIFO, samples the battery and polls the acquisition logic (recording
//! start/stop, status frames, RTC set); CAN frames go to it as they arrive (the G4's FDCAN has
//! only 3 RX FIFO slots, about 0.7 ms of a fully loaded 500 kbit/s bus). It also feeds the watchdog: a hung acquisition resets the box.

use embassy_futures::select::{select, Either};
use embassy_stm32::adc::{Adc, SampleTime};
use embassy_stm32::can::{Can, Frame};
use embassy_stm32::peripherals::{ADC1, IWDG, PC0};
use embassy_stm32::rtc::{DateTime, Rtc, RtcTimeProvider};
use embassy_stm32::wdg::IndependentWatchdog;
use embassy_stm32::Peri;
use embassy_time::{with_timeout, Duration, Instant, Ticker};
use embedded_can::Id;
use heapless::spsc::Producer;
use heapless::Vec;
use mb_firmware::acquisition::{Acquisition, Outputs};
use mb_firmware::engine::TriggerWheel;
use mb_firmware::imu::ImuSample;
use mb_firmware::queue::QueuedBlock;
use mb_firmware::time::UtcClock;
use mb_log::{CanFrame, Direction, FileHeader};

use super::input_capture::{EngineCapture, Input, Timebase};
use super::shared::{self, BLOCKS_QUEUED, CONFIG};
use super::Imu;

pub const ACQUIRE_PERIOD: Duration = Duration::from_millis(1);
/// Longest wait for a free CAN TX buffer per status frame.
const TX_TIMEOUT: Duration = Duration::from_micros(200);
/// Battery sampling period in ticks (the acquisition logic logs at the configured rate below this).
const BATTERY_EVERY: u32 = 10;
/// Most IMU samples read per tick: 8 at the 1 kHz output rate is an 8 ms backlog.
const IMU_BURST: usize = 8;
/// The IMU's output data period (see `Icm42688::init` in mod.rs).
const IMU_PERIOD_US: u64 = 1_000;

pub struct Sensors {
    pub can: Can<'static>,
    /// Kept alive: dropping it stops the input-capture timer.
    pub _input_capture: EngineCapture<'static>,
    /// `None` if the IMU did not answer at start-up (recording goes on without it).
    pub imu: Option<Imu>,
    pub adc: Adc<'static, ADC1>,
    pub battery_pin: Peri<'static, PC0>,
    pub rtc: Rtc,
    pub rtc_time: RtcTimeProvider,
    pub watchdog: IndependentWatchdog<'static, IWDG>,
    pub queue: Producer<'static, QueuedBlock>,
    pub template: FileHeader,
}

#[embassy_executor::task]
pub async fn acquire(mut io: Sensors) -> ! {
    let mut timebase = Timebase::new();
    let boot_us = timebase.now_us();
    let clock = match io.rtc_time.now() {
        Ok(utc) => {
            let subsec_us = utc.microsecond();
            UtcClock::from_rtc(unix_seconds(utc), subsec_us, boot_us)
        }
        Err(_) => UtcClock::from_rtc(0, 0, boot_us),
    };
    let mut acquisition = Acquisition::new(io.template, TriggerWheel::KISBEE_24_1, clock);
    let mut ticker = Ticker::every(ACQUIRE_PERIOD);
    let mut tick: u32 = 0;
    io.watchdog.unleash();
    loop {
        match select(ticker.next(), io.can.read()).await {
            Either::First(()) => {
                tick = tick.wrapping_add(1);
                let outputs = on_tick(&mut io, &mut acquisition, &mut timebase, tick);
                io.watchdog.pet();
                // Only `outputs` lives across this await (it is part of the task's static state).
                for tx in &outputs.tx {
                    if let Ok(frame) = Frame::new_standard(tx.id, tx.payload()) {
                        // Never wait long for a TX buffer: with the bus unplugged (no ACK) the
                        // mailboxes stay full, and a blocked loop would stop acquisition.
                        let _ = with_timeout(TX_TIMEOUT, io.can.write(&frame)).await;
                    }
                }
            }
            Either::Second(Ok(envelope)) => {
                let (id, extended) = match envelope.frame.id() {
                    Id::Standard(id) => (u32::from(id.as_raw()), false),
                    Id::Extended(id) => (id.as_raw(), true),
                };
                let header = envelope.frame.header();
                let data = envelope.frame.data();
                let mut payload = [0u8; 8];
                let len = data.len().min(8);
                payload[..len].copy_from_slice(&data[..len]);
                let frame = CanFrame {
                    id,
                    extended,
                    rtr: header.rtr(),
                    error: false,
                    direction: Direction::Rx,
                    dlc: header.len(),
                    data: payload,
                };
                acquisition.on_can(&mut io.queue, timebase.now_us(), &frame);
            }
            // Bus errors: the controller's error counters and bus-off recovery handle them.
            Either::Second(Err(_)) => {}
        }
    }
}

/// One acquisition tick: engine edges, IMU, battery, config, then the acquisition poll.
fn on_tick(
    io: &mut Sensors,
    acquisition: &mut Acquisition,
    timebase: &mut Timebase,
    tick: u32,
) -> Outputs {
    let queued_before = io.queue.len();
    let drained = timebase.drain();
    for edge in &drained.edges {
        match edge.input {
            Input::Crank => acquisition.on_tooth(&mut io.queue, edge.t_us),
            Input::InjectorOpen => acquisition.on_injector(&mut io.queue, edge.t_us, true),
            Input::InjectorClose => acquisition.on_injector(&mut io.queue, edge.t_us, false),
            // Dwell is not measured (0): TIM2 has no channel left for the dwell start.
            Input::Ignition => acquisition.on_spark(&mut io.queue, edge.t_us, 0),
        }
    }
    let now_us = drained.now_us;
    read_imu(io, acquisition, now_us);
    if tick % BATTERY_EVERY == 0 {
        let counts = io
            .adc
            .blocking_read(&mut io.battery_pin, SampleTime::CYCLES247_5);
        acquisition.on_battery(&mut io.queue, now_us, counts);
    }
    if let Ok(load) = CONFIG.try_receive() {
        acquisition.apply_config(load);
    }
    let view = shared::logger_view(Instant::now().as_micros());
    let outputs = acquisition.poll(&mut io.queue, now_us, &view);
    if let Some((unix_s, millis)) = outputs.rtc_write {
        set_rtc(&mut io.rtc, unix_s, millis);
    }
    if io.queue.len() > queued_before {
        BLOCKS_QUEUED.signal(());
    }
    outputs
}

/// Empties the IMU FIFO (up to a burst) and stamps the samples one output period apart,
/// ending at `now_us`, so the attitude filter sees the true sample spacing.
fn read_imu(io: &mut Sensors, acquisition: &mut Acquisition, now_us: u64) {
    let Some(imu) = io.imu.as_mut() else {
        return;
    };
    let mut burst: Vec<ImuSample, IMU_BURST> = Vec::new();
    while !burst.is_full() {
        match imu.read() {
            Ok(Some((sample, more))) => {
                let _ = burst.push(sample);
                if !more {
                    break;
                }
            }
            // No sample yet, or a bus/FIFO error (the driver resets the FIFO): next tick.
            Ok(None) | Err(_) => break,
        }
    }
    let count = burst.len() as u64;
    for (i, sample) in burst.iter().enumerate() {
        let age = (count - 1 - i as u64) * IMU_PERIOD_US;
        acquisition.on_imu(&mut io.queue, now_us.saturating_sub(age), sample);
    }
}

fn set_rtc(rtc: &mut Rtc, unix_s: u32, millis: u16) {
    let Some(utc) =
        chrono::DateTime::from_timestamp(i64::from(unix_s), u32::from(millis.min(999)) * 1_000_000)
    else {
        return;
    };
    // Acquisition already logged the new time; a failed write shows up at the next boot.
    let _ = rtc.set_datetime(utc.naive_utc().into());
}

/// Seconds since the Unix epoch of an RTC calendar value (UTC).
fn unix_seconds(t: DateTime) -> i64 {
    chrono::NaiveDateTime::from(t).and_utc().timestamp()
}
