//! The dataset's layout on disk: `DIR/<table>/box=<id>/date=<yyyy-mm-dd>/mode=<mode>/<ride>.parquet`
//! (Hive partitioning, which Spark, DataFusion, Ballista, DuckDB and polars discover by
//! themselves). One file per ride and table, named after the ride, so exporting a ride again
//! replaces its files and a new ride adds files: no engine ever sees a ride twice.
//!
//! The partition values are repeated inside the files under other names (`box_id`,
//! `ride_date`, `driving_mode`): engines that infer partition types (Spark reads `date=` as a
//! date, an all-digit box id as a number) then still agree, and a query never depends on how
//! an engine types the folder names. Spark refuses files whose columns repeat a partition name.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::{Error, Result};

/// The dataset's schema version, written into every row (`schema_version`) and checked by
/// `fleet`. Raise it when a column is renamed, removed or changes meaning.
pub const SCHEMA_VERSION: i64 = 1;

/// The three tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Table {
    /// One row per ride: every metric of `mb-host report`.
    Rides,
    /// One row per engine cycle (injection).
    Cycles,
    /// Vehicle signals resampled to [`crate::samples::SAMPLE_RATE_HZ`].
    Samples,
}

impl Table {
    pub const ALL: [Table; 3] = [Table::Rides, Table::Cycles, Table::Samples];

    /// The table's folder name.
    pub fn name(self) -> &'static str {
        match self {
            Table::Rides => "rides",
            Table::Cycles => "cycles",
            Table::Samples => "samples",
        }
    }
}

/// Where one ride goes: its partition and its file name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RidePlace {
    /// Box id, 16 hex digits (`unknown` for candump files and headerless logs).
    pub box_id: String,
    /// Ride id, unique in the dataset: `<box id>-s<session>`, or `file-<name>` for rides that
    /// are not a box session.
    pub ride_id: String,
    /// UTC date of the ride's start, `yyyy-mm-dd` (`unknown` without a clock).
    pub date: String,
    /// Driving mode name (`original`, `vc`, `unknown`).
    pub mode: String,
}

/// Value for rides without a box id or a UTC time.
pub const UNKNOWN: &str = "unknown";

impl RidePlace {
    /// `yyyy-mm` of [`RidePlace::date`] (or `unknown`).
    pub fn month(&self) -> String {
        if self.date == UNKNOWN {
            UNKNOWN.to_string()
        } else {
            self.date.chars().take(7).collect()
        }
    }

    /// `box=<id>/date=<date>/mode=<mode>`.
    pub fn partition(&self) -> PathBuf {
        PathBuf::from(format!("box={}", self.box_id))
            .join(format!("date={}", self.date))
            .join(format!("mode={}", self.mode))
    }

    fn file_name(&self) -> String {
        format!("{}.parquet", self.ride_id)
    }

    /// The identity columns every table starts with, `height` rows of them.
    pub fn identity_columns(&self, height: usize) -> Vec<Column> {
        let text = |name: &str, v: &str| Series::new(name.into(), vec![v; height]).into_column();
        vec![
            Series::new("schema_version".into(), vec![SCHEMA_VERSION; height]).into_column(),
            text("box_id", &self.box_id),
            text("ride_id", &self.ride_id),
            text("ride_date", &self.date),
            text("ride_month", &self.month()),
            text("driving_mode", &self.mode),
        ]
    }
}

/// Keeps only `[A-Za-z0-9._-]` (others become `_`): a ride id is a file name on every system.
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A dataset folder opened for writing: knows which ride files exist, so that a ride written
/// again replaces its old files even when it moves partition (e.g. its mode was unknown).
#[derive(Debug)]
pub struct DatasetWriter {
    root: PathBuf,
    /// (table, file name) -> existing files.
    existing: BTreeMap<(Table, String), Vec<PathBuf>>,
}

/// What writing one ride did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    /// The ride was not in the dataset.
    Added,
    /// The ride's old files were replaced.
    Replaced,
}

impl DatasetWriter {
    /// Opens (creates) the dataset folder and indexes the ride files already there.
    pub fn open(root: &Path) -> Result<DatasetWriter> {
        fs::create_dir_all(root).map_err(|source| Error::Write {
            path: root.to_path_buf(),
            source,
        })?;
        let mut existing: BTreeMap<(Table, String), Vec<PathBuf>> = BTreeMap::new();
        for table in Table::ALL {
            for file in partition_files(&root.join(table.name()))?
                .into_iter()
                .flat_map(|p| p.files)
            {
                if let Some(name) = file.file_name().and_then(|n| n.to_str()) {
                    existing
                        .entry((table, name.to_string()))
                        .or_default()
                        .push(file.clone());
                }
            }
        }
        Ok(DatasetWriter {
            root: root.to_path_buf(),
            existing,
        })
    }

    /// Writes one ride's table. The file appears complete or not at all (written beside it
    /// under a hidden name, then renamed), and the ride's old files elsewhere are removed.
    pub fn write(
        &mut self,
        table: Table,
        place: &RidePlace,
        df: &mut DataFrame,
    ) -> Result<Written> {
        let dir = self.root.join(table.name()).join(place.partition());
        fs::create_dir_all(&dir).map_err(|source| Error::Write {
            path: dir.clone(),
            source,
        })?;
        let target = dir.join(place.file_name());
        // Engines skip names that start with `.`: a half-written file is never read.
        let partial = dir.join(format!(".{}.partial", place.file_name()));
        let file = fs::File::create(&partial).map_err(|source| Error::Write {
            path: partial.clone(),
            source,
        })?;
        ParquetWriter::new(file)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(df)
            .map_err(|source| Error::Table {
                path: Some(partial.clone()),
                source,
            })?;
        fs::rename(&partial, &target).map_err(|source| Error::Write {
            path: target.clone(),
            source,
        })?;
        let old = self
            .existing
            .insert((table, place.file_name()), vec![target.clone()])
            .unwrap_or_default();
        for stale in old.iter().filter(|p| **p != target) {
            fs::remove_file(stale).map_err(|source| Error::Write {
                path: stale.clone(),
                source,
            })?;
        }
        Ok(if old.is_empty() {
            Written::Added
        } else {
            Written::Replaced
        })
    }
}

/// One leaf partition folder and its Parquet files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partition {
    /// `.../box=<id>/date=<date>/mode=<mode>`.
    pub dir: PathBuf,
    /// Its `*.parquet` files, sorted.
    pub files: Vec<PathBuf>,
}

/// Every leaf partition (`box=*/date=*/mode=*`) of one table folder with at least one Parquet
/// file, sorted. A missing table folder has none.
pub fn partition_files(table_dir: &Path) -> Result<Vec<Partition>> {
    let mut out = Vec::new();
    if !table_dir.is_dir() {
        return Ok(out);
    }
    for box_dir in sub_dirs(table_dir, "box=")? {
        for date_dir in sub_dirs(&box_dir, "date=")? {
            for mode_dir in sub_dirs(&date_dir, "mode=")? {
                let mut files: Vec<PathBuf> = read_dir(&mode_dir)?
                    .into_iter()
                    .filter(|p| {
                        p.is_file()
                            && p.extension().is_some_and(|e| e == "parquet")
                            && !p
                                .file_name()
                                .and_then(|n| n.to_str())
                                .is_some_and(|n| n.starts_with('.') || n.starts_with('_'))
                    })
                    .collect();
                files.sort();
                if !files.is_empty() {
                    out.push(Partition {
                        dir: mode_dir,
                        files,
                    });
                }
            }
        }
    }
    out.sort_by(|a, b| a.dir.cmp(&b.dir));
    Ok(out)
}

fn read_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = fs::read_dir(dir).map_err(|source| Error::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| Error::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        out.push(entry.path());
    }
    Ok(out)
}

fn sub_dirs(dir: &Path, prefix: &str) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = read_dir(dir)?
        .into_iter()
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(prefix))
        })
        .collect();
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn place(mode: &str) -> RidePlace {
        RidePlace {
            box_id: "00000000000000a1".into(),
            ride_id: "00000000000000a1-s7".into(),
            date: "2026-05-03".into(),
            mode: mode.into(),
        }
    }

    fn frame(x: f64) -> DataFrame {
        DataFrame::new_infer_height(vec![Column::new("x".into(), [x])]).unwrap()
    }

    #[test]
    fn a_ride_written_again_replaces_its_file_even_across_partitions() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = DatasetWriter::open(dir.path()).unwrap();
        assert_eq!(
            w.write(Table::Rides, &place("unknown"), &mut frame(1.0))
                .unwrap(),
            Written::Added
        );
        // A new writer (a later export) sees the file and moves the ride.
        let mut w = DatasetWriter::open(dir.path()).unwrap();
        assert_eq!(
            w.write(Table::Rides, &place("vc"), &mut frame(2.0))
                .unwrap(),
            Written::Replaced
        );
        let parts = partition_files(&dir.path().join("rides")).unwrap();
        assert_eq!(parts.len(), 1, "{parts:?}");
        assert!(parts[0]
            .dir
            .ends_with("box=00000000000000a1/date=2026-05-03/mode=vc"));
        assert_eq!(parts[0].files.len(), 1);
    }

    #[test]
    fn months_and_file_names() {
        assert_eq!(place("vc").month(), "2026-05");
        let unknown = RidePlace {
            date: UNKNOWN.into(),
            ..place("vc")
        };
        assert_eq!(unknown.month(), UNKNOWN);
        assert_eq!(file_safe("logs/ride 1.log"), "logs_ride_1.log");
    }
}
