//! How a command ended, and the one exit-status table of every `mb-host` command.
//!
//! A command that did not fail returns an [`Outcome`]: every input was read in full, or the
//! command completed but some of the input data was unrecoverable (bad blocks, truncation, gaps,
//! dropped records, bad candump lines; each one reported as an [`Issue`]). A command that failed
//! returns its crate's error. `mb-host`'s `main` prints the error with its source chain
//! ([`ErrorChain`]) and exits with the [`ExitStatus`] of the result; the stand-ins that run the
//! same entry points without building all of `mb-host` (the capture VM-test driver, the report
//! example) use the same table.

use std::fmt;

use crate::issue::Issue;

/// The result of a command that completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum Outcome {
    /// Done; nothing was lost.
    #[default]
    Complete,
    /// Done, but some input data was lost or damaged (the issues say where).
    DataLost,
}

impl Outcome {
    /// [`Outcome::DataLost`] when any issue lost data ([`crate::IssueKind::is_data_loss`]).
    pub fn from_issues<'a>(issues: impl IntoIterator<Item = &'a Issue>) -> Outcome {
        if issues.into_iter().any(|i| i.kind.is_data_loss()) {
            Outcome::DataLost
        } else {
            Outcome::Complete
        }
    }

    /// The worse of two outcomes (for commands over several inputs).
    pub fn and(self, other: Outcome) -> Outcome {
        self.max(other)
    }

    /// True for [`Outcome::DataLost`].
    pub fn data_lost(self) -> bool {
        self == Outcome::DataLost
    }
}

/// The exit status of every `mb-host` command (`mb-host --help` prints [`ExitStatus::HELP`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitStatus {
    /// 0: done, nothing lost.
    Success = 0,
    /// 1: the command failed: an input missing, unreadable or not a log, bad data (a calibration
    /// or parameter file), an output not writable, a CAN interface missing or down.
    Error = 1,
    /// 2: the command line is wrong (clap's own usage errors: unknown option, bad value).
    Usage = 2,
    /// 3: done, but input data was lost (a damaged log: bad blocks, truncation, gaps, dropped
    /// records, bad candump lines); the output holds everything that was intact.
    DataLost = 3,
}

impl ExitStatus {
    /// The table, for `--help`.
    pub const HELP: &'static str = "\
Exit status (every command):
  0  done
  1  failed: an input missing, unreadable or not a log, bad calibration or parameters,
     an output not writable, a CAN interface missing or down (the error says which)
  2  usage error: the command line is wrong (unknown option, bad value)
  3  done, but input data was lost (damaged log: bad blocks, truncation, gaps, dropped
     records, bad candump lines; each reported on stderr with file and byte offset)";

    /// The status of a command's result.
    pub fn of<E>(result: &Result<Outcome, E>) -> ExitStatus {
        match result {
            Ok(Outcome::Complete) => ExitStatus::Success,
            Ok(Outcome::DataLost) => ExitStatus::DataLost,
            Err(_) => ExitStatus::Error,
        }
    }

    /// The process exit code.
    pub const fn code(self) -> u8 {
        self as u8
    }
}

impl From<ExitStatus> for std::process::ExitCode {
    fn from(s: ExitStatus) -> Self {
        std::process::ExitCode::from(s.code())
    }
}

/// Displays an error followed by its `source()` chain, `outer: inner: innermost` (the form
/// `mb-host` prints after `error: `).
pub struct ErrorChain<'a>(pub &'a (dyn std::error::Error + 'static));

impl fmt::Display for ErrorChain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut source = self.0.source();
        while let Some(e) = source {
            write!(f, ": {e}")?;
            source = e.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::IssueKind;

    #[test]
    fn data_loss_issues_make_the_outcome_data_lost() {
        let late = Issue::new(IssueKind::LateRecord, "a.mbl", "late");
        let bad = Issue::new(IssueKind::BadBlock, "a.mbl", "crc").at(512);
        assert_eq!(Outcome::from_issues([&late]), Outcome::Complete);
        assert_eq!(Outcome::from_issues([&late, &bad]), Outcome::DataLost);
        assert_eq!(Outcome::Complete.and(Outcome::DataLost), Outcome::DataLost);
        assert!(!Outcome::Complete.and(Outcome::Complete).data_lost());
    }

    #[test]
    fn exit_status_table() {
        let ok: Result<Outcome, std::io::Error> = Ok(Outcome::Complete);
        let lost: Result<Outcome, std::io::Error> = Ok(Outcome::DataLost);
        let failed: Result<Outcome, std::io::Error> = Err(std::io::Error::other("x"));
        assert_eq!(ExitStatus::of(&ok).code(), 0);
        assert_eq!(ExitStatus::of(&failed).code(), 1);
        assert_eq!(ExitStatus::Usage.code(), 2);
        assert_eq!(ExitStatus::of(&lost).code(), 3);
        for s in [
            ExitStatus::Success,
            ExitStatus::Error,
            ExitStatus::Usage,
            ExitStatus::DataLost,
        ] {
            assert!(
                ExitStatus::HELP.contains(&format!("\n  {}  ", s.code())),
                "{s:?} is in the help table"
            );
        }
    }

    #[test]
    fn error_chain_prints_every_source() {
        #[derive(Debug, thiserror::Error)]
        #[error("reading {0}")]
        struct Outer(&'static str, #[source] std::io::Error);
        let e = Outer("a.mbl", std::io::Error::other("disk on fire"));
        assert_eq!(ErrorChain(&e).to_string(), "reading a.mbl: disk on fire");
    }
}
