//! `mb-log`: the measurement-box log format, as a `no_std`, sans-io codec.
//!
//! The normative spec is `schemas/LOG_FORMAT.md`. A log file is a sequence of 512-byte blocks
//! (one SD sector each): header blocks (fixed header, calibration, config text) then data
//! blocks of records. Every block carries a magic, a sequence number, a file tag and a CRC-32,
//! so damage loses only the affected blocks and readers resynchronise on the next good one.
//!
//! * Writing (firmware): [`encode_header`] yields the header blocks, [`BlockWriter`] packs
//!   [`Record`]s into sealed blocks.
//! * Reading: [`decode_block`] verifies one block and iterates its records; [`LogReader`] is a
//!   streaming decoder fed arbitrary byte chunks that reports every problem as an [`Issue`]
//!   with its byte offset; [`read_all`] runs it over a slice. With feature `alloc`:
//!   [`decode_all`] and [`encode_file`].
//!
//! [`CanFrame`] is a classic CAN frame as logged: any 11- or 29-bit id, RTR/error flags, the
//! wire DLC and the [`Direction`]. It is also the frame the host's SocketCAN capture and replay
//! handle. (The bus codec's `scooter_bus::Frame` is one DBC message as the ECUs send it;
//! `mb_rides::HostFrame` adds CAN FD and the interface for the host tools.)
#![cfg_attr(not(test), no_std)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod block;
#[cfg(feature = "alloc")]
pub mod file;
pub mod header;
pub mod reader;
pub mod record;
pub mod writer;

pub use block::{
    decode_block, Block, BlockError, BlockErrorKind, BlockKind, BlockView, BLOCK_SIZE, CRC32,
    FORMAT_MAJOR, FORMAT_MINOR, PAYLOAD_CAPACITY,
};
#[cfg(feature = "alloc")]
pub use file::{decode_all, encode_file, DecodedFile, DecodedLog};
pub use header::{
    decode_fixed_header, Calibration, ConfigInfo, DeadTimePoint, DeadTimeTable, FileHeader,
    FirmwareVersion, HeaderError, RtcAnchor,
};
pub use reader::{read_all, Issue, IssueKind, LogReader, ReadEvent, ReaderStats};
pub use record::{
    rtc_source, type_code, BatteryVoltage, CanFrame, CrankTooth, Direction, Dropped, EncodeError,
    EngineSpeed, Event, EventCode, IgnitionEvent, ImuSample, InjectionPulse, Record, RecordError,
    RecordErrorKind, RecordKind, Records, RtcSync,
};
pub use writer::{encode_header, BlockWriter, HeaderBlocks};
