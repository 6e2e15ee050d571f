//! Synthetic rides written straight into a dataset, for the tests and the bench: a plausible
//! ride's signals (velocity, throttle, engine speed, one injection and one ignition per engine
//! cycle, the ECU's mode) fed through mb-report's own analysis, then written by the export's
//! own writer. Nothing goes through `simulate` or a log file, so a bench can write a season of
//! rides in minutes; the figures are still computed by the code that `report` runs.
//!
//! VC rides use less fuel per kilometre than original rides by a per-box factor, with noise
//! per ride, so a fleet shows savings with spread. The figures are synthetic: they exercise the
//! statistics, they do not measure anything.

use mb_report::analysis::{Mode, RideAnalyzer};
use mb_report::report::{summarize, AnalyzedRide, RideSummary};
use mb_rides::calibration::Calibration;
use mb_rides::fuel::FuelModel;
use mb_rides::scooter_bus::enums::{CruiseState, DrivingMode};
use mb_rides::semantic::{EcuState, EngineSpeed, Ignition, Injection, Throttle, Velocity};
use mb_rides::{Sample, SessionKey};

use crate::dataset::{DatasetWriter, Written};
use crate::error::Result;
use crate::export::write_ride;

/// One synthetic ride.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthRide {
    pub device_id: u64,
    pub session: u32,
    /// Start, s since the Unix epoch (UTC).
    pub start_unix_s: i64,
    pub mode: Mode,
    pub duration_s: f64,
    /// Seeds the ride's noise.
    pub seed: u64,
}

/// splitmix64: a small, well-known deterministic generator (the rides must be reproducible
/// and the crate needs no random numbers elsewhere).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Signal rates of the synthetic ride, Hz.
const VELOCITY_HZ: f64 = 20.0;
const THROTTLE_HZ: f64 = 20.0;

/// Analyses a synthetic ride with mb-report (as `report` analyses a log).
pub fn analyze(ride: &SynthRide) -> (AnalyzedRide, RideSummary) {
    let calibration = Calibration::default();
    let fuel = FuelModel::new(&calibration);
    let mut analyzer = RideAnalyzer::new(&calibration, fuel.clone(), true);
    let mut rng = Rng::new(ride.seed);
    // Fuel per 100 km of this ride: per box, lower in VC, noisy per ride.
    let box_factor = 0.9 + 0.2 * Rng::new(ride.device_id).unit();
    let vc_factor = match ride.mode {
        Mode::Original => 1.0,
        Mode::Vc => 0.86 + 0.02 * Rng::new(ride.device_id ^ 0x5a).unit(),
    };
    let l_per_100km = 2.6 * box_factor * vc_factor * (1.0 + 0.08 * (rng.unit() - 0.5));
    let battery_v = 13.2;
    // volume_ul is affine in the pulse width above the dead time: invert it from two points.
    let (p1, p2) = (2000.0, 4000.0);
    let (f1, f2) = (fuel.volume_ul(p1, battery_v), fuel.volume_ul(p2, battery_v));
    let pulse_for = |ul: f64| p1 + (ul - f1) * (p2 - p1) / (f2 - f1);

    let t0_ns = (ride.start_unix_s as u64) * 1_000_000_000;
    let ns = |t: f64| t0_ns + (t * 1e9) as u64;
    let mode = DrivingMode::from(ride.mode).name();
    let ecu = EcuState {
        mode,
        cruise: CruiseState::ALL[0].name(),
        failsafe_class: 0,
        errors_mask: 0,
        cruise_set_kmh: 0.0,
        tss_emulated: ride.mode == Mode::Vc,
        ignition_relay_closed: true,
    };
    analyzer.feed(t0_ns, &Sample::EcuState(ecu));
    let cruise_kmh = 40.0 + 6.0 * rng.unit();
    let phase = rng.unit() * 100.0;
    let speed = |t: f64| {
        // Pull away, cruise with slow swings, stop at the end.
        let ramp = (t / 8.0).min(1.0) * ((ride.duration_s - t) / 8.0).clamp(0.0, 1.0);
        ramp * (cruise_kmh + 4.0 * ((t + phase) / 37.0).sin() + 2.0 * ((t + phase) / 11.0).sin())
    };
    let (mut next_velocity, mut next_throttle, mut next_cycle) = (0.0, 0.0, 0.0);
    while next_cycle < ride.duration_s || next_velocity < ride.duration_s {
        let t = next_velocity.min(next_throttle).min(next_cycle);
        let v = speed(t);
        if t == next_velocity {
            analyzer.feed(
                ns(t),
                &Sample::Velocity(Velocity {
                    set_kmh: if ride.mode == Mode::Vc {
                        cruise_kmh
                    } else {
                        0.0
                    },
                    measured_kmh: v,
                    rear_kmh: v * 1.01,
                    front_valid: true,
                    rear_valid: true,
                }),
            );
            next_velocity += 1.0 / VELOCITY_HZ;
        } else if t == next_throttle {
            let grip = (v / 50.0 * 100.0).clamp(0.0, 100.0);
            analyzer.feed(
                ns(t),
                &Sample::Throttle(Throttle {
                    grip_percent: Some(grip),
                    valve_command_percent: Some(grip * 0.9),
                    valve_percent: Some(grip * 0.9),
                }),
            );
            next_throttle += 1.0 / THROTTLE_HZ;
        } else {
            // One engine cycle: two revolutions at an rpm that follows the speed.
            let rpm = 2000.0 + 120.0 * v;
            analyzer.feed(ns(t), &Sample::EngineSpeed(EngineSpeed { rpm }));
            let cycle_s = 120.0 / rpm;
            // l/100 km * km/h -> ul/s, times the cycle's duration.
            let ul = (l_per_100km * v.max(3.0) / 100.0 * 1e6 / 3600.0 * cycle_s).max(0.5);
            analyzer.feed(
                ns(t),
                &Sample::Injection(Injection {
                    pulse_us: pulse_for(ul),
                    battery_v: Some(battery_v),
                    fuel_ul: None,
                }),
            );
            analyzer.feed(
                ns(t),
                &Sample::Ignition(Ignition {
                    advance_deg: 10.0 + 0.1 * v,
                    dwell_us: None,
                }),
            );
            next_cycle += cycle_s;
        }
    }
    let (acc, series) = analyzer.finish();
    let analyzed = AnalyzedRide {
        name: format!("box {:016x} session {}", ride.device_id, ride.session),
        key: SessionKey::Box {
            device_id: ride.device_id,
            session: ride.session,
        },
        file: format!("synthetic-{:016x}-{}.log", ride.device_id, ride.session),
        start_ns: Some(t0_ns),
        calibration,
        calibration_source: "defaults",
        acc,
        series,
    };
    let summary = summarize(&analyzed, None);
    (analyzed, summary)
}

/// Analyses a synthetic ride and writes it into the dataset; returns the rows per table.
pub fn write(writer: &mut DatasetWriter, ride: &SynthRide) -> Result<(Written, [usize; 3])> {
    let (analyzed, summary) = analyze(ride);
    let (_, written, rows) = write_ride(writer, &analyzed, &summary)?;
    Ok((written, rows))
}

/// A season: `rides` rides over `boxes` boxes and `months` months from 2026-01, the two modes
/// alternating per box, `mean_duration_s` long on average (+-50 %).
pub fn season(rides: usize, boxes: u64, months: u32, mean_duration_s: f64) -> Vec<SynthRide> {
    let mut rng = Rng::new(0xf1ee7);
    const JAN_2026: i64 = 1_767_225_600;
    (0..rides)
        .map(|i| {
            let device_id = 0x1000 + (i as u64 % boxes);
            let per_box = (i as u64 / boxes) as u32;
            let month = per_box % months;
            let day = rng.next_u64() % 28;
            let hour = 6 + rng.next_u64() % 14;
            SynthRide {
                device_id,
                session: per_box + 1,
                start_unix_s: JAN_2026
                    + (i64::from(month) * 31 + day as i64) * 86_400
                    + hour as i64 * 3600,
                mode: if (per_box / months) % 2 == 0 {
                    Mode::Original
                } else {
                    Mode::Vc
                },
                duration_s: mean_duration_s * (0.5 + rng.unit()),
                seed: rng.next_u64(),
            }
        })
        .collect()
}
