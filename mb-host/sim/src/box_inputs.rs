//! What the measurement box's pins see, made from the simulated physics: the crank trigger
//! wheel's tooth edges, the injector and ignition-coil lines, the IMU's samples in the chip's
//! own axes, and the battery divider's ADC counts. The box (real `mb-firmware` code) turns them
//! into records; nothing here knows the log format.
//!
//! Edge times are true times (f64 µs); the box's 1 MHz input capture stamps them
//! ([`capture_us`]). The original engine controller (EFI and ignition) is modelled only as far
//! as its outputs: an injection pulse per four-stroke cycle at a fixed crank angle, the spark at
//! the EC's advance with a fixed coil dwell before it.

use mb_firmware::engine::{BatteryDivider, TriggerWheel};
use mb_firmware::imu::{AxisMap, ImuSample};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::nodes::gauss;
use crate::params::{SensorParams, G};

/// The crank trigger wheel of the simulated engine (the box's decoder is configured for it).
pub const WHEEL: TriggerWheel = TriggerWheel::KISBEE_24_1;

/// Crank position of the injection start in the four-stroke cycle, revolutions after the
/// first tooth 0 of the cycle: at tooth 0, in the exhaust stroke before the intake TDC, with
/// the intake valve closed (port injection; choice).
pub const INJECTION_START_REV: f64 = 0.0;

/// Coil dwell of the original ignition, µs (a small-engine coil charges in 2-4 ms; choice).
pub const COIL_DWELL_US: f64 = 3_000.0;

/// Output data period of the IMU, µs: the board runs the ICM-42688-P at 1 kHz.
pub const IMU_PERIOD_US: u64 = 1_000;

/// ADC sampling period of the battery divider, µs (the board samples every 10 ms).
pub const BATTERY_SAMPLE_US: u64 = 10_000;

/// The battery voltage itself changes (charging, noise) every this many µs (choice).
pub const BATTERY_UPDATE_US: u64 = 100_000;

/// The box's input-capture stamp of an edge at true time `t_us`: the 1 MHz timer's tick.
pub fn capture_us(t_us: f64) -> u64 {
    t_us.max(0.0).floor() as u64
}

/// Which line an edge is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pin {
    /// A crank tooth passed the pickup.
    Tooth,
    /// The injector line: `true` = injector opened, `false` = closed.
    Injector(bool),
    /// The coil's primary: `true` = charging starts, `false` = cut (the spark).
    Coil(bool),
}

/// One edge at its true time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinEdge {
    /// True time, µs.
    pub t_us: f64,
    /// The line and level.
    pub pin: Pin,
}

/// What the engine controller did in a step, for the fuel accounting and the ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EngineStep {
    /// An injection opened: its true start, µs, and width, µs.
    pub injection: Option<(f64, f64)>,
    /// A spark: true time, µs, advance, deg BTDC, and the coil's dwell before it, µs.
    pub spark: Option<(f64, f64, f64)>,
    /// Tooth 0 passed: true time, µs, and the engine speed averaged over the revolution that
    /// ended there, rpm.
    pub revolution: Option<(f64, f64)>,
}

/// An event once per four-stroke cycle at a crank position that may move (the spark with the
/// advance): counted by cycle, so no cycle's event is lost or doubled at a step boundary.
#[derive(Clone, Copy, Debug, Default)]
struct CycleEvent {
    next_cycle: Option<i64>,
}

impl CycleEvent {
    /// The event's crank position if it falls in `(.., c1]` (not before `c0`: an event whose
    /// position moved behind the crank fires at once).
    fn due(&mut self, c0: f64, c1: f64, phase: f64) -> Option<f64> {
        let n = *self
            .next_cycle
            .get_or_insert_with(|| ((c0 - phase) / 2.0).floor() as i64 + 1);
        let position = 2.0 * n as f64 + phase;
        if position > c1 {
            return None;
        }
        self.next_cycle = Some(n + 1);
        Some(position.max(c0))
    }
}

/// Crank, injector and coil lines from the simulated crank motion.
#[derive(Clone, Debug)]
pub struct EngineSignals {
    /// Crank position, revolutions; tooth 0 at whole numbers, a cycle is two revolutions.
    revs: f64,
    /// The next tooth position to pass (counting the missing ones).
    next_tooth: u64,
    injection: CycleEvent,
    coil_on: CycleEvent,
    spark: CycleEvent,
    injector_close_at: Option<f64>,
    /// The coil is charging since this true time, µs.
    coil_on_at: Option<f64>,
    /// rpm x µs accumulated since the last tooth 0 (the revolution's mean speed).
    rpm_us_since_tooth0: f64,
    last_tooth0_us: Option<f64>,
}

impl Default for EngineSignals {
    fn default() -> Self {
        Self {
            // Tooth 0 just passed: the decoder syncs on the first gap.
            revs: 0.5,
            next_tooth: 13,
            injection: CycleEvent::default(),
            coil_on: CycleEvent::default(),
            spark: CycleEvent::default(),
            injector_close_at: None,
            coil_on_at: None,
            rpm_us_since_tooth0: 0.0,
            last_tooth0_us: None,
        }
    }
}

impl EngineSignals {
    /// Crank position, revolutions.
    pub fn revs(&self) -> f64 {
        self.revs
    }

    /// Advance the crank at `rpm` over `(t0_us, t1_us]` (no motion below 100 rpm: stopped),
    /// pushing the edges in time order. `advance_deg` is the spark's angle before the
    /// compression TDC; `injection_width_us` gives the pulse width when an injection starts.
    pub fn step(
        &mut self,
        t0_us: f64,
        t1_us: f64,
        rpm: f64,
        advance_deg: f64,
        injection_width_us: impl FnOnce() -> f64,
        out: &mut Vec<PinEdge>,
    ) -> EngineStep {
        let start = out.len();
        let mut step = EngineStep::default();
        if let Some(close) = self.injector_close_at.filter(|t| *t <= t1_us) {
            out.push(PinEdge {
                t_us: close,
                pin: Pin::Injector(false),
            });
            self.injector_close_at = None;
        }
        if rpm <= 100.0 || t1_us <= t0_us {
            return step;
        }
        let c0 = self.revs;
        let c1 = c0 + rpm / 60.0 * (t1_us - t0_us) * 1e-6;
        self.revs = c1;
        let time_at = |c: f64| t0_us + (c - c0) / (c1 - c0) * (t1_us - t0_us);
        let positions = u64::from(WHEEL.positions);
        let real = u64::from(WHEEL.real_teeth());
        self.rpm_us_since_tooth0 += rpm * (t1_us - t0_us);
        while self.next_tooth as f64 / positions as f64 <= c1 {
            let c = self.next_tooth as f64 / positions as f64;
            let index = self.next_tooth % positions;
            self.next_tooth += 1;
            if index >= real {
                continue;
            }
            let t = time_at(c);
            out.push(PinEdge {
                t_us: t,
                pin: Pin::Tooth,
            });
            if index == 0 {
                if let Some(last) = self.last_tooth0_us {
                    // The step's share after tooth 0 belongs to the next revolution.
                    let after = rpm * (t1_us - t);
                    let mean = (self.rpm_us_since_tooth0 - after) / (t - last);
                    step.revolution = Some((t, mean));
                    self.rpm_us_since_tooth0 = after;
                } else {
                    self.rpm_us_since_tooth0 = rpm * (t1_us - t);
                }
                self.last_tooth0_us = Some(t);
            }
        }
        // The cycle: injection at its start, compression TDC one revolution after the
        // intake TDC.
        if let Some(c) = self.injection.due(c0, c1, INJECTION_START_REV) {
            let t = time_at(c);
            let width = injection_width_us().max(0.0);
            out.push(PinEdge {
                t_us: t,
                pin: Pin::Injector(true),
            });
            let close = t + width;
            if close <= t1_us {
                out.push(PinEdge {
                    t_us: close,
                    pin: Pin::Injector(false),
                });
            } else {
                self.injector_close_at = Some(close);
            }
            step.injection = Some((t, width));
        }
        let tdc = 1.0 + f64::from(WHEEL.tdc_after_tooth0_deg) / 360.0;
        let spark_rev = tdc - advance_deg / 360.0;
        let dwell_rev = rpm / 60.0 * COIL_DWELL_US * 1e-6;
        if let Some(c) = self.coil_on.due(c0, c1, spark_rev - dwell_rev) {
            if self.coil_on_at.is_none() {
                let t = time_at(c);
                out.push(PinEdge {
                    t_us: t,
                    pin: Pin::Coil(true),
                });
                self.coil_on_at = Some(t);
            }
        }
        if let Some(c) = self.spark.due(c0, c1, spark_rev) {
            let t = time_at(c);
            out.push(PinEdge {
                t_us: t,
                pin: Pin::Coil(false),
            });
            // The dwell the coil really had (the crank's speed or the advance changed since
            // it was switched on); 0 when the advance jumped past the switch-on angle.
            let dwell = self.coil_on_at.take().map_or(0.0, |on| t - on);
            step.spark = Some((t, advance_deg, dwell));
        }
        out[start..].sort_by(|a, b| a.t_us.total_cmp(&b.t_us));
        step
    }
}

/// The ICM-42688-P as mounted in the box: specific force and angular rate in the chip's axes
/// (the board maps them to the vehicle's with its [`AxisMap`]), with white noise and a constant
/// gyro bias per axis.
#[derive(Clone, Debug)]
pub struct ImuSensor {
    axes: AxisMap,
    accel_noise: f64,
    gyro_noise_rad_s: f64,
    gyro_bias_rad_s: [f64; 3],
    last_pitch: Option<f64>,
    rng: Pcg64Mcg,
}

impl ImuSensor {
    /// A chip whose axes the board maps to the vehicle's with `axes`; noise and the bias
    /// spread from `p`, the bias drawn from `seed`.
    pub fn new(axes: AxisMap, p: &SensorParams, seed: u64) -> Self {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let sigma = p.imu_gyro_bias_dps.to_radians();
        let gyro_bias_rad_s = [0; 3].map(|_| gauss(&mut rng, sigma));
        Self {
            axes,
            accel_noise: p.imu_accel_noise,
            gyro_noise_rad_s: p.imu_gyro_noise.to_radians(),
            gyro_bias_rad_s,
            last_pitch: None,
            rng,
        }
    }

    /// The gyro's bias in the chip's axes, rad/s.
    pub fn gyro_bias_rad_s(&self) -> [f64; 3] {
        self.gyro_bias_rad_s
    }

    /// One sample for a vehicle accelerating at `a_long` (m/s², along its x axis) at pitch
    /// `pitch_rad` (ISO 8855: nose down positive), level in roll; `dt_s` since the last one.
    pub fn sample(&mut self, a_long: f64, pitch_rad: f64, dt_s: f64) -> ImuSample {
        let pitch_rate = match self.last_pitch {
            Some(last) if dt_s > 0.0 => (pitch_rad - last) / dt_s,
            _ => 0.0,
        };
        self.last_pitch = Some(pitch_rad);
        // Specific force = acceleration - gravity, in the vehicle's axes (x fwd, y left, z up).
        let force = [a_long - G * pitch_rad.sin(), 0.0, G * pitch_rad.cos()];
        let rate = [0.0, pitch_rate, 0.0];
        let force = to_chip(&self.axes, force);
        let rate = to_chip(&self.axes, rate);
        let mut s = ImuSample::default();
        for i in 0..3 {
            s.accel[i] = (force[i] + gauss(&mut self.rng, self.accel_noise)) as f32;
            s.gyro[i] = (rate[i]
                + self.gyro_bias_rad_s[i]
                + gauss(&mut self.rng, self.gyro_noise_rad_s)) as f32;
        }
        s
    }
}

/// The chip-axis vector that `axes` maps onto the vehicle vector `v`
/// (`v[i] = ±chip[axes.index[i]]`).
pub fn to_chip(axes: &AxisMap, v: [f64; 3]) -> [f64; 3] {
    let mut chip = [0.0; 3];
    for (i, value) in v.iter().enumerate() {
        let slot = usize::from(axes.index[i]).min(2);
        chip[slot] = if axes.negate[i] { -value } else { *value };
    }
    chip
}

/// The battery and the box's divider into its 12-bit ADC.
#[derive(Clone, Debug)]
pub struct BatterySensor {
    volts: f64,
    divider: BatteryDivider,
}

impl BatterySensor {
    /// A battery at `volts`, read through the board's divider.
    pub fn new(volts: f64) -> Self {
        Self {
            volts,
            divider: BatteryDivider::BOARD,
        }
    }

    /// True battery voltage, V.
    pub fn volts(&self) -> f64 {
        self.volts
    }

    /// The charging system's new voltage: idle to running with engine speed, plus noise.
    pub fn update(&mut self, p: &SensorParams, run_share: f64, rng: &mut Pcg64Mcg) {
        self.volts = p.battery_idle_v
            + (p.battery_running_v - p.battery_idle_v) * run_share.clamp(0.0, 1.0)
            + gauss(rng, p.battery_noise_v);
    }

    /// What the ADC reads (rounded to a count, clamped to its range).
    pub fn adc_counts(&self) -> u16 {
        let d = &self.divider;
        let pin_mv = self.volts * 1000.0 * f64::from(d.r_bottom_ohm)
            / f64::from(d.r_top_ohm + d.r_bottom_ohm);
        let counts = pin_mv / f64::from(d.vref_mv) * f64::from(d.adc_full_scale);
        counts.round().clamp(0.0, f64::from(d.adc_full_scale)) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_revolution_has_23_teeth_and_one_cycle_per_two() {
        let mut e = EngineSignals::default();
        let mut edges = Vec::new();
        let (mut injections, mut sparks, mut revs) = (0, 0, Vec::new());
        for i in 0..1000u32 {
            let t0 = f64::from(i) * 1000.0;
            let s = e.step(t0, t0 + 1000.0, 6000.0, 10.0, || 2000.0, &mut edges);
            injections += usize::from(s.injection.is_some());
            sparks += usize::from(s.spark.is_some());
            revs.extend(s.revolution);
        }
        // 1 s at 6000 rpm: 100 revolutions, 50 cycles.
        let teeth = edges.iter().filter(|e| e.pin == Pin::Tooth).count();
        assert!((2299..=2301).contains(&teeth), "{teeth}");
        assert!((49..=51).contains(&injections), "{injections}");
        assert!((49..=51).contains(&sparks), "{sparks}");
        for (_, rpm) in &revs {
            assert!((rpm - 6000.0).abs() < 1e-6, "{rpm}");
        }
        assert!(edges.windows(2).all(|w| w[0].t_us <= w[1].t_us));
        // Each spark 10 deg before a TDC, its coil charged 3 ms before.
        let on: Vec<f64> = edges
            .iter()
            .filter(|e| e.pin == Pin::Coil(true))
            .map(|e| e.t_us)
            .collect();
        let cut: Vec<f64> = edges
            .iter()
            .filter(|e| e.pin == Pin::Coil(false))
            .map(|e| e.t_us)
            .collect();
        for (a, b) in on.iter().zip(&cut) {
            assert!((b - a - COIL_DWELL_US).abs() < 1e-6, "{a} {b}");
        }
    }

    #[test]
    fn chip_axes_map_back_to_the_vehicle() {
        let axes = AxisMap {
            index: [1, 0, 2],
            negate: [false, true, false],
        };
        let v = [1.0, 2.0, 3.0];
        let chip = to_chip(&axes, v);
        let back = axes.apply(chip.map(|c| c as f32));
        assert_eq!(back, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn adc_counts_read_back_within_one_count() {
        let b = BatterySensor::new(13.2);
        let mv = BatteryDivider::BOARD.millivolts(b.adc_counts());
        assert!((f64::from(mv) - 13_200.0).abs() < 5.0, "{mv}");
    }
}
