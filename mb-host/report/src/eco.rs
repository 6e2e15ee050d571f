//! The eco-score: fuel saved against what original mode would have used for the same speed
//! profile.
//!
//! The model (speed bands, reference rates, score) is the `eco-score` crate, the same the HMI
//! scores the ride with live. Here the reference is measured, not modelled: the fuel rate (ul/s)
//! of original-mode rides in each speed band, pooled over all original-mode rides given. A
//! ride's expected fuel is the sum over bands of its time in the band times the reference rate;
//! its score is
//!
//! ```text
//! eco_score_percent = (expected - actual) / expected * 100
//! ```
//!
//! over the bands the reference covers (at least [`MIN_REFERENCE_S`] of reference time). An
//! original-mode ride scores about 0 against its own mode; a positive score is fuel saved. The
//! score ignores differences in acceleration, gradient and stops within a band, so it is a rider
//! feedback figure, not a substitute for compare's ride-by-ride table.

use serde::Serialize;

use crate::analysis::{Mode, RideAccumulator};

pub use eco_score::MIN_REFERENCE_S;

/// Reference fuel rates per speed band, from original-mode rides.
#[derive(Clone, Debug, PartialEq)]
pub struct EcoReference {
    /// The rates, in the model shared with the HMI.
    pub model: eco_score::Reference,
    /// Number of original-mode rides pooled.
    pub rides: usize,
}

/// A ride's eco-score.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EcoScore {
    /// Fuel saved against the original-mode expectation, % (negative = more fuel).
    pub score_percent: f64,
    /// Saved fuel, ml.
    pub saved_ml: f64,
    /// Expected fuel in original mode over the covered time, ml.
    pub expected_ml: f64,
    /// Share of the ride's time in bands the reference covers, %.
    pub coverage_percent: f64,
    /// Original-mode rides in the reference.
    pub reference_rides: usize,
}

/// A ride's time and fuel per speed band, as the eco-score model takes them.
pub fn speed_profile(ride: &RideAccumulator) -> eco_score::SpeedProfile {
    let mut profile = eco_score::SpeedProfile::default();
    for (band, bin) in profile.bands.iter_mut().zip(ride.speed_bins.iter()) {
        band.time_s = bin.time_s;
        band.fuel_ul = bin.fuel_ul;
    }
    profile
}

impl EcoReference {
    /// Pools the original-mode rides (not mixed, with fuel) of `rides`; None when there is none.
    pub fn from_rides<'a>(
        rides: impl IntoIterator<Item = &'a RideAccumulator>,
    ) -> Option<EcoReference> {
        let mut pooled = eco_score::SpeedProfile::default();
        let mut n = 0;
        for r in rides {
            if r.dominant_mode() != (Some(Mode::Original), false) || r.injections == 0 {
                continue;
            }
            n += 1;
            pooled.merge(&speed_profile(r));
        }
        (n > 0).then(|| EcoReference {
            model: eco_score::Reference::from_profile(&pooled),
            rides: n,
        })
    }

    /// The score of a ride; None without fuel or without any covered band.
    pub fn score(&self, ride: &RideAccumulator) -> Option<EcoScore> {
        if ride.injections == 0 {
            return None;
        }
        let s = self.model.score(&speed_profile(ride))?;
        Some(EcoScore {
            score_percent: s.score_percent,
            saved_ml: s.saved_ul / 1000.0,
            expected_ml: s.expected_ul / 1000.0,
            coverage_percent: s.coverage_percent,
            reference_rides: self.rides,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eco_score::BANDS;

    fn ride(mode: Mode, band: usize, time_s: f64, fuel_ul: f64) -> RideAccumulator {
        let mut r = RideAccumulator::default();
        r.mode_s[if mode == Mode::Original { 0 } else { 1 }] = time_s;
        r.injections = 1;
        r.speed_bins[band].time_s = time_s;
        r.speed_bins[band].fuel_ul = fuel_ul;
        r
    }

    #[test]
    fn score_by_hand() {
        // Original: 100 s at the top band, 1000 ul -> 10 ul/s. VC: 50 s there, 400 ul; expected
        // 500 ul, saved 100 ul = 20 %.
        let orig = ride(Mode::Original, BANDS - 1, 100.0, 1000.0);
        let vc = ride(Mode::Vc, BANDS - 1, 50.0, 400.0);
        let reference = EcoReference::from_rides([&orig, &vc]).unwrap();
        assert_eq!(reference.rides, 1);
        let s = reference.score(&vc).unwrap();
        assert!((s.score_percent - 20.0).abs() < 1e-9);
        assert!((s.saved_ml - 0.1).abs() < 1e-12);
        assert!((s.coverage_percent - 100.0).abs() < 1e-9);
        // The reference ride scores 0 against itself.
        assert!(reference.score(&orig).unwrap().score_percent.abs() < 1e-9);
    }

    #[test]
    fn uncovered_bands_are_excluded() {
        let orig = ride(Mode::Original, 3, 100.0, 1000.0);
        let vc = ride(Mode::Vc, 5, 50.0, 400.0);
        let reference = EcoReference::from_rides([&orig]).unwrap();
        assert_eq!(reference.score(&vc), None);
        assert!(EcoReference::from_rides([&vc]).is_none());
    }
}
