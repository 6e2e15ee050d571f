//! The live eco-score: the ride's time and fuel per speed band, scored with the shared
//! `eco-score` model against the original-mode reference the HMI carries.
//!
//! Time comes from `MECU_Velocity` (the front-wheel speed, 20 ms), fuel from `MB_Engine`
//! (`FuelRate` over its 100 ms period), attributed to the speed band of the last velocity.
//! A gap longer than the message's receive timeout adds nothing: the HMI does not guess what
//! it did not see.

use eco_score::{Reference, SpeedProfile, BANDS};
use scooter_bus::messages::{MB_ENGINE, MECU_VELOCITY};

/// Saved fuel at which the leaf is fully built, ml *(choice: about the saving of 10 km of
/// urban riding in velocity-control mode)*.
pub const LEAF_FULL_ML: f64 = 50.0;

/// Original-mode fuel rate per speed band, ul/s, of the bundled original-mode road cycle
/// (`sample-logs/road-cycle-original`, pooled as `mb-report` pools original rides). The
/// mb-report test `hmi_reference` re-derives it from that log and fails when it drifts.
pub const ORIGINAL_MODE_RATES_UL_PER_S: [Option<f64>; BANDS] = [
    Some(9.8692),
    Some(154.6452),
    Some(145.0828),
    Some(144.1850),
    Some(164.2403),
    Some(77.3767),
    Some(110.1435),
    Some(239.9474),
    Some(266.2117),
    Some(278.2455),
];

/// The reference the HMI scores against.
pub const ORIGINAL_MODE_REFERENCE: Reference = Reference {
    rate_ul_per_s: ORIGINAL_MODE_RATES_UL_PER_S,
};

const MAX_VELOCITY_GAP_US: u64 = crate::rx_timeout_us(&MECU_VELOCITY);
const MAX_ENGINE_GAP_US: u64 = crate::rx_timeout_us(&MB_ENGINE);

/// Accumulates the ride's speed profile from the bus.
#[derive(Clone, Debug)]
pub struct EcoMeter {
    reference: Reference,
    profile: SpeedProfile,
    /// Time and speed of the last valid velocity.
    last_velocity: Option<(u64, f64)>,
    last_engine_us: Option<u64>,
}

impl EcoMeter {
    /// A meter scoring against `reference`.
    pub const fn new(reference: Reference) -> Self {
        Self {
            reference,
            profile: SpeedProfile {
                bands: [eco_score::BandTally {
                    time_s: 0.0,
                    fuel_ul: 0.0,
                }; BANDS],
            },
            last_velocity: None,
            last_engine_us: None,
        }
    }

    /// A velocity sample; invalid samples end the current stretch.
    pub fn on_velocity(&mut self, now_us: u64, speed_kmh: f32, valid: bool) {
        if let Some((t, v)) = self.last_velocity {
            let dt_us = now_us.saturating_sub(t);
            if dt_us <= MAX_VELOCITY_GAP_US {
                self.profile.add_time(v, dt_us as f64 * 1e-6);
            }
        }
        self.last_velocity = valid.then_some((now_us, f64::from(speed_kmh)));
    }

    /// A fuel-rate sample, the flow over the period that ends now.
    pub fn on_fuel_rate(&mut self, now_us: u64, fuel_rate_l_per_h: f32) {
        if let (Some(t), Some((_, v))) = (self.last_engine_us, self.last_velocity) {
            let dt_us = now_us.saturating_sub(t);
            if dt_us <= MAX_ENGINE_GAP_US {
                // l/h -> ul/s is 1e6 / 3600.
                let ul = f64::from(fuel_rate_l_per_h) * (1e6 / 3600.0) * (dt_us as f64 * 1e-6);
                self.profile.add_fuel(v, ul);
            }
        }
        self.last_engine_us = Some(now_us);
    }

    /// The ride so far.
    pub fn profile(&self) -> &SpeedProfile {
        &self.profile
    }

    /// The score so far; None before any time in a covered band.
    pub fn score(&self) -> Option<eco_score::Score> {
        self.reference.score(&self.profile)
    }

    /// Saved fuel so far, ml (0 before a score).
    pub fn saved_ml(&self) -> f64 {
        self.score().map_or(0.0, |s| s.saved_ul / 1000.0)
    }

    /// Leaf fill 0..=1 for `saved_ml`.
    pub fn leaf(saved_ml: f64) -> f64 {
        (saved_ml / LEAF_FULL_ML).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(rate: f64) -> Reference {
        Reference {
            rate_ul_per_s: [Some(rate); BANDS],
        }
    }

    #[test]
    fn fuel_against_reference_by_hand() {
        // 10 s at 30 km/h, 20 ms velocity frames, 100 ms engine frames at 0.9 l/h = 250 ul/s;
        // the reference burns 312.5 ul/s: expected 3125 ul, used 2500 ul, 20 % saved.
        let mut m = EcoMeter::new(reference(312.5));
        for i in 0..=500u64 {
            m.on_velocity(i * 20_000, 30.0, true);
            if i % 5 == 0 {
                m.on_fuel_rate(i * 20_000, 0.9);
            }
        }
        let s = m.score().unwrap();
        assert!((s.expected_ul - 3125.0).abs() < 1e-6, "{s:?}");
        // 0.9 l/h arrives as an f32: agreement to its precision.
        assert!((s.score_percent - 20.0).abs() < 1e-4, "{s:?}");
        assert!((m.saved_ml() - 0.625).abs() < 1e-6);
    }

    #[test]
    fn gaps_and_invalid_speeds_add_nothing() {
        let mut m = EcoMeter::new(reference(100.0));
        m.on_velocity(0, 30.0, true);
        m.on_velocity(1_000_000, 30.0, true); // 1 s gap: beyond the 200 ms timeout
        m.on_velocity(1_020_000, 30.0, false);
        m.on_velocity(1_040_000, 30.0, true); // after an invalid sample: no stretch
        let total: f64 = m.profile().bands.iter().map(|b| b.time_s).sum();
        assert!((total - 0.02).abs() < 1e-12, "{total}");
    }

    #[test]
    fn leaf_is_clamped() {
        assert_eq!(EcoMeter::leaf(-3.0), 0.0);
        assert_eq!(EcoMeter::leaf(LEAF_FULL_ML * 0.5), 0.5);
        assert_eq!(EcoMeter::leaf(LEAF_FULL_ML * 3.0), 1.0);
    }
}
