//! Producer side of the pipeline: records -> mb-log blocks -> queue.
//!
//! The recorder owns the open file's [`BlockWriter`], decides splits (by size
//! or time), seals partial blocks so no record waits longer than
//! [`MAX_BLOCK_AGE_US`] in RAM, and never blocks: when the queue is full,
//! sealed blocks wait in a small ordered outbox; while the outbox holds a
//! block, records that would need a new block are **dropped and counted
//! exactly**. As soon as the queue has taken the outbox, a `Dropped` record
//! (count since the last one, and total for the file) is logged before the
//! next record.

use crate::queue::{BlockSink, BlockTag, QueuedBlock};
use mb_log::{
    encode_header, BlockWriter, Dropped, Event, EventCode, FileHeader, Record, RecordKind,
    RtcAnchor, BLOCK_SIZE,
};

/// A partially filled block is sealed once its first record is this old, so a
/// record reaches the queue (and the card) within 200 ms even when traffic is low.
pub const MAX_BLOCK_AGE_US: u64 = 200_000;

/// Maximum config text carried in the file header.
pub const MAX_CONFIG_TEXT: usize = crate::config::MAX_CONFIG_BYTES;

/// Header blocks of a file with the largest config: ceil((120 + 4096) / 484) = 9.
const MAX_HEADER_BLOCKS: usize = 9;
/// Ordered blocks waiting for queue space: a split or stop needs at most two data
/// blocks, a FileEnd marker and a full header; one more data block may wait.
pub const OUTBOX_BLOCKS: usize = MAX_HEADER_BLOCKS + 7;

/// When to start a new file within a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitPolicy {
    /// Split when the file reaches this size (bytes, whole blocks).
    pub max_bytes: u32,
    /// Split after this long (µs); 0 = never by time.
    pub max_duration_us: u64,
}

/// Why a recording stopped (mb-log `RecordingStop` arg0 values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    Hmi = 1,
    CardFull = 2,
    SupplyLow = 3,
}

#[derive(Debug, Clone)]
struct OpenFile {
    writer: BlockWriter,
    header: FileHeader,
    header_count: u32,
    start_us: u64,
    blocks: u32,
    /// Time of the first record in the open block.
    block_opened_us: Option<u64>,
    dropped_in_file: u32,
}

/// Records -> blocks, with split, outbox and drop accounting.
#[derive(Debug)]
pub struct Recorder {
    template: FileHeader,
    config_text: heapless::Vec<u8, MAX_CONFIG_TEXT>,
    split: SplitPolicy,
    file: Option<OpenFile>,
    /// Blocks sealed but not yet taken by the queue, in order.
    outbox: heapless::Deque<QueuedBlock, OUTBOX_BLOCKS>,
    dropped_since_report: u32,
    dropped_total: u64,
    records_accepted: u64,
    blocks_queued: u64,
}

impl Recorder {
    /// `template` carries device id, firmware and calibration; session, split
    /// and start time are filled in per file.
    pub fn new(template: FileHeader, split: SplitPolicy) -> Self {
        Recorder {
            template,
            config_text: heapless::Vec::new(),
            split,
            file: None,
            outbox: heapless::Deque::new(),
            dropped_since_report: 0,
            dropped_total: 0,
            records_accepted: 0,
            blocks_queued: 0,
        }
    }

    /// Config text stored in the next file headers (truncated to the limit).
    pub fn set_config_text(&mut self, text: &[u8]) {
        self.config_text.clear();
        let n = text.len().min(MAX_CONFIG_TEXT);
        let _ = self
            .config_text
            .extend_from_slice(text.get(..n).unwrap_or(&[]));
    }

    pub fn set_split_policy(&mut self, split: SplitPolicy) {
        self.split = split;
    }

    pub fn is_recording(&self) -> bool {
        self.file.is_some()
    }

    /// Session and split of the open file.
    pub fn current_file(&self) -> Option<(u32, u32)> {
        self.file
            .as_ref()
            .map(|f| (f.header.session, f.header.split))
    }

    /// Records dropped because the queue was full, since power-up.
    pub fn dropped_total(&self) -> u64 {
        self.dropped_total
    }

    /// Records accepted into blocks (excluding dropped ones), since power-up.
    pub fn records_accepted(&self) -> u64 {
        self.records_accepted
    }

    pub fn blocks_queued(&self) -> u64 {
        self.blocks_queued
    }

    /// Begin session `session` (split 0) at `now_us` with UTC anchor `start`.
    /// Call with an empty outbox ([`Recorder::outbox_len`] == 0) so the new
    /// header fits behind the previous file's last blocks; `Acquisition` waits for it.
    pub fn start(&mut self, sink: &mut impl BlockSink, session: u32, start: RtcAnchor) {
        if self.file.is_some() {
            self.stop(sink, start.mono_us, StopReason::Hmi);
        }
        self.open_file(sink, session, 0, start);
        // Control events go straight into the writer (the outbox has room for
        // them by construction): they are never dropped.
        self.push_record(
            sink,
            Record::new(
                start.mono_us,
                RecordKind::Event(Event {
                    code: EventCode::RecordingStart,
                    arg0: 1,
                    arg1: session,
                }),
            ),
        );
    }

    /// Stop: log the stop event, seal the last block, queue the FileEnd marker.
    pub fn stop(&mut self, sink: &mut impl BlockSink, now_us: u64, reason: StopReason) {
        if self.file.is_none() {
            return;
        }
        self.push_record(
            sink,
            Record::new(
                now_us,
                RecordKind::Event(Event {
                    code: EventCode::RecordingStop,
                    arg0: reason as u32,
                    arg1: 0,
                }),
            ),
        );
        self.seal_open_block(sink);
        self.file = None;
        self.enqueue(QueuedBlock {
            tag: BlockTag::FileEnd,
            data: [0; BLOCK_SIZE],
        });
        self.drain(sink);
    }

    fn open_file(&mut self, sink: &mut impl BlockSink, session: u32, split: u32, start: RtcAnchor) {
        let mut header = self.template;
        header.session = session;
        header.split = split;
        header.start = start;
        let mut writer = BlockWriter::new(header.file_tag(), 0);
        let mut count = 0;
        if let Ok(blocks) = encode_header(&header, &self.config_text) {
            writer = blocks.data_writer();
            count = blocks.block_count();
            for (i, data) in blocks.enumerate() {
                let tag = if i == 0 {
                    BlockTag::FileStart { session, split }
                } else {
                    BlockTag::Body
                };
                if self.outbox.push_back(QueuedBlock { tag, data }).is_err() {
                    self.dropped_total += 1;
                }
            }
        }
        self.file = Some(OpenFile {
            writer,
            header,
            header_count: count,
            start_us: start.mono_us,
            blocks: 0,
            block_opened_us: None,
            dropped_in_file: 0,
        });
        self.drain(sink);
    }

    /// Periodic work: queue what waits, seal an old partial block, split by time.
    pub fn poll(&mut self, sink: &mut impl BlockSink, now_us: u64, utc_at_now: Option<RtcAnchor>) {
        self.drain(sink);
        let Some(f) = self.file.as_ref() else {
            return;
        };
        let (opened, start_us) = (f.block_opened_us, f.start_us);
        if let Some(opened) = opened {
            if now_us.saturating_sub(opened) >= MAX_BLOCK_AGE_US && self.outbox.is_empty() {
                self.seal_open_block(sink);
            }
        }
        if self.split.max_duration_us > 0
            && now_us.saturating_sub(start_us) >= self.split.max_duration_us
        {
            self.split_file(sink, now_us, utc_at_now);
        }
    }

    fn split_file(&mut self, sink: &mut impl BlockSink, now_us: u64, utc: Option<RtcAnchor>) {
        let Some((session, split)) = self.current_file() else {
            return;
        };
        if !self.outbox.is_empty() {
            // Queue full: split when it has drained (the file just grows a little).
            return;
        }
        let next = split.saturating_add(1);
        // Straight into the writer: `emit` would see the split still due.
        self.push_record(
            sink,
            Record::new(
                now_us,
                RecordKind::Event(Event {
                    code: EventCode::Split,
                    arg0: next,
                    arg1: 0,
                }),
            ),
        );
        self.seal_open_block(sink);
        let anchor = utc.unwrap_or(RtcAnchor {
            unix_us: 0,
            mono_us: now_us,
            valid: false,
        });
        self.open_file(sink, session, next, anchor);
    }

    /// Log one record (never waits; drops and counts when the queue is full).
    pub fn emit(&mut self, sink: &mut impl BlockSink, record: Record) {
        self.drain(sink);
        if self.file.is_none() {
            return;
        }
        if self.size_split_due() && self.outbox.is_empty() {
            let utc = self.file.as_ref().and_then(|f| {
                f.header.start.valid.then(|| {
                    let unix = f.header.start.unix_us_at(record.t_us).unwrap_or(0);
                    RtcAnchor {
                        unix_us: unix,
                        mono_us: record.t_us,
                        valid: true,
                    }
                })
            });
            self.split_file(sink, record.t_us, utc);
        }
        if self.dropped_since_report > 0 && self.outbox.is_empty() {
            let total = self.file.as_ref().map_or(0, |f| f.dropped_in_file);
            let report = Record::new(
                record.t_us,
                RecordKind::Dropped(Dropped {
                    since_last: self.dropped_since_report,
                    total,
                }),
            );
            self.dropped_since_report = 0;
            self.push_record(sink, report);
        }
        if !self.outbox.is_empty() && !self.fits(&record) {
            self.count_drop();
            return;
        }
        if self.push_record(sink, record) {
            self.records_accepted += 1;
        }
    }

    fn count_drop(&mut self) {
        self.dropped_since_report = self.dropped_since_report.saturating_add(1);
        self.dropped_total += 1;
        if let Some(f) = self.file.as_mut() {
            f.dropped_in_file = f.dropped_in_file.saturating_add(1);
        }
    }

    /// Whether `record` goes into the open block without sealing it.
    fn fits(&self, record: &Record) -> bool {
        let Some(f) = self.file.as_ref() else {
            return false;
        };
        let w = &f.writer;
        w.pending_records() == 0
            || (record.kind.encoded_len() <= w.remaining()
                && f.block_opened_us
                    .is_some_and(|t0| record.t_us.abs_diff(t0) < (1 << 31)))
    }

    /// Split before the file could exceed the size: the sealed blocks, the open
    /// one and one more for the `Split` event must fit.
    fn size_split_due(&self) -> bool {
        self.file.as_ref().is_some_and(|f| {
            u64::from(f.blocks + f.header_count + 2) * BLOCK_SIZE as u64
                > u64::from(self.split.max_bytes.max(BLOCK_SIZE as u32 * 4))
        })
    }

    /// Push into the writer; a block it seals goes to the queue or the outbox.
    fn push_record(&mut self, sink: &mut impl BlockSink, record: Record) -> bool {
        let Some(f) = self.file.as_mut() else {
            return false;
        };
        match f.writer.push(&record) {
            Ok(sealed) => {
                if let Some(block) = sealed {
                    f.block_opened_us = Some(record.t_us);
                    self.queue_data(sink, block);
                } else if f.block_opened_us.is_none() {
                    f.block_opened_us = Some(record.t_us);
                }
                true
            }
            // A record the format cannot represent: a logic error upstream, not data loss
            // of the bus; it is counted with the drops so it is visible.
            Err(_) => {
                self.count_drop();
                false
            }
        }
    }

    fn seal_open_block(&mut self, sink: &mut impl BlockSink) {
        let Some(f) = self.file.as_mut() else {
            return;
        };
        f.block_opened_us = None;
        if let Some(block) = f.writer.flush() {
            self.queue_data(sink, block);
        }
    }

    fn queue_data(&mut self, sink: &mut impl BlockSink, block: [u8; BLOCK_SIZE]) {
        if let Some(f) = self.file.as_mut() {
            f.blocks = f.blocks.saturating_add(1);
        }
        self.enqueue(QueuedBlock {
            tag: BlockTag::Body,
            data: block,
        });
        self.drain(sink);
    }

    fn enqueue(&mut self, item: QueuedBlock) {
        if self.outbox.push_back(item).is_err() {
            // Not reachable by construction (see OUTBOX_BLOCKS); visible if it happens.
            self.count_drop();
        }
    }

    /// Hand waiting blocks to the queue, in order, as far as it takes them.
    fn drain(&mut self, sink: &mut impl BlockSink) {
        while let Some(item) = self.outbox.pop_front() {
            match sink.try_push(item) {
                Ok(()) => self.blocks_queued += 1,
                Err(back) => {
                    let _ = self.outbox.push_front(back);
                    return;
                }
            }
        }
    }

    /// Blocks waiting for queue space.
    pub fn outbox_len(&self) -> usize {
        self.outbox.len()
    }
}
