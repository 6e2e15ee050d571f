//! Fuel per injection from the logged pulse width, and the inverse for the simulator.
//!
//! rusEFI's injector model (docs/design.md §8):
//!
//! ```text
//! mass   = flow * (pulse_width - dead_time(V_batt)),   flow = static_flow * sqrt(dp / dp_ref)
//! volume = mass / density(15 C)                         (the paper references volumes to +15 C)
//! ```
//!
//! A pulse no longer than the dead time injects nothing. The report (`mb-report`), the MCAP
//! converter (`/engine/injection.fuel_ul`) and the simulator's injector (`mb-sim`) all go through
//! [`FuelModel`], so the three agree by construction.

use crate::calibration::{Calibration, FuelProperties, InjectorCalibration};

/// Reference temperature of all fuel volumes, C.
pub const REFERENCE_TEMPERATURE_C: f64 = 15.0;

impl InjectorCalibration {
    /// Dead time at a battery voltage, ms: linear interpolation in the table, held constant
    /// beyond its ends. A non-finite voltage falls back to `default_battery_v`.
    pub fn dead_time_ms_at(&self, battery_v: f64) -> f64 {
        let v = if battery_v.is_finite() {
            battery_v
        } else {
            self.default_battery_v
        };
        let points = self
            .dead_time_battery_v
            .iter()
            .zip(self.dead_time_ms.iter());
        let mut previous: Option<(f64, f64)> = None;
        for (&bv, &t) in points {
            if v <= bv {
                return match previous {
                    None => t,
                    Some((pv, pt)) => pt + (t - pt) * (v - pv) / (bv - pv),
                };
            }
            previous = Some((bv, t));
        }
        // Above the table (or an empty table, which validation rejects).
        previous.map_or(0.0, |(_, t)| t)
    }

    /// Mass flow of the open injector at the service pressure difference, mg/ms.
    pub fn flow_mg_per_ms(&self) -> f64 {
        // g/min -> mg/ms: 1000 mg / 60000 ms.
        self.static_flow_g_per_min / 60.0 * (self.delta_p_kpa / self.reference_delta_p_kpa).sqrt()
    }
}

impl FuelProperties {
    /// Density at a fuel temperature, kg/l: `rho_15 / (1 + beta (T - 15))`.
    pub fn density_at(&self, temperature_c: f64) -> f64 {
        self.density_15c_kg_per_l
            / (1.0 + self.thermal_expansion_per_k * (temperature_c - REFERENCE_TEMPERATURE_C))
    }

    /// A volume referenced to +15 C expressed at another fuel temperature (same mass).
    pub fn volume_at(&self, volume_15c: f64, temperature_c: f64) -> f64 {
        volume_15c
            * (1.0 + self.thermal_expansion_per_k * (temperature_c - REFERENCE_TEMPERATURE_C))
    }
}

/// The injector and fuel model of one calibration, ready for per-pulse use.
#[derive(Clone, Debug, PartialEq)]
pub struct FuelModel {
    injector: InjectorCalibration,
    flow_mg_per_ms: f64,
    density_15c: f64,
}

impl FuelModel {
    /// Builds the model from a (validated) calibration.
    pub fn new(calibration: &Calibration) -> FuelModel {
        FuelModel {
            injector: calibration.injector.clone(),
            flow_mg_per_ms: calibration.injector.flow_mg_per_ms(),
            density_15c: calibration.fuel.density_15c_kg_per_l,
        }
    }

    /// The model a log's own header implies: the documented defaults overridden by every value
    /// the box recorded (the converter's `/engine/injection.fuel_ul` and the report's default).
    pub fn from_log_header(
        header: &mb_log::header::Calibration,
    ) -> Result<FuelModel, crate::calibration::CalibrationError> {
        Ok(FuelModel::new(
            &Calibration::default().with_log_header(header)?,
        ))
    }

    /// Volume of a logged pulse (`width_us`, latest battery voltage in mV if any), ul at +15 C.
    pub fn volume_ul_logged(&self, width_us: u32, battery_mv: Option<u16>) -> f64 {
        let battery_v = battery_mv.map_or(self.default_battery_v(), |mv| f64::from(mv) / 1000.0);
        self.volume_ul(f64::from(width_us), battery_v)
    }

    /// Battery voltage assumed when none was logged, V.
    pub fn default_battery_v(&self) -> f64 {
        self.injector.default_battery_v
    }

    /// Dead time at a battery voltage, us.
    pub fn dead_time_us(&self, battery_v: f64) -> f64 {
        self.injector.dead_time_ms_at(battery_v) * 1000.0
    }

    /// Fuel mass of one injection, mg. Zero for pulses not longer than the dead time (and for
    /// nonsensical widths: negative or not finite).
    pub fn mass_mg(&self, pulse_width_us: f64, battery_v: f64) -> f64 {
        let open_us = pulse_width_us - self.dead_time_us(battery_v);
        if open_us.is_finite() && open_us > 0.0 {
            self.flow_mg_per_ms * open_us / 1000.0
        } else {
            0.0
        }
    }

    /// Fuel volume of one injection referenced to +15 C, ul (mg / (kg/l) = ul).
    pub fn volume_ul(&self, pulse_width_us: f64, battery_v: f64) -> f64 {
        self.mass_mg(pulse_width_us, battery_v) / self.density_15c
    }

    /// Converts a mass to a volume referenced to +15 C: mg -> ul.
    pub fn mass_to_volume_ul(&self, mass_mg: f64) -> f64 {
        mass_mg / self.density_15c
    }

    /// The pulse width that injects `mass_mg` at `battery_v`, us: the inverse of
    /// [`FuelModel::mass_mg`] for positive masses (zero or negative mass -> zero width, no pulse).
    pub fn pulse_width_us_for_mass(&self, mass_mg: f64, battery_v: f64) -> f64 {
        if mass_mg.is_finite() && mass_mg > 0.0 {
            self.dead_time_us(battery_v) + mass_mg / self.flow_mg_per_ms * 1000.0
        } else {
            0.0
        }
    }

    /// The pulse width that injects `volume_ul` (at +15 C), us.
    pub fn pulse_width_us_for_volume(&self, volume_ul: f64, battery_v: f64) -> f64 {
        self.pulse_width_us_for_mass(volume_ul * self.density_15c, battery_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A calibration with round numbers so that expected values are easy to compute by hand.
    fn round_calibration() -> Calibration {
        let mut c = Calibration::default();
        c.injector.static_flow_g_per_min = 60.0; // 1 mg/ms
        c.injector.reference_delta_p_kpa = 300.0;
        c.injector.delta_p_kpa = 300.0;
        c.injector.dead_time_battery_v = vec![10.0, 14.0];
        c.injector.dead_time_ms = vec![1.0, 0.6];
        c.fuel.density_15c_kg_per_l = 0.75;
        c.validate("test").unwrap();
        c
    }

    #[test]
    fn dead_time_interpolates_and_clamps() {
        let c = round_calibration();
        let inj = &c.injector;
        assert!((inj.dead_time_ms_at(12.0) - 0.8).abs() < 1e-12);
        assert!((inj.dead_time_ms_at(11.0) - 0.9).abs() < 1e-12);
        assert_eq!(inj.dead_time_ms_at(6.0), 1.0);
        assert_eq!(inj.dead_time_ms_at(16.0), 0.6);
        assert_eq!(inj.dead_time_ms_at(14.0), 0.6);
        // NaN voltage uses the default (13.5 V): 1.0 - 0.4 * 3.5 / 4 = 0.65 ms.
        assert!((inj.dead_time_ms_at(f64::NAN) - 0.65).abs() < 1e-12);
    }

    #[test]
    fn default_dead_time_table_reproduces_rusefi_points() {
        let inj = Calibration::default().injector;
        assert!((inj.dead_time_ms_at(6.0) - 3.371).abs() < 1e-12);
        assert!((inj.dead_time_ms_at(8.0) - 1.974).abs() < 1e-12);
        assert!((inj.dead_time_ms_at(10.0) - 1.383).abs() < 1e-12);
        // Midway between 13 V (0.914) and 14 V (0.797).
        assert!((inj.dead_time_ms_at(13.5) - 0.8555).abs() < 1e-12);
    }

    #[test]
    fn mass_and_volume_by_hand() {
        let m = FuelModel::new(&round_calibration());
        // 3000 us at 12 V: 3.0 - 0.8 = 2.2 ms open at 1 mg/ms = 2.2 mg; / 0.75 = 2.9333 ul.
        assert!((m.mass_mg(3000.0, 12.0) - 2.2).abs() < 1e-12);
        assert!((m.volume_ul(3000.0, 12.0) - 2.2 / 0.75).abs() < 1e-12);
        // Shorter than the dead time: nothing.
        assert_eq!(m.mass_mg(700.0, 12.0), 0.0);
        assert_eq!(m.mass_mg(-5.0, 12.0), 0.0);
        assert_eq!(m.mass_mg(f64::INFINITY, 12.0), 0.0);
    }

    #[test]
    fn pressure_scales_flow_by_square_root() {
        let mut c = round_calibration();
        c.injector.delta_p_kpa = 1200.0; // 4x the reference -> 2x flow
        let m = FuelModel::new(&c);
        assert!((m.mass_mg(3000.0, 12.0) - 4.4).abs() < 1e-12);
    }

    #[test]
    fn inverse_round_trips() {
        let m = FuelModel::new(&Calibration::default());
        for &(mass, v) in &[(0.5, 9.0), (3.4, 13.5), (6.0, 14.2), (1e-3, 5.0)] {
            let pw = m.pulse_width_us_for_mass(mass, v);
            assert!((m.mass_mg(pw, v) - mass).abs() < 1e-9, "{mass} mg at {v} V");
            let vol = m.mass_to_volume_ul(mass);
            assert!((m.pulse_width_us_for_volume(vol, v) - pw).abs() < 1e-9);
        }
        assert_eq!(m.pulse_width_us_for_mass(0.0, 13.0), 0.0);
    }

    #[test]
    fn temperature_correction() {
        let f = Calibration::default().fuel;
        // 1000 ul at 15 C is 1000 * (1 + 0.00095 * 10) = 1009.5 ul at 25 C.
        assert!((f.volume_at(1000.0, 25.0) - 1009.5).abs() < 1e-9);
        assert!((f.density_at(15.0) - 0.745).abs() < 1e-12);
        assert!(f.density_at(30.0) < 0.745);
    }

    /// docs/design.md §8: 2.11 l/100 km at ~45 km/h and ~7000 rpm is ~3.4 mg per cycle; the
    /// default injector must deliver that within a plausible share of the four-stroke cycle.
    #[test]
    fn default_injector_is_plausible_at_top_speed() {
        let c = Calibration::default();
        let litres_per_hour = 2.11 / 100.0 * 45.0;
        let cycles_per_hour = 7000.0 / 2.0 * 60.0;
        let mg_per_cycle = litres_per_hour * c.fuel.density_15c_kg_per_l * 1e6 / cycles_per_hour;
        assert!(
            (mg_per_cycle - 3.4).abs() < 0.05,
            "{mg_per_cycle} mg per cycle"
        );
        let m = FuelModel::new(&c);
        let pw_ms = m.pulse_width_us_for_mass(mg_per_cycle, 13.5) / 1000.0;
        let cycle_ms = 60_000.0 / 7000.0 * 2.0;
        let duty = pw_ms / cycle_ms;
        assert!((0.2..0.6).contains(&duty), "pulse {pw_ms} ms, duty {duty}");
    }
}
