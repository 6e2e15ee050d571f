//! Why a simulation could not run or its files could not be written. Every variant names the
//! file (or the built-in text) it is about; the underlying error is its `source()`.

use std::io;
use std::path::PathBuf;

use mb_firmware::config::ConfigErrorKind;

/// An error of [`crate::output`], [`crate::params`] or [`crate::sim::SimConfig::set_mb_config`].
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario name is not one of [`crate::scenario::NAMES`].
    #[error("unknown scenario `{name}` (known: {})", crate::scenario::NAMES.join(", "))]
    UnknownScenario { name: String },
    /// An input file could not be read.
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// An output file or folder could not be written.
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// A parameter override (TOML) that does not parse or has unknown keys.
    #[error("parameter file {origin}")]
    Params {
        /// The file (or the name the text was given).
        origin: String,
        #[source]
        source: Box<toml::de::Error>,
    },
    /// A measurement-box card config (MBCONFIG.TXT format) that the box would reject.
    #[error("card config {origin}")]
    MbConfig {
        /// The file (or `built-in ...` for the simulator's own texts).
        origin: String,
        #[source]
        source: MbConfigError,
    },
    /// `simulate robustness`: the controller requirement does not hold over the matrix.
    #[error("the controller requirement fails {violations} times over {cases} cases")]
    RequirementFailed { violations: usize, cases: usize },
    /// `simulate faults`: rows that exceed the speed bound or their detection bound.
    #[error("{violations} of {runs} fault and attack runs fail their requirement")]
    FaultRequirementFailed { violations: usize, runs: usize },
    /// The simulated card recorder had to drop records (its queue overflowed).
    #[error("the recorder dropped {count} records writing below {}", dir.display())]
    RecorderDropped { dir: PathBuf, count: u64 },
}

/// A card-config line the measurement box rejects (`mb_firmware::config::parse`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: key `{key}`: {kind:?}")]
pub struct MbConfigError {
    /// 1-based line (0 for whole-file errors).
    pub line: u32,
    /// The key on that line.
    pub key: String,
    /// What is wrong.
    pub kind: ConfigErrorKind,
}

impl From<mb_firmware::config::ConfigError> for MbConfigError {
    fn from(e: mb_firmware::config::ConfigError) -> Self {
        MbConfigError {
            line: e.line,
            key: e.key.as_str().to_string(),
            kind: e.kind,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;
    use crate::output::{config_for, SimulateRequest};
    use crate::Mode;

    fn request(scenario: &str) -> SimulateRequest {
        SimulateRequest {
            scenario: scenario.to_string(),
            mode: Mode::Vc,
            out_dir: PathBuf::from("unused"),
            seed: 1,
            params: None,
            mb_config: None,
            trace: None,
            pi_sim: false,
            faults: Vec::new(),
        }
    }

    #[test]
    fn a_missing_parameter_file_is_named_with_the_os_error_as_source() {
        let req = SimulateRequest {
            params: Some(PathBuf::from("/nonexistent/params.toml")),
            ..request("s1")
        };
        let err = config_for(&req).expect_err("no such file");
        assert_eq!(err.to_string(), "reading /nonexistent/params.toml");
        let source = err.source().expect("io error");
        assert!(source.downcast_ref::<io::Error>().is_some(), "{source}");
    }

    #[test]
    fn a_bad_card_config_names_line_and_key() {
        let mut cfg = config_for(&request("s1")).unwrap_or_else(|e| panic!("{e}"));
        let err = cfg
            .set_mb_config("imu_hz = 100\nbattery_hz = fast\n")
            .expect_err("bad key");
        assert_eq!(err.line, 2);
        assert_eq!(err.kind, ConfigErrorKind::BadValue);
        assert!(
            err.to_string().starts_with("line 2: key `battery_hz`"),
            "{err}"
        );
        let unknown = config_for(&request("s9")).expect_err("unknown scenario");
        assert!(unknown.to_string().contains("`s9`"), "{unknown}");
    }
}
