//! Streaming writers: frames in log-time order in, the format's bytes out.

use std::io::{self, Seek, Write};

use crate::frame::HostFrame;
use crate::{asc, blf, candump, gvret, trc, Format};

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error(transparent)]
    Io(#[from] io::Error),
    /// BLF writes its header (file size, object count, end time) last: a file, not a pipe.
    #[error("{0} needs a seekable output file (not stdout)")]
    NeedsSeekableOutput(Format),
}

/// Did a frame go into the output?
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    Frame,
    /// The format has no way to carry this frame (e.g. a remote frame in GVRET CSV).
    Skipped(&'static str),
}

/// A writer of one format. Frames come in log-time order; a frame earlier than the first is
/// written at the start time (offsets cannot be negative).
pub trait FrameWriter {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written>;
    /// Writes what the format keeps for the end (trailer, header fields) and flushes.
    fn finish(&mut self) -> io::Result<()>;
}

impl Format {
    /// A writer into a file (or anything seekable).
    pub fn writer<'a, W: Write + Seek + 'a>(self, out: W) -> Box<dyn FrameWriter + 'a> {
        match self {
            Format::Blf => Box::new(blf::BlfWriter::new(out)),
            Format::Candump => Box::new(CandumpWriter::new(out)),
            Format::Asc => Box::new(asc::AscWriter::new(out)),
            Format::Trc => Box::new(trc::TrcWriter::new(out)),
            Format::Gvret => Box::new(gvret::GvretWriter::new(out)),
        }
    }

    /// A writer into a stream (stdout, a pipe); every format but BLF.
    pub fn stream_writer<'a, W: Write + 'a>(
        self,
        out: W,
    ) -> Result<Box<dyn FrameWriter + 'a>, WriteError> {
        Ok(match self {
            Format::Candump => Box::new(CandumpWriter::new(out)),
            Format::Asc => Box::new(asc::AscWriter::new(out)),
            Format::Trc => Box::new(trc::TrcWriter::new(out)),
            Format::Gvret => Box::new(gvret::GvretWriter::new(out)),
            Format::Blf => return Err(WriteError::NeedsSeekableOutput(self)),
        })
    }
}

struct CandumpWriter<W> {
    out: W,
    line: String,
}

impl<W: Write> CandumpWriter<W> {
    fn new(out: W) -> Self {
        Self {
            out,
            line: String::with_capacity(160),
        }
    }
}

impl<W: Write> FrameWriter for CandumpWriter<W> {
    fn write_frame(&mut self, time_ns: u64, frame: &HostFrame) -> io::Result<Written> {
        self.line.clear();
        candump::format_line(&mut self.line, time_ns, frame);
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        Ok(Written::Frame)
    }

    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// `canN` / `vcanN` / any name ending in a number N: channel N + 1 (ASC, BLF and TRC count
/// from 1); other names: channel 1.
pub(crate) fn channel_of(frame: &HostFrame) -> u32 {
    let name = frame.interface.as_str();
    let digits = name.len() - name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    name.get(name.len() - digits..)
        .and_then(|d| d.parse::<u32>().ok())
        .map_or(1, |n| n.saturating_add(1))
}

/// The interface name of a 1-based channel number: `can{N-1}`.
pub(crate) fn interface_of_channel(channel: u32) -> crate::Interface {
    crate::Interface::new(&format!("can{}", channel.saturating_sub(1))).unwrap_or_default()
}
