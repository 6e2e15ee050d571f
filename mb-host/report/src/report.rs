//! `mb-host report`: per ride (session) and in total.

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::error::{Error, Result};
use mb_rides::calibration::Calibration;
use mb_rides::fuel::FuelModel;
use serde::Serialize;

use crate::analysis::{
    bin_labels, BinAccumulator, Mode, RideAccumulator, RideAnalyzer, Series,
    GRADIENT_EDGES_PERCENT, SPEED_BAND_EDGES_KMH,
};
use crate::eco::{EcoReference, EcoScore};
use crate::stats::{crank_angle_spread, opt, signed, Spread};

/// How rides are analysed.
#[derive(Clone, Debug, Default)]
pub struct AnalysisSettings {
    /// A calibration file given by the user: used as is for every ride. Without it, each ride
    /// uses the documented defaults overridden by the values its log header carries.
    pub calibration: Option<Calibration>,
    /// CO2 factor override, g/l (`--co2`).
    pub co2_g_per_litre: Option<f64>,
    /// Keep per-cycle series (tables, plots).
    pub keep_series: bool,
}

/// One analysed ride.
#[derive(Clone, Debug)]
pub struct AnalyzedRide {
    /// Session name from mb-rides.
    pub name: String,
    /// Which box and session (or file) the ride came from.
    pub key: mb_rides::SessionKey,
    /// First file of the session.
    pub file: String,
    /// Session start (UTC ns), if known.
    pub start_ns: Option<u64>,
    /// The calibration used.
    pub calibration: Calibration,
    /// Where it came from.
    pub calibration_source: &'static str,
    /// The accumulated figures.
    pub acc: RideAccumulator,
    /// Series (empty unless kept).
    pub series: Series,
}

/// Loads every session of the inputs through mb-rides and analyses it.
pub fn analyze_inputs(
    inputs: &[PathBuf],
    settings: &AnalysisSettings,
) -> Result<Vec<AnalyzedRide>> {
    let rides = mb_rides::discover(inputs)?;
    let mut out = Vec::with_capacity(rides.sessions.len());
    for session in &rides.sessions {
        let name = session.name();
        let file = session.splits.first().map(|s| s.name()).unwrap_or_default();
        let (mut calibration, calibration_source) =
            match (&settings.calibration, session.file_header()) {
                (Some(c), _) => (c.clone(), "file"),
                (None, Some(h)) => (
                    Calibration::default()
                        .with_log_header(&h.calibration)
                        .map_err(|source| Error::Ride {
                            name: name.clone(),
                            file: file.clone(),
                            source: Box::new(source),
                        })?,
                    "defaults + log header",
                ),
                (None, None) => (Calibration::default(), "defaults"),
            };
        if let Some(g) = settings.co2_g_per_litre {
            calibration = calibration.with_co2_grams_per_litre(g)?;
        }
        let mut analyzer = RideAnalyzer::new(
            &calibration,
            FuelModel::new(&calibration),
            settings.keep_series,
        );
        for (t_ns, sample) in session.samples() {
            analyzer.feed(t_ns, &sample);
        }
        let (acc, series) = analyzer.finish();
        out.push(AnalyzedRide {
            name,
            key: session.key.clone(),
            file,
            start_ns: session.start_ns().or(acc.first_ns),
            calibration,
            calibration_source,
            acc,
            series,
        });
    }
    if out.is_empty() {
        return Err(Error::NoRides);
    }
    Ok(out)
}

/// Time, distance and fuel of one bin, for output.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BinSummary {
    /// Bin label, e.g. `25..30` km/h or `-3..-1` %.
    pub bin: String,
    /// Time in the bin, s.
    pub time_s: f64,
    /// Distance in the bin, km.
    pub distance_km: f64,
    /// Fuel in the bin, ml.
    pub fuel_ml: f64,
    /// Fuel per distance, ml/km (null below 10 m).
    pub ml_per_km: Option<f64>,
}

/// Bins as output rows.
pub fn bin_summaries(edges: &[f64], bins: &[BinAccumulator]) -> Vec<BinSummary> {
    bin_labels(edges)
        .into_iter()
        .zip(bins)
        .map(|(bin, b)| BinSummary {
            bin,
            time_s: b.time_s,
            distance_km: b.distance_m / 1000.0,
            fuel_ml: b.fuel_ul / 1000.0,
            ml_per_km: (b.distance_m >= 10.0).then(|| b.fuel_ul / b.distance_m),
        })
        .collect()
}

/// The report's figures for one ride. Null (None) means "not available from this log" and is
/// always explained in `warnings`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RideSummary {
    /// Session name.
    pub ride: String,
    /// First file of the session.
    pub file: String,
    /// `original`, `vc` or null when the log has no MECU state.
    pub mode: Option<Mode>,
    /// Both modes took more than 5 % of the time.
    pub mixed_modes: bool,
    /// Start, RFC 3339 UTC.
    pub start_utc: Option<String>,
    /// First to last sample, s.
    pub duration_s: f64,
    /// Ambient temperature, C: the log format has no temperature record, so always null.
    pub temperature_c: Option<f64>,
    /// Front-wheel distance, km.
    pub distance_km: Option<f64>,
    /// Rear (TSS) distance over the intervals where the rear velocity was valid at both ends,
    /// km (null when there are none). It covers only that part of the ride.
    pub rear_distance_km: Option<f64>,
    /// Front-wheel distance over the same intervals as `rear_distance_km`, km: what the rear
    /// distance is compared with.
    pub rear_covered_front_distance_km: Option<f64>,
    /// Rear minus front over those intervals, % of `rear_covered_front_distance_km` (null below
    /// 10 m).
    pub distance_disagreement_percent: Option<f64>,
    /// True when the disagreement exceeds the calibration's threshold.
    pub distance_flagged: bool,
    /// Fuel, ml at +15 C.
    pub fuel_ml: Option<f64>,
    /// l/100 km.
    pub l_per_100km: Option<f64>,
    /// g CO2 per km.
    pub co2_g_per_km: Option<f64>,
    /// g CO2 in total.
    pub co2_g: Option<f64>,
    /// CO2 factor used, g/l.
    pub co2_g_per_litre: f64,
    /// Injection pulses.
    pub injections: u64,
    /// Highest measured velocity, km/h.
    pub max_velocity_kmh: f64,
    /// Share of the ride's duration at the speed limit, %.
    pub at_limit_share_percent: Option<f64>,
    /// Time at the limit, s.
    pub at_limit_s: f64,
    /// Mean throttle valve position at the limit, % (time-weighted).
    pub at_limit_throttle_percent: Option<f64>,
    /// Fuel per cycle at the limit, ul at +15 C.
    pub at_limit_fuel_per_cycle_ul: Spread,
    /// Fuel mass per cycle at the limit, mg.
    pub at_limit_fuel_per_cycle_mg: Option<f64>,
    /// Engine speed at the limit, rpm.
    pub at_limit_rpm: Option<f64>,
    /// Ignition advance at the limit, signed: deg before TDC, negative = after TDC (printed as
    /// `x deg BTDC` / `x deg ATDC`).
    pub at_limit_ignition_advance_deg: Spread,
    /// Mean throttle valve position over the ride, % (time-weighted).
    pub throttle_mean_percent: Option<f64>,
    /// Eco-score, see the README.
    pub eco: Option<EcoScore>,
    /// Fuel per km by speed band (km/h).
    pub speed_bands: Vec<BinSummary>,
    /// Fuel per km by road gradient from the IMU pitch (%, uphill positive).
    pub gradient_bins: Vec<BinSummary>,
    /// Calibration used: `file`, `defaults + log header` or `defaults`.
    pub calibration: &'static str,
    /// Anything partial or suspicious about this ride.
    pub warnings: Vec<String>,
}

impl RideSummary {
    /// True when a headline figure is missing.
    pub fn is_partial(&self) -> bool {
        self.distance_km.is_none() || self.fuel_ml.is_none()
    }
}

/// Formats a UTC ns timestamp as RFC 3339.
pub fn rfc3339(ns: u64) -> Option<String> {
    let secs = i64::try_from(ns / 1_000_000_000).ok()?;
    let nanos = u32::try_from(ns % 1_000_000_000).ok()?;
    chrono::DateTime::from_timestamp(secs, nanos)
        .map(|t| t.format("%Y-%m-%dT%H:%M:%SZ").to_string())
}

/// Distance below which per-km figures are not given, km.
pub const MIN_DISTANCE_KM: f64 = 0.01;

/// The figures of one ride.
pub fn summarize(ride: &AnalyzedRide, eco_reference: Option<&EcoReference>) -> RideSummary {
    let acc = &ride.acc;
    let cal = &ride.calibration;
    let mut warnings = Vec::new();
    let duration_s = acc.duration_s();
    if acc.first_ns.is_none() {
        warnings.push("empty ride: no samples".to_string());
    }
    let distance_km = (acc.velocity_samples >= 2).then(|| acc.distance_front_m / 1000.0);
    if distance_km.is_none() {
        warnings.push(
            "no front-wheel velocity (MECU_Velocity) in the log: distance unavailable".into(),
        );
    }
    if acc.gaps > 0 {
        warnings.push(format!(
            "{} velocity gap(s) longer than {} s ({:.1} s in total) not integrated",
            acc.gaps,
            crate::analysis::MAX_GAP_S,
            acc.gap_s
        ));
    }
    if acc.velocity_invalid > 0 {
        warnings.push(format!(
            "{} velocity samples flagged invalid by the MECU",
            acc.velocity_invalid
        ));
    }
    let fuel_ml = (acc.injections > 0).then(|| acc.fuel_ul / 1000.0);
    if fuel_ml.is_none() {
        warnings.push("no injection records in the log: fuel, l/100 km and CO2 unavailable".into());
    }
    if acc.injections_default_battery > 0 {
        warnings.push(format!(
            "{} injection(s) before the first battery-voltage record used the default {} V",
            acc.injections_default_battery, cal.injector.default_battery_v
        ));
    }
    let rear_covered = acc.distance_front_rear_covered_m > 0.0;
    let rear_distance_km = rear_covered.then(|| acc.distance_rear_m / 1000.0);
    let rear_covered_front_distance_km =
        rear_covered.then(|| acc.distance_front_rear_covered_m / 1000.0);
    let distance_disagreement_percent = (acc.distance_front_rear_covered_m >= 10.0).then(|| {
        (acc.distance_rear_m - acc.distance_front_rear_covered_m)
            / acc.distance_front_rear_covered_m
            * 100.0
    });
    let distance_flagged = distance_disagreement_percent
        .is_some_and(|d| d.abs() > cal.report.distance_disagreement_percent);
    if let Some(d) = distance_disagreement_percent.filter(|_| distance_flagged) {
        warnings.push(format!(
            "front and rear (TSS) distance disagree by {d:.1} % (threshold {} %): wheel slip, sensor fault or wrong circumference",
            cal.report.distance_disagreement_percent
        ));
    }
    let per_km = |x: Option<f64>| match (x, distance_km) {
        (Some(x), Some(d)) if d >= MIN_DISTANCE_KM => Some(x / d),
        _ => None,
    };
    let litres = fuel_ml.map(|ml| ml / 1000.0);
    let l_per_100km = per_km(litres).map(|l| l * 100.0);
    let co2_g = litres.map(|l| l * cal.co2.grams_per_litre);
    let co2_g_per_km = per_km(co2_g);
    let (mode, mixed_modes) = acc.dominant_mode();
    if mode.is_none() {
        warnings.push("no MECU state in the log: driving mode unknown".into());
    }
    if mixed_modes {
        warnings.push("the ride switches driving mode (both > 5 % of the time)".into());
    }
    for t in &acc.issue_texts {
        warnings.push(t.clone());
    }
    if acc.issue_count > acc.issue_texts.len() as u64 {
        warnings.push(format!("... {} warning events in total", acc.issue_count));
    }
    let fuel_spread = acc.at_limit_fuel_per_cycle.summary();
    RideSummary {
        ride: ride.name.clone(),
        file: ride.file.clone(),
        mode,
        mixed_modes,
        start_utc: ride.start_ns.and_then(rfc3339),
        duration_s,
        temperature_c: None,
        distance_km,
        rear_distance_km,
        rear_covered_front_distance_km,
        distance_disagreement_percent,
        distance_flagged,
        fuel_ml,
        l_per_100km,
        co2_g_per_km,
        co2_g,
        co2_g_per_litre: cal.co2.grams_per_litre,
        injections: acc.injections,
        max_velocity_kmh: acc.max_kmh,
        at_limit_share_percent: (duration_s > 0.0).then(|| acc.at_limit_s / duration_s * 100.0),
        at_limit_s: acc.at_limit_s,
        at_limit_throttle_percent: acc.at_limit_valve.mean(),
        at_limit_fuel_per_cycle_ul: fuel_spread,
        at_limit_fuel_per_cycle_mg: fuel_spread
            .mean
            .map(|ul| ul * cal.fuel.density_15c_kg_per_l),
        at_limit_rpm: acc.at_limit_rpm.mean(),
        at_limit_ignition_advance_deg: acc.at_limit_advance.summary(),
        throttle_mean_percent: acc.valve_all.mean(),
        eco: eco_reference.and_then(|r| r.score(acc)),
        speed_bands: bin_summaries(&SPEED_BAND_EDGES_KMH, &acc.speed_bins),
        gradient_bins: bin_summaries(&GRADIENT_EDGES_PERCENT, &acc.gradient_bins),
        calibration: ride.calibration_source,
        warnings,
    }
}

/// Totals over all rides.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Total {
    /// Rides counted.
    pub rides: usize,
    /// s.
    pub duration_s: f64,
    /// km, over rides with a distance.
    pub distance_km: f64,
    /// ml, over rides with fuel.
    pub fuel_ml: f64,
    /// Over rides that have both distance and fuel.
    pub l_per_100km: Option<f64>,
    /// Over rides that have both distance and fuel.
    pub co2_g_per_km: Option<f64>,
    /// g, over rides with fuel.
    pub co2_g: f64,
    /// Rides with a missing headline figure.
    pub partial_rides: usize,
}

/// Totals of ride summaries.
pub fn total(rides: &[RideSummary]) -> Total {
    let mut t = Total {
        rides: rides.len(),
        duration_s: 0.0,
        distance_km: 0.0,
        fuel_ml: 0.0,
        l_per_100km: None,
        co2_g_per_km: None,
        co2_g: 0.0,
        partial_rides: rides.iter().filter(|r| r.is_partial()).count(),
    };
    let (mut both_km, mut both_l, mut both_g) = (0.0, 0.0, 0.0);
    for r in rides {
        t.duration_s += r.duration_s;
        t.distance_km += r.distance_km.unwrap_or(0.0);
        t.fuel_ml += r.fuel_ml.unwrap_or(0.0);
        t.co2_g += r.co2_g.unwrap_or(0.0);
        if let (Some(d), Some(f), Some(g)) = (r.distance_km, r.fuel_ml, r.co2_g) {
            both_km += d;
            both_l += f / 1000.0;
            both_g += g;
        }
    }
    if both_km >= MIN_DISTANCE_KM {
        t.l_per_100km = Some(both_l / both_km * 100.0);
        t.co2_g_per_km = Some(both_g / both_km);
    }
    t
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// Per ride.
    pub rides: Vec<RideSummary>,
    /// In total.
    pub total: Total,
}

/// Builds the report: eco reference from the inputs' own original-mode rides.
pub fn build_report(rides: &[AnalyzedRide]) -> Report {
    let reference = EcoReference::from_rides(rides.iter().map(|r| &r.acc));
    let summaries: Vec<RideSummary> = rides
        .iter()
        .map(|r| summarize(r, reference.as_ref()))
        .collect();
    let total = total(&summaries);
    Report {
        rides: summaries,
        total,
    }
}

/// h:mm:ss.
pub fn hms(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

fn mode_name(m: Option<Mode>) -> &'static str {
    m.map_or("unknown", Mode::name)
}

/// The rear (TSS) distance against the front distance over the part of the ride both cover (the
/// intervals where the rear speed was valid at both ends; the MECU marks it invalid below its
/// slip-check speed, so stops and slow riding are left out):
/// `rear/TSS 1.182 km vs front 1.181 km over the part where the rear speed was valid (93 % of
/// the distance): +0.1 %`.
fn rear_text(r: &RideSummary) -> String {
    let (Some(rear), Some(front)) = (r.rear_distance_km, r.rear_covered_front_distance_km) else {
        return "rear/TSS: no valid rear velocity in the log, front and rear not compared".into();
    };
    let share = match r.distance_km {
        // Rounded down: 99.6 % is not "100 %" of the distance.
        Some(d) if d > 0.0 => format!(" ({:.0} % of the distance)", (front / d * 100.0).floor()),
        _ => String::new(),
    };
    let verdict = match r.distance_disagreement_percent {
        Some(d) => format!(
            "{} %{}",
            signed(d, 1),
            if r.distance_flagged { ", DISAGREE" } else { "" }
        ),
        None => "too short to compare (< 10 m)".to_string(),
    };
    format!(
        "rear/TSS {rear:.3} km vs front {front:.3} km over the part where the rear speed was valid{share}: {verdict}"
    )
}

/// Plain-text rendering.
pub fn render_text(report: &Report) -> String {
    let mut s = String::new();
    for (i, r) in report.rides.iter().enumerate() {
        let _ = writeln!(
            s,
            "Ride {}: {}  [{}{}]  {}",
            i + 1,
            r.file,
            mode_name(r.mode),
            if r.mixed_modes { ", mixed" } else { "" },
            r.start_utc.as_deref().unwrap_or("start unknown")
        );
        let _ = writeln!(
            s,
            "  duration {}   distance {} km   max {:.1} km/h",
            hms(r.duration_s),
            opt(r.distance_km, 3),
            r.max_velocity_kmh
        );
        let _ = writeln!(s, "  {}", rear_text(r));
        let _ = writeln!(
            s,
            "  fuel {} ml ({} injections)   {} l/100 km   CO2 {} g/km, {} g ({} g/l)",
            opt(r.fuel_ml, 1),
            r.injections,
            opt(r.l_per_100km, 2),
            opt(r.co2_g_per_km, 1),
            opt(r.co2_g, 0),
            r.co2_g_per_litre
        );
        let _ = writeln!(
            s,
            "  at the limit {} % of the time: throttle {} %, fuel/cycle {} ul ({} mg), {} rpm, ignition {}",
            opt(r.at_limit_share_percent, 1),
            opt(r.at_limit_throttle_percent, 1),
            opt(r.at_limit_fuel_per_cycle_ul.mean, 2),
            opt(r.at_limit_fuel_per_cycle_mg, 2),
            opt(r.at_limit_rpm, 0),
            crank_angle_spread(&r.at_limit_ignition_advance_deg, 1)
        );
        match &r.eco {
            Some(e) => {
                let _ = writeln!(
                    s,
                    "  eco-score {} % (saved {:.1} ml against {:.1} ml expected in original mode for this speed profile; {:.0} % of the time covered)",
                    signed(e.score_percent, 1),
                    // What rounds to 0.0 prints as 0.0, never -0.0 (an original ride scored
                    // against the pool it is part of).
                    if e.saved_ml.abs() < 0.05 { 0.0 } else { e.saved_ml },
                    e.expected_ml,
                    e.coverage_percent
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "  eco-score n/a (no original-mode ride in the inputs to compare against)"
                );
            }
        }
        for w in &r.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "{:<4} {:<9} {:<20} {:>8} {:>9} {:>9} {:>10} {:>9} {:>8}",
        "#", "mode", "start (UTC)", "duration", "km", "fuel ml", "l/100km", "g CO2/km", "eco %"
    );
    for (i, r) in report.rides.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:<4} {:<9} {:<20} {:>8} {:>9} {:>9} {:>10} {:>9} {:>8}{}",
            i + 1,
            mode_name(r.mode),
            r.start_utc.as_deref().unwrap_or("-"),
            hms(r.duration_s),
            opt(r.distance_km, 3),
            opt(r.fuel_ml, 1),
            opt(r.l_per_100km, 2),
            opt(r.co2_g_per_km, 1),
            r.eco
                .as_ref()
                .map_or("-".to_string(), |e| signed(e.score_percent, 1)),
            if r.is_partial() { "  PARTIAL" } else { "" }
        );
    }
    let t = &report.total;
    let _ = writeln!(
        s,
        "{:<4} {:<9} {:<20} {:>8} {:>9.3} {:>9.1} {:>10} {:>9} {:>8}",
        "all",
        format!("{} rides", t.rides),
        "",
        hms(t.duration_s),
        t.distance_km,
        t.fuel_ml,
        opt(t.l_per_100km, 2),
        opt(t.co2_g_per_km, 1),
        ""
    );
    if t.partial_rides > 0 {
        let _ = writeln!(
            s,
            "{} ride(s) are PARTIAL (see warnings); totals per km use only rides with both distance and fuel.",
            t.partial_rides
        );
    }
    s
}
