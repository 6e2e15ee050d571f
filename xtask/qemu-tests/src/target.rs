//! Bare-metal side: cortex-m-rt entry, semihosting output and exit status, the SysTick
//! instruction meter and the stack paint.
//!
//! # Why SysTick counts instructions here
//! `cargo xtask qemu` runs QEMU with `-icount shift=0`: virtual time advances exactly 1 ns per
//! executed guest instruction, independent of the host. SysTick (processor clock, 25 MHz on
//! mps2-an386) is driven by that virtual clock, so one tick = 40 instructions, the same on
//! every run. The calibration below checks this against a loop of known length and fails the
//! run if QEMU was started without `-icount shift=0`. (Semihosting's SYS_CLOCK and
//! SYS_ELAPSED read the host's clock in QEMU: not deterministic, not used.) Resolution is one
//! tick (40 instructions) per reading; means over thousands of calls are finer.

use core::fmt::Write;
use core::panic::PanicInfo;
use core::ptr::{addr_of_mut, read_volatile, write_volatile};
use core::sync::atomic::{AtomicUsize, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hio};

use qemu_tests::cost::{self, LoadCost};
use qemu_tests::equivalence::{self, StepTrace, REFERENCE_STEPS};
use qemu_tests::protocol::{self, LineBuffer};
use qemu_tests::{suite, Meter};

/// Instructions per SysTick tick: 1 ns per instruction (`-icount shift=0`) / 40 ns per tick.
const INSNS_PER_TICK: u64 = 40;
const SYST_MASK: u32 = 0x00FF_FFFF;

/// Bytes painted below the control run's stack pointer.
const PAINT_BYTES: usize = 64 * 1024;
const PAINT: u32 = 0xC0FF_EE55;

/// The G431KB's RAM, the budget the control task's stack must fit in (with everything else).
const G431_RAM_BYTES: usize = 32 * 1024;

/// What runs outside the suite, for the panic and fault handlers' report.
const PHASES: [&str; 4] = [
    "target::systick_meter_counts_instructions",
    "target::reference_run",
    "target::log_full_load",
    "target::report",
];
static PHASE: AtomicUsize = AtomicUsize::new(0);
/// Tests passed outside the suite (the harness self-checks).
static TARGET_PASSED: AtomicUsize = AtomicUsize::new(0);

fn enter(phase: usize) {
    PHASE.store(phase, Ordering::Relaxed);
}

/// The test or phase running now.
fn running() -> &'static str {
    suite::current()
        .or_else(|| PHASES.get(PHASE.load(Ordering::Relaxed)).copied())
        .unwrap_or("(unknown)")
}

fn passed() -> usize {
    suite::passed() + TARGET_PASSED.load(Ordering::Relaxed)
}

static mut TRACE: [StepTrace; REFERENCE_STEPS] = [StepTrace {
    t_ms: 0,
    throttle_bits: 0,
    tss_hz_bits: 0,
    class: 0,
    relay: 0,
    frames_crc: 0,
}; REFERENCE_STEPS];

/// SysTick as a free-running 24-bit down counter, extended to 64 bits (it must be read at
/// least once per 2^24 ticks = 671 M instructions, which every metered loop does).
struct SysTickMeter {
    last: u32,
    ticks: u64,
}

impl SysTickMeter {
    fn start(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYST_MASK);
        syst.clear_current();
        syst.enable_counter();
        core::mem::forget(syst);
        Self {
            last: SYST::get_current(),
            ticks: 0,
        }
    }

    #[inline(always)]
    fn ticks(&mut self) -> u64 {
        let now = SYST::get_current();
        self.ticks += u64::from(self.last.wrapping_sub(now) & SYST_MASK);
        self.last = now;
        self.ticks
    }
}

impl Meter for &mut SysTickMeter {
    #[inline(always)]
    fn instructions(&mut self) -> u64 {
        self.ticks() * INSNS_PER_TICK
    }
    fn is_real(&self) -> bool {
        true
    }
}

fn stdout() -> LineBuffer<impl FnMut(&[u8])> {
    let mut host = hio::hstdout().ok();
    LineBuffer::new(move |line: &[u8]| {
        if let Some(h) = host.as_mut() {
            let _ = h.write_all(line);
        }
    })
}

/// Report `test` as failed and exit QEMU with a failure status. `restate`: print the
/// `test <name> ... ` prefix again (a panic loses the line buffer that held it).
fn fail(out: &mut dyn Write, test: &str, restate: bool, why: core::fmt::Arguments) -> ! {
    if restate {
        let _ = write!(out, "test {test} ... ");
    }
    let _ = writeln!(out, "FAILED: {why}");
    let _ = writeln!(out, "failed test: {test}");
    let _ = writeln!(out, "result: {} passed, 1 failed", passed());
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

/// `n` iterations of a two-instruction loop (`subs`, `bne`).
#[inline(never)]
fn known_loop(n: u32) {
    if n == 0 {
        return;
    }
    // SAFETY: register-only loop.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack)
        );
    }
}

/// The meter must read a known loop's instruction count (within one tick per reading, and
/// the call overhead), or nothing it reports later means anything.
fn calibrate(meter: &mut SysTickMeter, out: &mut dyn Write) {
    const NAME: &str = "target::systick_meter_counts_instructions";
    let _ = write!(out, "test {NAME} ... ");
    const N: u32 = 1_000_000;
    let t0 = meter.ticks();
    known_loop(N);
    let ticks = meter.ticks() - t0;
    let expected = 2 * u64::from(N) / INSNS_PER_TICK;
    // A few ticks of slack for the call, the reads and the tick phase.
    if ticks.abs_diff(expected) > 3 {
        fail(
            out,
            NAME,
            false,
            format_args!(
                "{ticks} SysTick ticks for {} instructions, expected {expected}: is QEMU \
                 running with -icount shift=0?",
                2 * N
            ),
        );
    }
    // Determinism within the run: the same loop again reads the same.
    let t1 = meter.ticks();
    known_loop(N);
    let again = meter.ticks() - t1;
    if again.abs_diff(ticks) > 1 {
        fail(
            out,
            NAME,
            false,
            format_args!("same loop read {ticks} then {again} ticks"),
        );
    }
    let _ = writeln!(out, "ok");
    TARGET_PASSED.fetch_add(1, Ordering::Relaxed);
    // What one reading costs (it is inside every metered window once).
    const READS: u64 = 10_000;
    let t2 = meter.ticks();
    let mut m = &mut *meter;
    for _ in 0..READS {
        core::hint::black_box(m.instructions());
    }
    let read_insns = (meter.ticks() - t2) * INSNS_PER_TICK / READS;
    let _ = writeln!(
        out,
        "meter calibration_insns={} ticks={ticks} insns_per_tick={INSNS_PER_TICK} \
         read_insns={read_insns}",
        2 * N
    );
}

/// Call `f` in a frame of its own, so all its locals (for the reference run: the whole `Mecu`)
/// sit below the stack pointer that [`with_stack_paint`] read.
#[inline(never)]
fn in_own_frame<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Run `f` with the [`PAINT_BYTES`] below the stack pointer painted first; returns its result
/// and its deepest stack use in bytes (the lowest word no longer holding the pattern).
#[inline(never)]
fn with_stack_paint<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let sp = cortex_m::register::msp::read() as usize;
    // Nothing of this frame lives below SP; a few bytes of room all the same.
    let top = (sp - 16) & !3;
    let bottom = top - PAINT_BYTES;
    // SAFETY: [bottom, top) is unused stack below the live frames (RAM is 4 MiB, the data and
    // bss sections sit at its bottom, far away); only `f` will use it.
    for addr in (bottom..top).step_by(4) {
        unsafe { write_volatile(addr as *mut u32, PAINT) };
    }
    let r = in_own_frame(f);
    let deepest = (bottom..top)
        .step_by(4)
        // SAFETY: the same painted region, read back.
        .find(|&addr| unsafe { read_volatile(addr as *const u32) } != PAINT)
        .unwrap_or(top);
    (r, sp - deepest)
}

/// The paint must measure a frame of known size: a 4 KiB local array.
fn check_stack_paint(out: &mut dyn Write) {
    const NAME: &str = "target::stack_paint_measures_a_known_frame";
    const KNOWN: usize = 4096;
    let _ = write!(out, "test {NAME} ... ");
    let (_, used) = with_stack_paint(|| {
        let mut buf = [0u8; KNOWN];
        core::hint::black_box(&mut buf);
        buf[7]
    });
    if !(KNOWN..KNOWN + 256).contains(&used) {
        fail(
            out,
            NAME,
            false,
            format_args!("a {KNOWN}-byte frame measured {used} bytes"),
        );
    }
    let _ = writeln!(out, "ok");
    TARGET_PASSED.fetch_add(1, Ordering::Relaxed);
}

#[entry]
fn main() -> ! {
    let mut out = stdout();
    let _ = writeln!(
        out,
        "qemu-tests on thumbv7em-none-eabihf (QEMU mps2-an386, Cortex-M4F)"
    );
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        fail(
            &mut out,
            "target::setup",
            true,
            format_args!("peripherals taken"),
        );
    };
    let mut meter = SysTickMeter::start(peripherals.SYST);
    calibrate(&mut meter, &mut out);
    check_stack_paint(&mut out);

    suite::run_all(&mut out);

    enter(1);

    // SAFETY: the only reference to TRACE, taken once.
    let trace: &mut [StepTrace] = unsafe { &mut *addr_of_mut!(TRACE) };
    let ((result, control), stack) = with_stack_paint(|| equivalence::run(&mut meter, trace));
    let _ = protocol::equivalence_lines(&mut out, &result, trace);
    let _ = protocol::cost_line(&mut out, "control.step", &control.step);
    let _ = protocol::cost_line(&mut out, "control.frame", &control.frame);
    let _ = protocol::cost_line(&mut out, "control.edge", &control.edge);
    let _ = protocol::cost_line(&mut out, "control.period", &control.period);
    let _ = writeln!(
        out,
        "stack control used={stack} painted={PAINT_BYTES} mecu_state={} ram_budget={G431_RAM_BYTES}",
        core::mem::size_of::<vc_ecu::Mecu>()
    );
    if stack < core::mem::size_of::<vc_ecu::Mecu>() {
        fail(
            &mut out,
            "target::stack_paint",
            true,
            format_args!("the control run's {stack} bytes of stack cannot hold its Mecu"),
        );
    }
    if stack + 64 >= PAINT_BYTES {
        fail(
            &mut out,
            "target::stack_paint",
            true,
            format_args!("the control run used the whole painted {PAINT_BYTES} bytes"),
        );
    }

    enter(2);
    let load: LoadCost = cost::blockwriter_full_load(&mut &mut meter, 2);
    let _ = protocol::load_line(&mut out, "log.blockwriter_push", &load);
    let mut queue = mb_firmware::queue::BlockQueue::new();
    let load = cost::acquisition_full_load(&mut &mut meter, &mut queue, 2);
    let _ = protocol::load_line(&mut out, "log.acquisition", &load);

    enter(3);
    let _ = writeln!(out, "result: {} passed, 0 failed", passed());
    out.flush();
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::bkpt();
    }
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    let mut out = stdout();
    fail(&mut out, running(), true, format_args!("{info}"))
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    let mut out = stdout();
    fail(
        &mut out,
        running(),
        true,
        format_args!("HardFault at pc {:#010x}", frame.pc()),
    )
}
