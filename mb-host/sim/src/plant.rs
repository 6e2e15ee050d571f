//! The plant: the original engine controller's ignition (EC), engine speed through the CVT,
//! the powertrain (Eq. 6 charge, torque, fuel), the road's gradient and the longitudinal
//! dynamics (Eq. 3-5). One [`Plant::step`] per solver step; the throttle valve's mechanics are
//! the TVA node's ([`crate::nodes::TvaNode`]).

use crate::engine_controller::EngineController;
use crate::params::SimParams;
use crate::powertrain::{self, PowertrainOutput};
use crate::scenario::{Gradient, Scenario};
use crate::vehicle::{forces, VehicleState};
use scooter_bus::enums::TssSource;

/// What drives the plant over one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantInputs {
    /// Scenario time at the step's start, s (anchors gradient profiles).
    pub t_s: f64,
    /// Real throttle-valve opening, 0..1.
    pub throttle: f64,
    /// The TSS selector: the MECU's emulated signal or the original sensor.
    pub tss_source: TssSource,
    /// The MECU's emulated TSS frequency, Hz.
    pub tss_emulated_hz: f64,
    /// The ignition relay is closed (engine may run).
    pub relay_closed: bool,
    /// Brake force, N.
    pub brake_n: f64,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantStep {
    /// Ignition advance, deg BTDC (negative: after TDC).
    pub advance_deg: f64,
    /// Powertrain output (wheel force, fuel per cycle, charge).
    pub pt: PowertrainOutput,
    /// Road gradient, %.
    pub gradient_pct: f64,
    /// Road angle, rad (positive uphill).
    pub angle_rad: f64,
    /// Distance at the step's start, m.
    pub x0_m: f64,
}

/// Engine speed, EC and vehicle state.
#[derive(Debug)]
pub struct Plant {
    /// Longitudinal state.
    pub veh: VehicleState,
    /// Engine speed, rpm.
    pub rpm: f64,
    /// The original EC (TSS -> retard).
    pub ec: EngineController,
    anchor_x: Option<f64>,
}

impl Plant {
    /// Standing, engine at idle.
    pub fn new(p: &SimParams) -> Self {
        Self {
            veh: VehicleState::default(),
            rpm: p.engine.idle_rpm,
            ec: EngineController::new(),
            anchor_x: None,
        }
    }

    /// Speed, km/h.
    pub fn v_kmh(&self) -> f64 {
        self.veh.v_ms * 3.6
    }

    /// The scenario's gradient at the current position (plus the `[road]` overlay), %.
    fn gradient_pct(&mut self, p: &SimParams, scenario: &Scenario, t_s: f64) -> f64 {
        let veh = &self.veh;
        let gradient_pct = match &scenario.gradient {
            Gradient::Distance(road) => road.gradient_percent(veh.x_m),
            Gradient::Anchored {
                t_s: at,
                before_pct,
                profile,
            } => {
                if t_s >= *at && self.anchor_x.is_none() {
                    self.anchor_x = Some(veh.x_m);
                }
                match self.anchor_x {
                    Some(ax) => profile.gradient_percent(veh.x_m - ax),
                    None => *before_pct,
                }
            }
        };
        gradient_pct + p.road.gradient_pct(veh.x_m)
    }

    /// Physics over `(t, t + dt]`.
    pub fn step(
        &mut self,
        p: &SimParams,
        scenario: &Scenario,
        inputs: &PlantInputs,
        dt: f64,
    ) -> PlantStep {
        let v_kmh = self.v_kmh();
        let throttle = inputs.throttle;
        let tss_hz = match inputs.tss_source {
            TssSource::Emulated => inputs.tss_emulated_hz,
            TssSource::Original => p.ignition.ec_tss_hz_per_kmh * v_kmh,
        };
        self.ec.step(p, tss_hz, dt);
        let rpm_target = if inputs.relay_closed {
            powertrain::target_rpm(p, v_kmh, throttle)
        } else {
            0.0
        };
        let tau = p.cvt.rpm_time_constant_s;
        self.rpm += (if tau > 0.0 { (dt / tau).min(1.0) } else { 1.0 }) * (rpm_target - self.rpm);
        let rpm = self.rpm;
        let advance_deg = self.ec.advance_deg(p, rpm);
        let pt = if inputs.relay_closed && rpm > 100.0 {
            powertrain::evaluate(p, self.veh.v_ms, throttle, rpm, advance_deg)
        } else {
            PowertrainOutput::default()
        };
        let gradient_pct = self.gradient_pct(p, scenario, inputs.t_s);
        let angle = (gradient_pct / 100.0).atan();
        let f = forces(p, self.veh.v_ms, angle, pt.wheel_force_n, inputs.brake_n);
        let x0_m = self.veh.x_m;
        self.veh.step(p, &f, dt);
        PlantStep {
            advance_deg,
            pt,
            gradient_pct,
            angle_rad: angle,
            x0_m,
        }
    }
}
