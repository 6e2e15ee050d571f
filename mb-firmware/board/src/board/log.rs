//! Log lines over RTT, with the `defmt` cargo feature only.
//!
//! The macros, the logger and the panic handler come from `board_log` (with the `defmt`
//! feature: defmt-rtt and panic-probe; without it: nothing logged, panic-halt). This module
//! holds what this board logs.
//!
//! The level filter is defmt's `DEFMT_LOG` at build time; `cargo xtask flash` sets `info`.
//! The lines come from thread mode (start-up and the SD writer), so acquisition spends nothing
//! on them; defmt-rtt takes a critical section per line, so a line logged from the acquisition
//! executor would not interleave with them either.

use mb_firmware::logger::{CardStatus, Step};

// The logger, the panic handler and the two macros are shared by every board (board_log).
use board_log as _;
// Without the feature, some of them are used only in code that the feature leaves out.
#[allow(unused_imports)]
pub(crate) use board_log::{info, warning};

/// A card write or flush that took at least this long is logged as a stall: the same bound
/// at which the acquisition logic reports the card as `Stalled` in MB_Status.
#[cfg(feature = "defmt")]
const WRITE_STALL_US: u64 = 100_000;

/// Logs what the SD writer does that a person at the probe wants to see: the card coming and
/// going (mount, removal, full, write error), each new recording file, write stalls. Without
/// the feature it holds and does nothing.
pub struct WriterLog {
    #[cfg(feature = "defmt")]
    card: CardStatus,
}

impl WriterLog {
    /// The logger starts with no card mounted.
    pub const fn new() -> Self {
        Self {
            #[cfg(feature = "defmt")]
            card: CardStatus::Absent,
        }
    }

    /// After each `Logger::poll`: what it did (`step`), the card's state and free space after
    /// it, and how long it took.
    pub fn update(&mut self, step: Step, card: CardStatus, free_bytes: u64, took_us: u64) {
        #[cfg(feature = "defmt")]
        {
            if card != self.card {
                let (from, to) = (card_name(self.card), card_name(card));
                self.card = card;
                match card {
                    CardStatus::Ready => info!(
                        "card: {=str} -> {=str}, {=u64} MiB free",
                        from,
                        to,
                        free_bytes >> 20
                    ),
                    _ => warning!("card: {=str} -> {=str}", from, to),
                }
            }
            match step {
                Step::Opened { session, split } => {
                    info!(
                        "recording file: session {=u32}, split {=u32}",
                        session, split
                    )
                }
                Step::Closed => info!("recording file closed"),
                Step::Wrote | Step::Flushed if took_us >= WRITE_STALL_US => {
                    warning!("card write stalled for {=u64} ms", took_us / 1000)
                }
                _ => {}
            }
        }
        #[cfg(not(feature = "defmt"))]
        let _ = (step, card, free_bytes, took_us);
    }
}

#[cfg(feature = "defmt")]
fn card_name(card: CardStatus) -> &'static str {
    match card {
        CardStatus::Absent => "absent",
        CardStatus::Ready => "ready",
        CardStatus::Full => "full",
        CardStatus::WriteError => "write error",
        CardStatus::Unsupported => "unsupported (no FAT16/FAT32 partition)",
    }
}
