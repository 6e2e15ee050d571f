//! Why `report`, `compare` or `lifecycle` failed. Every variant names the file, ride or
//! argument it is about; the underlying error is its `source()` (`mb-host` prints the chain).

use std::io;
use std::path::PathBuf;

use mb_rides::calibration::CalibrationError;
use mb_rides::DiscoverError;

/// An error of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An input is missing, unreadable or not a log.
    #[error(transparent)]
    Discover(#[from] DiscoverError),
    /// The calibration file, or a value given for it, is invalid.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// A ride's log header holds calibration values out of range.
    #[error("ride {name} ({file})")]
    Ride {
        name: String,
        file: String,
        #[source]
        source: Box<CalibrationError>,
    },
    /// The inputs hold no session.
    #[error("no rides found in the inputs")]
    NoRides,
    /// No ride has velocity or injection data.
    #[error("no ride in the inputs has velocity or injection data ({rides} ride(s), all empty)")]
    NoData { rides: usize },
    /// The inputs of one argument (`--original`, `--vc`) failed.
    #[error("{arg}")]
    Argument {
        arg: &'static str,
        #[source]
        source: Box<Error>,
    },
    /// A file or folder could not be created or written.
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// A table could not be built or written.
    #[error("table{}", path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Table {
        /// The file, when writing one.
        path: Option<PathBuf>,
        #[source]
        source: polars::error::PolarsError,
    },
    /// A plot could not be drawn (plotters' error, as text: its errors are not `Send`).
    #[error("plot: {0}")]
    Plot(String),
    /// JSON could not be written (to stdout or a file).
    #[error("writing JSON{}", path.as_ref().map(|p| format!(" to {}", p.display())).unwrap_or_default())]
    Json {
        path: Option<PathBuf>,
        #[source]
        source: serde_json::Error,
    },
    /// Writing to stdout failed.
    #[error("writing to stdout")]
    Stdout(#[source] io::Error),
}

impl From<polars::error::PolarsError> for Error {
    fn from(source: polars::error::PolarsError) -> Self {
        Error::Table { path: None, source }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
