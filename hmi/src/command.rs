//! The HMI's transmitting side and the whole node: joystick pushes become `HMI_Command`
//! requests (cruise and recording as edges, the driving mode as a level), sent every 50 ms with
//! the E2E counter and CRC, plus the heartbeat and `HMI_RtcSet`. Every frame is built by the
//! `scooter-bus` codec.

use scooter_bus::e2e::AliveCounter;
use scooter_bus::enums::{
    CruiseRequest, CruiseState, DrivingModeRequest, NodeState, RecordingRequest, RecordingState,
};
use scooter_bus::messages::{HmiCommand, HmiHeartbeat, HmiRtcSet, HMI_COMMAND, HMI_HEARTBEAT};
use scooter_bus::Frame;

use crate::dashboard::Dashboard;
use crate::joystick::Direction;
use crate::screen::{HmiNote, Screen};

/// Frames an edge request is held for (the bus rule: at least 3), followed by one `None`.
pub const HOLD_FRAMES: u8 = 3;

/// Below this front-wheel speed the scooter counts as standing, km/h *(choice: the MECU
/// applies a mode change only at standstill; the HMI asks only then)*.
pub const STANDSTILL_KMH: f32 = 1.0;

/// How long an HMI note stays on the screen, us.
pub const NOTE_US: u64 = 3_000_000;

/// `HMI_RtcSet` repetitions when the rider sets the clock, and their spacing (schemas README).
pub const RTC_SET_REPEATS: u8 = 3;
const RTC_SET_SPACING_US: u64 = 100_000;

/// The HMI's software version in its heartbeat: the crate's version.
const SOFTWARE: (u8, u8) = (
    parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
);

const fn parse_u8(s: &str) -> u8 {
    let bytes = s.as_bytes();
    let mut value: u32 = 0;
    let mut i = 0;
    while i < bytes.len() {
        value = value * 10 + (bytes[i] - b'0') as u32;
        i += 1;
    }
    if value > 255 {
        255
    } else {
        value as u8
    }
}

/// An edge-triggered request on the bus: held for [`HOLD_FRAMES`] frames, then `None` for one
/// frame, so the next request is a new edge. One push may wait while another is on the bus.
#[derive(Clone, Copy, Debug)]
struct EdgeRequest<T> {
    none: T,
    holding: Option<(T, u8)>,
    gap: bool,
    queued: Option<T>,
}

impl<T: Copy + PartialEq> EdgeRequest<T> {
    const fn new(none: T) -> Self {
        Self {
            none,
            holding: None,
            gap: false,
            queued: None,
        }
    }

    fn push(&mut self, request: T) {
        if self.holding.is_none() && !self.gap {
            self.holding = Some((request, HOLD_FRAMES));
        } else if self.queued.is_none() {
            self.queued = Some(request);
        }
    }

    /// The value of the next frame.
    fn next_frame(&mut self) -> T {
        if let Some((request, left)) = self.holding {
            self.holding = (left > 1).then_some((request, left - 1));
            self.gap = left == 1;
            return request;
        }
        if self.gap {
            self.gap = false;
            if let Some(q) = self.queued.take() {
                self.holding = Some((q, HOLD_FRAMES));
            }
        }
        self.none
    }
}

/// A periodic transmission; the first is due at the first poll.
#[derive(Clone, Copy, Debug)]
struct Period {
    next_us: Option<u64>,
    period_us: u64,
}

impl Period {
    const fn new(period_ms: u64) -> Self {
        Self {
            next_us: None,
            period_us: period_ms * 1000,
        }
    }

    fn due(&mut self, now_us: u64) -> bool {
        let next = *self.next_us.get_or_insert(now_us);
        if now_us < next {
            return false;
        }
        // After a stall, skip the missed slots rather than sending a burst.
        let missed = (now_us - next) / self.period_us;
        self.next_us = Some(next + (missed + 1) * self.period_us);
        true
    }
}

/// What a joystick push did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JoystickOutcome {
    Cruise(CruiseRequest),
    Mode(DrivingModeRequest),
    Recording(RecordingRequest),
    /// Not sent; the screen shows the note.
    Refused(HmiNote),
}

/// The HMI node.
#[derive(Clone, Debug)]
pub struct Hmi {
    dashboard: Dashboard,
    mode_request: DrivingModeRequest,
    cruise: EdgeRequest<CruiseRequest>,
    recording: EdgeRequest<RecordingRequest>,
    brake: bool,
    command: Period,
    heartbeat: Period,
    command_counter: AliveCounter,
    heartbeat_counter: AliveCounter,
    first_poll_us: Option<u64>,
    /// Unix time minus local time, us, once the clock is known.
    clock_offset_us: Option<i64>,
    rtc_sends_left: u8,
    next_rtc_us: u64,
    note: Option<(HmiNote, u64)>,
}

impl Hmi {
    /// An HMI that scores the eco-score against `reference` (the firmware uses
    /// [`crate::eco::ORIGINAL_MODE_REFERENCE`]).
    pub const fn new(reference: eco_score::Reference) -> Self {
        Self {
            dashboard: Dashboard::new(reference),
            mode_request: DrivingModeRequest::None,
            cruise: EdgeRequest::new(CruiseRequest::None),
            recording: EdgeRequest::new(RecordingRequest::None),
            brake: false,
            command: Period::new(cycle_ms(HMI_COMMAND.cycle_time_ms)),
            heartbeat: Period::new(cycle_ms(HMI_HEARTBEAT.cycle_time_ms)),
            command_counter: AliveCounter::new(),
            heartbeat_counter: AliveCounter::new(),
            first_poll_us: None,
            clock_offset_us: None,
            rtc_sends_left: 0,
            next_rtc_us: 0,
            note: None,
        }
    }

    /// A frame from the bus.
    pub fn on_frame(&mut self, now_us: u64, id: u16, data: &[u8]) {
        self.dashboard.on_frame(now_us, id, data);
    }

    /// The brake-light switch (sent in every `HMI_Command`).
    pub fn set_brake(&mut self, applied: bool) {
        self.brake = applied;
    }

    /// The driving mode the HMI asks for.
    pub fn mode_request(&self) -> DrivingModeRequest {
        self.mode_request
    }

    /// A joystick push at `now_us`, interpreted with what the dashboard knows now.
    pub fn on_joystick(&mut self, now_us: u64, direction: Direction) -> JoystickOutcome {
        let state = self.dashboard.mecu_state(now_us);
        match direction {
            Direction::Up => {
                let request = match state.map(|s| s.cruise_state) {
                    Some(CruiseState::Suspended) => CruiseRequest::Resume,
                    _ => CruiseRequest::Set,
                };
                self.cruise.push(request);
                JoystickOutcome::Cruise(request)
            }
            Direction::Down => {
                self.cruise.push(CruiseRequest::Cancel);
                JoystickOutcome::Cruise(CruiseRequest::Cancel)
            }
            Direction::Left | Direction::Right => {
                let standing = self
                    .dashboard
                    .mecu_velocity(now_us)
                    .is_some_and(|v| v.front_valid && v.front_velocity_kmh < STANDSTILL_KMH);
                if !standing {
                    self.note = Some((HmiNote::StopToChangeMode, now_us + NOTE_US));
                    return JoystickOutcome::Refused(HmiNote::StopToChangeMode);
                }
                self.mode_request = if direction == Direction::Left {
                    DrivingModeRequest::Original
                } else {
                    DrivingModeRequest::VelocityControl
                };
                JoystickOutcome::Mode(self.mode_request)
            }
            Direction::Press => {
                let recording = self.dashboard.mb_status(now_us).is_some_and(|s| {
                    matches!(
                        s.recording_state,
                        RecordingState::Recording | RecordingState::Stopping
                    )
                });
                let request = if recording {
                    RecordingRequest::Stop
                } else {
                    RecordingRequest::Start
                };
                self.recording.push(request);
                JoystickOutcome::Recording(request)
            }
        }
    }

    /// The HMI's clock reads `unix_ms` at `now_us`. `rider_set` = the rider set it (sent
    /// [`RTC_SET_REPEATS`] times 100 ms apart); otherwise the RTC was valid at start-up (sent
    /// once).
    pub fn set_clock(&mut self, now_us: u64, unix_ms: u64, rider_set: bool) {
        let unix_us = i64::try_from(unix_ms.saturating_mul(1000)).unwrap_or(i64::MAX);
        self.clock_offset_us = Some(unix_us.saturating_sub(now_us as i64));
        self.rtc_sends_left = if rider_set { RTC_SET_REPEATS } else { 1 };
        self.next_rtc_us = now_us;
    }

    /// Unix time in us at `now_us`, once the clock is known.
    pub fn unix_time_us(&self, now_us: u64) -> Option<u64> {
        let offset = self.clock_offset_us?;
        u64::try_from((now_us as i64).saturating_add(offset)).ok()
    }

    /// The frames due at `now_us`, in order, to `send`.
    pub fn poll(&mut self, now_us: u64, mut send: impl FnMut(Frame)) {
        let started = *self.first_poll_us.get_or_insert(now_us);
        if self.command.due(now_us) {
            send(
                HmiCommand {
                    counter: self.command_counter.next_value(),
                    driving_mode_request: self.mode_request,
                    cruise_request: self.cruise.next_frame(),
                    recording_request: self.recording.next_frame(),
                    brake_active: self.brake,
                }
                .encode(),
            );
        }
        if self.heartbeat.due(now_us) {
            let uptime_s = (now_us - started) / 1_000_000;
            send(
                HmiHeartbeat {
                    counter: self.heartbeat_counter.next_value(),
                    node_state: NodeState::Operational,
                    uptime_s: u16::try_from(uptime_s).unwrap_or(u16::MAX),
                    software_major: SOFTWARE.0,
                    software_minor: SOFTWARE.1,
                }
                .encode(),
            );
        }
        if self.rtc_sends_left > 0 && now_us >= self.next_rtc_us {
            if let Some(unix_us) = self.unix_time_us(now_us) {
                send(rtc_set(unix_us));
            }
            self.rtc_sends_left -= 1;
            self.next_rtc_us = now_us + RTC_SET_SPACING_US;
        }
    }

    /// The screen at `now_us`.
    pub fn screen(&self, now_us: u64) -> Screen {
        let mut screen = self.dashboard.screen(now_us, self.mode_request);
        screen.note = self
            .note
            .filter(|(_, until)| now_us < *until)
            .map(|(n, _)| n);
        screen
    }

    /// The dashboard's view of the bus.
    pub fn dashboard(&self) -> &Dashboard {
        &self.dashboard
    }
}

const fn cycle_ms(cycle: Option<u16>) -> u64 {
    match cycle {
        Some(ms) => ms as u64,
        None => 100,
    }
}

/// The `HMI_RtcSet` frame for Unix time `unix_us`.
pub fn rtc_set(unix_us: u64) -> Frame {
    HmiRtcSet {
        unix_time_s: u32::try_from(unix_us / 1_000_000).unwrap_or(u32::MAX),
        milliseconds: ((unix_us / 1000) % 1000) as u16,
    }
    .encode()
}
