//! `mb-formats`: the CAN log formats other tools write and read, as sans-io readers (feed
//! bytes, take events, finish) and streaming writers, and their detection by content.
//!
//! | format | read | write | carries |
//! |---|---|---|---|
//! | [`Format::Candump`] (can-utils) | yes | yes | UTC µs, interface, FD/BRS/ESI, remote, error, direction (`-x`) |
//! | [`Format::Asc`] (Vector ASCII) | yes | yes | start date (ms) + µs offsets, channel, FD/BRS/ESI, remote, error frames, direction |
//! | [`Format::Blf`] (Vector binary) | yes | yes | start (ms) + ns offsets, channel, FD/BRS/ESI, remote, error frames, direction |
//! | [`Format::Trc`] (PEAK 1.0 to 2.1) | yes | 2.1 | start + µs offsets, bus, FD/BRS/ESI, remote, error frames, direction |
//! | [`Format::Gvret`] (SavvyCAN CSV) | yes | yes | UTC µs, bus, direction, up to 64 bytes (no FD flags, remote or error frames) |
//!
//! ```
//! use mb_formats::{Event, Format, Reader};
//! let mut reader = Reader::new(Format::Candump);
//! reader.feed(b"(1700000000.000100) can0 123#0102\n");
//! reader.finish();
//! let Some(Event::Frame(f)) = reader.next_event() else { panic!() };
//! assert_eq!((f.time_ns, f.frame.id), (1_700_000_000_000_100_000, 0x123));
//! ```

pub mod asc;
pub mod blf;
pub mod candump;
pub mod frame;
pub mod gvret;
mod lines;
mod reader;
mod time;
pub mod trc;
pub mod writer;

pub use frame::{Direction, HostFrame, Interface};
pub use reader::{Event, FileReader, Issue, Reader, TimedFrame};
pub use writer::{FrameWriter, WriteError};

/// A CAN log format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Format {
    Candump,
    Asc,
    Blf,
    Trc,
    Gvret,
}

impl Format {
    pub const ALL: [Format; 5] = [
        Format::Candump,
        Format::Asc,
        Format::Blf,
        Format::Trc,
        Format::Gvret,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Format::Candump => "candump",
            Format::Asc => "Vector ASC",
            Format::Blf => "Vector BLF",
            Format::Trc => "PEAK TRC",
            Format::Gvret => "GVRET CSV",
        }
    }

    /// Recognises a CAN log from its first bytes (a few KiB), never from its name.
    pub fn detect(head: &[u8]) -> Option<Format> {
        if head.starts_with(blf::FILE_SIGNATURE) {
            return Some(Format::Blf);
        }
        let text = lines::text_prefix(head)?;
        if gvret::looks_like_gvret(text) {
            Some(Format::Gvret)
        } else if trc::looks_like_trc(text) {
            Some(Format::Trc)
        } else if asc::looks_like_asc(text) {
            Some(Format::Asc)
        } else if candump::looks_like_candump(head) {
            Some(Format::Candump)
        } else {
            None
        }
    }

    /// UTC start of the log from its first bytes: the header's start time, else the first
    /// frame's time found in `head`.
    pub fn start_ns(self, head: &[u8]) -> Option<u64> {
        if self == Format::Blf {
            return blf::header_start_ns(head);
        }
        let mut reader = Reader::new(self);
        reader.feed(head);
        while let Some(event) = reader.next_event() {
            if let Event::Frame(f) = event {
                return Some(f.time_ns);
            }
        }
        None
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
