//! What the dashboard shows: plain values, one field per element of the screen. `None` means
//! the source message is not being received (timeout or E2E failure), and the screen says so.

use scooter_bus::enums::{
    ActiveErrors, CardState, CruiseState, DrivingMode, DrivingModeRequest, FailSafeClass,
    RecordingState,
};

/// Set and scooter velocity (`MECU_Velocity`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VelocityView {
    /// The velocity the controller tracks (grip or cruise), km/h.
    pub set_kmh: f32,
    /// Front-wheel velocity, km/h.
    pub scooter_kmh: f32,
    /// Both wheel-speed sensors agree.
    pub valid: bool,
}

/// Driving mode, cruise and fail-safe (`MECU_State`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MecuView {
    pub mode: DrivingMode,
    pub cruise: CruiseState,
    /// Stored cruise set speed, km/h; 0 = none.
    pub cruise_set_kmh: f32,
    pub fail_safe: FailSafeClass,
    pub errors: ActiveErrors,
}

/// Engine figures the measurement box sends (`MB_Engine`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EngineView {
    pub rpm: u16,
    /// Last injection pulse, ms.
    pub injection_ms: f32,
    /// Injected fuel flow, l/h.
    pub fuel_rate_l_per_h: f32,
}

/// The measurement box's recording (`MB_Status`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecordingView {
    pub state: RecordingState,
    pub card: CardState,
    pub session: u16,
}

/// The live eco-score.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EcoView {
    /// Fuel saved against the original-mode expectation, %; None before any covered speed band.
    pub score_percent: Option<f32>,
    /// Fuel saved so far, ml (negative = more than expected).
    pub saved_ml: f32,
    /// How much of the leaf is built, 0..=1 (see [`crate::eco::LEAF_FULL_ML`]).
    pub leaf: f32,
}

/// A note the HMI itself raises (not a bus fail-safe).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HmiNote {
    /// A mode change was asked for while moving: the MECU changes mode only at standstill.
    StopToChangeMode,
}

/// One whole screen.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Screen {
    pub velocity: Option<VelocityView>,
    pub mecu: Option<MecuView>,
    pub engine: Option<EngineView>,
    pub recording: Option<RecordingView>,
    pub eco: EcoView,
    /// The MECU's heartbeat is missing.
    pub mecu_silent: bool,
    /// The measurement box's heartbeat is missing.
    pub mb_silent: bool,
    /// The driving mode the HMI asks for (a level on the bus).
    pub mode_request: DrivingModeRequest,
    pub note: Option<HmiNote>,
}
