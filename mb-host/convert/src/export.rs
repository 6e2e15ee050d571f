//! `mb-host export --format FORMAT`: the CAN frames of any input, in log-time order, as a log
//! of another tool: can-utils candump (`canplayer`, SavvyCAN, python-can), Vector ASC and BLF
//! (CANalyzer/CANoe), PEAK TRC (PCAN-View) or SavvyCAN's GVRET CSV. The writers are
//! `mb_formats`'.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use mb_rides::mb_formats::writer::{FrameWriter, Written};
use mb_rides::mb_formats::Format;
use mb_rides::reorder::Merge;
use mb_rides::{discover, Issue, Outcome, Record, Rides};

use crate::convert::ConvertError;

#[derive(Debug, Clone, Default)]
pub struct ExportSummary {
    pub frames: u64,
    /// Frames the format cannot carry (remote or error frames in GVRET CSV), not written.
    pub skipped: u64,
    pub issues: Vec<Issue>,
}

impl ExportSummary {
    /// [`Outcome::DataLost`] when input data was lost, else [`Outcome::Complete`].
    pub fn outcome(&self) -> Outcome {
        Outcome::from_issues(&self.issues)
    }
}

/// Writes every CAN frame of the inputs, in log-time order, to `output` (`-` = stdout; every
/// format but BLF, which fills its header last and needs a file).
pub fn export<P: AsRef<Path>>(
    inputs: &[P],
    format: Format,
    output: &Path,
    on_issue: &mut dyn FnMut(&Issue),
) -> Result<ExportSummary, ConvertError> {
    let rides = discover(inputs)?;
    let output_error = |error| ConvertError::Output {
        path: output.to_path_buf(),
        error,
    };
    if output == Path::new("-") {
        let mut writer = format
            .stream_writer(BufWriter::new(io::stdout().lock()))
            .map_err(|e| output_error(io::Error::new(io::ErrorKind::InvalidInput, e)))?;
        return write_frames(&rides, writer.as_mut(), on_issue).map_err(output_error);
    }
    let file = File::create(output).map_err(output_error)?;
    let mut writer = format.writer(BufWriter::with_capacity(256 * 1024, file));
    write_frames(&rides, writer.as_mut(), on_issue).map_err(output_error)
}

/// [`export`] as a candump log.
pub fn export_candump<P: AsRef<Path>>(
    inputs: &[P],
    output: &Path,
    on_issue: &mut dyn FnMut(&Issue),
) -> Result<ExportSummary, ConvertError> {
    export(inputs, Format::Candump, output, on_issue)
}

/// Writes the frames of `rides` through `writer`, then finishes it.
pub fn write_frames(
    rides: &Rides,
    writer: &mut dyn FrameWriter,
    on_issue: &mut dyn FnMut(&Issue),
) -> io::Result<ExportSummary> {
    let mut summary = ExportSummary::default();
    let streams: Vec<_> = rides.sessions.iter().map(|s| s.records()).collect();
    for timed in Merge::new(streams) {
        match &timed.record {
            Record::Can(frame) => match writer.write_frame(timed.time_ns, frame)? {
                Written::Frame => summary.frames += 1,
                Written::Skipped(_) => summary.skipped += 1,
            },
            Record::Issue(issue) => {
                on_issue(issue);
                summary.issues.push((**issue).clone());
            }
            Record::Box(_) => {}
        }
    }
    writer.finish()?;
    Ok(summary)
}

/// Writes the frames of `rides` as candump lines.
pub fn write_candump(
    rides: &Rides,
    out: &mut impl Write,
    on_issue: &mut dyn FnMut(&Issue),
) -> io::Result<ExportSummary> {
    let mut writer = Format::Candump
        .stream_writer(out)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    write_frames(rides, writer.as_mut(), on_issue)
}
