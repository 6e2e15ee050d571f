//! What the acquisition side (interrupt executor) and the SD writer (thread mode) share: the
//! lock-free block queue, a snapshot of the writer's state, and the config file's result.

use core::cell::Cell;

use embassy_sync::blocking_mutex::raw::CriticalSectionRawMutex;
use embassy_sync::blocking_mutex::Mutex;
use embassy_sync::channel::Channel;
use heapless::spsc::{Consumer, Producer};
use mb_firmware::acquisition::LoggerView;
use mb_firmware::logger::{CardStatus, ConfigLoad};
use mb_firmware::queue::{BlockQueue, QueuedBlock};
use static_cell::ConstStaticCell;

/// The RAM block queue (`mb_firmware::queue::QUEUE_BLOCKS` blocks, sized in its README). A
/// `ConstStaticCell`, not a `StaticCell`: the queue is built at compile time (zeroed, in
/// `.bss`), never on the stack, and `take` hands out its one `&'static mut`.
static QUEUE: ConstStaticCell<BlockQueue> = ConstStaticCell::new(BlockQueue::new());

/// Splits the queue into its two ends. Call once (a second call panics).
pub fn split_queue() -> (
    Producer<'static, QueuedBlock>,
    Consumer<'static, QueuedBlock>,
) {
    QUEUE.take().split()
}

/// The writer's state as of its last poll, plus when its current poll started (a stall).
#[derive(Clone, Copy)]
pub struct WriterState {
    pub view: LoggerView,
    /// `embassy_time` microseconds at which the running poll began; `None` between polls.
    pub busy_since_us: Option<u64>,
}

static WRITER: Mutex<CriticalSectionRawMutex, Cell<WriterState>> =
    Mutex::new(Cell::new(WriterState {
        view: LoggerView {
            card: CardStatus::Absent,
            next_session: None,
            free_bytes: 0,
            stalled_for_us: 0,
            longest_write_us: 0,
        },
        busy_since_us: None,
    }));

pub fn publish_writer_state(state: WriterState) {
    WRITER.lock(|w| w.set(state));
}

/// The writer's view for the acquisition side, with the stall of a write still in progress.
pub fn logger_view(now_us: u64) -> LoggerView {
    let state = WRITER.lock(|w| w.get());
    let mut view = state.view;
    view.stalled_for_us = state
        .busy_since_us
        .map_or(0, |since| now_us.saturating_sub(since));
    view
}

/// The config file read at each mount, from the writer to the acquisition side.
pub static CONFIG: Channel<CriticalSectionRawMutex, ConfigLoad, 1> = Channel::new();

/// Set by the acquisition loop when it queued blocks, so an idle writer wakes at once.
pub static BLOCKS_QUEUED: embassy_sync::signal::Signal<CriticalSectionRawMutex, ()> =
    embassy_sync::signal::Signal::new();
