//! One measurement-box log file (schemas/LOG_FORMAT.md) over `std::io::Read`: a thin std
//! adapter around `mb-log`'s sans-io [`mb_log::LogReader`], which verifies every 512-byte block
//! (magic, CRC-32, sequence, file tag), resynchronises after damage and reports each problem
//! with its byte offset. Memory: one read buffer and the decoder's one block, whatever the size.

use std::io::{self, Read};

use mb_log::{FileHeader, IssueKind as LogIssueKind, ReadEvent, Record, BLOCK_SIZE};

use crate::issue::{Issue, IssueKind};

/// First bytes of every block.
pub const MAGIC: [u8; 4] = *b"MBLK";

/// How many leading blocks we look at to recognise a log whose first block is damaged.
const SNIFF_BLOCKS: usize = 8;

/// Read size: large enough to amortise syscalls, small enough to stay in cache.
const READ_CHUNK: usize = 64 * 1024;

/// True if one of the first blocks starts with the block magic.
pub fn looks_like_box_log(head: &[u8]) -> bool {
    head.chunks(BLOCK_SIZE)
        .take(SNIFF_BLOCKS)
        .any(|b| b.starts_with(&MAGIC))
}

/// The decoded file header plus the config text it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogHeader {
    pub header: FileHeader,
    /// Config text from the card, as stored by the box (lossily decoded as UTF-8).
    pub config: String,
    /// False when the config text is incomplete or its CRC does not match.
    pub config_intact: bool,
    pub file_tag: u32,
}

/// One thing read from a log file.
#[derive(Debug, Clone, PartialEq)]
pub enum LogItem {
    /// `offset`: byte offset of the block holding the record.
    Record {
        offset: u64,
        record: Record,
    },
    Issue(Issue),
}

/// Converts an `mb-log` issue into ours, naming the file.
pub fn issue_from_log(file: &str, issue: &mb_log::Issue) -> Issue {
    let kind = match issue.kind {
        LogIssueKind::SequenceGap { .. } => IssueKind::Gap,
        LogIssueKind::TruncatedTail => IssueKind::Truncated,
        LogIssueKind::BadBlock(_)
        | LogIssueKind::Skipped
        | LogIssueKind::ForeignBlock { .. }
        | LogIssueKind::BadHeader(_)
        | LogIssueKind::BadRecord(_) => IssueKind::BadBlock,
    };
    // mb-log's Display starts with "offset N (+L bytes): "; ours prints the place itself.
    let text = issue.to_string();
    let detail = text
        .split_once("): ")
        .map(|(_, d)| d.to_string())
        .unwrap_or(text);
    // Our kind already says "bad block".
    let detail = detail
        .strip_prefix("bad block: ")
        .map(str::to_string)
        .unwrap_or(detail);
    let mut out = Issue::new(kind, file, detail).at(issue.offset);
    if issue.len > 0 {
        out = out.length(issue.len);
    }
    out
}

/// Streams the events of one log file.
pub struct LogReader<R: Read> {
    input: R,
    file: String,
    decoder: Box<mb_log::LogReader>,
    buf: Box<[u8]>,
    start: usize,
    end: usize,
    /// Bytes given to the decoder so far.
    fed: u64,
    eof: bool,
    finished: bool,
    header: Option<(FileHeader, mb_log::ConfigInfo)>,
    config: Vec<u8>,
    config_end: Option<(bool, bool)>,
    headers_seen: u32,
    /// Stop after the header (for `read_header`).
    header_only: bool,
}

impl<R: Read> LogReader<R> {
    pub fn new(input: R, file: impl Into<String>) -> Self {
        Self {
            input,
            file: file.into(),
            decoder: Box::new(mb_log::LogReader::new()),
            buf: vec![0u8; READ_CHUNK].into_boxed_slice(),
            start: 0,
            end: 0,
            fed: 0,
            eof: false,
            finished: false,
            header: None,
            config: Vec::new(),
            config_end: None,
            headers_seen: 0,
            header_only: false,
        }
    }

    /// Yield only the records of type `type_code` (see [`mb_log::LogReader::only_record_type`]):
    /// the others are not decoded, so a pre-pass for one record type costs little more than
    /// verifying the blocks.
    pub fn only_record_type(mut self, type_code: u8) -> Self {
        self.decoder.only_record_type(Some(type_code));
        self
    }

    /// Decoder totals (blocks, bad blocks, records, ...).
    pub fn stats(&self) -> &mb_log::ReaderStats {
        self.decoder.stats()
    }

    /// Offset of the block whose events are being drained.
    fn block_offset(&self) -> u64 {
        self.fed.saturating_sub(BLOCK_SIZE as u64)
    }

    /// Gives the decoder more input. Returns false when there is nothing more to give.
    fn feed(&mut self) -> bool {
        if self.finished {
            return false;
        }
        if self.start == self.end && !self.eof {
            match read_some(&mut self.input, &mut self.buf) {
                Ok(0) => self.eof = true,
                Ok(n) => {
                    self.start = 0;
                    self.end = n;
                }
                Err(_) => self.eof = true,
            }
        }
        if self.start < self.end {
            let chunk = self.buf.get(self.start..self.end).unwrap_or_default();
            let n = self.decoder.feed(chunk);
            self.start += n;
            self.fed += n as u64;
            return true;
        }
        self.decoder.finish();
        self.finished = true;
        true
    }

    /// The next item; also collects header and config as they pass.
    fn next_item(&mut self) -> Option<LogItem> {
        loop {
            let offset = self.block_offset();
            let event = self.decoder.next_event();
            match event {
                Some(ReadEvent::Record(record)) => return Some(LogItem::Record { offset, record }),
                Some(ReadEvent::Issue(issue)) => {
                    return Some(LogItem::Issue(issue_from_log(&self.file, &issue)))
                }
                Some(ReadEvent::Header { header, config, .. }) => {
                    self.headers_seen += 1;
                    if self.header.is_none() {
                        self.header = Some((header, config));
                    }
                }
                Some(ReadEvent::ConfigChunk { offset: at, data }) => {
                    if self.headers_seen == 1 {
                        let at = at as usize;
                        if self.config.len() < at {
                            self.config.resize(at, b'?');
                        }
                        self.config.truncate(at);
                        self.config.extend_from_slice(data);
                    }
                }
                Some(ReadEvent::ConfigEnd { complete, crc_ok }) => {
                    if self.config_end.is_none() {
                        self.config_end = Some((complete, crc_ok));
                    }
                    if self.header_only {
                        return None;
                    }
                }
                None => {
                    if !self.feed() {
                        return None;
                    }
                }
            }
        }
    }
}

fn read_some(input: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match input.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = LogItem;

    fn next(&mut self) -> Option<LogItem> {
        self.next_item()
    }
}

/// Reads the header and config of a log file. `Err`: the header is missing or damaged (the
/// issue says where).
pub fn read_header(input: impl Read, file: &str) -> Result<LogHeader, Issue> {
    let mut reader = LogReader::new(input, file);
    reader.header_only = true;
    let mut first_issue: Option<Issue> = None;
    while let Some(item) = reader.next_item() {
        match item {
            LogItem::Record { .. } => break,
            LogItem::Issue(issue) => {
                first_issue.get_or_insert(issue);
            }
        }
        if reader.config_end.is_some() {
            break;
        }
    }
    let Some((header, _info)) = reader.header else {
        return Err(first_issue.unwrap_or_else(|| {
            Issue::new(IssueKind::BadBlock, file, "no readable file header").at(0)
        }));
    };
    let (complete, crc_ok) = reader.config_end.unwrap_or((false, false));
    Ok(LogHeader {
        file_tag: header.file_tag(),
        header,
        config: String::from_utf8_lossy(&reader.config).into_owned(),
        config_intact: complete && crc_ok,
    })
}
