//! One sans-io reader for every format: [`Reader::feed`] byte chunks of any size, drain
//! [`Reader::next_event`] until it returns `None`, repeat; [`Reader::finish`] at the end of the
//! input, then drain once more. [`FileReader`] drives it from any `std::io::Read`.

use std::borrow::Cow;
use std::io::Read;

use crate::frame::HostFrame;
use crate::lines::LineBuffer;
use crate::{asc, blf, candump, gvret, trc, Format};

/// A frame and its absolute time.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedFrame {
    /// Byte offset in the file of the line or object holding the frame.
    pub offset: u64,
    /// UTC nanoseconds since the Unix epoch (formats without a start date: since the
    /// measurement start).
    pub time_ns: u64,
    pub frame: HostFrame,
}

/// Something in the input that is not a readable frame; reading goes on after it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}byte {offset}: {reason}", line.map(|l| format!("line {l}, ")).unwrap_or_default())]
pub struct Issue {
    pub offset: u64,
    /// 1-based line number (text formats).
    pub line: Option<u64>,
    pub reason: Cow<'static, str>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Frame(TimedFrame),
    Issue(Issue),
}

/// What a text format's parser makes of one line.
pub(crate) enum Line {
    Frame(u64, HostFrame),
    /// Header, comment, status or another event that is not a CAN frame.
    Skip,
    Bad(Cow<'static, str>),
}

pub(crate) trait LineParser {
    fn parse(&mut self, line: &str) -> Line;
}

struct CandumpLines;

impl LineParser for CandumpLines {
    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            return Line::Skip;
        }
        match candump::parse_line(line) {
            Ok(r) => Line::Frame(r.time_ns, r.frame),
            Err(reason) => Line::Bad(reason.into()),
        }
    }
}

struct TextReader {
    lines: LineBuffer,
    parser: Box<dyn LineParser + Send>,
}

impl TextReader {
    fn next_event(&mut self) -> Option<Event> {
        loop {
            let raw = self.lines.next_line()?;
            let (offset, line) = (raw.offset, Some(raw.number));
            if raw.too_long {
                let reason = "line longer than 64 KiB".into();
                return Some(Event::Issue(Issue {
                    offset,
                    line,
                    reason,
                }));
            }
            let Ok(text) = std::str::from_utf8(raw.bytes) else {
                let reason = "line is not text".into();
                return Some(Event::Issue(Issue {
                    offset,
                    line,
                    reason,
                }));
            };
            match self.parser.parse(text) {
                Line::Frame(time_ns, frame) => {
                    return Some(Event::Frame(TimedFrame {
                        offset,
                        time_ns,
                        frame,
                    }))
                }
                Line::Skip => continue,
                Line::Bad(reason) => {
                    return Some(Event::Issue(Issue {
                        offset,
                        line,
                        reason,
                    }))
                }
            }
        }
    }
}

enum Inner {
    Text(TextReader),
    Blf(Box<blf::BlfReader>),
}

/// The sans-io reader of one format.
pub struct Reader {
    inner: Inner,
}

impl Reader {
    pub fn new(format: Format) -> Self {
        let text = |parser: Box<dyn LineParser + Send>| {
            Inner::Text(TextReader {
                lines: LineBuffer::default(),
                parser,
            })
        };
        let inner = match format {
            Format::Candump => text(Box::new(CandumpLines)),
            Format::Asc => text(Box::<asc::AscParser>::default()),
            Format::Trc => text(Box::<trc::TrcParser>::default()),
            Format::Gvret => text(Box::new(gvret::GvretParser)),
            Format::Blf => Inner::Blf(Box::default()),
        };
        Self { inner }
    }

    pub fn feed(&mut self, bytes: &[u8]) {
        match &mut self.inner {
            Inner::Text(t) => t.lines.feed(bytes),
            Inner::Blf(b) => b.feed(bytes),
        }
    }

    /// The input has ended: the next events include the unterminated rest, or say where the
    /// input was cut.
    pub fn finish(&mut self) {
        match &mut self.inner {
            Inner::Text(t) => t.lines.finish(),
            Inner::Blf(b) => b.finish(),
        }
    }

    /// The next frame or issue, or `None` when more input is needed (after
    /// [`finish`](Self::finish): when the input is exhausted).
    pub fn next_event(&mut self) -> Option<Event> {
        match &mut self.inner {
            Inner::Text(t) => t.next_event(),
            Inner::Blf(b) => b.next_event(),
        }
    }
}

/// Reads a whole input through a [`Reader`], 64 KiB at a time; a read error is the last event.
pub struct FileReader<R> {
    input: R,
    reader: Reader,
    chunk: Vec<u8>,
    offset: u64,
    done: bool,
}

impl<R: Read> FileReader<R> {
    pub fn new(format: Format, input: R) -> Self {
        Self {
            input,
            reader: Reader::new(format),
            chunk: vec![0; 64 * 1024],
            offset: 0,
            done: false,
        }
    }
}

impl<R: Read> Iterator for FileReader<R> {
    type Item = Event;

    fn next(&mut self) -> Option<Event> {
        loop {
            if let Some(event) = self.reader.next_event() {
                return Some(event);
            }
            if self.done {
                return None;
            }
            match self.input.read(&mut self.chunk) {
                Ok(0) => {
                    self.done = true;
                    self.reader.finish();
                }
                Ok(n) => {
                    self.offset += n as u64;
                    self.reader.feed(self.chunk.get(..n).unwrap_or_default());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.done = true;
                    self.reader.finish();
                    return Some(Event::Issue(Issue {
                        offset: self.offset,
                        line: None,
                        reason: format!("read error: {e}").into(),
                    }));
                }
            }
        }
    }
}
