//! Vector ASCII logs (`.asc`, CANalyzer/CANoe), as python-can's `ASCReader`/`ASCWriter` and
//! Vector's own files have them:
//!
//! ```text
//! date Sat Sep 30 15:06:13.191 2017
//! base hex  timestamps absolute
//! internal events logged
//! Begin Triggerblock Sat Sep 30 15:06:13.191 2017
//!    0.000000 Start of measurement
//!    2.501000 1 ErrorFrame
//!    2.510001 2 100 Tx r 4
//!    3.098426 1  18EBFF00x       Rx d 8 01 A0 0F A6 60 3B D1 40
//!   30.005021 CANFD   1 Rx        300      1 0 8  8 11 C2 03 04 05 06 07 08 ...
//! End TriggerBlock
//! ```
//!
//! Times are seconds since the measurement start given by the `date` (or `Begin Triggerblock`)
//! line; that date has milliseconds and no time zone. This crate writes it in UTC and reads it
//! as UTC. Statistics, chip status, J1939 transport and other events are skipped.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::{self, Write};

use crate::frame::{Direction, HostFrame};
use crate::reader::{Line, LineParser};
use crate::time::{parse_decimal_ns, Civil, MONTHS, NS_PER_SEC, WEEKDAYS};
use crate::writer::{channel_of, interface_of_channel, FrameWriter, Written};

/// True if the first lines are an ASC header (`date`, `base`, `Begin Triggerblock`).
pub fn looks_like_asc(head: &str) -> bool {
    head.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("//"))
        .take(4)
        .any(|l| {
            let lower = l.get(..18).unwrap_or(l).to_ascii_lowercase();
            lower.starts_with("date ")
                || lower.starts_with("base hex")
                || lower.starts_with("base dec")
                || lower.starts_with("begin triggerblock")
        })
}

#[derive(Debug)]
pub(crate) struct AscParser {
    /// Measurement start (UTC ns); 0 until a date line says.
    start_ns: u64,
    radix: u32,
}

impl Default for AscParser {
    fn default() -> Self {
        Self {
            start_ns: 0,
            radix: 16,
        }
    }
}

/// `Sat Sep 30 15:06:13.191 2017`, `Sat Sep 30 03:06:13.191 PM 2017` (German day and month
/// names too, as CANoe writes them on a German system).
pub(crate) fn parse_date(text: &str) -> Option<u64> {
    let words: Vec<&str> = text.split_ascii_whitespace().collect();
    let (month, day, clock, meridiem, year) = match words.as_slice() {
        [_, m, d, t, ampm, y] => (*m, *d, *t, Some(*ampm), *y),
        [_, m, d, t, y] => (*m, *d, *t, None, *y),
        _ => return None,
    };
    let month = month_number(month)?;
    let mut parts = clock.split(':');
    let mut hour: u32 = parts.next()?.parse().ok()?;
    let minute: u32 = parts.next()?.parse().ok()?;
    let seconds = parse_decimal_ns(parts.next()?, NS_PER_SEC)?;
    match meridiem.map(str::to_ascii_uppercase).as_deref() {
        None => {}
        Some("AM") if hour == 12 => hour = 0,
        Some("AM") => {}
        Some("PM") if hour < 12 => hour += 12,
        Some("PM") => {}
        Some(_) => return None,
    }
    Civil {
        year: year.parse().ok()?,
        month,
        day: day.parse().ok()?,
        hour,
        minute,
        second: (seconds / NS_PER_SEC) as u32,
        nanos: (seconds % NS_PER_SEC) as u32,
        weekday: 0,
    }
    .to_unix_ns()
}

fn month_number(name: &str) -> Option<u32> {
    const GERMAN: [(&str, u32); 5] = [("Mär", 3), ("Mrz", 3), ("Mai", 5), ("Okt", 10), ("Dez", 12)];
    MONTHS
        .iter()
        .position(|m| m.eq_ignore_ascii_case(name))
        .map(|i| i as u32 + 1)
        .or_else(|| GERMAN.iter().find(|(m, _)| *m == name).map(|(_, n)| *n))
}

fn direction(word: &str) -> Option<Direction> {
    if word.eq_ignore_ascii_case("rx") {
        Some(Direction::Rx)
    } else if word.eq_ignore_ascii_case("tx") {
        Some(Direction::Tx)
    } else {
        None
    }
}

impl AscParser {
    fn header(&mut self, line: &str) -> bool {
        let lower = line.get(..20).unwrap_or(line).to_ascii_lowercase();
        if let Some(rest) = lower
            .strip_prefix("date ")
            .map(|_| line.get(5..).unwrap_or(""))
        {
            if let Some(ns) = parse_date(rest) {
                self.start_ns = ns;
            }
            true
        } else if lower.starts_with("begin triggerblock") {
            if let Some(ns) = line.get(18..).and_then(parse_date) {
                self.start_ns = ns;
            }
            true
        } else if lower.starts_with("base ") {
            self.radix = if lower.starts_with("base dec") {
                10
            } else {
                16
            };
            true
        } else {
            false
        }
    }

    fn id(&self, word: &str) -> Result<(u32, bool), Cow<'static, str>> {
        let (digits, extended) = match word.strip_suffix(['x', 'X']) {
            Some(d) => (d, true),
            None => (word, false),
        };
        let id = u32::from_str_radix(digits, self.radix).map_err(|_| "bad CAN id")?;
        let max = if extended { 0x1FFF_FFFF } else { 0x7FF };
        if id > max {
            return Err("CAN id out of range".into());
        }
        Ok((id, extended))
    }

    fn byte(&self, word: &str) -> Result<u8, Cow<'static, str>> {
        u8::from_str_radix(word, self.radix).map_err(|_| "bad data byte".into())
    }

    fn data(
        &self,
        frame: &mut HostFrame,
        words: &[&str],
        len: usize,
    ) -> Result<(), Cow<'static, str>> {
        let bytes = words
            .get(..len)
            .ok_or("fewer data bytes than the length says")?;
        for (slot, word) in frame.data.iter_mut().zip(bytes) {
            *slot = self.byte(word)?;
        }
        frame.len = len as u8;
        Ok(())
    }

    /// `<ch> <id> <Rx|Tx> d <dlc> <bytes...>`, `<ch> <id> <dir> r [dlc]`, `<ch> ErrorFrame`.
    fn classic(
        &self,
        channel: u32,
        words: &[&str],
    ) -> Result<Option<HostFrame>, Cow<'static, str>> {
        let mut frame = HostFrame {
            interface: interface_of_channel(channel),
            ..HostFrame::default()
        };
        match words {
            [w, ..] if w.eq_ignore_ascii_case("errorframe") => {
                frame.error = true;
                return Ok(Some(frame));
            }
            [id, dir, kind, rest @ ..] => {
                let Some(dir) = direction(dir) else {
                    // Statistics, J1939 transport, chip status: not frames.
                    return Ok(None);
                };
                (frame.id, frame.extended) = self.id(id)?;
                frame.direction = Some(dir);
                if kind.eq_ignore_ascii_case("r") {
                    frame.rtr = true;
                    if let Some(dlc) = rest
                        .first()
                        .filter(|w| w.bytes().all(|b| b.is_ascii_digit()))
                    {
                        frame.len = self.byte(dlc)?.min(8);
                    }
                } else if kind.eq_ignore_ascii_case("d") {
                    // A classic frame has at most 8 bytes whatever the DLC says (CANoe and
                    // python-can read `d 40` as 8 bytes too).
                    let dlc = self.byte(rest.first().ok_or("missing DLC")?)?;
                    self.data(
                        &mut frame,
                        rest.get(1..).unwrap_or_default(),
                        usize::from(dlc.min(8)),
                    )?;
                    if (9..=15).contains(&dlc) {
                        frame.raw_dlc = Some(dlc);
                    }
                } else {
                    return Ok(None);
                }
            }
            _ => return Ok(None),
        }
        Ok(Some(frame))
    }

    /// `CANFD <ch> <dir> <id> [name] <brs> <esi> <dlc> <len> <bytes...> <timing fields...>`.
    fn fd(&self, words: &[&str]) -> Result<Option<HostFrame>, Cow<'static, str>> {
        let [channel, dir, rest @ ..] = words else {
            return Err("short CANFD line".into());
        };
        let channel: u32 = channel.parse().map_err(|_| "bad CANFD channel")?;
        let dir = direction(dir).ok_or("CANFD direction is neither Rx nor Tx")?;
        let mut frame = HostFrame {
            interface: interface_of_channel(channel),
            direction: Some(dir),
            fd: true,
            ..HostFrame::default()
        };
        if rest
            .first()
            .is_some_and(|w| w.eq_ignore_ascii_case("errorframe"))
        {
            frame.error = true;
            return Ok(Some(frame));
        }
        let [id, name_or_brs, rest @ ..] = rest else {
            return Err("short CANFD line".into());
        };
        (frame.id, frame.extended) = self.id(id)?;
        // The symbolic name column is optional (only when the database named the message).
        let rest = if name_or_brs.bytes().all(|b| b.is_ascii_digit()) {
            words
                .get(words.len() - rest.len() - 1..)
                .unwrap_or_default()
        } else {
            rest
        };
        let [brs, esi, dlc, len, data @ ..] = rest else {
            return Err("short CANFD line".into());
        };
        frame.brs = *brs == "1";
        frame.esi = *esi == "1";
        let dlc = u8::from_str_radix(dlc, self.radix).map_err(|_| "bad CANFD DLC")?;
        let len: usize = len.parse().map_err(|_| "bad CANFD data length")?;
        if dlc > 15 || len > 64 {
            return Err("CANFD DLC or length out of range".into());
        }
        if len == 0 && dlc > 0 {
            frame.rtr = true;
            frame.len = HostFrame::fd_len_of_dlc(dlc);
        } else {
            self.data(&mut frame, data, len)?;
        }
        Ok(Some(frame))
    }
}

impl LineParser for AscParser {
    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim();
        if line.is_empty() || line.starts_with("//") || self.header(line) {
            return Line::Skip;
        }
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let [stamp, channel, rest @ ..] = words.as_slice() else {
            return Line::Skip;
        };
        let Some(offset_ns) = parse_decimal_ns(stamp, NS_PER_SEC) else {
            // `End TriggerBlock`, `internal events logged`, ...
            return Line::Skip;
        };
        let frame = if channel.eq_ignore_ascii_case("canfd") {
            self.fd(rest)
        } else if let Ok(channel) = channel.parse::<u32>() {
            self.classic(channel, rest)
        } else {
            // `CAN 1 Status:...`, `Start of measurement`.
            Ok(None)
        };
        match frame {
            Ok(Some(frame)) => Line::Frame(self.start_ns.saturating_add(offset_ns), frame),
            Ok(None) => Line::Skip,
            Err(reason) => Line::Bad(reason),
        }
    }
}

/// `Sat Sep 30 15:06:13.191 2017` (UTC, milliseconds).
fn format_date(out: &mut String, ns: u64) {
    let c = Civil::from_unix_ns(ns);
    let _ = write!(
        out,
        "{} {} {:02} {:02}:{:02}:{:02}.{:03} {}",
        WEEKDAYS.get(c.weekday as usize).unwrap_or(&"Sun"),
        MONTHS.get(c.month as usize - 1).unwrap_or(&"Jan"),
        c.day,
        c.hour,
        c.minute,
        c.second,
        c.nanos / 1_000_000,
        c.year
    );
}

/// Writes the layout python-can's `ASCWriter` writes (CANoe reads it), with the start date in
/// UTC at the first frame's millisecond and microsecond offsets.
pub struct AscWriter<W> {
    out: W,
    start_ns: Option<u64>,
    line: String,
}

impl<W: Write> AscWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            start_ns: None,
            line: String::with_capacity(256),
        }
    }

    fn header(&mut self, start_ns: u64) -> io::Result<()> {
        let mut date = String::new();
        format_date(&mut date, start_ns);
        write!(
            self.out,
            "date {date}\nbase hex  timestamps absolute\ninternal events logged\n\
             Begin Triggerblock {date}\n   0.000000 Start of measurement\n"
        )
    }
}

impl<W: Write> FrameWriter for AscWriter<W> {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written> {
        let start = match self.start_ns {
            Some(s) => s,
            None => {
                let s = time_ns / 1_000_000 * 1_000_000;
                self.header(s)?;
                self.start_ns = Some(s);
                s
            }
        };
        let rel = time_ns.saturating_sub(start);
        let line = &mut self.line;
        line.clear();
        let _ = write!(
            line,
            "{:>4}.{:06} ",
            rel / NS_PER_SEC,
            rel % NS_PER_SEC / 1000
        );
        let channel = channel_of(frame);
        let dir = match frame.direction {
            Some(Direction::Tx) => "Tx",
            _ => "Rx",
        };
        let mut id = String::with_capacity(10);
        let _ = write!(
            id,
            "{:X}{}",
            frame.id,
            if frame.extended { "x" } else { "" }
        );
        if frame.error {
            let _ = write!(line, "{channel}  ErrorFrame");
        } else if frame.fd {
            let (len, data_len) = if frame.rtr {
                (frame.dlc(), 0)
            } else {
                (frame.dlc(), frame.len)
            };
            let _ = write!(
                line,
                "CANFD {channel:>3} {dir:<4} {id:>8}  {:>32} {} {} {len:x} {data_len:>2}",
                "", frame.brs as u8, frame.esi as u8
            );
            for b in frame.payload() {
                let _ = write!(line, " {b:02X}");
            }
            let flags = (1u32 << 12) | (u32::from(frame.brs) << 13) | (u32::from(frame.esi) << 14);
            let _ = write!(
                line,
                " {:>8} {:>4} {flags:>8X} {:>8} {:>8} {:>8} {:>8} {:>8}",
                0, 0, 0, 0, 0, 0, 0
            );
        } else if frame.rtr {
            let _ = write!(line, "{channel}  {id:<15} {dir:<4} r {:x}", frame.len);
        } else {
            let _ = write!(line, "{channel}  {id:<15} {dir:<4} d {:x}", frame.dlc());
            for b in frame.payload() {
                let _ = write!(line, " {b:02X}");
            }
        }
        line.push('\n');
        self.out.write_all(line.as_bytes())?;
        Ok(Written::Frame)
    }

    fn finish(&mut self) -> io::Result<()> {
        if self.start_ns.is_none() {
            self.header(0)?;
        }
        self.out.write_all(b"End TriggerBlock\n")?;
        self.out.flush()
    }
}
