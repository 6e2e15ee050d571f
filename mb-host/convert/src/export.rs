//! `mb-host export --candump`: the CAN frames of any input as a can-utils `candump -L` log
//! (readable by `canplayer`, SavvyCAN, python-can's `CanutilsLogReader`).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use mb_rides::reorder::Merge;
use mb_rides::{discover, Issue, Outcome, Record, Rides};

use crate::convert::ConvertError;

#[derive(Debug, Clone, Default)]
pub struct ExportSummary {
    pub frames: u64,
    pub issues: Vec<Issue>,
}

impl ExportSummary {
    /// [`Outcome::DataLost`] when input data was lost, else [`Outcome::Complete`].
    pub fn outcome(&self) -> Outcome {
        Outcome::from_issues(&self.issues)
    }
}

/// Writes every CAN frame of the inputs, in log-time order, to `output` (`-` = stdout).
pub fn export_candump<P: AsRef<Path>>(
    inputs: &[P],
    output: &Path,
    on_issue: &mut dyn FnMut(&Issue),
) -> Result<ExportSummary, ConvertError> {
    let rides = discover(inputs)?;
    let written = if output == Path::new("-") {
        write_candump(&rides, &mut BufWriter::new(io::stdout().lock()), on_issue)
    } else {
        File::create(output)
            .and_then(|file| write_candump(&rides, &mut BufWriter::new(file), on_issue))
    };
    written.map_err(|error| ConvertError::Output {
        path: output.to_path_buf(),
        error,
    })
}

/// Writes the frames of `rides` as candump lines.
pub fn write_candump(
    rides: &Rides,
    out: &mut impl Write,
    on_issue: &mut dyn FnMut(&Issue),
) -> io::Result<ExportSummary> {
    let mut summary = ExportSummary::default();
    let streams: Vec<_> = rides.sessions.iter().map(|s| s.records()).collect();
    let mut line = String::with_capacity(64);
    for timed in Merge::new(streams) {
        match &timed.record {
            Record::Can(frame) => {
                line.clear();
                mb_rides::candump::format_line(&mut line, timed.time_ns, frame);
                line.push('\n');
                out.write_all(line.as_bytes())?;
                summary.frames += 1;
            }
            Record::Issue(issue) => {
                on_issue(issue);
                summary.issues.push((**issue).clone());
            }
            Record::Box(_) => {}
        }
    }
    out.flush()?;
    Ok(summary)
}
