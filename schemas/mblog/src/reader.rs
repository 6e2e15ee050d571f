//! Streaming, sans-io reader (LOG_FORMAT.md section 5): feed it byte chunks of any size,
//! drain events. One 512-byte buffer, no allocation; the same code reads a file, a stream
//! or fuzzer input.

use crate::block::{
    decode_block, Block, BlockErrorKind, BlockKind, BLOCK_HEADER_LEN, BLOCK_MAGIC, BLOCK_SIZE,
    CRC32, PAYLOAD_CAPACITY,
};
use crate::header::{decode_fixed_header, ConfigInfo, FileHeader, HeaderError};
use crate::record::{decode_record_at, record_span_at, Record, RecordError};

const BLOCK: u64 = BLOCK_SIZE as u64;

/// Something wrong in the input, located by byte offset (from the first byte fed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Issue {
    pub offset: u64,
    /// Bytes affected; 0 for issues that mark a position (sequence gaps).
    pub len: u64,
    pub kind: IssueKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IssueKind {
    /// One block (len 512) failed verification; runs of zero / erased blocks are merged
    /// into one issue (len = 512 * n).
    BadBlock(BlockErrorKind),
    /// Bytes that belong to no block (the block grid shifted: bytes inserted or removed).
    Skipped,
    /// Verified blocks of another file (different file tag) that are not a new file's
    /// first header block; skipped. Consecutive ones of one file are merged (len = 512 * n,
    /// `seq` of the first).
    ForeignBlock { file_tag: u32, seq: u32 },
    /// Blocks `expected..found` are missing (found > expected), or a block repeats / goes
    /// back (found < expected). Lost block count = found - expected.
    SequenceGap { expected: u32, found: u32 },
    /// The input ended inside a block.
    TruncatedTail,
    /// The first header block verified but its fixed part is invalid.
    BadHeader(HeaderError),
    /// A record inside a verified block is malformed (offset = the record's byte offset).
    BadRecord(RecordError),
}

impl core::fmt::Display for Issue {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "offset {} (+{} bytes): ", self.offset, self.len)?;
        match &self.kind {
            IssueKind::BadBlock(k) => write!(f, "bad block: {k}"),
            IssueKind::Skipped => f.write_str("bytes outside any block skipped"),
            IssueKind::ForeignBlock { file_tag, seq } => {
                write!(f, "block seq {seq} of another file (tag {file_tag:#010x})")
            }
            IssueKind::SequenceGap { expected, found } if found > expected => write!(
                f,
                "sequence gap: expected {expected}, found {found} ({} blocks lost)",
                found - expected
            ),
            IssueKind::SequenceGap { expected, found } => {
                write!(f, "sequence went back: expected {expected}, found {found}")
            }
            IssueKind::TruncatedTail => f.write_str("input ends inside a block"),
            IssueKind::BadHeader(e) => write!(f, "{e}"),
            IssueKind::BadRecord(e) => write!(f, "{e}"),
        }
    }
}

/// What the reader yields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadEvent<'a> {
    /// A file starts (its first header block verified). `offset` = that block's offset.
    Header {
        offset: u64,
        header: FileHeader,
        config: ConfigInfo,
    },
    /// Config text bytes at `offset` within the config (chunks arrive in order; a lost header
    /// block leaves a hole).
    ConfigChunk {
        offset: u32,
        data: &'a [u8],
    },
    /// The config text is complete (`complete`), and whether its CRC-32 matched.
    ConfigEnd {
        complete: bool,
        crc_ok: bool,
    },
    Record(Record),
    Issue(Issue),
}

/// Running totals, for inspection tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReaderStats {
    pub bytes: u64,
    pub header_blocks: u64,
    pub data_blocks: u64,
    /// Blocks that failed verification (zero runs count every block).
    pub bad_blocks: u64,
    pub foreign_blocks: u64,
    /// Sum of forward sequence gaps.
    pub lost_blocks: u64,
    pub records: u64,
    pub bad_records: u64,
    pub unknown_records: u64,
    pub skipped_bytes: u64,
}

#[derive(Debug, Clone, Copy)]
enum Queued {
    Empty,
    Header {
        offset: u64,
        header: FileHeader,
        config: ConfigInfo,
    },
    ConfigChunk {
        config_offset: u32,
        start: u16,
        end: u16,
    },
    ConfigEnd {
        complete: bool,
        crc_ok: bool,
    },
    Issue(Issue),
}

const QUEUE_LEN: usize = 8;

#[derive(Clone)]
struct ConfigProgress {
    info: ConfigInfo,
    next: u32,
    digest: crc::Digest<'static, u32>,
    hole: bool,
    done: bool,
}

impl core::fmt::Debug for ConfigProgress {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ConfigProgress")
            .field("info", &self.info)
            .field("next", &self.next)
            .field("hole", &self.hole)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

#[derive(Debug, Clone)]
struct FileState {
    tag: u32,
    expected_seq: u32,
    config: Option<ConfigProgress>,
}

#[derive(Debug, Clone, Copy)]
struct RecordCursor {
    pos: usize,
    payload_len: usize,
    base_t_us: u64,
}

/// The streaming decoder. Loop: drain [`LogReader::next_event`] until `None`, then
/// [`LogReader::feed`] more bytes (it takes at most one block's worth per call and nothing
/// while events are pending); at end of input call [`LogReader::finish`] and drain again.
/// [`read_all`] does this loop for a byte slice.
#[derive(Debug, Clone)]
pub struct LogReader {
    buf: Block,
    fill: usize,
    buf_offset: u64,
    holding: bool,
    grid: u64,
    accounted_to: u64,
    pending_issue: Option<Issue>,
    queue: [Queued; QUEUE_LEN],
    q_head: usize,
    q_len: usize,
    records: Option<RecordCursor>,
    file: Option<FileState>,
    eof: bool,
    tail_done: bool,
    stats: ReaderStats,
    only_type: Option<u8>,
}

impl Default for LogReader {
    fn default() -> Self {
        Self::new()
    }
}

impl LogReader {
    pub fn new() -> Self {
        Self {
            buf: [0; BLOCK_SIZE],
            fill: 0,
            buf_offset: 0,
            holding: false,
            grid: 0,
            accounted_to: 0,
            pending_issue: None,
            queue: [Queued::Empty; QUEUE_LEN],
            q_head: 0,
            q_len: 0,
            records: None,
            file: None,
            eof: false,
            tail_done: false,
            stats: ReaderStats::default(),
            only_type: None,
        }
    }

    /// Decode only records of type `type_code` (e.g. a pre-pass that wants just the
    /// [`crate::type_code::RTC_SYNC`] records); records of other types are stepped over by their
    /// length alone: not decoded, not counted in the stats, no issues for them. Blocks are
    /// verified and reported as always, so the records kept are exactly those a full read
    /// yields. `None` (the default) decodes every record.
    pub fn only_record_type(&mut self, type_code: Option<u8>) {
        self.only_type = type_code;
    }

    pub fn stats(&self) -> &ReaderStats {
        &self.stats
    }

    /// True while events are waiting (then `feed` takes nothing).
    pub fn has_events(&self) -> bool {
        self.q_len > 0 || self.records.is_some() || (self.eof && !self.tail_done)
    }

    /// Offer input bytes; returns how many were taken (0 while events are pending or after
    /// `finish`). Call again with the rest.
    pub fn feed(&mut self, input: &[u8]) -> usize {
        if self.eof || self.has_events() {
            return 0;
        }
        self.release_block();
        let n = (BLOCK_SIZE - self.fill).min(input.len());
        self.buf[self.fill..self.fill + n].copy_from_slice(&input[..n]);
        self.fill += n;
        self.stats.bytes += n as u64;
        if self.fill == BLOCK_SIZE {
            self.process_block();
        }
        n
    }

    /// Mark the end of input; the remaining events (truncated tail, unfinished config) follow.
    pub fn finish(&mut self) {
        self.eof = true;
    }

    /// The next event, or None when more input (or `finish`) is needed.
    pub fn next_event(&mut self) -> Option<ReadEvent<'_>> {
        loop {
            if self.q_len > 0 {
                let q = self.queue[self.q_head];
                self.q_head = (self.q_head + 1) % QUEUE_LEN;
                self.q_len -= 1;
                return match q {
                    Queued::Empty => continue,
                    Queued::Header {
                        offset,
                        header,
                        config,
                    } => Some(ReadEvent::Header {
                        offset,
                        header,
                        config,
                    }),
                    Queued::ConfigChunk {
                        config_offset,
                        start,
                        end,
                    } => Some(ReadEvent::ConfigChunk {
                        offset: config_offset,
                        data: self
                            .buf
                            .get(usize::from(start)..usize::from(end))
                            .unwrap_or(&[]),
                    }),
                    Queued::ConfigEnd { complete, crc_ok } => {
                        Some(ReadEvent::ConfigEnd { complete, crc_ok })
                    }
                    Queued::Issue(i) => Some(ReadEvent::Issue(i)),
                };
            }
            if let Some(cur) = self.records {
                if cur.pos >= cur.payload_len {
                    self.records = None;
                    continue;
                }
                let payload = self
                    .buf
                    .get(BLOCK_HEADER_LEN..BLOCK_HEADER_LEN + cur.payload_len)
                    .unwrap_or(&[]);
                if let Some(only) = self.only_type {
                    let (type_code, next) = record_span_at(payload, cur.pos);
                    if type_code != only {
                        self.records = next.map(|pos| RecordCursor { pos, ..cur });
                        continue;
                    }
                }
                let (item, next) = decode_record_at(payload, cur.pos, cur.base_t_us);
                self.records = next.map(|pos| RecordCursor { pos, ..cur });
                match item {
                    None => self.stats.unknown_records += 1,
                    Some(Ok(r)) => {
                        self.stats.records += 1;
                        return Some(ReadEvent::Record(r));
                    }
                    Some(Err(e)) => {
                        self.stats.bad_records += 1;
                        return Some(ReadEvent::Issue(Issue {
                            offset: self.buf_offset + (BLOCK_HEADER_LEN + cur.pos) as u64,
                            len: 0,
                            kind: IssueKind::BadRecord(e),
                        }));
                    }
                }
                continue;
            }
            if self.eof && !self.tail_done {
                self.tail_done = true;
                self.process_tail();
                continue;
            }
            return None;
        }
    }

    fn push(&mut self, q: Queued) {
        // At most 6 events are queued per block; the queue is drained before the next one.
        debug_assert!(self.q_len < QUEUE_LEN, "event queue overflow");
        if self.q_len < QUEUE_LEN {
            self.queue[(self.q_head + self.q_len) % QUEUE_LEN] = q;
            self.q_len += 1;
        }
    }

    fn issue(&mut self, offset: u64, len: u64, kind: IssueKind) {
        self.push(Queued::Issue(Issue { offset, len, kind }));
    }

    /// Drop the block whose events have been drained.
    fn release_block(&mut self) {
        if self.holding {
            self.holding = false;
            self.fill = 0;
            self.buf_offset += BLOCK;
        }
    }

    fn flush_pending_issue(&mut self) {
        if let Some(p) = self.pending_issue.take() {
            if let IssueKind::BadBlock(_) = p.kind {
                self.stats.bad_blocks += p.len.div_ceil(BLOCK);
            } else if p.kind == IssueKind::Skipped {
                self.stats.skipped_bytes += p.len;
            }
            self.accounted_to = self.accounted_to.max(p.offset + p.len);
            self.push(Queued::Issue(p));
        }
    }

    fn report_skipped_before(&mut self, offset: u64) {
        if offset > self.accounted_to {
            let len = offset - self.accounted_to;
            self.stats.skipped_bytes += len;
            self.issue(self.accounted_to, len, IssueKind::Skipped);
            self.accounted_to = offset;
        }
    }

    fn process_block(&mut self) {
        let view = match decode_block(&self.buf) {
            Ok(v) => v,
            Err(e) => return self.bad_block(e.kind),
        };
        let (kind, seq, tag, base, plen) = (
            view.kind,
            view.seq,
            view.file_tag,
            view.base_t_us,
            view.payload.len(),
        );
        let off = self.buf_offset;
        let starts_file = kind == BlockKind::Header && seq == 0;
        let foreign = !starts_file && self.file.as_ref().is_some_and(|f| f.tag != tag);
        if foreign {
            self.stats.foreign_blocks += 1;
            // Runs of another file's blocks (stale sectors after a power cut) are one issue.
            if let Some(p) = self.pending_issue.as_mut() {
                if matches!(p.kind, IssueKind::ForeignBlock { file_tag, .. } if file_tag == tag)
                    && p.offset + p.len == off
                {
                    p.len += BLOCK;
                    self.accounted_to = off + BLOCK;
                    self.holding = true;
                    return;
                }
            }
        }
        // A bad block reported just before turns out to overlap this good one: the grid
        // shifted, so those bytes were not a block at all.
        if let Some(p) = self.pending_issue {
            if off < p.offset + p.len {
                // Only the last block of a merged run can overlap.
                let last = p.offset + p.len - BLOCK;
                if last > p.offset {
                    self.pending_issue = Some(Issue {
                        len: last - p.offset,
                        ..p
                    });
                    self.flush_pending_issue();
                }
                self.pending_issue = Some(Issue {
                    offset: last,
                    len: off.saturating_sub(last),
                    kind: IssueKind::Skipped,
                });
            }
        }
        self.flush_pending_issue();
        self.report_skipped_before(off);
        self.accounted_to = off + BLOCK;
        self.grid = off % BLOCK;
        self.holding = true;
        if foreign {
            self.pending_issue = Some(Issue {
                offset: off,
                len: BLOCK,
                kind: IssueKind::ForeignBlock { file_tag: tag, seq },
            });
            return;
        }

        if starts_file {
            self.end_config();
            self.stats.header_blocks += 1;
            let mut file = FileState {
                tag,
                expected_seq: 1,
                config: None,
            };
            match decode_fixed_header(&self.buf[BLOCK_HEADER_LEN..BLOCK_HEADER_LEN + plen]) {
                Ok((header, config)) => {
                    self.push(Queued::Header {
                        offset: off,
                        header,
                        config,
                    });
                    file.config = Some(ConfigProgress {
                        info: config,
                        next: 0,
                        digest: CRC32.digest(),
                        hole: false,
                        done: false,
                    });
                }
                Err(e) => self.issue(off, BLOCK, IssueKind::BadHeader(e)),
            }
            self.file = Some(file);
            self.config_chunk(seq, plen);
            return;
        }
        let file = self.file.get_or_insert(FileState {
            tag,
            expected_seq: 0,
            config: None,
        });
        let expected = file.expected_seq;
        file.expected_seq = expected.max(seq.wrapping_add(1));
        if seq != expected {
            if seq > expected {
                self.stats.lost_blocks += u64::from(seq - expected);
            }
            self.issue(
                off,
                0,
                IssueKind::SequenceGap {
                    expected,
                    found: seq,
                },
            );
        }
        match kind {
            BlockKind::Header => {
                self.stats.header_blocks += 1;
                self.config_chunk(seq, plen);
            }
            BlockKind::Data => {
                self.stats.data_blocks += 1;
                self.end_config();
                self.records = Some(RecordCursor {
                    pos: 0,
                    payload_len: plen,
                    base_t_us: base,
                });
            }
        }
    }

    /// Queue the config bytes carried by header block `seq` (payload of `plen` bytes in buf).
    fn config_chunk(&mut self, seq: u32, plen: usize) {
        let Some(cfg) = self.file.as_mut().and_then(|f| f.config.as_mut()) else {
            return;
        };
        if cfg.done {
            return;
        }
        let stream_start = u64::from(seq) * PAYLOAD_CAPACITY as u64;
        let stream_end = stream_start + plen as u64;
        let cfg_start = u64::from(cfg.info.stream_offset);
        let cfg_end = cfg_start + u64::from(cfg.info.len);
        let (a, b) = (stream_start.max(cfg_start), stream_end.min(cfg_end));
        let mut queued = None;
        if a < b {
            let config_offset = (a - cfg_start) as u32;
            let start = BLOCK_HEADER_LEN + (a - stream_start) as usize;
            let end = BLOCK_HEADER_LEN + (b - stream_start) as usize;
            if config_offset >= cfg.next {
                if config_offset > cfg.next {
                    cfg.hole = true;
                }
                cfg.digest.update(self.buf.get(start..end).unwrap_or(&[]));
                cfg.next = (b - cfg_start) as u32;
                queued = Some(Queued::ConfigChunk {
                    config_offset,
                    start: start as u16,
                    end: end as u16,
                });
            }
        }
        if let Some(q) = queued {
            self.push(q);
        }
        let complete = self
            .file
            .as_ref()
            .and_then(|f| f.config.as_ref())
            .is_some_and(|c| c.next == c.info.len);
        if complete {
            self.end_config();
        }
    }

    /// Emit ConfigEnd once for the current file, complete or not.
    fn end_config(&mut self) {
        let Some(cfg) = self.file.as_mut().and_then(|f| f.config.as_mut()) else {
            return;
        };
        if cfg.done {
            return;
        }
        cfg.done = true;
        let complete = !cfg.hole && cfg.next == cfg.info.len;
        let crc_ok = complete && cfg.digest.clone().finalize() == cfg.info.crc;
        self.push(Queued::ConfigEnd { complete, crc_ok });
    }

    fn bad_block(&mut self, kind: BlockErrorKind) {
        let off = self.buf_offset;
        if off % BLOCK == self.grid {
            let mergeable = matches!(kind, BlockErrorKind::Zero | BlockErrorKind::Erased);
            match self.pending_issue.as_mut() {
                Some(p)
                    if mergeable
                        && p.kind == IssueKind::BadBlock(kind)
                        && p.offset + p.len == off =>
                {
                    p.len += BLOCK;
                }
                _ => {
                    self.flush_pending_issue();
                    self.report_skipped_before(off);
                    self.pending_issue = Some(Issue {
                        offset: off,
                        len: BLOCK,
                        kind: IssueKind::BadBlock(kind),
                    });
                }
            }
        }
        // Resynchronise: the next candidate is the first magic (or a magic prefix at the
        // buffer end) before the next grid position, else the grid position itself.
        let to_grid = match (self.grid + BLOCK - off % BLOCK) % BLOCK {
            0 => BLOCK_SIZE,
            n => n as usize,
        };
        let shift = (1..to_grid)
            .find(|&p| {
                let end = (p + BLOCK_MAGIC.len()).min(BLOCK_SIZE);
                self.buf[p..end] == BLOCK_MAGIC[..end - p]
            })
            .unwrap_or(to_grid);
        self.buf.copy_within(shift.., 0);
        self.fill = BLOCK_SIZE - shift;
        self.buf_offset += shift as u64;
    }

    fn process_tail(&mut self) {
        self.release_block();
        self.flush_pending_issue();
        let end = self.buf_offset + self.fill as u64;
        if end > self.accounted_to {
            let start = self.accounted_to.max(self.buf_offset);
            self.report_skipped_before(start);
            self.issue(start, end - start, IssueKind::TruncatedTail);
            self.accounted_to = end;
        }
        self.fill = 0;
        self.end_config();
    }
}

/// Read a whole byte slice, calling `on_event` for every event, in order.
pub fn read_all(input: &[u8], on_event: impl FnMut(ReadEvent<'_>)) -> ReaderStats {
    LogReader::new().read_slice(input, on_event)
}

impl LogReader {
    /// Feed this reader (as configured, e.g. by [`LogReader::only_record_type`]) a whole byte
    /// slice as the end of its input, calling `on_event` for every event, in order.
    pub fn read_slice(
        mut self,
        input: &[u8],
        mut on_event: impl FnMut(ReadEvent<'_>),
    ) -> ReaderStats {
        let mut rest = input;
        loop {
            while let Some(ev) = self.next_event() {
                on_event(ev);
            }
            if rest.is_empty() {
                if self.eof {
                    return *self.stats();
                }
                self.finish();
                continue;
            }
            let n = self.feed(rest);
            rest = &rest[n..];
        }
    }
}
