//! `mb-host export --parquet DIR`: rides analysed exactly as `mb-host report` analyses them
//! (mb-report's analysis, summary and tables), written into the fleet dataset.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use mb_report::analysis::Mode;
use mb_report::report::{self, AnalysisSettings, AnalyzedRide, RideSummary};
use mb_report::tables;
use mb_rides::{Outcome, SessionKey};

use crate::dataset::{file_safe, DatasetWriter, RidePlace, Table, Written, UNKNOWN};
use crate::error::Result;
use crate::samples::samples_frame;

/// What an export wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ExportSummary {
    /// Rides new to the dataset.
    pub added: usize,
    /// Rides already in it, replaced.
    pub replaced: usize,
    /// Rows written per table (rides, cycles, samples).
    pub rows: [usize; 3],
    /// Whether some input data was lost (damaged logs: every intact record is exported).
    pub data_lost: bool,
}

impl ExportSummary {
    pub fn outcome(&self) -> Outcome {
        if self.data_lost {
            Outcome::DataLost
        } else {
            Outcome::Complete
        }
    }
}

/// Analyses every ride of `inputs` (as `report` does) and writes it into the dataset at `dir`.
pub fn export_parquet(
    inputs: &[PathBuf],
    dir: &Path,
    settings: &AnalysisSettings,
) -> Result<ExportSummary> {
    let settings = AnalysisSettings {
        keep_series: true,
        ..settings.clone()
    };
    let rides = report::analyze_inputs(inputs, &settings)?;
    let summaries = report::build_report(&rides).rides;
    let mut writer = DatasetWriter::open(dir)?;
    let mut summary = ExportSummary::default();
    for (ride, ride_summary) in rides.iter().zip(&summaries) {
        let (place, written, rows) = write_ride(&mut writer, ride, ride_summary)?;
        debug_assert!(!place.ride_id.is_empty());
        match written {
            Written::Added => summary.added += 1,
            Written::Replaced => summary.replaced += 1,
        }
        for (total, n) in summary.rows.iter_mut().zip(rows) {
            *total += n;
        }
        summary.data_lost |= ride.acc.data_loss_issues > 0;
    }
    Ok(summary)
}

/// Where a ride goes in the dataset.
pub fn place_of(ride: &AnalyzedRide, summary: &RideSummary) -> RidePlace {
    let (box_id, ride_id) = match &ride.key {
        SessionKey::Box { device_id, session } => {
            let box_id = format!("{device_id:016x}");
            let ride_id = format!("{box_id}-s{session}");
            (box_id, ride_id)
        }
        SessionKey::Orphan { file } | SessionKey::Candump { file } => {
            (UNKNOWN.to_string(), format!("file-{}", file_safe(file)))
        }
    };
    RidePlace {
        box_id,
        ride_id,
        date: summary
            .start_utc
            .as_deref()
            .and_then(|t| t.get(..10))
            .unwrap_or(UNKNOWN)
            .to_string(),
        mode: summary.mode.map_or(UNKNOWN, Mode::name).to_string(),
    }
}

/// The three tables of one ride, identity columns first.
pub fn ride_tables(
    ride: &AnalyzedRide,
    summary: &RideSummary,
) -> Result<(RidePlace, [DataFrame; 3])> {
    let place = place_of(ride, summary);
    // The folder carries the ride's mode; its files carry it as `driving_mode`.
    let rides = tables::rides_frame(std::slice::from_ref(summary))?.drop("mode")?;
    let mut cycles = tables::cycles_frame(std::slice::from_ref(ride))?.drop("ride")?;
    cycles.rename("mode", "mode_at_cycle".into())?;
    let samples = samples_frame(&ride.series)?;
    let with_identity = |df: DataFrame| -> Result<DataFrame> {
        let mut columns = place.identity_columns(df.height());
        columns.extend(df.columns().iter().cloned());
        Ok(DataFrame::new_infer_height(columns)?)
    };
    Ok((
        place.clone(),
        [
            with_identity(rides)?,
            with_identity(cycles)?,
            with_identity(samples)?,
        ],
    ))
}

/// Writes one analysed ride's three tables; returns its place, whether it was new, and the
/// rows written per table.
pub fn write_ride(
    writer: &mut DatasetWriter,
    ride: &AnalyzedRide,
    summary: &RideSummary,
) -> Result<(RidePlace, Written, [usize; 3])> {
    let (place, frames) = ride_tables(ride, summary)?;
    let mut written = Written::Added;
    let mut rows = [0; 3];
    for ((table, mut df), n) in Table::ALL.into_iter().zip(frames).zip(&mut rows) {
        *n = df.height();
        if writer.write(table, &place, &mut df)? == Written::Replaced {
            written = Written::Replaced;
        }
    }
    Ok((place, written, rows))
}
