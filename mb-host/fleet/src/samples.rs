//! The `samples` table: the ride's vehicle signals on a fixed time grid.
//!
//! The box logs each signal when it changes or when its CAN message arrives, each at its own
//! rate; engines that join or average signals want one row per instant. Each signal is
//! sampled and held: a grid point carries the latest value logged at or before it (null
//! before the first), which is what a receiver of the bus knew at that time. Interpolating
//! would invent values between CAN frames.

use polars::prelude::*;

use mb_report::analysis::Series as RideSeries;

use crate::error::Result;

/// Rate of the `samples` table's grid, Hz.
pub const SAMPLE_RATE_HZ: f64 = 10.0;

/// Walks one time-ordered signal and yields the value held at each grid time.
struct Hold<'a, T> {
    events: &'a [(f64, T)],
    next: usize,
    held: Option<T>,
}

impl<'a, T: Copy> Hold<'a, T> {
    fn new(events: &'a [(f64, T)]) -> Self {
        Hold {
            events,
            next: 0,
            held: None,
        }
    }

    fn at(&mut self, t_s: f64) -> Option<T> {
        while let Some(&(t, v)) = self.events.get(self.next) {
            if t > t_s {
                break;
            }
            self.held = Some(v);
            self.next += 1;
        }
        self.held
    }
}

/// The last event time of the ride's series, s since its first sample.
fn end_s(series: &RideSeries) -> f64 {
    let last = |t: Option<f64>| t.unwrap_or(0.0);
    last(series.cycles.last().map(|c| c.t_s))
        .max(last(series.velocity.last().map(|v| v.0)))
        .max(last(series.throttle.last().map(|v| v.0)))
        .max(last(series.ignition.last().map(|v| v.0)))
}

/// The resampled signals of one ride (series kept by the analysis), without identity columns.
pub fn samples_frame(series: &RideSeries) -> Result<DataFrame> {
    let velocity: Vec<(f64, (f64, f64))> = series
        .velocity
        .iter()
        .map(|&(t, set, measured)| (t, (set, measured)))
        .collect();
    let throttle: Vec<(f64, (Option<f64>, Option<f64>))> = series
        .throttle
        .iter()
        .map(|&(t, grip, valve)| (t, (grip, valve)))
        .collect();
    let cycles: Vec<(f64, (Option<f64>, Option<f64>))> = series
        .cycles
        .iter()
        .map(|c| (c.t_s, (c.rpm, c.gradient_percent)))
        .collect();
    let ignition = &series.ignition;

    let n =
        if velocity.is_empty() && cycles.is_empty() && throttle.is_empty() && ignition.is_empty() {
            0
        } else {
            (end_s(series) * SAMPLE_RATE_HZ).floor() as usize + 1
        };
    let (mut v, mut th, mut cy, mut ig) = (
        Hold::new(&velocity),
        Hold::new(&throttle),
        Hold::new(&cycles),
        Hold::new(ignition),
    );
    let mut t_s = Vec::with_capacity(n);
    let (mut measured, mut set) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut grip, mut valve) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut rpm, mut gradient) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut advance = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / SAMPLE_RATE_HZ;
        t_s.push(t);
        let vel = v.at(t);
        measured.push(vel.map(|x| x.1));
        set.push(vel.map(|x| x.0));
        let thr = th.at(t);
        grip.push(thr.and_then(|x| x.0));
        valve.push(thr.and_then(|x| x.1));
        let cyc = cy.at(t);
        rpm.push(cyc.and_then(|x| x.0));
        gradient.push(cyc.and_then(|x| x.1));
        advance.push(ig.at(t));
    }
    let col = |name: &str, v: Vec<Option<f64>>| Series::new(name.into(), v).into_column();
    Ok(DataFrame::new_infer_height(vec![
        Series::new("t_s".into(), t_s).into_column(),
        col("velocity_kmh", measured),
        col("set_kmh", set),
        col("grip_percent", grip),
        col("throttle_valve_percent", valve),
        col("rpm", rpm),
        col("ignition_advance_deg_btdc", advance),
        col("gradient_percent", gradient),
    ])?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_signal_is_held_until_its_next_value() {
        let series = RideSeries {
            velocity: vec![(0.05, 20.0, 18.0), (0.25, 20.0, 19.0)],
            ignition: vec![(0.12, 5.0)],
            ..RideSeries::default()
        };
        let df = samples_frame(&series).unwrap();
        assert_eq!(
            df.height(),
            3,
            "0.0, 0.1, 0.2 s: the last event is at 0.25 s"
        );
        let v: Vec<Option<f64>> = df
            .column("velocity_kmh")
            .unwrap()
            .f64()
            .unwrap()
            .into_iter()
            .collect();
        assert_eq!(v, [None, Some(18.0), Some(18.0)]);
        let a: Vec<Option<f64>> = df
            .column("ignition_advance_deg_btdc")
            .unwrap()
            .f64()
            .unwrap()
            .into_iter()
            .collect();
        assert_eq!(a, [None, None, Some(5.0)]);
    }

    #[test]
    fn a_ride_without_series_has_no_samples() {
        assert_eq!(samples_frame(&RideSeries::default()).unwrap().height(), 0);
    }
}
