//! TIM2 (32 bit, 1 MHz, free-running) input capture of the engine signals. One timer for all of
//! them, so crank teeth, sparks and injector edges share one timebase and the ignition angle
//! is exact to the tick.
//!
//! - CH1 (PA0): crank tooth, rising edge
//! - CH2 (PA1): ignition (end of coil dwell), rising edge after the front-end
//! - CH3 (PB10, TI3): injector opens (rising edge after the inverting comparator)
//! - CH4 (TI3 again, indirect mode): injector closes (falling edge of the same pin)
//!
//! The interrupt handler only timestamps edges into small queues; the acquisition loop drains
//! them every millisecond and converts them to the 64-bit monotonic clock (see [`Timebase`]).

use core::cell::RefCell;

use embassy_stm32::interrupt::typelevel::{Handler, Interrupt, TIM2 as Tim2Interrupt};
use embassy_stm32::peripherals::{PA0, PA1, PB10, TIM2};
use embassy_stm32::time::Hertz;
use embassy_stm32::timer::input_capture::CapturePin;
use embassy_stm32::timer::low_level::{FilterValue, InputCaptureMode, InputTISelection, Timer};
use embassy_stm32::timer::{Ch1, Ch2, Ch3, Channel};
use embassy_stm32::{gpio::Pull, pac, Peri};
use embassy_sync::blocking_mutex::raw::CriticalSectionRawMutex;
use embassy_sync::blocking_mutex::Mutex;
use heapless::{Deque, Vec};
use mb_firmware::time::MonotonicExtender;

/// Input-capture tick rate: the logic's engine decoders take microseconds.
pub const TICK_HZ: u32 = 1_000_000;
/// Queue depth per input. The busiest input is the 24-1 crank wheel: 4 kHz at 10 000 rpm, so
/// 4 edges per 1 ms drain; 64 covers a 15 ms hiccup of the acquisition loop.
pub const QUEUE_DEPTH: usize = 64;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Input {
    Crank = 0,
    Ignition = 1,
    InjectorOpen = 2,
    InjectorClose = 3,
}

pub const INPUTS: [Input; 4] = [
    Input::Crank,
    Input::Ignition,
    Input::InjectorOpen,
    Input::InjectorClose,
];

/// Capture timestamps per input. An edge that finds its queue full (or is over-captured) is
/// lost; the decoders see a longer period (crank: a sync loss they recover from).
type EdgeQueue = Deque<u32, QUEUE_DEPTH>;

static EDGES: Mutex<CriticalSectionRawMutex, RefCell<[EdgeQueue; 4]>> =
    Mutex::new(RefCell::new([const { Deque::new() }; 4]));

/// One edge on the monotonic clock.
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    pub t_us: u64,
    pub input: Input,
}

/// Edges of one drain, in time order.
pub struct Drained {
    pub edges: Vec<Edge, { 4 * QUEUE_DEPTH }>,
    /// Monotonic time of the drain, after every edge in `edges`.
    pub now_us: u64,
}

/// Relates TIM2's 32-bit counter to the 64-bit monotonic clock that stamps every record.
pub struct Timebase {
    extender: MonotonicExtender,
}

impl Timebase {
    pub fn new() -> Self {
        Self {
            extender: MonotonicExtender::new(),
        }
    }

    /// Current monotonic time. Must run at least once per counter wrap (71 min); the loop runs
    /// it every millisecond.
    pub fn now_us(&mut self) -> u64 {
        self.extender.extend(pac::TIM2.cnt().read())
    }

    /// Takes every queued edge. Captures are older than the counter value read afterwards, so
    /// each one's 64-bit time is `now - (now_raw - capture)` (wrapping), whatever their order.
    pub fn drain(&mut self) -> Drained {
        let mut raw: [Vec<u32, QUEUE_DEPTH>; 4] = Default::default();
        EDGES.lock(|queues| {
            let mut queues = queues.borrow_mut();
            for (queue, out) in queues.iter_mut().zip(raw.iter_mut()) {
                while let Some(t) = queue.pop_front() {
                    // Cannot fail: both hold QUEUE_DEPTH entries.
                    let _ = out.push(t);
                }
            }
        });
        let now_raw = pac::TIM2.cnt().read();
        let now_us = self.extender.extend(now_raw);
        let mut edges = Vec::new();
        for (input, captures) in INPUTS.iter().zip(raw.iter()) {
            for &capture in captures {
                let age = u64::from(now_raw.wrapping_sub(capture));
                // Cannot fail: 4 queues of QUEUE_DEPTH.
                let _ = edges.push(Edge {
                    t_us: now_us.saturating_sub(age),
                    input: *input,
                });
            }
        }
        // The crank decoder must see the teeth before a spark that follows them.
        edges.sort_unstable_by_key(|edge| edge.t_us);
        Drained { edges, now_us }
    }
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
pub struct EngineCapture<'d> {
    _timer: Timer<'d, TIM2>,
    _crank: CapturePin<'d, TIM2, Ch1>,
    _ignition: CapturePin<'d, TIM2, Ch2>,
    _injector: CapturePin<'d, TIM2, Ch3>,
}

pub fn start<'d>(
    tim: Peri<'d, TIM2>,
    crank: Peri<'d, PA0>,
    ignition: Peri<'d, PA1>,
    injector: Peri<'d, PB10>,
) -> EngineCapture<'d> {
    // The signal front-ends drive the pins push-pull.
    let crank = CapturePin::new(crank, Pull::None);
    let ignition = CapturePin::new(ignition, Pull::None);
    let injector = CapturePin::new(injector, Pull::None);

    let mut timer = Timer::new(tim);
    timer.set_tick_freq(Hertz(TICK_HZ));
    timer.set_max_compare_value(u32::MAX);
    for (channel, tisel, mode) in [
        (
            Channel::Ch1,
            InputTISelection::Normal,
            InputCaptureMode::Rising,
        ),
        (
            Channel::Ch2,
            InputTISelection::Normal,
            InputCaptureMode::Rising,
        ),
        (
            Channel::Ch3,
            InputTISelection::Normal,
            InputCaptureMode::Rising,
        ),
        // CH4 listens to TI3 (the injector pin) and captures its falling edge.
        (
            Channel::Ch4,
            InputTISelection::Alternate,
            InputCaptureMode::Falling,
        ),
    ] {
        timer.set_input_ti_selection(channel, tisel);
        // 8 samples at 170 MHz / 32: rejects glitches shorter than ~1.5 us.
        timer.set_input_capture_filter(channel, FilterValue::FDTS_DIV32_N8);
        timer.set_input_capture_mode(channel, mode);
        timer.set_input_capture_prescaler(channel, 0);
        timer.enable_channel(channel, true);
        timer.enable_input_interrupt(channel, true);
    }
    timer.start();
    Tim2Interrupt::unpend();
    // SAFETY: the handler only touches TIM2 and the critical-section-protected queues.
    unsafe { Tim2Interrupt::enable() };

    EngineCapture {
        _timer: timer,
        _crank: crank,
        _ignition: ignition,
        _injector: injector,
    }
}
