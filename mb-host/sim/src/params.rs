//! Every model parameter of the simulator, in one place, with its source.
//!
//! Sources: `(paper)` = the paper's table "List of simulation related properties" or its text;
//! `(design)` = docs/design.md (§6 and §8); `(vc-ecu)` = imported from
//! `vc_ecu::params` (never duplicated here); `(choice)` = a documented modelling choice of this
//! crate where no source gives a number. docs/simulation.md repeats this table.
//!
//! A TOML file given with `--params FILE` overrides any subset: every section and key is
//! optional, unknown keys are an error naming the key.

use serde::Deserialize;

use crate::error::SimError;

/// Standard gravity, m/s^2.
pub const G: f64 = 9.81;

/// Wheel radius r, m (paper; imported from `vc_ecu::params`, the project's one copy).
pub fn wheel_radius_m() -> f64 {
    f64::from(vc_ecu::params::WHEEL_RADIUS_M)
}

/// All parameters. Field names are the TOML section names.
#[derive(Clone, Debug, PartialEq, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// `[vehicle]` Eq. 4 properties.
    pub vehicle: VehicleParams,
    /// `[wheel_power]` the full-throttle wheel power polynomial P(v) of Eq. 5.
    pub wheel_power: WheelPowerParams,
    /// `[cvt]` centrifugal clutch and variator.
    pub cvt: CvtParams,
    /// `[engine]` air, fuel, friction.
    pub engine: EngineParams,
    /// `[ignition]` MBT map, spark efficiency and the original EC's retard governor.
    pub ignition: IgnitionParams,
    /// `[actuators]` TVA dynamics, TPS noise.
    pub actuators: ActuatorParams,
    /// `[sensors]` wheel-speed sensor noise, battery voltage.
    pub sensors: SensorParams,
    /// `[integration]` solver step.
    pub integration: IntegrationParams,
    /// `[road]` a gradient profile added to the scenario's own.
    pub road: RoadParams,
}

/// A gradient profile laid over every scenario's road (default: none, the scenario's road).
#[derive(Clone, Debug, PartialEq, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RoadParams {
    /// Points `[distance from the start m, gradient %]`, linearly interpolated and held beyond
    /// the ends (positive uphill), added to the scenario's gradient (choice: empty). Example:
    /// `gradient = [[0, 0], [300, 3], [900, 3], [1000, -2]]`.
    pub gradient: Vec<[f64; 2]>,
}

impl RoadParams {
    /// The added gradient at a distance from the start, %.
    pub fn gradient_pct(&self, x_m: f64) -> f64 {
        let xs: Vec<f64> = self.gradient.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = self.gradient.iter().map(|p| p[1]).collect();
        interp(&xs, &ys, x_m)
    }
}

/// Eq. 4 properties (paper table) plus wind.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Frontal area A, m^2 (paper).
    pub frontal_area_m2: f64,
    /// Inertia of the front wheel J_f, kg m^2 (paper).
    pub inertia_front_kgm2: f64,
    /// Inertia of the rear wheel (with the driven parts) J_r, kg m^2 (paper).
    pub inertia_rear_kgm2: f64,
    /// Mass of the scooter m_sc, kg (paper).
    pub mass_scooter_kg: f64,
    /// Mass of the rider m_r, kg (paper: 80 kg in the table; the road-test rider was 85 kg).
    pub mass_rider_kg: f64,
    /// Air resistance coefficient c_w (paper).
    pub drag_coefficient: f64,
    /// Rolling resistance coefficient c_r (paper).
    pub rolling_coefficient: f64,
    /// Air density rho, kg/m^3 (paper).
    pub air_density_kg_m3: f64,
    /// Head wind (positive against the direction of travel), m/s (choice: 0, still air).
    pub head_wind_m_s: f64,
    /// Rider braking deceleration limit, m/s^2 (choice: a calm stop on a scooter).
    pub max_brake_decel_m_s2: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            frontal_area_m2: 0.78,
            inertia_front_kgm2: 0.327,
            inertia_rear_kgm2: 1.3228,
            mass_scooter_kg: 99.0,
            mass_rider_kg: 80.0,
            drag_coefficient: 0.64,
            rolling_coefficient: 0.015,
            air_density_kg_m3: 1.225,
            head_wind_m_s: 0.0,
            max_brake_decel_m_s2: 3.0,
        }
    }
}

/// The full-throttle wheel power P(v), kW, v in km/h, at MBT ignition (Eq. 5).
///
/// The paper's dynamometer figure is lost; docs/design.md §6 gives its shape: rising while the
/// centrifugal clutch engages (to ~15 km/h), then falling with speed (CVT losses, engine), peak
/// within the ~2.5 kW of a modern 50 cc four-stroke. Piecewise polynomial, continuous at the
/// peak:
///
/// * `v <= v_peak`: `P = P_peak * (a1 u + a2 u^2 + a3 u^3)`, `u = v / v_peak`
///   (a1 + a2 + a3 = 1 gives P(v_peak) = P_peak; a1 sets the starting force
///   `a1 P_peak / v_peak`; the default is a slipping clutch's constant force).
/// * `v_peak < v <= v_fit_max`: `P = P_peak + b2 w^2 + b3 w^3`, `w = v - v_peak`.
/// * beyond `v_fit_max`: linear decline with `beyond_slope_kw_per_kmh` (over-revving).
///
/// P(v) is what a dynamometer measures with the EC's own (unrestricted) ignition map, i.e. the
/// restriction bypassed, as the paper's VC mode runs. The falling branch passes through two
/// anchors (choice): P(45) = 1.45 kW, P(55) = 1.2 kW. They are set by the paper's own numbers
/// through the spark model below: holding 45 km/h at full throttle with ~16 deg ATDC (paper)
/// leaves ~71 % of the torque of the EC's 5 deg BTDC map (Cook-Powell, MBT 26 deg BTDC), so
/// full-throttle power at 45 km/h must be ~1.4-1.5 kW; the unrestricted top speed is then
/// ~51 km/h (above the limit, as a restricted 50 cc scooter is).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WheelPowerParams {
    /// Peak wheel power, kW (choice, within the ~2.5 kW of docs/design.md §6).
    pub peak_kw: f64,
    /// Speed of the peak, where the clutch is fully engaged at full throttle, km/h (paper: 15).
    pub peak_kmh: f64,
    /// Rising-branch coefficients a1, a2, a3 (choice: 1, 0, 0: constant force while the
    /// clutch slips at its engagement speed, i.e. power rising linearly to the peak).
    pub rise: [f64; 3],
    /// Falling-branch coefficients b2 (kW/(km/h)^2), b3 (kW/(km/h)^3) (fit to the anchors).
    pub fall: [f64; 2],
    /// End of the fitted range, km/h (choice).
    pub fit_max_kmh: f64,
    /// Decline beyond the fitted range, kW per km/h (choice).
    pub beyond_slope_kw_per_kmh: f64,
}

impl Default for WheelPowerParams {
    fn default() -> Self {
        Self {
            peak_kw: 2.0,
            peak_kmh: 15.0,
            rise: [1.0, 0.0, 0.0],
            fall: [-9.444_444e-4, 1.111_111e-5],
            fit_max_kmh: 55.0,
            beyond_slope_kw_per_kmh: -0.05,
        }
    }
}

/// Centrifugal clutch and variator (choices; design §6: ~7000 rpm at 45 km/h, clutch engaged by
/// ~15 km/h at full throttle).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CvtParams {
    /// Engine speed per km/h in the lowest ratio, rpm/(km/h) (choice: 7000 rpm at 15 km/h).
    pub low_rpm_per_kmh: f64,
    /// Engine speed per km/h in the top ratio, rpm/(km/h) (design §6: 7000 rpm at 45 km/h).
    pub top_rpm_per_kmh: f64,
    /// Variator shift speed with the throttle closed, rpm (choice).
    pub shift_rpm_closed: f64,
    /// Variator shift speed at full throttle, rpm (choice; the rollers hold peak-power rpm).
    pub shift_rpm_wot: f64,
    /// Engine speed the slipping clutch holds at full throttle, rpm (choice).
    pub slip_rpm_wot: f64,
    /// Drum speed (engine-side) below which the clutch is open, rpm (choice).
    pub clutch_in_rpm: f64,
    /// Drum speed above which the clutch is locked, rpm (choice).
    pub clutch_lock_rpm: f64,
    /// Belt/gear efficiency, both directions (choice; the paper's discussion puts the
    /// variomatic loss at 28 %).
    pub efficiency: f64,
    /// Time constant of the engine speed following its kinematic target, s (choice: flywheel
    /// and variator rollers).
    pub rpm_time_constant_s: f64,
}

impl Default for CvtParams {
    fn default() -> Self {
        Self {
            low_rpm_per_kmh: 7000.0 / 15.0,
            top_rpm_per_kmh: 7000.0 / 45.0,
            shift_rpm_closed: 4000.0,
            shift_rpm_wot: 7000.0,
            slip_rpm_wot: 7000.0,
            clutch_in_rpm: 3000.0,
            clutch_lock_rpm: 4000.0,
            efficiency: 0.75,
            rpm_time_constant_s: 0.15,
        }
    }
}

/// Engine air, fuel and friction (mean-value model).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineParams {
    /// Displacement, cm^3 (Kisbee 50 4T: 49.9 cm^3).
    pub displacement_cm3: f64,
    /// Volumetric efficiency table: engine speed, rpm (choice, typical small 2-valve engine).
    pub ve_rpm: Vec<f64>,
    /// Volumetric efficiency at each `ve_rpm` (choice; gives ~3.5 mg fuel per cycle at full
    /// throttle and 7000 rpm, the plausibility figure of design §8 is 3.4 mg).
    pub ve: Vec<f64>,
    /// Stoichiometric air/fuel ratio, lambda = 1 (design §6: 14.7).
    pub afr_stoich: f64,
    /// Idle speed, rpm (choice).
    pub idle_rpm: f64,
    /// Friction mean effective pressure FMEP = c0 + c1 * n/1000, bar (choice; with
    /// `pumping_bar` gives the 2-3 bar motoring MEP of design §6 at 7000 rpm).
    pub fmep_bar: [f64; 2],
    /// Pumping MEP at a fully closed throttle, bar; scales with (1 - air fraction) (choice).
    pub pumping_bar: f64,
    /// Throttle leakage/idle-bypass area as a fraction of the open bore (choice).
    pub throttle_leak_area: f64,
    /// Ratio of the engine's equivalent flow area to the open throttle area at `beta_ref_rpm`
    /// (orifices in series: the throttle's effect on the charge fades as it opens, more at low
    /// engine speed; the documented non-linearity of throttle -> power). No source gives it; it
    /// is calibrated to the one measured point of the map, the paper's ~50 % throttle at 45 km/h
    /// in VC (docs/simulation.md shows the sensitivity: 0.15 gives 36 %).
    pub beta: f64,
    /// Engine speed at which `beta` holds; beta scales with rpm, rpm (choice).
    pub beta_ref_rpm: f64,
    /// Flow area of this engine's butterfly against the nominal one the MECU's valve
    /// characteristic was calibrated on (1.0; 0.85 is a 15 % leaner butterfly: the same opening
    /// passes less air, so the engine needs more valve for the same charge). Scales the opened
    /// area above the leakage (choice: the part-to-part spread of bore, plate and stop screw).
    pub butterfly_area_scale: f64,
}

impl Default for EngineParams {
    fn default() -> Self {
        Self {
            displacement_cm3: 49.9,
            ve_rpm: vec![1500.0, 4000.0, 6500.0, 7500.0, 9500.0],
            ve: vec![0.70, 0.80, 0.86, 0.85, 0.72],
            afr_stoich: 14.7,
            idle_rpm: 1800.0,
            fmep_bar: [0.9, 0.12],
            pumping_bar: 1.0,
            throttle_leak_area: 0.008,
            beta: 0.3,
            beta_ref_rpm: 7000.0,
            butterfly_area_scale: 1.0,
        }
    }
}

/// Ignition: MBT, spark efficiency, and the original engine controller's speed restriction.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IgnitionParams {
    /// EC base advance map: engine speed, rpm.
    pub map_rpm: Vec<f64>,
    /// EC base advance at each `map_rpm`, deg before TDC (paper: 5 deg BTDC at top speed in VC
    /// mode; the other points are choices).
    pub map_advance_deg: Vec<f64>,
    /// Engine speeds of the MBT table, rpm.
    pub mbt_rpm: Vec<f64>,
    /// Minimum advance for best torque at each `mbt_rpm`, deg BTDC (choice: textbook values for
    /// a small two-valve engine, rising with speed, Heywood ch. 9: 15 deg at idle to ~26-28 deg
    /// at 7000-9000 rpm). The EC's map runs later than MBT (emissions), which the paper calls
    /// "the optimum range"; the spark model charges both modes for their distance from MBT.
    pub mbt_advance_deg: Vec<f64>,
    /// Cook-Powell quadratic spark efficiency: torque factor = 1 - k * (deg from MBT)^2
    /// (design §8: ~0.5/2/7-8/15-19 % loss at 5/10/20/30 deg -> k = 2e-4 per deg^2).
    pub spark_loss_per_deg2: f64,
    /// Speed limit the original EC enforces on its TSS speed, km/h (vc-ecu `V_MAX_KMH` by
    /// default; kept here so a study can move it).
    pub ec_limit_kmh: f64,
    /// Retard starts this far below the limit, km/h (choice).
    pub ec_retard_start_below_kmh: f64,
    /// Proportional retard gain, deg per km/h (choice).
    pub ec_kp_deg_per_kmh: f64,
    /// Integral retard gain, deg per (km/h s) (choice).
    pub ec_ki_deg_per_kmh_s: f64,
    /// Largest retard the EC applies, deg from the map (choice: beyond ~35 deg ATDC combustion
    /// becomes unstable; ECs limit it).
    pub ec_max_retard_deg: f64,
    /// Time constant of the EC's TSS speed measurement, s (choice: period averaging).
    pub ec_tss_filter_s: f64,
    /// How the EC converts the TSS frequency it receives into km/h, Hz per km/h. Default: twice
    /// Eq. 2 (the paper: the emulated signal is "two times lower" than the real TSS signal),
    /// so the EC reads the emulated signal as half the speed and never restricts.
    pub ec_tss_hz_per_kmh: f64,
}

impl Default for IgnitionParams {
    fn default() -> Self {
        let eq2_hz_per_kmh = f64::from(vc_ecu::tss_emulation::emulated_tss_hz(1.0));
        Self {
            map_rpm: vec![1500.0, 4000.0, 6000.0, 7000.0, 9000.0],
            map_advance_deg: vec![10.0, 9.0, 6.0, 5.0, 5.0],
            mbt_rpm: vec![1500.0, 4000.0, 7000.0, 9000.0],
            mbt_advance_deg: vec![15.0, 22.0, 26.0, 28.0],
            spark_loss_per_deg2: 2.0e-4,
            ec_limit_kmh: f64::from(vc_ecu::params::V_MAX_KMH),
            ec_retard_start_below_kmh: 1.0,
            ec_kp_deg_per_kmh: 8.0,
            ec_ki_deg_per_kmh_s: 20.0,
            ec_max_retard_deg: 40.0,
            ec_tss_filter_s: 0.1,
            ec_tss_hz_per_kmh: 2.0 * eq2_hz_per_kmh,
        }
    }
}

/// TVA and TPS.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorParams {
    /// TVA first-order time constant, s (choice: with the rate limit a full 0-100 % step is within
    /// 0.4 % after 60 ms; paper: positions within 60 ms at 99.63 % accuracy).
    pub tva_time_constant_s: f64,
    /// TVA slew-rate limit, % per s (choice: stepper speed).
    pub tva_rate_pct_per_s: f64,
    /// TVA position report noise (1 sigma), % (paper: 99.63 % positioning accuracy).
    pub tva_noise_pct: f64,
    /// TPS channel noise (1 sigma), % (paper: 99.84 % measuring accuracy).
    pub tps_noise_pct: f64,
    /// Time constant of the rider's hand on the grip, s (choice).
    pub grip_time_constant_s: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            tva_time_constant_s: 0.010,
            tva_rate_pct_per_s: 5000.0,
            tva_noise_pct: 0.1,
            tps_noise_pct: 0.05,
            grip_time_constant_s: 0.08,
        }
    }
}

/// Wheel-speed sensors, battery.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorParams {
    /// Edge timing jitter of the front WSS (1 sigma), us (choice).
    pub wss_jitter_us: f64,
    /// Tooth-spacing error of the 48-step disc (1 sigma of each tooth's angle error,
    /// fraction of one step) (choice).
    pub wss_tooth_error: f64,
    /// Angular offset of sensor B against sensor A, fraction of a step (choice).
    pub wss_b_offset_steps: f64,
    /// Battery voltage with the engine running (charging), V (choice).
    pub battery_running_v: f64,
    /// Battery voltage at idle, V (choice).
    pub battery_idle_v: f64,
    /// Battery voltage noise (1 sigma), V (choice).
    pub battery_noise_v: f64,
    /// IMU accelerometer noise (1 sigma), m/s^2 (choice).
    pub imu_accel_noise: f64,
    /// IMU gyro noise (1 sigma), deg/s (choice).
    pub imu_gyro_noise: f64,
    /// IMU gyro bias left after the chip's factory trim (1 sigma of each axis' constant
    /// offset, drawn per seed), deg/s (choice; the attitude filter turns a bias `b` into a
    /// steady error of about `b` x its 1 s time constant).
    pub imu_gyro_bias_dps: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            wss_jitter_us: 2.0,
            wss_tooth_error: 0.002,
            wss_b_offset_steps: 0.37,
            battery_running_v: 13.8,
            battery_idle_v: 12.6,
            battery_noise_v: 0.05,
            imu_accel_noise: 0.05,
            imu_gyro_noise: 0.2,
            imu_gyro_bias_dps: 0.1,
        }
    }
}

/// Solver.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrationParams {
    /// Fixed step of the semi-implicit Euler integration, us (choice: 1 ms).
    pub step_us: u64,
}

impl Default for IntegrationParams {
    fn default() -> Self {
        Self { step_us: 1000 }
    }
}

impl SimParams {
    /// Parse a TOML override; missing keys keep their defaults. `origin` names the text in
    /// errors (the TOML error, with line, column and key, is the source).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, SimError> {
        toml::from_str(text).map_err(|e| SimError::Params {
            origin: origin.to_string(),
            source: Box::new(e),
        })
    }

    /// Read a TOML override file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Total mass m_sc + m_r, kg.
    pub fn mass_kg(&self) -> f64 {
        self.vehicle.mass_scooter_kg + self.vehicle.mass_rider_kg
    }

    /// Mass plus the wheels' rotational inertia (J_f + J_r) / r^2, kg (Eq. 4).
    pub fn effective_mass_kg(&self) -> f64 {
        let r = wheel_radius_m();
        self.mass_kg()
            + (self.vehicle.inertia_front_kgm2 + self.vehicle.inertia_rear_kgm2) / (r * r)
    }
}

/// Linear interpolation in a table, held constant beyond its ends (empty table: 0).
pub fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len().min(ys.len());
    if n == 0 {
        return 0.0;
    }
    let (x0, y0) = (xs[0], ys[0]);
    if x <= x0 {
        return y0;
    }
    for i in 1..n {
        if x <= xs[i] {
            let (xa, ya, xb, yb) = (xs[i - 1], ys[i - 1], xs[i], ys[i]);
            if xb <= xa {
                return yb;
            }
            return ya + (yb - ya) * (x - xa) / (xb - xa);
        }
    }
    ys[n - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_overrides_a_subset_and_rejects_unknown_keys() {
        let p = SimParams::from_toml(
            "[engine]\nbeta = 0.15\n[vehicle]\nhead_wind_m_s = 3.0\n",
            "t.toml",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.engine.beta, 0.15);
        assert_eq!(p.vehicle.head_wind_m_s, 3.0);
        assert_eq!(p.vehicle.mass_scooter_kg, 99.0);
        let err =
            SimParams::from_toml("[engine]\nbetta = 1.0\n", "t.toml").expect_err("unknown key");
        assert_eq!(err.to_string(), "parameter file t.toml");
        let cause = std::error::Error::source(&err).map(ToString::to_string);
        assert!(
            cause.as_deref().is_some_and(|c| c.contains("betta")),
            "{cause:?}"
        );
    }

    #[test]
    fn road_overlay_and_butterfly_come_from_the_toml() {
        let p = SimParams::from_toml(
            "[road]\ngradient = [[100.0, 0.0], [200.0, 4.0]]\n[engine]\nbutterfly_area_scale = 0.85\n",
            "t.toml",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.road.gradient_pct(0.0), 0.0);
        assert!((p.road.gradient_pct(150.0) - 2.0).abs() < 1e-12);
        assert_eq!(p.road.gradient_pct(1e6), 4.0);
        assert_eq!(p.engine.butterfly_area_scale, 0.85);
        assert_eq!(SimParams::default().road.gradient_pct(50.0), 0.0);
        assert!(SimParams::from_toml("[road]\ngradient = [[1.0]]\n", "t.toml").is_err());
    }

    #[test]
    fn effective_mass_includes_the_wheels() {
        let p = SimParams::default();
        assert!(
            (p.effective_mass_kg() - 211.3).abs() < 0.1,
            "{}",
            p.effective_mass_kg()
        );
    }
}
