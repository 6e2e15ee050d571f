//! The fail-safe class-4 latch (engine shut down) must survive a watchdog or software reset and
//! clear only on a power cycle. It lives in a `.uninit` RAM word that cortex-m-rt never zeroes;
//! the RCC brown-out/power-on reset flag tells a power cycle from a reset.

use core::mem::MaybeUninit;
use core::ptr::{addr_of, addr_of_mut};

use embassy_stm32::pac;

/// Distinct patterns, so random RAM after power-up is unlikely to read as "latched".
const LATCHED: u32 = 0x4C41_5443;
const CLEAR: u32 = 0x0000_0000;

// A `static mut` in `.uninit`, the pattern cortex-m-rt documents for RAM it must not touch at
// start-up, and not a `static_cell` cell: `StaticCell` / `ConstStaticCell` keep a "taken" flag
// beside the value and are zero- or value-initialised at every reset, which would clear the
// latch that has to survive it. Only volatile word reads and writes go through raw pointers
// (no reference to the static is ever made), from the one control task.
#[unsafe(link_section = ".uninit.CLASS4_LATCH")]
static mut CLASS4_LATCH: MaybeUninit<u32> = MaybeUninit::uninit();

/// Reads (and then clears) the reset cause; returns whether class 4 was latched before it.
/// Call once, before anything stores.
pub fn class4_latched_at_boot() -> bool {
    let power_cycle = pac::RCC.csr().read().borrstf();
    pac::RCC.csr().modify(|w| w.set_rmvf(true));
    if power_cycle {
        store_class4_latched(false);
        return false;
    }
    // SAFETY: single-threaded start-up; any bit pattern is a valid u32.
    let word = unsafe { addr_of!(CLASS4_LATCH).cast::<u32>().read_volatile() };
    word == LATCHED
}

pub fn store_class4_latched(latched: bool) {
    let word = if latched { LATCHED } else { CLEAR };
    // SAFETY: only the control loop writes, from one task.
    unsafe {
        addr_of_mut!(CLASS4_LATCH)
            .cast::<u32>()
            .write_volatile(word)
    };
}
