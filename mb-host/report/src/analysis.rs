//! Streaming analysis of one ride: fed sample by sample (in log-time order), constant memory
//! unless series are kept for tables and plots.
//!
//! Conventions (the README repeats them):
//! - Distance: trapezoidal integral of the logged front-wheel velocity (`MECU_Velocity.
//!   FrontVelocity`, the `/vehicle/velocity.measured_kmh` of the MCAP) between consecutive
//!   velocity samples. Intervals longer than [`MAX_GAP_S`] are not bridged (counted as gaps).
//!   The rear (TSS) distance is integrated the same way and compared.
//! - Time shares, time in speed bands and mode time: each interval between velocity samples
//!   is attributed to the state at its start (zero-order hold).
//! - Fuel: every injection pulse through [`mb_rides::fuel::FuelModel`], attributed to the
//!   velocity, mode, throttle and gradient known at that instant.

use mb_rides::calibration::Calibration;
use mb_rides::fuel::FuelModel;
use mb_rides::semantic::{Level, Sample};

use crate::stats::Running;

/// Longest interval between velocity samples that is integrated, s.
pub const MAX_GAP_S: f64 = 1.0;

/// Upper edges of the speed bands, km/h; a last band takes everything above. The eco-score
/// model's bands, shared with the HMI.
pub use eco_score::SPEED_BAND_EDGES_KMH;

/// Upper edges of the gradient bins, % (uphill positive); a last bin takes everything above.
pub const GRADIENT_EDGES_PERCENT: [f64; 6] = [-6.0, -3.0, -1.0, 1.0, 3.0, 6.0];

/// Driving mode as the MECU reports it: the one host-side driving-mode type, shared with the
/// simulator (`MECU_State.DrivingMode` labels convert with [`Mode::from_dbc_label`]).
pub use mb_rides::Mode;

/// Time, distance and fuel in one bin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BinAccumulator {
    /// Time spent, s.
    pub time_s: f64,
    /// Distance, m.
    pub distance_m: f64,
    /// Fuel, ul at +15 C.
    pub fuel_ul: f64,
}

impl BinAccumulator {
    fn add(&mut self, other: &BinAccumulator) {
        self.time_s += other.time_s;
        self.distance_m += other.distance_m;
        self.fuel_ul += other.fuel_ul;
    }
}

/// One row of the per-cycle table (one injection = one four-stroke cycle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRow {
    /// Seconds since the ride's first sample.
    pub t_s: f64,
    /// Mode at that instant.
    pub mode: Option<Mode>,
    /// Latest measured (front) velocity, km/h.
    pub velocity_kmh: Option<f64>,
    /// Latest set velocity, km/h.
    pub set_kmh: Option<f64>,
    /// Latest engine speed, rpm.
    pub rpm: Option<f64>,
    /// Latest throttle valve position, %.
    pub valve_percent: Option<f64>,
    /// Latest grip position, %.
    pub grip_percent: Option<f64>,
    /// Electrical pulse width, us.
    pub pulse_us: f64,
    /// Battery voltage used for the dead time, V.
    pub battery_v: f64,
    /// Fuel of this cycle, ul at +15 C.
    pub fuel_ul: f64,
    /// Latest ignition advance, deg before TDC.
    pub advance_deg: Option<f64>,
    /// Latest road gradient from the IMU pitch, % (uphill positive).
    pub gradient_percent: Option<f64>,
}

/// Time series kept for plots.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Per injection.
    pub cycles: Vec<CycleRow>,
    /// (t_s, set_kmh, measured_kmh).
    pub velocity: Vec<(f64, f64, f64)>,
    /// (t_s, grip %, valve %).
    pub throttle: Vec<(f64, Option<f64>, Option<f64>)>,
    /// (t_s, advance deg).
    pub ignition: Vec<(f64, f64)>,
}

/// Everything accumulated over one ride.
#[derive(Clone, Debug, Default)]
pub struct RideAccumulator {
    /// First and last sample time, ns UTC.
    pub first_ns: Option<u64>,
    /// See `first_ns`.
    pub last_ns: Option<u64>,
    /// Velocity samples seen.
    pub velocity_samples: u64,
    /// Velocity samples flagged invalid (front).
    pub velocity_invalid: u64,
    /// Front-wheel distance, m.
    pub distance_front_m: f64,
    /// Rear (TSS) distance, m, integrated over intervals with valid rear samples.
    pub distance_rear_m: f64,
    /// Front distance over the same intervals as `distance_rear_m`, m.
    pub distance_front_rear_covered_m: f64,
    /// Time covered by velocity samples (intervals <= MAX_GAP_S), s.
    pub observed_s: f64,
    /// Intervals longer than MAX_GAP_S and their total length.
    pub gaps: u64,
    /// See `gaps`, s.
    pub gap_s: f64,
    /// Time at the speed limit, s.
    pub at_limit_s: f64,
    /// Time per mode (original, vc), s.
    pub mode_s: [f64; 2],
    /// Highest measured velocity, km/h.
    pub max_kmh: f64,
    /// Injections seen.
    pub injections: u64,
    /// Injections too short to open the injector.
    pub injections_below_dead_time: u64,
    /// Total fuel, ul at +15 C.
    pub fuel_ul: f64,
    /// Fuel per mode, ul.
    pub mode_fuel_ul: [f64; 2],
    /// Injections before any battery voltage was logged (default voltage used).
    pub injections_default_battery: u64,
    /// Ignition events seen.
    pub ignitions: u64,
    /// At the limit: fuel per cycle (ul), per injection.
    pub at_limit_fuel_per_cycle: Running,
    /// At the limit: throttle valve position (%), time-weighted.
    pub at_limit_valve: Running,
    /// At the limit: ignition advance (deg before TDC), per ignition event.
    pub at_limit_advance: Running,
    /// At the limit: engine speed (rpm), per injection.
    pub at_limit_rpm: Running,
    /// Whole ride: throttle valve position, time-weighted.
    pub valve_all: Running,
    /// Per speed band (see SPEED_BAND_EDGES_KMH).
    pub speed_bins: [BinAccumulator; SPEED_BAND_EDGES_KMH.len() + 1],
    /// Per gradient bin (see GRADIENT_EDGES_PERCENT); only while attitude is known.
    pub gradient_bins: [BinAccumulator; GRADIENT_EDGES_PERCENT.len() + 1],
    /// Attitude samples seen.
    pub attitude_samples: u64,
    /// Warning-or-worse events (data loss, fail-safe, card errors), with the first few texts.
    pub issue_count: u64,
    /// See `issue_count`.
    pub issue_texts: Vec<String>,
    /// Load issues that lost data (bad blocks, truncation, gaps, ...): the report covers only
    /// what was intact, and `mb-host` exits with its data-lost status.
    pub data_loss_issues: u64,
}

/// Feeds samples of one ride into a [`RideAccumulator`].
pub struct RideAnalyzer {
    fuel: FuelModel,
    at_limit_kmh: f64,
    keep_series: bool,
    acc: RideAccumulator,
    series: Series,
    // Latest state.
    velocity: Option<(u64, f64, f64, Option<f64>)>, // (t, measured, set, rear if valid)
    valve: Option<f64>,
    grip: Option<f64>,
    mode: Option<Mode>,
    rpm: Option<f64>,
    advance: Option<f64>,
    gradient: Option<f64>,
}

/// Index of the bin of `x` for upper `edges`.
pub fn bin_index(edges: &[f64], x: f64) -> usize {
    edges.iter().position(|e| x < *e).unwrap_or(edges.len())
}

/// Labels of bins with upper `edges` ("<2", "2-10", ..., ">=44").
pub fn bin_labels(edges: &[f64]) -> Vec<String> {
    let mut labels = Vec::with_capacity(edges.len() + 1);
    for (i, e) in edges.iter().enumerate() {
        labels.push(match i {
            0 => format!("<{e}"),
            _ => format!("{}..{e}", edges[i - 1]),
        });
    }
    if let Some(last) = edges.last() {
        labels.push(format!(">={last}"));
    }
    labels
}

impl RideAnalyzer {
    /// An analyzer using `fuel` for every pulse and `calibration` for thresholds.
    pub fn new(calibration: &Calibration, fuel: FuelModel, keep_series: bool) -> RideAnalyzer {
        RideAnalyzer {
            fuel,
            at_limit_kmh: calibration.vehicle.speed_limit_kmh
                - calibration.report.at_limit_tolerance_kmh,
            keep_series,
            acc: RideAccumulator::default(),
            series: Series::default(),
            velocity: None,
            valve: None,
            grip: None,
            mode: None,
            rpm: None,
            advance: None,
            gradient: None,
        }
    }

    fn t_s(&self, t_ns: u64) -> f64 {
        self.acc
            .first_ns
            .map_or(0.0, |f| t_ns.saturating_sub(f) as f64 / 1e9)
    }

    fn at_limit(&self) -> bool {
        self.velocity
            .is_some_and(|(_, v, _, _)| v >= self.at_limit_kmh)
    }

    /// Feeds one sample at log time `t_ns`.
    pub fn feed(&mut self, t_ns: u64, sample: &Sample) {
        if self.acc.first_ns.is_none() {
            self.acc.first_ns = Some(t_ns);
        }
        self.acc.last_ns = Some(self.acc.last_ns.map_or(t_ns, |l| l.max(t_ns)));
        match sample {
            Sample::Velocity(v) => self.on_velocity(
                t_ns,
                v.measured_kmh,
                v.set_kmh,
                v.front_valid,
                v.rear_valid.then_some(v.rear_kmh),
            ),
            Sample::Throttle(th) => {
                self.grip = th.grip_percent.or(self.grip);
                self.valve = th.valve_percent.or(self.valve);
                if self.keep_series {
                    let t = self.t_s(t_ns);
                    self.series
                        .throttle
                        .push((t, th.grip_percent, th.valve_percent));
                }
            }
            Sample::EcuState(s) => {
                if let Some(m) = Mode::from_dbc_label(s.mode) {
                    self.mode = Some(m);
                }
            }
            Sample::EngineSpeed(e) => self.rpm = Some(e.rpm),
            Sample::Injection(i) => self.on_injection(t_ns, i.pulse_us, i.battery_v),
            Sample::Ignition(ig) => {
                self.acc.ignitions += 1;
                self.advance = Some(ig.advance_deg);
                if self.at_limit() {
                    self.acc.at_limit_advance.push(ig.advance_deg);
                }
                if self.keep_series {
                    let t = self.t_s(t_ns);
                    self.series.ignition.push((t, ig.advance_deg));
                }
            }
            Sample::Attitude(a) => {
                self.acc.attitude_samples += 1;
                // Pitch positive = nose down = downhill; gradient uphill positive.
                self.gradient = Some(-a.pitch_deg.to_radians().tan() * 100.0);
            }
            Sample::Event(e) if e.level >= Level::Warning => {
                self.acc.issue_count += 1;
                if e.is_data_loss() {
                    self.acc.data_loss_issues += 1;
                }
                if self.acc.issue_texts.len() < 5 {
                    let file = e
                        .file
                        .as_deref()
                        .map(|f| format!(" ({f})"))
                        .unwrap_or_default();
                    self.acc
                        .issue_texts
                        .push(format!("{}: {}{file}", e.name, e.message));
                }
            }
            _ => {}
        }
    }

    fn on_velocity(
        &mut self,
        t_ns: u64,
        measured: f64,
        set: f64,
        front_valid: bool,
        rear: Option<f64>,
    ) {
        let acc = &mut self.acc;
        acc.velocity_samples += 1;
        if !front_valid {
            acc.velocity_invalid += 1;
        }
        if let Some((t0, v0, _, rear0)) = self.velocity {
            let dt = t_ns.saturating_sub(t0) as f64 / 1e9;
            if dt > MAX_GAP_S {
                acc.gaps += 1;
                acc.gap_s += dt;
            } else if dt > 0.0 {
                let front_m = (v0 + measured) / 2.0 / 3.6 * dt;
                acc.distance_front_m += front_m;
                acc.observed_s += dt;
                if let (Some(r0), Some(r1)) = (rear0, rear) {
                    acc.distance_rear_m += (r0 + r1) / 2.0 / 3.6 * dt;
                    acc.distance_front_rear_covered_m += front_m;
                }
                if v0 >= self.at_limit_kmh {
                    acc.at_limit_s += dt;
                    if let Some(valve) = self.valve {
                        acc.at_limit_valve.push_weighted(valve, dt);
                    }
                }
                if let Some(valve) = self.valve {
                    acc.valve_all.push_weighted(valve, dt);
                }
                if let Some(m) = self.mode {
                    acc.mode_s[m.index()] += dt;
                }
                let bin = &mut acc.speed_bins[bin_index(&SPEED_BAND_EDGES_KMH, v0)];
                bin.time_s += dt;
                bin.distance_m += front_m;
                if let Some(g) = self.gradient {
                    let bin = &mut acc.gradient_bins[bin_index(&GRADIENT_EDGES_PERCENT, g)];
                    bin.time_s += dt;
                    bin.distance_m += front_m;
                }
            }
        }
        if measured.is_finite() {
            acc.max_kmh = acc.max_kmh.max(measured);
        }
        self.velocity = Some((t_ns, measured, set, rear));
        if self.keep_series {
            let t = self.t_s(t_ns);
            self.series.velocity.push((t, set, measured));
        }
    }

    fn on_injection(&mut self, t_ns: u64, pulse_us: f64, battery_v: Option<f64>) {
        let battery_v = match battery_v {
            Some(v) => v,
            None => {
                self.acc.injections_default_battery += 1;
                self.fuel.default_battery_v()
            }
        };
        let fuel_ul = self.fuel.volume_ul(pulse_us, battery_v);
        let at_limit = self.at_limit();
        let acc = &mut self.acc;
        acc.injections += 1;
        if fuel_ul <= 0.0 {
            acc.injections_below_dead_time += 1;
        }
        acc.fuel_ul += fuel_ul;
        if let Some(m) = self.mode {
            acc.mode_fuel_ul[m.index()] += fuel_ul;
        }
        let v = self.velocity.map(|(_, v, _, _)| v);
        acc.speed_bins[bin_index(&SPEED_BAND_EDGES_KMH, v.unwrap_or(0.0))].fuel_ul += fuel_ul;
        if let Some(g) = self.gradient {
            acc.gradient_bins[bin_index(&GRADIENT_EDGES_PERCENT, g)].fuel_ul += fuel_ul;
        }
        if at_limit {
            acc.at_limit_fuel_per_cycle.push(fuel_ul);
            if let Some(rpm) = self.rpm {
                acc.at_limit_rpm.push(rpm);
            }
        }
        if self.keep_series {
            let row = CycleRow {
                t_s: self.t_s(t_ns),
                mode: self.mode,
                velocity_kmh: v,
                set_kmh: self.velocity.map(|(_, _, s, _)| s),
                rpm: self.rpm,
                valve_percent: self.valve,
                grip_percent: self.grip,
                pulse_us,
                battery_v,
                fuel_ul,
                advance_deg: self.advance,
                gradient_percent: self.gradient,
            };
            self.series.cycles.push(row);
        }
    }

    /// The accumulated ride and (if kept) its series.
    pub fn finish(self) -> (RideAccumulator, Series) {
        (self.acc, self.series)
    }
}

impl RideAccumulator {
    /// Ride duration from first to last sample, s.
    pub fn duration_s(&self) -> f64 {
        match (self.first_ns, self.last_ns) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e9,
            _ => 0.0,
        }
    }

    /// The mode the ride spent most time in, and whether the other mode took more than 5 %.
    pub fn dominant_mode(&self) -> (Option<Mode>, bool) {
        let [o, v] = self.mode_s;
        let total = o + v;
        if total <= 0.0 {
            return (None, false);
        }
        let dominant = if o >= v { Mode::Original } else { Mode::Vc };
        let mixed = o.min(v) / total > 0.05;
        (Some(dominant), mixed)
    }

    /// Adds another ride's bins (pooling for per-mode statistics).
    pub fn pool_bins(
        into_speed: &mut [BinAccumulator],
        into_gradient: &mut [BinAccumulator],
        from: &RideAccumulator,
    ) {
        for (a, b) in into_speed.iter_mut().zip(from.speed_bins.iter()) {
            a.add(b);
        }
        for (a, b) in into_gradient.iter_mut().zip(from.gradient_bins.iter()) {
            a.add(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb_rides::semantic::{EcuState, Injection, Velocity};

    fn velocity(kmh: f64) -> Sample {
        Sample::Velocity(Velocity {
            set_kmh: 45.0,
            measured_kmh: kmh,
            rear_kmh: kmh,
            front_valid: true,
            rear_valid: true,
        })
    }

    fn state(mode: &'static str) -> Sample {
        Sample::EcuState(EcuState {
            mode,
            cruise: "Off",
            failsafe_class: 0,
            errors_mask: 0,
            cruise_set_kmh: 0.0,
            tss_emulated: false,
            ignition_relay_closed: true,
        })
    }

    #[test]
    fn bins() {
        assert_eq!(bin_index(&SPEED_BAND_EDGES_KMH, 0.0), 0);
        assert_eq!(
            bin_index(&SPEED_BAND_EDGES_KMH, 44.9),
            SPEED_BAND_EDGES_KMH.len()
        );
        assert_eq!(bin_index(&SPEED_BAND_EDGES_KMH, 12.0), 2);
        let labels = bin_labels(&SPEED_BAND_EDGES_KMH);
        assert_eq!(labels.len(), SPEED_BAND_EDGES_KMH.len() + 1);
        assert_eq!(labels[0], "<2");
        assert_eq!(labels[2], "10..15");
    }

    #[test]
    fn distance_time_and_fuel_by_hand() {
        let cal = Calibration::default();
        let model = FuelModel::new(&cal);
        let mut a = RideAnalyzer::new(&cal, model.clone(), true);
        let s = 1_000_000_000u64;
        a.feed(0, &state("VelocityControl"));
        // 36 km/h = 10 m/s for 0.5 s steps over 2 s -> 20 m; then a 3 s gap (not bridged).
        for i in 0..=4 {
            a.feed(i * s / 2, &velocity(36.0));
        }
        a.feed(5 * s, &velocity(36.0));
        // At the limit for one 0.5 s interval: 45 km/h.
        a.feed(5 * s + s / 2, &velocity(45.0));
        a.feed(6 * s, &velocity(45.0));
        let inj = Sample::Injection(Injection {
            pulse_us: 5000.0,
            battery_v: Some(13.5),
            fuel_ul: None,
        });
        a.feed(6 * s + 1, &inj);
        a.feed(6 * s + 2, &inj);
        let (acc, series) = a.finish();
        // 20 m + (10+12.5)/2 * 0.5 + 12.5 * 0.5 = 20 + 5.625 + 6.25.
        assert!(
            (acc.distance_front_m - 31.875).abs() < 1e-9,
            "{}",
            acc.distance_front_m
        );
        assert!((acc.distance_rear_m - 31.875).abs() < 1e-9);
        assert_eq!(acc.gaps, 1);
        assert!((acc.gap_s - 3.0).abs() < 1e-9);
        assert!((acc.at_limit_s - 0.5).abs() < 1e-9);
        assert!((acc.mode_s[Mode::Vc.index()] - 3.0).abs() < 1e-9);
        let one = model.volume_ul(5000.0, 13.5);
        assert!((acc.fuel_ul - 2.0 * one).abs() < 1e-12);
        assert_eq!(acc.at_limit_fuel_per_cycle.n(), 2);
        assert_eq!(series.cycles.len(), 2);
        assert_eq!(acc.dominant_mode(), (Some(Mode::Vc), false));
        assert!((acc.duration_s() - 6.0).abs() < 1e-6);
    }

    #[test]
    fn default_battery_is_counted() {
        let cal = Calibration::default();
        let model = FuelModel::new(&cal);
        let mut a = RideAnalyzer::new(&cal, model.clone(), false);
        a.feed(
            0,
            &Sample::Injection(Injection {
                pulse_us: 3000.0,
                battery_v: None,
                fuel_ul: None,
            }),
        );
        let (acc, series) = a.finish();
        assert_eq!(acc.injections_default_battery, 1);
        assert!(
            (acc.fuel_ul - model.volume_ul(3000.0, cal.injector.default_battery_v)).abs() < 1e-12
        );
        assert!(series.cycles.is_empty());
    }
}
