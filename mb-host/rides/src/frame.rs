//! The host's CAN frame: defined in `mb-formats` (which reads and writes every CAN log format)
//! and re-exported here so the rides API names it in one place.

pub use mb_formats::frame::*;
