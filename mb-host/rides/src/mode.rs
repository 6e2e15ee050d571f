//! The driving mode, as every host tool names it: the simulator's run mode, the report's and
//! compare's per-ride mode and `mb-host simulate --mode`. On the bus it is
//! `MECU_State.DrivingMode` ([`scooter_bus::enums::DrivingMode`]); the conversions below are the
//! only place the two meet.

use scooter_bus::enums::DrivingMode;
use serde::Serialize;

/// Driving mode of a ride: the stock restriction or velocity control.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Mode {
    /// Original restriction: ignition retard above the limit, TSS passed through.
    Original,
    /// Velocity control: the grip is the set velocity, the EC sees the emulated TSS.
    Vc,
}

impl Mode {
    /// Every mode, in [`Mode::index`] order.
    pub const ALL: [Mode; 2] = [Mode::Original, Mode::Vc];

    /// Short name, as on the command line and in tables and JSON: `original`, `vc`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Original => "original",
            Mode::Vc => "vc",
        }
    }

    /// Position in [`Mode::ALL`] (for per-mode arrays).
    pub fn index(self) -> usize {
        match self {
            Mode::Original => 0,
            Mode::Vc => 1,
        }
    }

    /// The mode of a DBC value-table label of `MECU_State.DrivingMode` (`Original`,
    /// `VelocityControl`), as decoded samples carry it.
    pub fn from_dbc_label(label: &str) -> Option<Mode> {
        DrivingMode::ALL
            .iter()
            .find(|m| m.name() == label)
            .map(|&m| Mode::from(m))
    }
}

impl From<DrivingMode> for Mode {
    fn from(m: DrivingMode) -> Mode {
        match m {
            DrivingMode::Original => Mode::Original,
            DrivingMode::VelocityControl => Mode::Vc,
        }
    }
}

impl From<Mode> for DrivingMode {
    fn from(m: Mode) -> DrivingMode {
        match m {
            Mode::Original => DrivingMode::Original,
            Mode::Vc => DrivingMode::VelocityControl,
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bus_and_host_modes_convert_both_ways() {
        for m in Mode::ALL {
            assert_eq!(Mode::from(DrivingMode::from(m)), m);
            assert_eq!(Mode::ALL[m.index()], m);
        }
        assert_eq!(Mode::from_dbc_label("VelocityControl"), Some(Mode::Vc));
        assert_eq!(Mode::from_dbc_label("Original"), Some(Mode::Original));
        assert_eq!(Mode::from_dbc_label("vc"), None);
    }

    #[test]
    fn command_line_names_are_the_short_names() {
        use clap::ValueEnum;
        for m in Mode::ALL {
            assert_eq!(Mode::from_str(m.name(), false), Ok(m));
        }
        assert!(Mode::from_str("fast", false).is_err());
    }
}
