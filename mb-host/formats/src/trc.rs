//! PEAK-System trace files (`.trc`, PCAN-View, PCAN-Explorer), versions 1.0 to 2.1:
//!
//! ```text
//! ;$FILEVERSION=2.1
//! ;$STARTTIME=43008.920986006946        days since 1899-12-30 (UTC)
//! ;$COLUMNS=N,O,T,B,I,d,R,L,D
//!       1      2501.000 DT 2      00C8 Tx -  8    09 08 07 06 05 04 03 02
//!       2      2502.125 FB 1  18FF0001 Rx -  9    00 11 22 33 44 55 66 77 88 99 AA BB
//! ```
//!
//! 1.x lines are `N) offset_ms [bus] Rx|Tx id [-] dlc data|RTR` (1.0: no direction, no
//! start time). 2.x types: `DT` data, `RR` remote, `FD` / `FB` (BRS) / `FE` (BRS+ESI) / `BI`
//! (ESI) CAN FD, `ER` error frame; status and event lines are skipped. An id of more than 4 hex
//! digits is a 29-bit id, as PEAK's tools and python-can read it.
//!
//! [`TrcWriter`] writes 2.1 with a start time on a multiple of 864 ms (exactly 0.00001 days,
//! so the header's decimal day count is exact) and microsecond offsets.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::{self, Write};

use crate::frame::{Direction, HostFrame};
use crate::reader::{Line, LineParser};
use crate::time::{parse_decimal_ns, NS_PER_DAY};
use crate::writer::{channel_of, interface_of_channel, FrameWriter, Written};

/// Days from 1899-12-30 (the OLE automation date's zero) to 1970-01-01.
const OLE_EPOCH_DAYS: u64 = 25_569;
/// The writer's start-time grid: 0.00001 days.
const START_GRID_NS: u64 = 864_000_000;
const NS_PER_MS: u64 = 1_000_000;

/// True if the first line is a TRC header line (`;$FILEVERSION`, or 1.0's `;####` banner
/// followed by PEAK's column description).
pub fn looks_like_trc(head: &str) -> bool {
    let mut lines = head.lines().map(str::trim).filter(|l| !l.is_empty());
    match lines.next() {
        Some(first) if first.starts_with(";$FILEVERSION") => true,
        Some(first) if first.starts_with(";###") => head.contains("PCAN") || head.contains("PEAK"),
        _ => false,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Version {
    V1_0,
    V1_1,
    V1_2,
    V1_3,
    V2,
}

/// Column positions of a 2.x file.
#[derive(Debug, Default, Clone)]
struct Columns {
    offset: Option<usize>,
    kind: Option<usize>,
    bus: Option<usize>,
    id: Option<usize>,
    direction: Option<usize>,
    len: Option<usize>,
    dlc: Option<usize>,
    data: Option<usize>,
}

#[derive(Debug)]
pub(crate) struct TrcParser {
    version: Version,
    start_ns: u64,
    columns: Columns,
}

impl Default for TrcParser {
    fn default() -> Self {
        Self {
            version: Version::V1_0,
            start_ns: 0,
            columns: Columns::default(),
        }
    }
}

fn parse_start(days: &str) -> Option<u64> {
    parse_decimal_ns(days.trim(), NS_PER_DAY)?.checked_sub(OLE_EPOCH_DAYS * NS_PER_DAY)
}

impl TrcParser {
    fn header(&mut self, line: &str) {
        if let Some(v) = line.strip_prefix(";$FILEVERSION=") {
            self.version = match v.trim() {
                "1.1" => Version::V1_1,
                "1.2" => Version::V1_2,
                "1.3" => Version::V1_3,
                "2.0" | "2.1" => Version::V2,
                _ => Version::V1_0,
            };
        } else if let Some(days) = line.strip_prefix(";$STARTTIME=") {
            self.start_ns = parse_start(days).unwrap_or(0);
        } else if let Some(cols) = line.strip_prefix(";$COLUMNS=") {
            let names: Vec<&str> = cols.trim().split(',').collect();
            let at = |n: &str| names.iter().position(|c| *c == n);
            self.columns = Columns {
                offset: at("O"),
                kind: at("T"),
                bus: at("B"),
                id: at("I"),
                direction: at("d"),
                len: at("l"),
                dlc: at("L"),
                data: at("D"),
            };
        }
    }

    fn offset_ns(word: &str) -> Result<u64, Cow<'static, str>> {
        parse_decimal_ns(word, NS_PER_MS).ok_or_else(|| "bad time offset".into())
    }

    /// 1.x: `N) offset [bus] [type] id [-] dlc data|RTR`.
    fn v1(&self, words: &[&str]) -> Result<Option<(u64, HostFrame)>, Cow<'static, str>> {
        let (offset, bus, dir, id, dlc, data) = match (self.version, words) {
            (Version::V1_0, [_, o, id, dlc, data @ ..]) => (o, None, None, id, dlc, data),
            (Version::V1_1, [_, o, t, id, dlc, data @ ..]) => (o, None, Some(t), id, dlc, data),
            (Version::V1_2, [_, o, b, t, id, dlc, data @ ..]) => {
                (o, Some(b), Some(t), id, dlc, data)
            }
            (Version::V1_3, [_, o, b, t, id, _, dlc, data @ ..]) => {
                (o, Some(b), Some(t), id, dlc, data)
            }
            _ => return Err("too few columns".into()),
        };
        let direction = match dir.copied() {
            None => None,
            Some("Rx") => Some(Direction::Rx),
            Some("Tx") => Some(Direction::Tx),
            // Warng, Error, Overrun, ...: bus events, not frames.
            Some(_) => return Ok(None),
        };
        if *id == "FFFFFFFF" {
            return Ok(None);
        }
        let mut frame = frame_with_id(id)?;
        frame.direction = direction;
        if let Some(b) = bus {
            frame.interface = interface_of_channel(b.parse().map_err(|_| "bad bus number")?);
        }
        let dlc: u8 = dlc.parse().map_err(|_| "bad DLC")?;
        if dlc > 8 {
            return Err("DLC above 8".into());
        }
        if data.first() == Some(&"RTR") {
            frame.rtr = true;
            frame.len = dlc;
        } else {
            fill(
                &mut frame,
                data.get(..usize::from(dlc))
                    .ok_or("fewer data bytes than the DLC")?,
            )?;
        }
        let time = self.start_ns.saturating_add(Self::offset_ns(offset)?);
        Ok(Some((time, frame)))
    }

    fn v2(&self, words: &[&str]) -> Result<Option<(u64, HostFrame)>, Cow<'static, str>> {
        let c = &self.columns;
        let col = |i: Option<usize>| i.and_then(|i| words.get(i).copied());
        let kind = col(c.kind).ok_or("missing type column")?;
        let (fd, brs, esi) = match kind {
            "DT" | "RR" | "ER" => (false, false, false),
            "FD" => (true, false, false),
            "FB" => (true, true, false),
            "FE" => (true, true, true),
            "BI" => (true, false, true),
            // ST status, EC error counter, EV event, ...
            _ => return Ok(None),
        };
        let id = col(c.id).ok_or("missing id column")?;
        let mut frame = if kind == "ER" {
            // An error frame's id column holds its error class bits (or `-`).
            let class = if id == "-" {
                Ok(0)
            } else {
                u32::from_str_radix(id, 16)
            };
            HostFrame {
                id: class.map_err(|_| "bad error frame id")? & 0x1FFF_FFFF,
                error: true,
                ..HostFrame::default()
            }
        } else {
            frame_with_id(id)?
        };
        frame.fd = fd;
        frame.brs = brs;
        frame.esi = esi;
        frame.rtr = kind == "RR";
        if let Some(b) = col(c.bus) {
            frame.interface = interface_of_channel(b.parse().map_err(|_| "bad bus number")?);
        }
        frame.direction = match col(c.direction) {
            Some("Rx") => Some(Direction::Rx),
            Some("Tx") => Some(Direction::Tx),
            _ => None,
        };
        let len = match (col(c.len), col(c.dlc)) {
            (Some(l), _) => l.parse::<u8>().map_err(|_| "bad length")?,
            (None, Some(d)) => {
                let dlc = d.parse::<u8>().map_err(|_| "bad DLC")?;
                if dlc > 15 {
                    return Err("DLC above 15".into());
                }
                if fd {
                    HostFrame::fd_len_of_dlc(dlc)
                } else {
                    dlc.min(8)
                }
            }
            (None, None) => return Err("no length or DLC column".into()),
        };
        if len > 64 {
            return Err("length above 64".into());
        }
        if frame.rtr {
            frame.len = len;
        } else {
            let data = c.data.and_then(|i| words.get(i..)).unwrap_or_default();
            fill(
                &mut frame,
                data.get(..usize::from(len))
                    .ok_or("fewer data bytes than the length")?,
            )?;
        }
        if let (Some(d), false, false) = (col(c.dlc), fd, frame.rtr) {
            if let Ok(raw @ 9..=15) = d.parse::<u8>() {
                frame.raw_dlc = Some(raw);
            }
        }
        let offset = col(c.offset).ok_or("missing time offset")?;
        let time = self.start_ns.saturating_add(Self::offset_ns(offset)?);
        Ok(Some((time, frame)))
    }
}

fn frame_with_id(word: &str) -> Result<HostFrame, Cow<'static, str>> {
    let id = u32::from_str_radix(word, 16).map_err(|_| "bad CAN id")?;
    let extended = word.len() > 4;
    if id > if extended { 0x1FFF_FFFF } else { 0x7FF } {
        return Err("CAN id out of range".into());
    }
    Ok(HostFrame {
        id,
        extended,
        ..HostFrame::default()
    })
}

fn fill(frame: &mut HostFrame, bytes: &[&str]) -> Result<(), Cow<'static, str>> {
    for (slot, word) in frame.data.iter_mut().zip(bytes) {
        *slot = u8::from_str_radix(word, 16).map_err(|_| "bad data byte")?;
    }
    frame.len = bytes.len() as u8;
    Ok(())
}

impl LineParser for TrcParser {
    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim();
        if line.is_empty() {
            return Line::Skip;
        }
        if line.starts_with(';') {
            self.header(line);
            return Line::Skip;
        }
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let parsed = if self.version == Version::V2 {
            self.v2(&words)
        } else {
            self.v1(&words)
        };
        match parsed {
            Ok(Some((time, frame))) => Line::Frame(time, frame),
            Ok(None) => Line::Skip,
            Err(reason) => Line::Bad(reason),
        }
    }
}

/// Writes TRC 2.1 (columns `N,O,T,B,I,d,R,L,D`).
pub struct TrcWriter<W> {
    out: W,
    start_ns: Option<u64>,
    number: u64,
    line: String,
}

impl<W: Write> TrcWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            start_ns: None,
            number: 0,
            line: String::with_capacity(256),
        }
    }

    fn header(&mut self, start_ns: u64) -> io::Result<()> {
        let grid = start_ns / START_GRID_NS + OLE_EPOCH_DAYS * 100_000;
        write!(
            self.out,
            ";$FILEVERSION=2.1\r\n;$STARTTIME={}.{:05}\r\n;$COLUMNS=N,O,T,B,I,d,R,L,D\r\n;\r\n\
             ;   Written by mb-host\r\n\
             ;   Message   Time    Type    ID     Rx/Tx\r\n\
             ;   Number    Offset  |  Bus  [hex]  |  Reserved\r\n\
             ;   |         [ms]    |  |    |      |  |  Data Length Code\r\n\
             ;   |         |       |  |    |      |  |  |    Data [hex] ...\r\n\
             ;---+-- ------+------ +- +- --+----- +- +- +--- +- -- -- -- -- -- -- --\r\n",
            grid / 100_000,
            grid % 100_000
        )
    }
}

impl<W: Write> FrameWriter for TrcWriter<W> {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written> {
        let start = match self.start_ns {
            Some(s) => s,
            None => {
                let s = time_ns / START_GRID_NS * START_GRID_NS;
                self.header(s)?;
                self.start_ns = Some(s);
                s
            }
        };
        self.number += 1;
        let rel_us = time_ns.saturating_sub(start) / 1000;
        let kind = match (frame.error, frame.rtr, frame.fd, frame.brs, frame.esi) {
            (true, ..) => "ER",
            (_, true, ..) => "RR",
            (_, _, false, ..) => "DT",
            (_, _, true, false, false) => "FD",
            (_, _, true, true, false) => "FB",
            (_, _, true, true, true) => "FE",
            (_, _, true, false, true) => "BI",
        };
        let line = &mut self.line;
        line.clear();
        let id_width = if frame.extended { 8 } else { 4 };
        let dir = match frame.direction {
            Some(Direction::Tx) => "Tx",
            _ => "Rx",
        };
        let dlc = if frame.rtr && !frame.fd {
            frame.len
        } else {
            frame.dlc()
        };
        let _ = write!(
            line,
            "{:>7} {:>9}.{:03} {kind} {:>2} {:>8} {dir} -  {dlc:<4}",
            self.number,
            rel_us / 1000,
            rel_us % 1000,
            channel_of(frame),
            format!("{:0id_width$X}", frame.id),
        );
        for b in frame.payload() {
            let _ = write!(line, " {b:02X}");
        }
        line.push_str("\r\n");
        self.out.write_all(line.as_bytes())?;
        Ok(Written::Frame)
    }

    fn finish(&mut self) -> io::Result<()> {
        if self.start_ns.is_none() {
            self.header(0)?;
        }
        self.out.flush()
    }
}
