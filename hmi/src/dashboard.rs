//! The receiving side of the HMI: decodes the frames it listens to, checks the E2E-protected
//! ones (CRC, alive counter) and every receive timeout of the DBC, and keeps the latest values
//! for the [`Screen`].

use scooter_bus::e2e::AliveCounterMonitor;
use scooter_bus::enums::{DrivingModeRequest, NodeState};
use scooter_bus::messages::{
    MbEngine, MbHeartbeat, MbStatus, MecuHeartbeat, MecuState, MecuVelocity, MB_ENGINE,
    MB_HEARTBEAT, MB_STATUS, MECU_HEARTBEAT, MECU_STATE, MECU_VELOCITY,
};
use scooter_bus::MessageSpec;

use crate::eco::EcoMeter;
use crate::screen::{EcoView, EngineView, MecuView, RecordingView, Screen, VelocityView};

/// A value of an E2E-protected message with its monitor.
#[derive(Clone, Debug)]
struct Protected<T> {
    monitor: AliveCounterMonitor,
    value: Option<T>,
}

impl<T: Copy> Protected<T> {
    const fn new(spec: &MessageSpec) -> Self {
        Self {
            monitor: AliveCounterMonitor::for_message(spec),
            value: None,
        }
    }

    /// Checks `data` and decodes it; the value when it was taken.
    fn receive(
        &mut self,
        now_ms: u32,
        data: &[u8],
        decode: impl FnOnce(&[u8]) -> Option<T>,
    ) -> Option<T> {
        if !self.monitor.check(now_ms, data).is_accepted() {
            return None;
        }
        let value = decode(data)?;
        self.value = Some(value);
        Some(value)
    }

    fn get(&self, now_ms: u32) -> Option<T> {
        if self.monitor.is_timed_out(now_ms) {
            None
        } else {
            self.value
        }
    }
}

/// A value of an unprotected message with the time it came.
#[derive(Clone, Copy, Debug)]
struct Plain<T> {
    timeout_us: u64,
    value: Option<(u64, T)>,
}

impl<T: Copy> Plain<T> {
    const fn new(spec: &MessageSpec) -> Self {
        Self {
            timeout_us: crate::rx_timeout_us(spec),
            value: None,
        }
    }

    fn get(&self, now_us: u64) -> Option<T> {
        self.value
            .filter(|(t, _)| now_us.saturating_sub(*t) <= self.timeout_us)
            .map(|(_, v)| v)
    }
}

/// The dashboard's view of the bus.
#[derive(Clone, Debug)]
pub struct Dashboard {
    state: Protected<MecuState>,
    velocity: Protected<MecuVelocity>,
    mecu_heartbeat: Protected<NodeState>,
    mb_heartbeat: Protected<NodeState>,
    engine: Plain<MbEngine>,
    status: Plain<MbStatus>,
    eco: EcoMeter,
}

fn ms(now_us: u64) -> u32 {
    // The monitors use wrapping millisecond arithmetic.
    (now_us / 1000) as u32
}

impl Dashboard {
    /// A dashboard that has heard nothing yet, scoring against `reference`.
    pub const fn new(reference: eco_score::Reference) -> Self {
        Self {
            state: Protected::new(&MECU_STATE),
            velocity: Protected::new(&MECU_VELOCITY),
            mecu_heartbeat: Protected::new(&MECU_HEARTBEAT),
            mb_heartbeat: Protected::new(&MB_HEARTBEAT),
            engine: Plain::new(&MB_ENGINE),
            status: Plain::new(&MB_STATUS),
            eco: EcoMeter::new(reference),
        }
    }

    /// A received frame; frames of other ids, and frames that fail their checks, are ignored.
    pub fn on_frame(&mut self, now_us: u64, id: u16, data: &[u8]) {
        let now_ms = ms(now_us);
        match id {
            MecuState::ID => {
                self.state
                    .receive(now_ms, data, |d| MecuState::decode(d).ok());
            }
            MecuVelocity::ID => {
                let velocity = self
                    .velocity
                    .receive(now_ms, data, |d| MecuVelocity::decode(d).ok());
                if let Some(v) = velocity {
                    self.eco
                        .on_velocity(now_us, v.front_velocity_kmh, v.front_valid);
                }
            }
            MecuHeartbeat::ID => {
                self.mecu_heartbeat.receive(now_ms, data, |d| {
                    MecuHeartbeat::decode(d).ok().map(|h| h.node_state)
                });
            }
            MbHeartbeat::ID => {
                self.mb_heartbeat.receive(now_ms, data, |d| {
                    MbHeartbeat::decode(d).ok().map(|h| h.node_state)
                });
            }
            MbEngine::ID => {
                if let Ok(e) = MbEngine::decode(data) {
                    self.engine.value = Some((now_us, e));
                    self.eco.on_fuel_rate(now_us, e.fuel_rate_l_per_h);
                }
            }
            MbStatus::ID => {
                if let Ok(s) = MbStatus::decode(data) {
                    self.status.value = Some((now_us, s));
                }
            }
            _ => {}
        }
    }

    /// Latest `MECU_State`, None when timed out.
    pub fn mecu_state(&self, now_us: u64) -> Option<MecuState> {
        self.state.get(ms(now_us))
    }

    /// Latest `MECU_Velocity`, None when timed out.
    pub fn mecu_velocity(&self, now_us: u64) -> Option<MecuVelocity> {
        self.velocity.get(ms(now_us))
    }

    /// Latest `MB_Status`, None when timed out.
    pub fn mb_status(&self, now_us: u64) -> Option<MbStatus> {
        self.status.get(now_us)
    }

    /// The eco meter.
    pub fn eco(&self) -> &EcoMeter {
        &self.eco
    }

    /// The screen at `now_us`; `mode_request` is what the HMI itself asks for.
    pub fn screen(&self, now_us: u64, mode_request: DrivingModeRequest) -> Screen {
        let now_ms = ms(now_us);
        let score = self.eco.score();
        let saved_ml = self.eco.saved_ml();
        Screen {
            velocity: self.velocity.get(now_ms).map(|v| VelocityView {
                set_kmh: v.set_velocity_kmh,
                scooter_kmh: v.front_velocity_kmh,
                valid: v.front_valid,
            }),
            mecu: self.state.get(now_ms).map(|s| MecuView {
                mode: s.driving_mode,
                cruise: s.cruise_state,
                cruise_set_kmh: s.cruise_set_speed_kmh,
                fail_safe: s.fail_safe_class,
                errors: s.active_errors,
            }),
            engine: self.engine.get(now_us).map(|e| EngineView {
                rpm: e.engine_speed_rpm,
                injection_ms: e.injection_time_ms,
                fuel_rate_l_per_h: e.fuel_rate_l_per_h,
            }),
            recording: self.status.get(now_us).map(|s| RecordingView {
                state: s.recording_state,
                card: s.card_state,
                session: s.session,
            }),
            eco: EcoView {
                score_percent: score.map(|s| s.score_percent as f32),
                saved_ml: saved_ml as f32,
                leaf: EcoMeter::leaf(saved_ml) as f32,
            },
            mecu_silent: self.mecu_heartbeat.get(now_ms).is_none(),
            mb_silent: self.mb_heartbeat.get(now_ms).is_none(),
            mode_request,
            note: None,
        }
    }
}
