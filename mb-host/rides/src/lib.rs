//! `mb-rides`: the one way the host tools load rides.
//!
//! ```no_run
//! let rides = mb_rides::discover(&["card.img", "more/logs/"]).unwrap();
//! for session in &rides.sessions {
//!     println!("{}: {} split(s)", session.name(), session.splits.len());
//!     // Semantic samples (velocity, throttle, injection, ...), in log-time order, streamed:
//!     for (time_ns, sample) in session.samples() {
//!         let _ = (time_ns, sample);
//!     }
//!     // Or the raw timed records (CAN frames, box records, issues):
//!     for timed in session.records() {
//!         let _ = timed.time_ns;
//!     }
//! }
//! ```
//!
//! - [`discover`]: any mix of files, folders and SD-card images; detection by content.
//! - [`Session`]: the splits of one recording (device id + session counter), ordered by
//!   split counter, merged into one timeline ([`Session::records`]).
//! - [`clock`]: absolute time from header RTC + monotonic clock, corrected by RTC syncs.
//! - [`reorder`]: log-time order with a bounded window; k-way merge across sessions.
//! - [`decode`]: DBC decoding through `scooter-bus`.
//! - [`semantic`]: velocity, throttle, ECU state, engine, injection, ignition, IMU, events.
//! - [`candump`]: can-utils log files, read and written; [`mb_formats`] has every other CAN
//!   log format (ASC, BLF, TRC, GVRET CSV), which [`discover`] recognises by content too.
//! - [`HostFrame`]: a CAN frame from any source (classic or FD, with its interface); box logs'
//!   [`mb_log::CanFrame`]s convert into it (`From`) and classic ones back (`TryFrom`).
//!   [`decode`] reads a host frame's id and payload as a DBC message (the bus codec's
//!   `scooter_bus::Frame` is what the ECUs encode). [`Direction`] is the log codec's own type.
//! - [`Mode`]: the driving mode; [`Outcome`]: complete, or completed with data lost.

pub mod boxlog;
pub mod calibration;
/// can-utils candump logs (`mb_formats::candump`, re-exported under its old path).
pub use mb_formats::candump;
pub mod card;
pub mod clock;
pub mod decode;
pub mod discover;
pub mod frame;
pub mod fuel;
pub mod issue;
pub mod mode;
pub mod outcome;
pub mod reorder;
pub mod semantic;
pub mod session;

pub use card::Location;
pub use discover::{discover, DiscoverError, Rides};
pub use frame::{Direction, HostFrame, Interface};
pub use issue::{Issue, IssueKind};
pub use mode::Mode;
pub use outcome::{ErrorChain, ExitStatus, Outcome};
pub use semantic::{Extractor, Sample};
pub use session::{Record, Session, SessionKey, Split, SplitKind, Timed};

pub use mb_formats;
/// Re-exported so users name the box's record and header types through one crate.
pub use mb_log;
pub use scooter_bus;
