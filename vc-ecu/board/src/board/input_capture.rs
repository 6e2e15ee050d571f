//! TIM2 (32 bit, 1 MHz) input capture of the two front wheel-speed sensors (CH1, CH2) and the
//! rear transmission-speed sensor (CH3).
//!
//! The interrupt handler only timestamps edges into small queues; the control task drains them
//! every cycle and hands the timestamps to the logic, which computes periods (wrapping
//! differences of a free-running 32-bit counter, so the 71-minute wrap needs no special case).

use core::cell::RefCell;

use embassy_stm32::interrupt::typelevel::{Handler, Interrupt, TIM2 as Tim2Interrupt};
use embassy_stm32::peripherals::{PA0, PA1, PA9, TIM2};
use embassy_stm32::time::Hertz;
use embassy_stm32::timer::input_capture::CapturePin;
use embassy_stm32::timer::low_level::{FilterValue, InputCaptureMode, InputTISelection, Timer};
use embassy_stm32::timer::{Ch1, Ch2, Ch3, Channel};
use embassy_stm32::{gpio::Pull, pac, Peri};
use embassy_sync::blocking_mutex::raw::CriticalSectionRawMutex;
use embassy_sync::blocking_mutex::Mutex;
use heapless::{Deque, Vec};

/// Input-capture timer tick rate: the logic's wheel-speed equation assumes 1 MHz ticks.
pub const TICK_HZ: u32 = 1_000_000;
/// Queue depth per input: a front sensor gives ~9 edges per 20 ms at 45 km/h, the TSS (52 pulses per
/// wheel revolution) ~9 too; 64 leaves room for several late control cycles.
pub const QUEUE_DEPTH: usize = 64;

#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Input {
    WheelA = 0,
    WheelB = 1,
    Tss = 2,
}

const INPUT_COUNT: usize = 3;

/// Capture timestamps per input. An edge that finds its queue full (or is over-captured) is
/// lost; the logic then sees one width spanning two pulses, which its checks handle.
type EdgeQueue = Deque<u32, QUEUE_DEPTH>;

static EDGES: Mutex<CriticalSectionRawMutex, RefCell<[EdgeQueue; INPUT_COUNT]>> =
    Mutex::new(RefCell::new([const { Deque::new() }; INPUT_COUNT]));

/// Edges of one input taken out of the queue in one go.
pub struct Drained {
    pub timestamps: Vec<u32, QUEUE_DEPTH>,
}

/// Takes every queued edge of `input` (short critical section: a copy of at most `QUEUE_DEPTH` words).
pub fn drain(input: Input) -> Drained {
    EDGES.lock(|queues| {
        let mut queues = queues.borrow_mut();
        let queue = &mut queues[input as usize];
        let mut timestamps = Vec::new();
        while let Some(t) = queue.pop_front() {
            // Cannot fail: both hold QUEUE_DEPTH entries.
            let _ = timestamps.push(t);
        }
        Drained { timestamps }
    })
}

/// TIM2 capture/compare interrupt: reads each fired channel's capture register (which clears
/// its flag) into that channel's queue.
pub struct CaptureHandler;

impl Handler<Tim2Interrupt> for CaptureHandler {
    unsafe fn on_interrupt() {
        let tim = pac::TIM2;
        let status = tim.sr().read();
        let mut overcaptured = 0u32;
        EDGES.lock(|queues| {
            let mut queues = queues.borrow_mut();
            for (channel, queue) in queues.iter_mut().enumerate() {
                if !status.ccif(channel) {
                    continue;
                }
                let timestamp = tim.ccr(channel).read();
                if status.ccof(channel) {
                    overcaptured |= 1 << (9 + channel);
                }
                let _ = queue.push_back(timestamp);
            }
        });
        if overcaptured != 0 {
            // Status flags are rc_w0: writing 1 leaves a flag alone, 0 clears it.
            tim.sr()
                .write_value(pac::timer::regs::SrGp16(!overcaptured));
        }
    }
}

/// The running input-capture timer and its pins; dropping it would stop the timer clock.
pub struct WheelCapture<'d> {
    _timer: Timer<'d, TIM2>,
    _wheel_a: CapturePin<'d, TIM2, Ch1>,
    _wheel_b: CapturePin<'d, TIM2, Ch2>,
    _tss: CapturePin<'d, TIM2, Ch3>,
}

pub fn start<'d>(
    tim: Peri<'d, TIM2>,
    wheel_a: Peri<'d, PA0>,
    wheel_b: Peri<'d, PA1>,
    tss: Peri<'d, PA9>,
) -> WheelCapture<'d> {
    // Sensor outputs are open-collector through the front-end; the board has the pull-ups.
    let wheel_a = CapturePin::new(wheel_a, Pull::None);
    let wheel_b = CapturePin::new(wheel_b, Pull::None);
    let tss = CapturePin::new(tss, Pull::None);

    let mut timer = Timer::new(tim);
    timer.set_tick_freq(Hertz(TICK_HZ));
    timer.set_max_compare_value(u32::MAX);
    for channel in [Channel::Ch1, Channel::Ch2, Channel::Ch3] {
        timer.set_input_ti_selection(channel, InputTISelection::Normal);
        // 8 samples at 170 MHz / 32: rejects glitches shorter than ~1.5 us.
        timer.set_input_capture_filter(channel, FilterValue::FDTS_DIV32_N8);
        timer.set_input_capture_mode(channel, InputCaptureMode::Rising);
        timer.set_input_capture_prescaler(channel, 0);
        timer.enable_channel(channel, true);
        timer.enable_input_interrupt(channel, true);
    }
    timer.start();
    Tim2Interrupt::unpend();
    // SAFETY: the handler only touches TIM2 and the critical-section-protected queues.
    unsafe { Tim2Interrupt::enable() };

    WheelCapture {
        _timer: timer,
        _wheel_a: wheel_a,
        _wheel_b: wheel_b,
        _tss: tss,
    }
}
