//! Welch's t-test between the two modes' per-ride fuel consumption, as the paper's road-test
//! table compares them (mean and spread of each mode's rides).
//!
//! The 97.5 % quantile of Student's t comes from the Cornish-Fisher expansion in 1/df
//! (Abramowitz & Stegun 26.7.5, four terms): a closed form of `sqrt` and powers, so that the
//! SQL engines compute the very same interval from `schemas/fleet.sql` (none of them has a t
//! quantile function). It is within 1 % of the exact quantile for df >= 2 and within 0.05 %
//! for df >= 5 (tested below against tabulated values).

/// Two-sided 95 % interval.
pub const CONFIDENCE: f64 = 0.95;

/// The standard normal 97.5 % quantile.
pub const Z_975: f64 = 1.959_963_984_540_054;

/// Student's t 97.5 % quantile for `df` degrees of freedom (Cornish-Fisher, see the module).
pub fn t_975(df: f64) -> f64 {
    let z = Z_975;
    let g1 = (z.powi(3) + z) / 4.0;
    let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
    let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
    let g4 = (79.0 * z.powi(9) + 776.0 * z.powi(7) + 1482.0 * z.powi(5)
        - 1920.0 * z.powi(3)
        - 945.0 * z)
        / 92160.0;
    z + g1 / df + g2 / df.powi(2) + g3 / df.powi(3) + g4 / df.powi(4)
}

/// Count, mean and sample variance of one mode's per-ride l/100 km.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub n: u64,
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
}

impl Moments {
    /// From a count, mean and sample variance (as an engine's group-by gives them).
    pub fn from_var(n: u64, mean: f64, var: f64) -> Moments {
        let m2 = if n > 1 { var * (n - 1) as f64 } else { 0.0 };
        Moments { n, mean, m2 }
    }

    /// Chan et al.'s pairwise update: the moments of both groups together.
    pub fn merge(self, other: Moments) -> Moments {
        if self.n == 0 {
            return other;
        }
        if other.n == 0 {
            return self;
        }
        let n = self.n + other.n;
        let delta = other.mean - self.mean;
        let mean = self.mean + delta * other.n as f64 / n as f64;
        let m2 = self.m2 + other.m2 + delta * delta * (self.n as f64 * other.n as f64) / n as f64;
        Moments { n, mean, m2 }
    }

    /// Sample variance (n - 1), if n >= 2.
    pub fn var(&self) -> Option<f64> {
        (self.n >= 2).then(|| self.m2 / (self.n - 1) as f64)
    }
}

/// The VC saving of one box and month: how much less fuel per 100 km the VC rides used than
/// the original rides, relative to the original mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Saving {
    /// (original - vc) / original, %.
    pub percent: f64,
    /// 95 % interval of `percent` (Welch), %.
    pub ci_low_percent: f64,
    pub ci_high_percent: f64,
    /// Welch's t statistic of original - vc.
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
}

/// Welch's test of `original` against `vc`; None unless both have >= 2 rides and a spread.
pub fn saving(original: &Moments, vc: &Moments) -> Option<Saving> {
    let a = original.var()? / original.n as f64;
    let b = vc.var()? / vc.n as f64;
    let se = (a + b).sqrt();
    if se <= 0.0 || original.mean == 0.0 {
        return None;
    }
    let df =
        (a + b).powi(2) / (a.powi(2) / (original.n - 1) as f64 + b.powi(2) / (vc.n - 1) as f64);
    let diff = original.mean - vc.mean;
    let half = t_975(df) * se;
    let percent = |x: f64| 100.0 * x / original.mean;
    Some(Saving {
        percent: percent(diff),
        ci_low_percent: percent(diff - half),
        ci_high_percent: percent(diff + half),
        t: diff / se,
        df,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quantile_is_close_to_the_tabulated_values() {
        // Student's t, 0.975 quantile (standard tables).
        let table = [
            (2.0, 4.302_653, 0.01),
            (5.0, 2.570_582, 5e-4),
            (10.0, 2.228_139, 5e-5),
            (30.0, 2.042_272, 1e-6),
            (120.0, 1.979_930, 1e-6),
        ];
        for (df, exact, tolerance) in table {
            let rel = (t_975(df) - exact).abs() / exact;
            assert!(
                rel < tolerance,
                "df {df}: {} vs {exact} ({rel:e})",
                t_975(df)
            );
        }
    }

    fn moments(xs: &[f64]) -> Moments {
        xs.iter().fold(Moments::default(), |m, &x| {
            m.merge(Moments {
                n: 1,
                mean: x,
                m2: 0.0,
            })
        })
    }

    #[test]
    fn merged_moments_equal_the_direct_ones() {
        let xs = [2.1, 2.5, 2.2, 2.9, 2.4, 2.6];
        let m = moments(&xs);
        let mean = xs.iter().sum::<f64>() / 6.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0;
        assert!((m.mean - mean).abs() < 1e-15);
        assert!((m.var().unwrap() - var).abs() < 1e-15);
        let split = moments(&xs[..2]).merge(moments(&xs[2..]));
        assert!((split.var().unwrap() - var).abs() < 1e-15);
    }

    #[test]
    fn welch_matches_a_hand_computed_case() {
        // original: mean 3, var 0.25, n 5; vc: mean 2.5, var 0.09, n 4.
        let o = Moments::from_var(5, 3.0, 0.25);
        let v = Moments::from_var(4, 2.5, 0.09);
        let s = saving(&o, &v).unwrap();
        let (a, b) = (0.25 / 5.0, 0.09 / 4.0);
        let df = (a + b) * (a + b) / (a * a / 4.0 + b * b / 3.0);
        assert!((s.df - df).abs() < 1e-12, "{}", s.df);
        assert!((s.percent - 100.0 * 0.5 / 3.0).abs() < 1e-12);
        assert!((s.t - 0.5 / (a + b).sqrt()).abs() < 1e-12);
        assert!(s.ci_low_percent < s.percent && s.percent < s.ci_high_percent);
        let half = (s.ci_high_percent - s.ci_low_percent) / 2.0;
        assert!((half - 100.0 * t_975(df) * (a + b).sqrt() / 3.0).abs() < 1e-12);
    }

    #[test]
    fn no_saving_without_two_rides_of_each_mode_or_without_spread() {
        let two = Moments::from_var(2, 3.0, 0.1);
        assert_eq!(saving(&Moments::from_var(1, 3.0, 0.0), &two), None);
        assert_eq!(saving(&two, &Moments::default()), None);
        let flat = Moments::from_var(3, 3.0, 0.0);
        assert_eq!(saving(&flat, &flat), None);
    }
}
