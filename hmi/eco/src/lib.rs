//! The eco-score: fuel saved against what original mode would have used for the same speed
//! profile. One model for the HMI, which scores the ride live on the dashboard, and for
//! `mb-report`, which scores logged rides.
//!
//! A ride is reduced to its [`SpeedProfile`]: time and fuel in each speed band
//! ([`SPEED_BAND_EDGES_KMH`]). The original-mode [`Reference`] is a fuel rate (ul/s) per band,
//! pooled from original-mode driving; a band is used only with at least [`MIN_REFERENCE_S`] of
//! reference time. A ride's expected fuel is the sum over the covered bands of its time in the
//! band times the reference rate, and its score is
//!
//! ```text
//! score_percent = (expected - actual) / expected * 100
//! ```
//!
//! Original-mode driving scores about 0 against its own reference; a positive score is fuel
//! saved. The score ignores differences in acceleration, gradient and stops within a band: it
//! is rider feedback, not a substitute for a ride-by-ride comparison.
#![no_std]
#![forbid(unsafe_code)]

/// Upper edges of the speed bands, km/h; a last band takes everything above.
pub const SPEED_BAND_EDGES_KMH: [f64; 9] = [2.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 44.0];

/// Number of speed bands.
pub const BANDS: usize = SPEED_BAND_EDGES_KMH.len() + 1;

/// Least reference time in a band for the band to be used, s.
pub const MIN_REFERENCE_S: f64 = 5.0;

/// The band of a speed (km/h); a NaN goes into the last band, as any speed above the edges.
pub fn band_index(speed_kmh: f64) -> usize {
    SPEED_BAND_EDGES_KMH
        .iter()
        .position(|edge| speed_kmh < *edge)
        .unwrap_or(SPEED_BAND_EDGES_KMH.len())
}

/// Time and fuel in one speed band.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BandTally {
    /// Time spent in the band, s.
    pub time_s: f64,
    /// Fuel injected while in the band, ul.
    pub fuel_ul: f64,
}

/// Time and fuel per speed band: what the score needs of a ride.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedProfile {
    /// Indexed by [`band_index`].
    pub bands: [BandTally; BANDS],
}

impl SpeedProfile {
    /// Adds `dt_s` seconds spent at `speed_kmh`.
    pub fn add_time(&mut self, speed_kmh: f64, dt_s: f64) {
        self.bands[band_index(speed_kmh)].time_s += dt_s;
    }

    /// Adds `fuel_ul` injected at `speed_kmh`.
    pub fn add_fuel(&mut self, speed_kmh: f64, fuel_ul: f64) {
        self.bands[band_index(speed_kmh)].fuel_ul += fuel_ul;
    }

    /// Adds another profile band by band (pooling rides).
    pub fn merge(&mut self, other: &SpeedProfile) {
        for (a, b) in self.bands.iter_mut().zip(other.bands.iter()) {
            a.time_s += b.time_s;
            a.fuel_ul += b.fuel_ul;
        }
    }
}

/// Original-mode fuel rate per speed band, ul/s; None where the reference has too little time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Indexed by [`band_index`].
    pub rate_ul_per_s: [Option<f64>; BANDS],
}

/// A ride's eco-score against a [`Reference`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    /// Fuel saved against the original-mode expectation, % (negative = more fuel).
    pub score_percent: f64,
    /// Saved fuel over the covered bands, ul (negative = more fuel).
    pub saved_ul: f64,
    /// Expected fuel in original mode over the covered bands, ul.
    pub expected_ul: f64,
    /// Share of the ride's time in bands the reference covers, %.
    pub coverage_percent: f64,
}

impl Reference {
    /// The reference of pooled original-mode driving: the rate of each band with at least
    /// [`MIN_REFERENCE_S`] of time.
    pub fn from_profile(pooled: &SpeedProfile) -> Reference {
        let mut rate_ul_per_s = [None; BANDS];
        for (rate, band) in rate_ul_per_s.iter_mut().zip(pooled.bands.iter()) {
            if band.time_s >= MIN_REFERENCE_S {
                *rate = Some(band.fuel_ul / band.time_s);
            }
        }
        Reference { rate_ul_per_s }
    }

    /// The score of `ride`; None when no time of the ride falls in a covered band or the
    /// expected fuel there is zero.
    pub fn score(&self, ride: &SpeedProfile) -> Option<Score> {
        let (mut expected, mut actual, mut covered_s, mut total_s) = (0.0, 0.0, 0.0, 0.0);
        for (band, rate) in ride.bands.iter().zip(self.rate_ul_per_s.iter()) {
            total_s += band.time_s;
            if let Some(rate) = rate {
                expected += band.time_s * rate;
                actual += band.fuel_ul;
                covered_s += band.time_s;
            }
        }
        // Also rejects NaN sums.
        if !(expected > 0.0 && total_s > 0.0) {
            return None;
        }
        Some(Score {
            score_percent: (expected - actual) / expected * 100.0,
            saved_ul: expected - actual,
            expected_ul: expected,
            coverage_percent: covered_s / total_s * 100.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_band(band: usize, time_s: f64, fuel_ul: f64) -> SpeedProfile {
        let mut p = SpeedProfile::default();
        p.bands[band] = BandTally { time_s, fuel_ul };
        p
    }

    #[test]
    fn bands_by_upper_edge() {
        assert_eq!(band_index(0.0), 0);
        assert_eq!(band_index(2.0), 1);
        assert_eq!(band_index(12.0), 2);
        assert_eq!(band_index(44.9), BANDS - 1);
        assert_eq!(band_index(f64::NAN), BANDS - 1);
    }

    #[test]
    fn score_by_hand() {
        // Reference: 100 s at the top band, 1000 ul -> 10 ul/s. Ride: 50 s there, 400 ul;
        // expected 500 ul, saved 100 ul = 20 %.
        let reference = Reference::from_profile(&one_band(BANDS - 1, 100.0, 1000.0));
        let s = reference.score(&one_band(BANDS - 1, 50.0, 400.0)).unwrap();
        assert!((s.score_percent - 20.0).abs() < 1e-9);
        assert!((s.saved_ul - 100.0).abs() < 1e-9);
        assert!((s.expected_ul - 500.0).abs() < 1e-9);
        assert!((s.coverage_percent - 100.0).abs() < 1e-9);
    }

    #[test]
    fn reference_scores_zero_against_itself() {
        let mut pooled = one_band(3, 60.0, 700.0);
        pooled.merge(&one_band(7, 30.0, 900.0));
        let reference = Reference::from_profile(&pooled);
        assert!(reference.score(&pooled).unwrap().score_percent.abs() < 1e-9);
    }

    #[test]
    fn short_and_uncovered_bands_are_excluded() {
        let reference = Reference::from_profile(&one_band(3, MIN_REFERENCE_S * 0.5, 100.0));
        assert_eq!(reference.rate_ul_per_s[3], None);
        let reference = Reference::from_profile(&one_band(3, 100.0, 1000.0));
        assert_eq!(reference.score(&one_band(5, 50.0, 400.0)), None);
        // Half the ride's time in the covered band.
        let mut ride = one_band(3, 10.0, 80.0);
        ride.merge(&one_band(5, 10.0, 80.0));
        let s = reference.score(&ride).unwrap();
        assert!((s.coverage_percent - 50.0).abs() < 1e-9);
        assert!((s.score_percent - 20.0).abs() < 1e-9);
    }

    #[test]
    fn profile_accumulates_by_speed() {
        let mut p = SpeedProfile::default();
        p.add_time(12.0, 0.02);
        p.add_time(12.5, 0.02);
        p.add_fuel(12.0, 3.5);
        assert!((p.bands[2].time_s - 0.04).abs() < 1e-12);
        assert_eq!(p.bands[2].fuel_ul, 3.5);
        assert_eq!(p.bands[0], BandTally::default());
    }
}
