//! Vector Binary Logging Format (`.blf`, CANoe/CANalyzer). No public specification exists;
//! the layout follows python-can's `blf` module and Toby Lorenz' vector_blf library:
//!
//! - a file header (`LOGG`, 144 bytes) with the measurement start and end as Windows
//!   `SYSTEMTIME` (milliseconds, taken as UTC), the file size and object count;
//! - `LOBJ` objects, each padded by `size % 4` bytes; log containers (type 10) hold further
//!   objects, zlib-compressed, and an object may continue in the next container;
//! - frames: `CAN_MESSAGE` (1), `CAN_MESSAGE2` (86), `CAN_ERROR_EXT` (73), `CAN_FD_MESSAGE`
//!   (100) and `CAN_FD_MESSAGE_64` (101), timestamps in ns (or 10 µs) since the start.
//!
//! The writer writes classic frames as `CAN_MESSAGE`, CAN FD as `CAN_FD_MESSAGE` and error
//! frames as `CAN_ERROR_EXT`, in zlib containers of 128 KiB, the start at the first frame's
//! millisecond.

use std::borrow::Cow;
use std::io::{self, Seek, SeekFrom, Write};

use flate2::write::ZlibEncoder;
use flate2::Compression;

use crate::frame::{Direction, HostFrame};
use crate::reader::{Event, Issue, TimedFrame};
use crate::time::Civil;
use crate::writer::{channel_of, interface_of_channel, FrameWriter, Written};

pub const FILE_SIGNATURE: &[u8; 4] = b"LOGG";
const OBJ_SIGNATURE: &[u8; 4] = b"LOBJ";
const FILE_HEADER_SIZE: usize = 144;
const OBJ_BASE: usize = 16;
const OBJ_V1: usize = 16;
const OBJ_V2: usize = 24;
const CONTAINER_HEADER: usize = 16;
const CONTAINER_CAPACITY: usize = 128 * 1024;

const CAN_MESSAGE: u32 = 1;
const LOG_CONTAINER: u32 = 10;
const CAN_ERROR_EXT: u32 = 73;
const CAN_MESSAGE2: u32 = 86;
const CAN_FD_MESSAGE: u32 = 100;
const CAN_FD_MESSAGE_64: u32 = 101;

const NO_COMPRESSION: u16 = 0;
const ZLIB_DEFLATE: u16 = 2;

const CAN_MSG_EXT: u32 = 0x8000_0000;
const REMOTE_FLAG: u8 = 0x80;
const DIR_TX: u8 = 0x01;
const FD_EDL: u8 = 0x1;
const FD_BRS: u8 = 0x2;
const FD_ESI: u8 = 0x4;
const TIME_TEN_MICS: u32 = 1;
const TIME_ONE_NANS: u32 = 2;
/// The largest object the reader accepts (a CAN FD object is < 200 bytes; containers 128 KiB).
const MAX_OBJECT: usize = 16 * 1024 * 1024;

fn u16_at(b: &[u8], at: usize) -> u16 {
    b.get(at..at + 2)
        .map_or(0, |s| u16::from_le_bytes([s[0], s[1]]))
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4)
        .map_or(0, |s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    if let Some(s) = b.get(at..at + 8) {
        x.copy_from_slice(s);
    }
    u64::from_le_bytes(x)
}

fn byte_at(b: &[u8], at: usize) -> u8 {
    b.get(at).copied().unwrap_or(0)
}

/// A `SYSTEMTIME` (8 × u16) as UTC ns; all zero (python-can writes that for a start before
/// 1990) or impossible: `None`.
fn systemtime_ns(b: &[u8]) -> Option<u64> {
    let f = |i: usize| u32::from(u16_at(b, i * 2));
    Civil {
        year: i64::from(f(0)),
        month: f(1),
        weekday: f(2),
        day: f(3),
        hour: f(4),
        minute: f(5),
        second: f(6),
        nanos: f(7).min(999) * 1_000_000,
    }
    .to_unix_ns()
}

fn systemtime_bytes(ns: u64) -> [u8; 16] {
    let c = Civil::from_unix_ns(ns);
    let fields = [
        c.year as u16,
        c.month as u16,
        c.weekday as u16,
        c.day as u16,
        c.hour as u16,
        c.minute as u16,
        c.second as u16,
        (c.nanos / 1_000_000) as u16,
    ];
    let mut out = [0u8; 16];
    for (slot, v) in out.chunks_exact_mut(2).zip(fields) {
        slot.copy_from_slice(&v.to_le_bytes());
    }
    out
}

/// The measurement start from a BLF file's first bytes.
pub fn header_start_ns(head: &[u8]) -> Option<u64> {
    if !head.starts_with(FILE_SIGNATURE) {
        return None;
    }
    systemtime_ns(head.get(40..56)?)
}

#[derive(Debug, Default, PartialEq, Eq)]
enum Phase {
    #[default]
    Header,
    Objects,
    /// Not a BLF file: nothing more to read.
    Stopped,
}

/// The sans-io BLF reader (see [`crate::Reader`]).
#[derive(Default)]
pub(crate) struct BlfReader {
    phase: Phase,
    /// Undecoded file bytes; `outer[0]` is at file offset `outer_offset`.
    outer: Vec<u8>,
    outer_pos: usize,
    outer_offset: u64,
    /// Decompressed container bytes not yet parsed (an object may span containers).
    inner: Vec<u8>,
    inner_pos: usize,
    /// File offset of the container the inner bytes came from, for issues.
    container_offset: u64,
    start_ns: u64,
    finished: bool,
    events: std::collections::VecDeque<Event>,
}

impl BlfReader {
    pub fn feed(&mut self, bytes: &[u8]) {
        if self.outer_pos > 0 && self.outer_pos * 2 >= self.outer.len() {
            self.outer.drain(..self.outer_pos);
            self.outer_offset += self.outer_pos as u64;
            self.outer_pos = 0;
        }
        self.outer.extend_from_slice(bytes);
    }

    pub fn finish(&mut self) {
        self.finished = true;
    }

    fn issue(&mut self, offset: u64, reason: impl Into<Cow<'static, str>>) {
        self.events.push_back(Event::Issue(Issue {
            offset,
            line: None,
            reason: reason.into(),
        }));
    }

    pub fn next_event(&mut self) -> Option<Event> {
        loop {
            if let Some(e) = self.events.pop_front() {
                return Some(e);
            }
            if !self.step() {
                return self.events.pop_front();
            }
        }
    }

    /// Decodes one piece of input; false when more input is needed (or none is left).
    fn step(&mut self) -> bool {
        if self.parse_inner() {
            return true;
        }
        let rest = self.outer.get(self.outer_pos..).unwrap_or_default();
        let here = self.outer_offset + self.outer_pos as u64;
        match self.phase {
            Phase::Stopped => false,
            Phase::Header => {
                if rest.len() < 8 {
                    if self.finished && !rest.is_empty() {
                        self.phase = Phase::Stopped;
                        self.issue(0, "file ends inside the BLF header");
                    }
                    return false;
                }
                if !rest.starts_with(FILE_SIGNATURE) {
                    self.phase = Phase::Stopped;
                    self.issue(0, "not a BLF file (no LOGG signature)");
                    return true;
                }
                let size = (u32_at(rest, 4) as usize).clamp(72, 4096);
                if rest.len() < size {
                    if self.finished {
                        self.phase = Phase::Stopped;
                        self.issue(0, "file ends inside the BLF header");
                    }
                    return false;
                }
                self.start_ns = systemtime_ns(rest.get(40..56).unwrap_or_default()).unwrap_or(0);
                self.outer_pos += size;
                self.phase = Phase::Objects;
                true
            }
            Phase::Objects => {
                if rest.is_empty() {
                    return false;
                }
                if rest.len() < OBJ_BASE {
                    if self.finished {
                        self.outer_pos += rest.len();
                        self.issue(here, "file ends inside an object header");
                    }
                    return self.finished;
                }
                if !rest.starts_with(OBJ_SIGNATURE) {
                    return self.resync(here);
                }
                let size = u32_at(rest, 8) as usize;
                if !(OBJ_BASE..=MAX_OBJECT).contains(&size) {
                    self.issue(here, format!("object size {size} out of range"));
                    self.outer_pos += 4;
                    // Skipping the bad signature is progress, whether or not a new one follows.
                    self.resync(here + 4);
                    return true;
                }
                let padded = size + size % 4;
                let available = rest.len();
                if available < size {
                    if self.finished {
                        self.outer_pos += available;
                        self.issue(here, "file ends inside an object (truncated)");
                    }
                    return self.finished;
                }
                let object = rest.get(..size).unwrap_or_default().to_vec();
                self.outer_pos += padded.min(available);
                let kind = u32_at(&object, 12);
                if kind == LOG_CONTAINER {
                    self.container(&object, here);
                } else {
                    // An object outside any container: parse it as if it were inside one.
                    self.inner.drain(..self.inner_pos);
                    self.inner_pos = 0;
                    self.inner.extend_from_slice(&object);
                    self.container_offset = here;
                }
                true
            }
        }
    }

    /// Skips to the next `LOBJ` signature; reports the skipped bytes.
    fn resync(&mut self, here: u64) -> bool {
        let rest = self.outer.get(self.outer_pos..).unwrap_or_default();
        let found = rest
            .windows(4)
            .skip(1)
            .position(|w| w == OBJ_SIGNATURE)
            .map(|p| p + 1);
        match found {
            // Padding after an object is at most 3 bytes and not worth an issue.
            Some(skip) if skip <= 3 && rest.iter().take(skip).all(|&b| b == 0) => {
                self.outer_pos += skip;
            }
            Some(skip) => {
                self.outer_pos += skip;
                self.issue(
                    here,
                    format!("{skip} bytes without an object signature skipped"),
                );
            }
            None if self.finished => {
                let len = rest.len();
                self.outer_pos += len;
                if rest.iter().any(|&b| b != 0) {
                    self.issue(
                        here,
                        format!("{len} bytes without an object signature skipped"),
                    );
                }
            }
            // Keep the last 3 bytes: a signature may start there.
            None => {
                let keep = rest.len().min(3);
                let skip = rest.len() - keep;
                if skip > 0 && rest.iter().take(skip).any(|&b| b != 0) {
                    self.issue(
                        here,
                        format!("{skip} bytes without an object signature skipped"),
                    );
                }
                self.outer_pos += skip;
                return false;
            }
        }
        true
    }

    fn container(&mut self, object: &[u8], offset: u64) {
        let method = u16_at(object, OBJ_BASE);
        let expected = u32_at(object, OBJ_BASE + 8) as usize;
        let payload = object
            .get(OBJ_BASE + CONTAINER_HEADER..)
            .unwrap_or_default();
        self.inner.drain(..self.inner_pos);
        self.inner_pos = 0;
        self.container_offset = offset;
        match method {
            NO_COMPRESSION => self.inner.extend_from_slice(payload),
            ZLIB_DEFLATE => {
                let mut out = Vec::with_capacity(expected.min(MAX_OBJECT));
                let mut z = flate2::write::ZlibDecoder::new(&mut out);
                let ok = z.write_all(payload).and_then(|_| z.finish().map(|_| ()));
                if let Err(e) = ok {
                    self.issue(offset, format!("log container does not decompress: {e}"));
                    // An object split across this container and the next is lost with it.
                    self.inner.clear();
                    return;
                }
                self.inner.extend_from_slice(&out);
            }
            m => self.issue(
                offset,
                format!("log container with unknown compression {m} skipped"),
            ),
        }
    }

    /// Parses the next object of the decompressed bytes; false when it needs the next container.
    fn parse_inner(&mut self) -> bool {
        let data = self.inner.get(self.inner_pos..).unwrap_or_default();
        if data.len() < OBJ_BASE {
            return false;
        }
        // Objects are padded; the next signature is within a few bytes.
        let Some(skip) = data.windows(4).take(8).position(|w| w == OBJ_SIGNATURE) else {
            let offset = self.container_offset;
            let Some(p) = data.windows(4).position(|w| w == OBJ_SIGNATURE) else {
                self.inner_pos = self.inner.len() - 3;
                self.issue(
                    offset,
                    "container bytes without an object signature skipped",
                );
                return true;
            };
            self.inner_pos += p;
            self.issue(
                offset,
                format!("{p} container bytes without an object signature skipped"),
            );
            return true;
        };
        let obj = data.get(skip..).unwrap_or_default();
        if obj.len() < OBJ_BASE {
            return false;
        }
        let size = u32_at(obj, 8) as usize;
        if !(OBJ_BASE + OBJ_V1..=MAX_OBJECT).contains(&size) {
            self.inner_pos += skip + 4;
            let offset = self.container_offset;
            self.issue(offset, format!("object size {size} out of range"));
            return true;
        }
        if obj.len() < size {
            return false;
        }
        let obj = obj.get(..size).unwrap_or_default().to_vec();
        self.inner_pos += skip + size;
        if let Some(frame) = self.decode_object(&obj) {
            self.events.push_back(Event::Frame(frame));
        }
        true
    }

    fn decode_object(&mut self, obj: &[u8]) -> Option<TimedFrame> {
        let header_size = usize::from(u16_at(obj, 4));
        let version = u16_at(obj, 6);
        let kind = u32_at(obj, 12);
        let (flags, timestamp, body_at) = match version {
            1 => (u32_at(obj, 16), u64_at(obj, 24), OBJ_BASE + OBJ_V1),
            2 => (u32_at(obj, 16), u64_at(obj, 24), OBJ_BASE + OBJ_V2),
            _ => return None,
        };
        let body = obj.get(body_at..).unwrap_or_default();
        let offset_ns = match flags {
            TIME_TEN_MICS => timestamp.saturating_mul(10_000),
            _ => timestamp,
        };
        let frame = match kind {
            CAN_MESSAGE | CAN_MESSAGE2 => can_message(body),
            CAN_ERROR_EXT => error_ext(body),
            CAN_FD_MESSAGE => fd_message(body),
            CAN_FD_MESSAGE_64 => fd_message_64(body, obj.len(), header_size),
            _ => return None,
        };
        let Some(frame) = frame else {
            let offset = self.container_offset;
            self.issue(offset, format!("object type {kind} too short"));
            return None;
        };
        Some(TimedFrame {
            offset: self.container_offset,
            time_ns: self.start_ns.saturating_add(offset_ns),
            frame,
        })
    }
}

fn id_fields(frame: &mut HostFrame, raw: u32) {
    frame.id = raw & 0x1FFF_FFFF;
    frame.extended = raw & CAN_MSG_EXT != 0;
}

fn copy_data(frame: &mut HostFrame, src: &[u8], len: usize) {
    let len = len.min(64);
    for (i, slot) in frame.data.iter_mut().take(len).enumerate() {
        *slot = src.get(i).copied().unwrap_or(0);
    }
    frame.len = len as u8;
}

/// channel u16, flags u8, dlc u8, id u32, data[8].
/// The direction bit of a CAN_MESSAGE(2) / CAN_FD_MESSAGE flags byte.
fn direction_of(flags: u8) -> Direction {
    if flags & DIR_TX != 0 {
        Direction::Tx
    } else {
        Direction::Rx
    }
}

fn can_message(b: &[u8]) -> Option<HostFrame> {
    if b.len() < 16 {
        return None;
    }
    let flags = byte_at(b, 2);
    let dlc = byte_at(b, 3);
    let mut f = HostFrame {
        interface: interface_of_channel(u32::from(u16_at(b, 0))),
        rtr: flags & REMOTE_FLAG != 0,
        direction: Some(direction_of(flags)),
        ..HostFrame::default()
    };
    id_fields(&mut f, u32_at(b, 4));
    if f.rtr {
        f.len = dlc.min(8);
    } else {
        copy_data(&mut f, b.get(8..16)?, usize::from(dlc.min(8)));
    }
    if dlc > 8 && dlc <= 15 && !f.rtr {
        f.raw_dlc = Some(dlc);
    }
    Some(f)
}

/// channel u16, length u16, flags u32, ecc u8, position u8, dlc u8, pad, frame length u32,
/// id u32, ext flags u16, pad[2], data[8].
fn error_ext(b: &[u8]) -> Option<HostFrame> {
    if b.len() < 32 {
        return None;
    }
    let mut f = HostFrame {
        interface: interface_of_channel(u32::from(u16_at(b, 0))),
        error: true,
        ..HostFrame::default()
    };
    id_fields(&mut f, u32_at(b, 16));
    copy_data(&mut f, b.get(24..32)?, usize::from(byte_at(b, 10).min(8)));
    Some(f)
}

/// channel u16, flags u8, dlc u8, id u32, frame length u32, bit count u8, fd flags u8,
/// valid bytes u8, pad[5], data[64].
fn fd_message(b: &[u8]) -> Option<HostFrame> {
    if b.len() < 20 {
        return None;
    }
    let flags = byte_at(b, 2);
    let fd_flags = byte_at(b, 13);
    let mut f = HostFrame {
        interface: interface_of_channel(u32::from(u16_at(b, 0))),
        rtr: flags & REMOTE_FLAG != 0,
        fd: fd_flags & FD_EDL != 0,
        brs: fd_flags & FD_BRS != 0,
        esi: fd_flags & FD_ESI != 0,
        direction: Some(direction_of(flags)),
        ..HostFrame::default()
    };
    id_fields(&mut f, u32_at(b, 4));
    if f.rtr {
        f.len = HostFrame::fd_len_of_dlc(byte_at(b, 3).min(15));
    } else {
        copy_data(
            &mut f,
            b.get(20..).unwrap_or_default(),
            usize::from(byte_at(b, 14)),
        );
    }
    Some(f)
}

/// channel u8, dlc u8, valid bytes u8, tx count u8, id u32, frame length u32, flags u32,
/// 4 × u32 bit timing, bit count u16, direction u8, ext data offset u8, crc u32, data.
fn fd_message_64(b: &[u8], obj_size: usize, header_size: usize) -> Option<HostFrame> {
    const FIXED: usize = 40;
    if b.len() < FIXED {
        return None;
    }
    let flags = u32_at(b, 12);
    let mut f = HostFrame {
        interface: interface_of_channel(u32::from(byte_at(b, 0))),
        rtr: flags & 0x0010 != 0,
        fd: flags & 0x1000 != 0,
        brs: flags & 0x2000 != 0,
        esi: flags & 0x4000 != 0,
        direction: Some(if byte_at(b, 34) != 0 {
            Direction::Tx
        } else {
            Direction::Rx
        }),
        ..HostFrame::default()
    };
    id_fields(&mut f, u32_at(b, 4));
    let valid = usize::from(byte_at(b, 2));
    if f.rtr {
        f.len = HostFrame::fd_len_of_dlc(byte_at(b, 1).min(15));
    } else {
        // Missing bytes read as zero, as CANoe does (python-can issue 1905).
        let ext = usize::from(byte_at(b, 35));
        let end = if ext > 0 { ext } else { obj_size };
        let field = end.saturating_sub(header_size + FIXED).min(valid);
        copy_data(
            &mut f,
            b.get(FIXED..FIXED + field).unwrap_or_default(),
            valid,
        );
    }
    Some(f)
}

/// The BLF writer; needs `Seek` to fill the header's size, count and end time last.
pub struct BlfWriter<W> {
    out: W,
    start_ns: Option<u64>,
    stop_ns: u64,
    /// Uncompressed objects of the container being filled.
    container: Vec<u8>,
    objects: u32,
    /// Bytes written after the header.
    file_size: u64,
    uncompressed_size: u64,
    compressed: Vec<u8>,
    header_written: bool,
}

impl<W: Write + Seek> BlfWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            start_ns: None,
            stop_ns: 0,
            container: Vec::with_capacity(CONTAINER_CAPACITY + 256),
            objects: 0,
            file_size: FILE_HEADER_SIZE as u64,
            uncompressed_size: FILE_HEADER_SIZE as u64,
            compressed: Vec::with_capacity(CONTAINER_CAPACITY / 2),
            header_written: false,
        }
    }

    fn header_bytes(&self) -> [u8; FILE_HEADER_SIZE] {
        let mut h = [0u8; FILE_HEADER_SIZE];
        h[..4].copy_from_slice(FILE_SIGNATURE);
        h[4..8].copy_from_slice(&(FILE_HEADER_SIZE as u32).to_le_bytes());
        // Application id 5 (python-can's), BL version 2.6.8.1.
        h[8..16].copy_from_slice(&[5, 0, 0, 0, 2, 6, 8, 1]);
        h[16..24].copy_from_slice(&self.file_size.to_le_bytes());
        h[24..32].copy_from_slice(&self.uncompressed_size.to_le_bytes());
        h[32..36].copy_from_slice(&self.objects.to_le_bytes());
        if let Some(start) = self.start_ns {
            h[40..56].copy_from_slice(&systemtime_bytes(start));
            h[56..72].copy_from_slice(&systemtime_bytes(self.stop_ns));
        }
        h
    }

    fn add_object(&mut self, kind: u32, time_ns: u64, body: &[u8]) -> io::Result<()> {
        let start = self.start_ns.unwrap_or(0);
        let size = (OBJ_BASE + OBJ_V1 + body.len()) as u32;
        let c = &mut self.container;
        c.extend_from_slice(OBJ_SIGNATURE);
        c.extend_from_slice(&((OBJ_BASE + OBJ_V1) as u16).to_le_bytes());
        c.extend_from_slice(&1u16.to_le_bytes());
        c.extend_from_slice(&size.to_le_bytes());
        c.extend_from_slice(&kind.to_le_bytes());
        c.extend_from_slice(&TIME_ONE_NANS.to_le_bytes());
        c.extend_from_slice(&[0; 4]);
        c.extend_from_slice(&time_ns.saturating_sub(start).to_le_bytes());
        c.extend_from_slice(body);
        c.extend(std::iter::repeat_n(0u8, size as usize % 4));
        self.objects += 1;
        self.stop_ns = self.stop_ns.max(time_ns);
        if self.container.len() >= CONTAINER_CAPACITY {
            self.flush_container()?;
        }
        Ok(())
    }

    fn flush_container(&mut self) -> io::Result<()> {
        if self.container.is_empty() {
            return Ok(());
        }
        let cut = self.container.len().min(CONTAINER_CAPACITY);
        self.compressed.clear();
        let mut z = ZlibEncoder::new(&mut self.compressed, Compression::fast());
        z.write_all(self.container.get(..cut).unwrap_or_default())?;
        z.finish()?;
        let size = (OBJ_BASE + CONTAINER_HEADER + self.compressed.len()) as u32;
        let mut head = [0u8; OBJ_BASE + CONTAINER_HEADER];
        head[..4].copy_from_slice(OBJ_SIGNATURE);
        head[4..6].copy_from_slice(&(OBJ_BASE as u16).to_le_bytes());
        head[6..8].copy_from_slice(&1u16.to_le_bytes());
        head[8..12].copy_from_slice(&size.to_le_bytes());
        head[12..16].copy_from_slice(&LOG_CONTAINER.to_le_bytes());
        head[16..18].copy_from_slice(&ZLIB_DEFLATE.to_le_bytes());
        head[24..28].copy_from_slice(&(cut as u32).to_le_bytes());
        self.out.write_all(&head)?;
        self.out.write_all(&self.compressed)?;
        let pad = size as usize % 4;
        self.out.write_all(&[0u8; 3][..pad])?;
        self.file_size += u64::from(size) + pad as u64;
        self.uncompressed_size += (OBJ_BASE + CONTAINER_HEADER + cut) as u64;
        // An object that crossed the capacity continues in the next container.
        self.container.drain(..cut);
        Ok(())
    }
}

impl<W: Write + Seek> FrameWriter for BlfWriter<W> {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written> {
        if !self.header_written {
            self.start_ns = Some(time_ns / 1_000_000 * 1_000_000);
            self.out.write_all(&self.header_bytes())?;
            self.header_written = true;
        }
        let channel = channel_of(frame).min(u32::from(u16::MAX)) as u16;
        let mut raw_id = frame.id;
        if frame.extended {
            raw_id |= CAN_MSG_EXT;
        }
        let mut flags = if frame.rtr { REMOTE_FLAG } else { 0 };
        if frame.direction == Some(Direction::Tx) {
            flags |= DIR_TX;
        }
        let mut body = [0u8; 84];
        let payload = frame.payload();
        if frame.error {
            body[..2].copy_from_slice(&channel.to_le_bytes());
            body[10] = frame.len.min(8);
            body[16..20].copy_from_slice(&raw_id.to_le_bytes());
            body[24..24 + payload.len().min(8)].copy_from_slice(&payload[..payload.len().min(8)]);
            self.add_object(CAN_ERROR_EXT, time_ns, &body[..32])?;
        } else if frame.fd {
            body[..2].copy_from_slice(&channel.to_le_bytes());
            body[2] = flags;
            body[3] = frame.dlc();
            body[4..8].copy_from_slice(&raw_id.to_le_bytes());
            body[13] =
                FD_EDL | if frame.brs { FD_BRS } else { 0 } | if frame.esi { FD_ESI } else { 0 };
            body[14] = payload.len() as u8;
            body[20..20 + payload.len()].copy_from_slice(payload);
            self.add_object(CAN_FD_MESSAGE, time_ns, &body[..84])?;
        } else {
            body[..2].copy_from_slice(&channel.to_le_bytes());
            body[2] = flags;
            body[3] = if frame.rtr { frame.len } else { frame.dlc() };
            body[4..8].copy_from_slice(&raw_id.to_le_bytes());
            body[8..8 + payload.len().min(8)].copy_from_slice(&payload[..payload.len().min(8)]);
            self.add_object(CAN_MESSAGE, time_ns, &body[..16])?;
        }
        Ok(Written::Frame)
    }

    fn finish(&mut self) -> io::Result<()> {
        if !self.header_written {
            self.out.write_all(&self.header_bytes())?;
            self.header_written = true;
        }
        while !self.container.is_empty() {
            self.flush_container()?;
        }
        self.out.seek(SeekFrom::Start(0))?;
        let header = self.header_bytes();
        self.out.write_all(&header)?;
        self.out.seek(SeekFrom::End(0))?;
        self.out.flush()
    }
}
