//! The RAM block queue between acquisition (producer) and the SD writer (consumer).
//!
//! Each entry is one sealed 512-byte mb-log block plus a tag that tells the
//! writer where it goes. On the board the queue is a lock-free
//! `heapless::spsc::Queue` split into a producer (acquisition, interrupt
//! priority) and a consumer (SD writer, thread mode); tests use the queue
//! directly. The traits below let the logic take either.
//!
//! Sizing: see README ("Queue sizing"): [`QUEUE_BLOCKS`] = 96 blocks (50 KB)
//! holds 250 ms of a 100 %-loaded 500 kbit/s bus of the worst (DLC 0) frames
//! plus engine and IMU records with 34 % margin.

use mb_log::BLOCK_SIZE;

/// Usable queue entries on the board.
pub const QUEUE_BLOCKS: usize = 96;

/// The board's queue: heapless' SPSC queue keeps one slot free, hence `+ 1`.
pub type BlockQueue = heapless::spsc::Queue<QueuedBlock, { QUEUE_BLOCKS + 1 }>;

/// Where a queued block belongs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockTag {
    /// Header block 0 of a new file: close any open file, open
    /// `/<session>/<split + 1>.MBL` (8 decimal digits each) and write it.
    FileStart { session: u32, split: u32 },
    /// Any further block of the open file.
    Body,
    /// The recording stopped: flush and close the file (the block bytes are unused).
    FileEnd,
}

#[derive(Clone, PartialEq, Eq)]
pub struct QueuedBlock {
    pub tag: BlockTag,
    pub data: [u8; BLOCK_SIZE],
}

impl core::fmt::Debug for QueuedBlock {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("QueuedBlock")
            .field("tag", &self.tag)
            .finish()
    }
}

/// Producer end of the queue.
// The block comes back by value when the queue is full: no heap on the MCU.
#[allow(clippy::result_large_err)]
pub trait BlockSink {
    /// Enqueue, or hand the block back when the queue is full (never waits).
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock>;
    /// Entries that could be pushed right now.
    fn free_slots(&self) -> usize;
    /// Usable entries in all.
    fn capacity_slots(&self) -> usize;
}

/// Consumer end of the queue.
pub trait BlockSource {
    fn peek(&self) -> Option<&QueuedBlock>;
    fn pop(&mut self) -> Option<QueuedBlock>;
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<const N: usize> BlockSink for heapless::spsc::Queue<QueuedBlock, N> {
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock> {
        self.enqueue(block)
    }
    fn free_slots(&self) -> usize {
        self.capacity() - self.len()
    }
    fn capacity_slots(&self) -> usize {
        self.capacity()
    }
}

impl<const N: usize> BlockSource for heapless::spsc::Queue<QueuedBlock, N> {
    fn peek(&self) -> Option<&QueuedBlock> {
        heapless::spsc::Queue::peek(self)
    }
    fn pop(&mut self) -> Option<QueuedBlock> {
        self.dequeue()
    }
    fn len(&self) -> usize {
        heapless::spsc::Queue::len(self)
    }
}

impl BlockSink for heapless::spsc::Producer<'_, QueuedBlock> {
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock> {
        self.enqueue(block)
    }
    fn free_slots(&self) -> usize {
        self.capacity() - self.len()
    }
    fn capacity_slots(&self) -> usize {
        self.capacity()
    }
}

impl BlockSource for heapless::spsc::Consumer<'_, QueuedBlock> {
    fn peek(&self) -> Option<&QueuedBlock> {
        heapless::spsc::Consumer::peek(self)
    }
    fn pop(&mut self) -> Option<QueuedBlock> {
        self.dequeue()
    }
    fn len(&self) -> usize {
        heapless::spsc::Consumer::len(self)
    }
}
