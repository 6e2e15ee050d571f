//! can-utils `candump` log files (`candump -l` / `candump -L`; both write the same line format):
//!
//! ```text
//! (1700000000.123456) can0 123#DEADBEEF          classic CAN, 11-bit id
//! (1700000000.123456) can0 12345678#00           29-bit id (8 hex digits)
//! (1700000000.123456) can0 123#R                 remote frame (optionally `#R3`: length 3)
//! (1700000000.123456) can0 20000080#0000000000000000   error frame (CAN_ERR_FLAG in the id)
//! (1700000000.123456) can0 123##1DEADBEEF        CAN FD: `##`, one flags nibble, data
//! (1700000000.123456) can0 123#1122334455667788_E  classic CAN with raw DLC 9..15
//! (1700000000.123456) can0 123#DEAD T            optional direction (`candump -x`)
//! ```
//!
//! Parsing is line by line from any `BufRead`, so a file of any size is streamed.

use std::fmt::Write as _;
use std::io::BufRead;

use crate::frame::{Direction, HostFrame, Interface};

/// CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_ERR_FLAG from linux/can.h.
const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
const CAN_SFF_MASK: u32 = 0x0000_07FF;
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
/// CANFD_BRS, CANFD_ESI flag bits of the FD flags nibble.
const CANFD_BRS: u8 = 0x01;
const CANFD_ESI: u8 = 0x02;

/// One parsed candump line: wall-clock time and frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CandumpRecord {
    /// Byte offset of the line in the file (0 from [`parse_line`]).
    pub offset: u64,
    /// Nanoseconds since the Unix epoch (UTC), from the `(sec.usec)` stamp.
    pub time_ns: u64,
    pub frame: HostFrame,
}

/// Why a line did not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line} (byte {offset}): {reason}")]
pub struct CandumpError {
    /// 1-based line number.
    pub line: u64,
    /// Byte offset of the line's start in the file.
    pub offset: u64,
    pub reason: &'static str,
}

/// True if `head` (the first bytes of a file) looks like a candump log: the first non-empty line
/// parses.
pub fn looks_like_candump(head: &[u8]) -> bool {
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        // The head may cut a multi-byte char; candump logs are ASCII anyway.
        Err(e) => match std::str::from_utf8(head.get(..e.valid_up_to()).unwrap_or_default()) {
            Ok(t) => t,
            Err(_) => return false,
        },
    };
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    match lines.next() {
        Some(first) => parse_line(first).is_ok(),
        None => false,
    }
}

/// Parses one candump log line (without the newline).
pub fn parse_line(line: &str) -> Result<CandumpRecord, &'static str> {
    let line = line.trim();
    let rest = line.strip_prefix('(').ok_or("missing '(' timestamp")?;
    let (stamp, rest) = rest.split_once(')').ok_or("missing ')' after timestamp")?;
    let time_ns = parse_stamp(stamp)?;
    let mut fields = rest.split_ascii_whitespace();
    let interface = fields.next().ok_or("missing interface name")?;
    let frame_text = fields.next().ok_or("missing frame")?;
    let direction = match fields.next() {
        None => None,
        Some("R") => Some(Direction::Rx),
        Some("T") => Some(Direction::Tx),
        Some(_) => return Err("unexpected text after frame"),
    };
    if fields.next().is_some() {
        return Err("unexpected text after frame");
    }
    let mut frame = parse_frame(frame_text)?;
    frame.interface = Interface::new(interface).ok_or("interface name longer than 15 bytes")?;
    frame.direction = direction;
    Ok(CandumpRecord {
        offset: 0,
        time_ns,
        frame,
    })
}

fn parse_stamp(stamp: &str) -> Result<u64, &'static str> {
    let (sec, frac) = stamp.split_once('.').unwrap_or((stamp, ""));
    if sec.is_empty() || !sec.bytes().all(|b| b.is_ascii_digit()) {
        return Err("bad timestamp seconds");
    }
    if frac.len() > 9 || !frac.bytes().all(|b| b.is_ascii_digit()) {
        return Err("bad timestamp fraction");
    }
    let sec: u64 = sec.parse().map_err(|_| "bad timestamp seconds")?;
    let mut frac_ns: u64 = if frac.is_empty() {
        0
    } else {
        frac.parse().map_err(|_| "bad timestamp fraction")?
    };
    for _ in frac.len()..9 {
        frac_ns *= 10;
    }
    sec.checked_mul(1_000_000_000)
        .and_then(|ns| ns.checked_add(frac_ns))
        .ok_or("timestamp out of range")
}

fn hex_nibble(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// Parses `ID#DATA`, `ID#R[len]`, `ID##FDATA` as can-utils' `parse_canframe` does.
pub fn parse_frame(text: &str) -> Result<HostFrame, &'static str> {
    let (id_text, body) = text.split_once('#').ok_or("missing '#' in frame")?;
    let raw_id = u32::from_str_radix(id_text, 16).map_err(|_| "bad CAN id")?;
    let mut frame = HostFrame::default();
    match id_text.len() {
        3 => {
            if raw_id > CAN_SFF_MASK {
                return Err("11-bit CAN id above 0x7FF");
            }
            frame.id = raw_id;
        }
        8 => {
            if raw_id & CAN_ERR_FLAG != 0 {
                frame.error = true;
                frame.id = raw_id & CAN_ERR_MASK;
            } else {
                frame.extended = true;
                frame.id = raw_id & CAN_EFF_MASK;
            }
        }
        _ => return Err("CAN id must have 3 or 8 hex digits"),
    }

    let (fd, data_text) = match body.strip_prefix('#') {
        Some(fd_body) => {
            if fd_body.starts_with('#') {
                return Err("CAN XL frames are not supported");
            }
            let flags = fd_body
                .bytes()
                .next()
                .and_then(hex_nibble)
                .ok_or("missing CAN FD flags nibble")?;
            frame.fd = true;
            frame.brs = flags & CANFD_BRS != 0;
            frame.esi = flags & CANFD_ESI != 0;
            (true, fd_body.get(1..).unwrap_or(""))
        }
        None => (false, body),
    };

    if !fd {
        if let Some(rtr) = data_text.strip_prefix(['R', 'r']) {
            frame.rtr = true;
            let len = match rtr.as_bytes() {
                [] => 0,
                [d] if (b'0'..=b'8').contains(d) => d - b'0',
                [d, b'_', rest @ ..] if (b'0'..=b'8').contains(d) => {
                    let raw = parse_len8_dlc(rest)?;
                    frame.raw_dlc = Some(raw);
                    d - b'0'
                }
                _ => return Err("bad remote frame length"),
            };
            frame.len = len;
            return Ok(frame);
        }
    }

    let (hex, len8_dlc) = match (fd, data_text.split_once('_')) {
        (false, Some((hex, dlc))) => (hex, Some(parse_len8_dlc(dlc.as_bytes())?)),
        _ => (data_text, None),
    };
    let max_len = if fd { 64 } else { 8 };
    let mut len = 0usize;
    let mut bytes = hex.bytes().filter(|&b| b != b'.');
    while let Some(hi) = bytes.next() {
        let lo = bytes.next().ok_or("odd number of data hex digits")?;
        let value = hex_nibble(hi)
            .zip(hex_nibble(lo))
            .map(|(h, l)| h << 4 | l)
            .ok_or("bad data hex digit")?;
        let slot = frame
            .data
            .get_mut(len)
            .filter(|_| len < max_len)
            .ok_or("too many data bytes")?;
        *slot = value;
        len += 1;
    }
    if fd && !HostFrame::is_valid_fd_len(len) {
        return Err("CAN FD payload length is not a valid DLC length");
    }
    frame.len = len as u8;
    if let Some(raw) = len8_dlc {
        if len != 8 {
            return Err("raw DLC suffix needs 8 data bytes");
        }
        frame.raw_dlc = Some(raw);
    }
    Ok(frame)
}

fn parse_len8_dlc(text: &[u8]) -> Result<u8, &'static str> {
    match text {
        [d] => match hex_nibble(*d) {
            Some(v @ 9..=15) => Ok(v),
            _ => Err("raw DLC suffix must be 9..F"),
        },
        _ => Err("raw DLC suffix must be one hex digit"),
    }
}

/// Formats one frame as a candump log line (no trailing newline), as `candump -L` writes it.
pub fn format_line(out: &mut String, time_ns: u64, frame: &HostFrame) {
    let sec = time_ns / 1_000_000_000;
    let usec = (time_ns % 1_000_000_000) / 1_000;
    let _ = write!(out, "({sec:010}.{usec:06}) {} ", frame.interface_or("can0"));
    if frame.error {
        let _ = write!(out, "{:08X}#", frame.id | CAN_ERR_FLAG);
    } else if frame.extended {
        let _ = write!(out, "{:08X}#", frame.id & CAN_EFF_MASK);
    } else {
        let _ = write!(out, "{:03X}#", frame.id & CAN_SFF_MASK);
    }
    if frame.fd {
        let flags = (frame.brs as u8 * CANFD_BRS) | (frame.esi as u8 * CANFD_ESI);
        let _ = write!(out, "#{flags:X}");
    } else if frame.rtr {
        out.push('R');
        if frame.len > 0 {
            let _ = write!(out, "{}", frame.len);
        }
        if let Some(raw) = frame.raw_dlc {
            let _ = write!(out, "_{raw:X}");
        }
        return;
    }
    for b in frame.payload() {
        let _ = write!(out, "{b:02X}");
    }
    if let (false, Some(raw)) = (frame.fd, frame.raw_dlc) {
        let _ = write!(out, "_{raw:X}");
    }
}

/// Keeps the RTR flag out of callers that only want the linux `can_id` word.
pub fn linux_can_id(frame: &HostFrame) -> u32 {
    let mut id = frame.id;
    if frame.extended {
        id |= CAN_EFF_FLAG;
    }
    if frame.rtr {
        id |= CAN_RTR_FLAG;
    }
    if frame.error {
        id |= CAN_ERR_FLAG;
    }
    id
}

/// Streams records from a candump log. Blank lines and `#` comments are skipped; a line that
/// does not parse is reported (with line number and byte offset) and skipped.
pub struct CandumpReader<R> {
    input: R,
    raw: Vec<u8>,
    line_no: u64,
    offset: u64,
}

impl<R: BufRead> CandumpReader<R> {
    pub fn new(input: R) -> Self {
        Self {
            input,
            raw: Vec::with_capacity(128),
            line_no: 0,
            offset: 0,
        }
    }

    /// Byte offset of the next unread line.
    pub fn offset(&self) -> u64 {
        self.offset
    }
}

impl<R: BufRead> Iterator for CandumpReader<R> {
    type Item = Result<CandumpRecord, CandumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            self.raw.clear();
            let start = self.offset;
            let n = match self.input.read_until(b'\n', &mut self.raw) {
                Ok(0) => return None,
                Ok(n) => n,
                Err(_) => {
                    return Some(Err(CandumpError {
                        line: self.line_no + 1,
                        offset: start,
                        reason: "read error",
                    }))
                }
            };
            self.offset += n as u64;
            self.line_no += 1;
            let Ok(text) = std::str::from_utf8(&self.raw) else {
                return Some(Err(CandumpError {
                    line: self.line_no,
                    offset: start,
                    reason: "line is not text",
                }));
            };
            let text = text.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            return Some(
                parse_line(text)
                    .map(|mut r| {
                        r.offset = start;
                        r
                    })
                    .map_err(|reason| CandumpError {
                        line: self.line_no,
                        offset: start,
                        reason,
                    }),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_shapes() {
        let r = parse_line("(1700000000.123456) can0 123#DEADBEEF").unwrap();
        assert_eq!(r.time_ns, 1_700_000_000_123_456_000);
        assert_eq!(r.frame.id, 0x123);
        assert!(!r.frame.extended);
        assert_eq!(r.frame.payload(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        assert_eq!(r.frame.interface_or("x"), "can0");

        let r = parse_line("(1.5) vcan1 1ABCDEF0#01").unwrap();
        assert_eq!(r.time_ns, 1_500_000_000);
        assert!(r.frame.extended);
        assert_eq!(r.frame.id, 0x1ABC_DEF0);

        let r = parse_line("(1.000001) can0 7FF#R").unwrap();
        assert!(r.frame.rtr && r.frame.len == 0);
        let r = parse_line("(1.000001) can0 7FF#R3").unwrap();
        assert!(r.frame.rtr && r.frame.len == 3);

        let r = parse_line("(1.000001) can0 20000080#0000000000000000").unwrap();
        assert!(r.frame.error && !r.frame.extended);
        assert_eq!(r.frame.id, 0x80);
        assert_eq!(r.frame.len, 8);

        let r = parse_line("(1.000001) can0 123##311223344556677889900AABB").unwrap();
        assert!(r.frame.fd && r.frame.brs && r.frame.esi);
        assert_eq!(r.frame.len, 12);

        let r = parse_line("(1.000001) can0 123#").unwrap();
        assert_eq!(r.frame.len, 0);

        let r = parse_line("(1.000001) can0 123#1122334455667788_E T").unwrap();
        assert_eq!(r.frame.raw_dlc, Some(0xE));
        assert_eq!(r.frame.direction, Some(Direction::Tx));
    }

    #[test]
    fn rejects_malformed_lines() {
        for bad in [
            "",
            "1.0 can0 123#00",
            "(1.0) can0 1234#00",
            "(1.0) can0 800#00",
            "(1.0) can0 123#0",
            "(1.0) can0 123#001122334455667788",
            "(1.0) can0 123##0112233445566778899",
            "(1.0) can0 123#GG",
            "(x.0) can0 123#00",
            "(1.0) can0",
            "(1.0) can0 123#00 Q",
        ] {
            assert!(parse_line(bad).is_err(), "{bad:?} parsed");
        }
    }

    #[test]
    fn format_round_trips() {
        for line in [
            "(1700000000.123456) can0 123#DEADBEEF",
            "(0000000001.000001) vcan0 1ABCDEF0#01",
            "(0000000001.000001) can0 7FF#R",
            "(0000000001.000001) can0 7FF#R3",
            "(0000000001.000001) can0 20000080#0000000000000000",
            "(0000000001.000001) can0 123##311223344556677889900AABB",
            "(0000000001.000001) can0 123#",
            "(0000000001.000001) can0 123#1122334455667788_E",
        ] {
            let r = parse_line(line).unwrap();
            let mut out = String::new();
            format_line(&mut out, r.time_ns, &r.frame);
            assert_eq!(parse_line(&out).unwrap(), r, "{line} -> {out}");
        }
    }

    #[test]
    fn reader_reports_bad_lines_with_offsets() {
        let text = "(1.0) can0 123#00\ngarbage\n\n(2.0) can0 124#01\n";
        let items: Vec<_> = CandumpReader::new(text.as_bytes()).collect();
        assert_eq!(items.len(), 3);
        assert!(items[0].is_ok());
        let err = items[1].clone().unwrap_err();
        assert_eq!((err.line, err.offset), (2, 18));
        assert_eq!(items[2].as_ref().unwrap().frame.id, 0x124);
    }

    #[test]
    fn sniffs_candump_content() {
        assert!(looks_like_candump(b"\n(1.0) can0 123#00\n(2.0) can0 12"));
        assert!(!looks_like_candump(b"hello world\n"));
        assert!(!looks_like_candump(&[0u8; 64]));
    }
}
