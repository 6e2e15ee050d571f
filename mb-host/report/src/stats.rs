//! Small running statistics (Welford), so the report streams a ride in constant memory, and the
//! number formatting the printed report and compare share (signed values, crank angles).

use serde::Serialize;

/// Running count, mean and variance (Welford's algorithm), optionally weighted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Running {
    weight: f64,
    mean: f64,
    m2: f64,
    n: u64,
}

impl Running {
    /// Adds a sample of weight 1.
    pub fn push(&mut self, x: f64) {
        self.push_weighted(x, 1.0);
    }

    /// Adds a sample with a weight (e.g. its duration). Non-finite samples and non-positive
    /// weights are ignored.
    pub fn push_weighted(&mut self, x: f64, w: f64) {
        if !x.is_finite() || !w.is_finite() || w <= 0.0 {
            return;
        }
        self.n += 1;
        self.weight += w;
        let delta = x - self.mean;
        self.mean += delta * w / self.weight;
        self.m2 += w * delta * (x - self.mean);
    }

    /// Merges another accumulator (pooled statistics over rides).
    pub fn merge(&mut self, other: &Running) {
        if other.weight <= 0.0 {
            return;
        }
        if self.weight <= 0.0 {
            *self = *other;
            return;
        }
        let weight = self.weight + other.weight;
        let delta = other.mean - self.mean;
        self.mean += delta * other.weight / weight;
        self.m2 += other.m2 + delta * delta * self.weight * other.weight / weight;
        self.weight = weight;
        self.n += other.n;
    }

    /// Number of samples.
    pub fn n(&self) -> u64 {
        self.n
    }

    /// Mean, None without samples.
    pub fn mean(&self) -> Option<f64> {
        (self.n > 0).then_some(self.mean)
    }

    /// Standard deviation (population for weighted samples, sample (n-1) for unit weights
    /// with n >= 2), None with fewer than 2 samples.
    pub fn std_dev(&self) -> Option<f64> {
        if self.n < 2 {
            return None;
        }
        let unit_weights = (self.weight - self.n as f64).abs() < 1e-9;
        let denom = if unit_weights {
            self.weight - 1.0
        } else {
            self.weight
        };
        Some((self.m2 / denom).max(0.0).sqrt())
    }

    /// Mean, spread and count for output.
    pub fn summary(&self) -> Spread {
        Spread {
            mean: self.mean(),
            std_dev: self.std_dev(),
            n: self.n,
        }
    }
}

/// Mean, standard deviation and count of a quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Mean, null without samples.
    pub mean: Option<f64>,
    /// Standard deviation, null with fewer than 2 samples.
    pub std_dev: Option<f64>,
    /// Number of samples.
    pub n: u64,
}

/// `x` with `digits` decimals (a value that shows as zero without a sign: `0.0`, not `-0.0`),
/// or `n/a`.
pub fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("n/a".to_string(), |v| {
        let v = if rounds_to_zero(v, digits) { 0.0 } else { v };
        format!("{v:.digits$}")
    })
}

/// True when `x` shows as zero with `digits` decimals (0.04 with 1 decimal, -0.0).
fn rounds_to_zero(x: f64, digits: usize) -> bool {
    format!("{:.digits$}", x.abs())
        .bytes()
        .all(|b| b == b'0' || b == b'.')
}

/// `x` with `digits` decimals and an explicit sign (`+0.1`, `-2.5`), except that a value that
/// shows as zero is printed unsigned (`0.0`, never `-0.0` or `+0.0`).
pub fn signed(x: f64, digits: usize) -> String {
    if rounds_to_zero(x, digits) {
        format!("{:.digits$}", 0.0)
    } else {
        format!("{x:+.digits$}")
    }
}

/// A crank angle given in degrees before top dead centre (the logs' and the tables' signed
/// convention: positive = before TDC, negative = after TDC), printed the way the paper writes
/// it: `5.0 deg BTDC`, `13.6 deg ATDC` (for -13.6), `0.0 deg at TDC` when it shows as zero;
/// `n/a` when not finite.
pub fn crank_angle(deg_btdc: f64, digits: usize) -> String {
    if !deg_btdc.is_finite() {
        "n/a".to_string()
    } else if rounds_to_zero(deg_btdc, digits) {
        format!("{:.digits$} deg at TDC", 0.0)
    } else if deg_btdc > 0.0 {
        format!("{deg_btdc:.digits$} deg BTDC")
    } else {
        format!("{:.digits$} deg ATDC", -deg_btdc)
    }
}

/// Mean ± standard deviation (n) of a crank angle in degrees before TDC: the mean's sign picks
/// BTDC/ATDC, the spread is unsigned: `13.6 deg ATDC ± 12.4 deg (n=68828)`.
pub fn crank_angle_spread(s: &Spread, digits: usize) -> String {
    format!(
        "{} ± {} (n={})",
        s.mean.map_or("n/a".to_string(), |m| crank_angle(m, digits)),
        s.std_dev
            .map_or("n/a".to_string(), |d| format!("{:.digits$} deg", d.abs())),
        s.n
    )
}

/// Mean and sample standard deviation of a slice (for per-ride values in compare).
pub fn spread_of(values: &[f64]) -> Spread {
    let mut r = Running::default();
    for v in values {
        r.push(*v);
    }
    r.summary()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std_by_hand() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sum of squares 32, sample variance 32/7.
        let s = spread_of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.n, 8);
        assert!((s.mean.unwrap() - 5.0).abs() < 1e-12);
        assert!((s.std_dev.unwrap() - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn weighted_mean() {
        let mut r = Running::default();
        r.push_weighted(10.0, 1.0);
        r.push_weighted(20.0, 3.0);
        assert!((r.mean().unwrap() - 17.5).abs() < 1e-12);
        // Population variance: (1 * 7.5^2 + 3 * 2.5^2) / 4 = 18.75.
        assert!((r.std_dev().unwrap() - 18.75f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn merge_equals_one_pass() {
        let xs = [1.0, 3.0, 8.0, -2.0, 5.5];
        let mut a = Running::default();
        let mut b = Running::default();
        let mut all = Running::default();
        for (i, x) in xs.iter().enumerate() {
            all.push(*x);
            if i < 2 {
                a.push(*x)
            } else {
                b.push(*x)
            }
        }
        a.merge(&b);
        assert!((a.mean().unwrap() - all.mean().unwrap()).abs() < 1e-12);
        assert!((a.std_dev().unwrap() - all.std_dev().unwrap()).abs() < 1e-12);
    }

    #[test]
    fn crank_angles_print_btdc_or_atdc() {
        assert_eq!(crank_angle(5.0, 1), "5.0 deg BTDC");
        assert_eq!(crank_angle(-13.6, 1), "13.6 deg ATDC");
        assert_eq!(crank_angle(0.0, 1), "0.0 deg at TDC");
        assert_eq!(crank_angle(-0.0, 1), "0.0 deg at TDC");
        assert_eq!(crank_angle(-0.04, 1), "0.0 deg at TDC");
        assert_eq!(crank_angle(0.04, 1), "0.0 deg at TDC");
        assert_eq!(crank_angle(-10.0, 0), "10 deg ATDC");
        assert_eq!(crank_angle(f64::NAN, 1), "n/a");
        let spread = |mean, std_dev, n| Spread { mean, std_dev, n };
        assert_eq!(
            crank_angle_spread(&spread(Some(-13.6), Some(12.4), 68828), 1),
            "13.6 deg ATDC ± 12.4 deg (n=68828)"
        );
        assert_eq!(
            crank_angle_spread(&spread(Some(5.0), Some(0.0), 3), 1),
            "5.0 deg BTDC ± 0.0 deg (n=3)"
        );
        assert_eq!(
            crank_angle_spread(&spread(Some(-0.0), None, 1), 1),
            "0.0 deg at TDC ± n/a (n=1)"
        );
        assert_eq!(
            crank_angle_spread(&spread(None, None, 0), 1),
            "n/a ± n/a (n=0)"
        );
    }

    #[test]
    fn signed_zero_prints_unsigned() {
        assert_eq!(signed(0.123, 1), "+0.1");
        assert_eq!(signed(-2.55, 2), "-2.55");
        assert_eq!(signed(0.0, 1), "0.0");
        assert_eq!(signed(-0.0, 1), "0.0");
        assert_eq!(signed(-0.04, 1), "0.0");
        assert_eq!(signed(0.04, 1), "0.0");
        assert_eq!(signed(-0.05001, 1), "-0.1");
        assert_eq!(signed(3.0, 0), "+3");
        assert_eq!(opt(None, 2), "n/a");
        assert_eq!(opt(Some(1.26), 1), "1.3");
        assert_eq!(opt(Some(-0.04), 1), "0.0");
        assert_eq!(opt(Some(-1.5), 1), "-1.5");
    }

    #[test]
    fn empty_and_single() {
        let r = Running::default();
        assert_eq!(r.mean(), None);
        let s = spread_of(&[3.0]);
        assert_eq!(s.mean, Some(3.0));
        assert_eq!(s.std_dev, None);
        let mut n = Running::default();
        n.push(f64::NAN);
        assert_eq!(n.n(), 0);
    }
}
