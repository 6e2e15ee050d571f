//! SavvyCAN's native CSV ("GVRET" format), which SavvyCAN loads and saves:
//!
//! ```text
//! Time Stamp,ID,Extended,Dir,Bus,LEN,D1,D2,D3,D4,D5,D6,D7,D8
//! 1700000000123456,00000123,false,Rx,0,3,01,02,03
//! ```
//!
//! Time stamps are microseconds; this crate writes them since the Unix epoch (UTC), so the
//! absolute time survives. The format has no remote, error or CAN FD flags: such frames are
//! not written ([`Written::Skipped`]); payloads longer than 8 bytes are written and read with
//! as many data columns as bytes.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::{self, Write};

use crate::frame::{Direction, HostFrame};
use crate::reader::{Line, LineParser};
use crate::writer::{FrameWriter, Written};

const HEADER: &str = "Time Stamp,ID,Extended,Dir,Bus,LEN,D1,D2,D3,D4,D5,D6,D7,D8";

pub fn looks_like_gvret(head: &str) -> bool {
    head.trim_start().starts_with("Time Stamp,ID,Extended")
}

#[derive(Debug, Default)]
pub(crate) struct GvretParser;

fn row(line: &str) -> Result<(u64, HostFrame), Cow<'static, str>> {
    let mut cells = line.split(',').map(str::trim);
    let mut next = |what: &'static str| cells.next().ok_or(what);
    let time_us: u64 = next("missing time stamp")?
        .parse()
        .map_err(|_| "bad time stamp")?;
    let id = u32::from_str_radix(next("missing id")?, 16).map_err(|_| "bad id")?;
    let extended = match next("missing Extended")?.to_ascii_lowercase().as_str() {
        "true" | "1" => true,
        "false" | "0" => false,
        _ => return Err("Extended is neither true nor false".into()),
    };
    let direction = match next("missing Dir")? {
        d if d.eq_ignore_ascii_case("rx") => Some(Direction::Rx),
        d if d.eq_ignore_ascii_case("tx") => Some(Direction::Tx),
        _ => None,
    };
    let bus: u32 = next("missing Bus")?.parse().map_err(|_| "bad bus")?;
    let len: usize = next("missing LEN")?.parse().map_err(|_| "bad LEN")?;
    if len > 64 || id > if extended { 0x1FFF_FFFF } else { 0x7FF } {
        return Err("LEN or id out of range".into());
    }
    let mut frame = HostFrame {
        id,
        extended,
        direction,
        len: len as u8,
        fd: len > 8,
        interface: crate::Interface::new(&format!("can{bus}")).unwrap_or_default(),
        ..HostFrame::default()
    };
    for slot in frame.data.iter_mut().take(len) {
        let cell = next("fewer data bytes than LEN")?;
        *slot = u8::from_str_radix(cell, 16).map_err(|_| "bad data byte")?;
    }
    let time_ns = time_us.checked_mul(1000).ok_or("time stamp out of range")?;
    Ok((time_ns, frame))
}

impl LineParser for GvretParser {
    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim();
        if line.is_empty() || line.starts_with("Time Stamp") {
            return Line::Skip;
        }
        match row(line) {
            Ok((t, f)) => Line::Frame(t, f),
            Err(reason) => Line::Bad(reason),
        }
    }
}

pub struct GvretWriter<W> {
    out: W,
    header_written: bool,
    line: String,
}

impl<W: Write> GvretWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            header_written: false,
            line: String::with_capacity(128),
        }
    }

    fn header(&mut self) -> io::Result<()> {
        if !self.header_written {
            self.header_written = true;
            writeln!(self.out, "{HEADER}")?;
        }
        Ok(())
    }
}

/// SavvyCAN numbers buses from 0: `can0` is bus 0.
fn bus_of(frame: &HostFrame) -> u32 {
    crate::writer::channel_of(frame).saturating_sub(1)
}

impl<W: Write> FrameWriter for GvretWriter<W> {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written> {
        self.header()?;
        if frame.error {
            return Ok(Written::Skipped("GVRET CSV has no error frames"));
        }
        if frame.rtr {
            return Ok(Written::Skipped("GVRET CSV has no remote frames"));
        }
        let line = &mut self.line;
        line.clear();
        let dir = match frame.direction {
            Some(Direction::Tx) => "Tx",
            _ => "Rx",
        };
        let _ = write!(
            line,
            "{},{:08X},{},{dir},{},{}",
            time_ns / 1000,
            frame.id,
            frame.extended,
            bus_of(frame),
            frame.len
        );
        for b in frame.payload() {
            let _ = write!(line, ",{b:02X}");
        }
        line.push('\n');
        self.out.write_all(line.as_bytes())?;
        Ok(Written::Frame)
    }

    fn finish(&mut self) -> io::Result<()> {
        self.header()?;
        self.out.flush()
    }
}
