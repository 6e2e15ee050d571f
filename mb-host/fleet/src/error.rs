//! Why an export or a fleet aggregation failed. Every variant names the file or folder it is
//! about; the underlying error is its `source()` (`mb-host` prints the chain).

use std::io;
use std::path::PathBuf;

/// An error of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Loading or analysing the rides failed (inputs, calibration, tables).
    #[error(transparent)]
    Report(#[from] mb_report::Error),
    /// A dataset folder or file could not be created, written, renamed or removed.
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// A dataset folder could not be listed.
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The folder given to `fleet` holds no `rides` table.
    #[error("{}: no fleet dataset here (no rides/box=*/date=*/mode=*/*.parquet; write one with `mb-host export --parquet`)", path.display())]
    NoDataset { path: PathBuf },
    /// A table could not be built, written or read.
    #[error("table{}", path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Table {
        /// The file or partition, when there is one.
        path: Option<PathBuf>,
        #[source]
        source: polars::error::PolarsError,
    },
    /// A partition's rides table was written with another schema version.
    #[error("{}: schema version {found}, this mb-host reads version {expected}", path.display())]
    SchemaVersion {
        path: PathBuf,
        found: i64,
        expected: i64,
    },
    /// JSON could not be written.
    #[error("writing JSON")]
    Json(#[source] serde_json::Error),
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
