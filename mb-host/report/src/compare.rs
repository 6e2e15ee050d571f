//! `mb-host compare`: original vs VC rides, the way the paper's road-test table does.

use std::fmt::Write as _;

use serde::Serialize;

use crate::analysis::{
    bin_labels, BinAccumulator, Mode, RideAccumulator, GRADIENT_EDGES_PERCENT, SPEED_BAND_EDGES_KMH,
};
use crate::eco::EcoReference;
use crate::report::{hms, summarize, AnalyzedRide, RideSummary};
use crate::stats::{crank_angle_spread, opt, signed, spread_of, Running, Spread};

/// One row of the road-test table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareRow {
    /// The side the ride was given on (`--original` / `--vc`).
    pub mode: Mode,
    /// Ride (session) name and file.
    pub ride: String,
    /// First file.
    pub file: String,
    /// Ambient temperature, C (null: not in the log format).
    pub temperature_c: Option<f64>,
    /// s.
    pub duration_s: f64,
    /// km.
    pub distance_km: Option<f64>,
    /// ml at +15 C.
    pub fuel_ml: Option<f64>,
    /// l/100 km.
    pub l_per_100km: Option<f64>,
    /// Eco-score against the original rides, %.
    pub eco_score_percent: Option<f64>,
}

/// Statistics of one mode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModeStats {
    /// Which mode.
    pub mode: Mode,
    /// Rides with both distance and fuel.
    pub n: usize,
    /// Per-ride consumption: mean, standard deviation, n.
    pub l_per_100km: Spread,
    /// Per-ride volume, ml.
    pub fuel_ml: Spread,
    /// Per-ride distance, km.
    pub distance_km: Spread,
    /// Per-ride duration, s.
    pub duration_s: Spread,
    /// Ignition advance at the speed limit, pooled over all events of the mode, signed: deg
    /// before TDC, negative = after TDC (printed as `x deg BTDC` / `x deg ATDC`).
    pub at_limit_ignition_advance_deg: Spread,
    /// Throttle valve at the speed limit, pooled time-weighted mean, %.
    pub at_limit_throttle_percent: Option<f64>,
    /// Fuel per cycle at the limit, pooled, ul.
    pub at_limit_fuel_per_cycle_ul: Option<f64>,
}

/// One bin compared.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BinComparison {
    /// Bin label.
    pub bin: String,
    /// Original: fuel per distance, ml/km (null below 100 m in the bin).
    pub original_ml_per_km: Option<f64>,
    /// VC: fuel per distance, ml/km.
    pub vc_ml_per_km: Option<f64>,
    /// Distance original / VC, km.
    pub original_km: f64,
    /// See `original_km`.
    pub vc_km: f64,
    /// 1 - vc/original, %.
    pub saving_percent: Option<f64>,
}

/// The comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// One row per ride, originals first.
    pub rows: Vec<CompareRow>,
    /// Original mode.
    pub original: ModeStats,
    /// VC mode.
    pub vc: ModeStats,
    /// 1 - mean(VC) / mean(original) of the per-ride l/100 km, %.
    pub saving_percent: Option<f64>,
    /// mean(original) - mean(VC), l/100 km.
    pub difference_l_per_100km: Option<f64>,
    /// sqrt(sd_original^2 + sd_vc^2), l/100 km (null with fewer than 2 rides in a mode).
    pub combined_std_dev_l_per_100km: Option<f64>,
    /// CO2 saved, g/100 km (difference x CO2 factor).
    pub co2_saved_g_per_100km: Option<f64>,
    /// CO2 factor, g/l.
    pub co2_g_per_litre: f64,
    /// Plain statement on the difference against the spread.
    pub verdict: String,
    /// Fuel per km by speed band, km/h.
    pub speed_bands: Vec<BinComparison>,
    /// Fuel per km by gradient, % uphill positive.
    pub gradient_bins: Vec<BinComparison>,
    /// Mode mismatches, partial rides.
    pub warnings: Vec<String>,
}

fn mode_stats(mode: Mode, rides: &[&AnalyzedRide], summaries: &[&RideSummary]) -> ModeStats {
    let complete: Vec<&&RideSummary> = summaries
        .iter()
        .filter(|s| s.l_per_100km.is_some())
        .collect();
    let l: Vec<f64> = complete.iter().filter_map(|s| s.l_per_100km).collect();
    let ml: Vec<f64> = complete.iter().filter_map(|s| s.fuel_ml).collect();
    let km: Vec<f64> = complete.iter().filter_map(|s| s.distance_km).collect();
    let dur: Vec<f64> = complete.iter().map(|s| s.duration_s).collect();
    let mut advance = Running::default();
    let mut valve = Running::default();
    let mut fuel = Running::default();
    for r in rides {
        advance.merge(&r.acc.at_limit_advance);
        valve.merge(&r.acc.at_limit_valve);
        fuel.merge(&r.acc.at_limit_fuel_per_cycle);
    }
    ModeStats {
        mode,
        n: l.len(),
        l_per_100km: spread_of(&l),
        fuel_ml: spread_of(&ml),
        distance_km: spread_of(&km),
        duration_s: spread_of(&dur),
        at_limit_ignition_advance_deg: advance.summary(),
        at_limit_throttle_percent: valve.mean(),
        at_limit_fuel_per_cycle_ul: fuel.mean(),
    }
}

fn pooled_bins(rides: &[&AnalyzedRide]) -> (Vec<BinAccumulator>, Vec<BinAccumulator>) {
    let mut speed = vec![BinAccumulator::default(); SPEED_BAND_EDGES_KMH.len() + 1];
    let mut gradient = vec![BinAccumulator::default(); GRADIENT_EDGES_PERCENT.len() + 1];
    for r in rides {
        RideAccumulator::pool_bins(&mut speed, &mut gradient, &r.acc);
    }
    (speed, gradient)
}

fn compare_bins(
    edges: &[f64],
    original: &[BinAccumulator],
    vc: &[BinAccumulator],
) -> Vec<BinComparison> {
    let per_km = |b: &BinAccumulator| (b.distance_m >= 100.0).then(|| b.fuel_ul / b.distance_m);
    bin_labels(edges)
        .into_iter()
        .zip(original.iter().zip(vc))
        .map(|(bin, (o, v))| {
            let (om, vm) = (per_km(o), per_km(v));
            BinComparison {
                bin,
                original_ml_per_km: om,
                vc_ml_per_km: vm,
                original_km: o.distance_m / 1000.0,
                vc_km: v.distance_m / 1000.0,
                saving_percent: match (om, vm) {
                    (Some(o), Some(v)) if o > 0.0 => Some((1.0 - v / o) * 100.0),
                    _ => None,
                },
            }
        })
        .collect()
}

/// Compares original-mode and VC rides.
pub fn compare(original: &[AnalyzedRide], vc: &[AnalyzedRide]) -> Comparison {
    let reference = EcoReference::from_rides(original.iter().map(|r| &r.acc));
    let o_sum: Vec<RideSummary> = original
        .iter()
        .map(|r| summarize(r, reference.as_ref()))
        .collect();
    let v_sum: Vec<RideSummary> = vc
        .iter()
        .map(|r| summarize(r, reference.as_ref()))
        .collect();
    let mut warnings = Vec::new();
    let mut rows = Vec::new();
    for (side, sums) in [(Mode::Original, &o_sum), (Mode::Vc, &v_sum)] {
        for s in sums.iter() {
            if let Some(logged) = s.mode.filter(|m| *m != side) {
                warnings.push(format!(
                    "{} was given as {} but its log says {}",
                    s.file,
                    side.name(),
                    logged.name()
                ));
            }
            if s.l_per_100km.is_none() {
                warnings.push(format!(
                    "{}: no consumption (partial ride), left out of the averages",
                    s.file
                ));
            }
            rows.push(CompareRow {
                mode: side,
                ride: s.ride.clone(),
                file: s.file.clone(),
                temperature_c: s.temperature_c,
                duration_s: s.duration_s,
                distance_km: s.distance_km,
                fuel_ml: s.fuel_ml,
                l_per_100km: s.l_per_100km,
                eco_score_percent: s.eco.as_ref().map(|e| e.score_percent),
            });
        }
    }
    let o_refs: Vec<&AnalyzedRide> = original.iter().collect();
    let v_refs: Vec<&AnalyzedRide> = vc.iter().collect();
    let o_stats = mode_stats(Mode::Original, &o_refs, &o_sum.iter().collect::<Vec<_>>());
    let v_stats = mode_stats(Mode::Vc, &v_refs, &v_sum.iter().collect::<Vec<_>>());
    let co2_g_per_litre = original
        .first()
        .or(vc.first())
        .map_or(2280.0, |r| r.calibration.co2.grams_per_litre);
    let (mo, mv) = (o_stats.l_per_100km.mean, v_stats.l_per_100km.mean);
    let difference = mo.zip(mv).map(|(o, v)| o - v);
    let saving_percent = mo
        .zip(mv)
        .filter(|(o, _)| *o > 0.0)
        .map(|(o, v)| (1.0 - v / o) * 100.0);
    let combined = o_stats
        .l_per_100km
        .std_dev
        .zip(v_stats.l_per_100km.std_dev)
        .map(|(a, b)| (a * a + b * b).sqrt());
    let verdict = match (difference, combined) {
        (None, _) => "No comparison: a mode has no ride with both distance and fuel.".to_string(),
        (Some(d), None) => format!(
            "Difference {} l/100 km (original minus VC) from n = {} original and n = {} VC ride(s): with fewer than 2 rides in a mode there is no ride-to-ride spread to judge it against.",
            signed(d, 3), o_stats.n, v_stats.n
        ),
        (Some(d), Some(c)) if d.abs() <= c => format!(
            "The difference ({} l/100 km) is within the spread of the rides (combined standard deviation {c:.3} l/100 km): not conclusive.",
            signed(d, 3)
        ),
        (Some(d), Some(c)) => format!(
            "The difference ({} l/100 km) is larger than the spread of the rides (combined standard deviation {c:.3} l/100 km).",
            signed(d, 3)
        ),
    };
    let (os, og) = pooled_bins(&o_refs);
    let (vs, vg) = pooled_bins(&v_refs);
    Comparison {
        rows,
        original: o_stats,
        vc: v_stats,
        saving_percent,
        difference_l_per_100km: difference,
        combined_std_dev_l_per_100km: combined,
        co2_saved_g_per_100km: difference.map(|d| d * co2_g_per_litre),
        co2_g_per_litre,
        verdict,
        speed_bands: compare_bins(&SPEED_BAND_EDGES_KMH, &os, &vs),
        gradient_bins: compare_bins(&GRADIENT_EDGES_PERCENT, &og, &vg),
        warnings,
    }
}

fn spread_text(s: &Spread, digits: usize) -> String {
    format!(
        "{} ± {} (n={})",
        opt(s.mean, digits),
        opt(s.std_dev, digits),
        s.n
    )
}

/// Plain-text rendering in the paper's layout.
pub fn render_text(c: &Comparison) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Road-test table");
    let _ = writeln!(
        s,
        "{:<9} {:<40} {:>7} {:>8} {:>9} {:>9} {:>9} {:>8} {:>7}",
        "mode", "ride", "temp C", "duration", "km", "ml", "l/100km", "average", "eco %"
    );
    for (mode, stats) in [(Mode::Original, &c.original), (Mode::Vc, &c.vc)] {
        let rows: Vec<&CompareRow> = c.rows.iter().filter(|r| r.mode == mode).collect();
        let middle = rows.len() / 2;
        for (i, r) in rows.iter().enumerate() {
            let average = if i == middle {
                opt(stats.l_per_100km.mean, 2)
            } else {
                String::new()
            };
            let mut file = r.file.clone();
            if file.chars().count() > 40 {
                file = format!(
                    "...{}",
                    file.chars()
                        .skip(file.chars().count() - 37)
                        .collect::<String>()
                );
            }
            let _ = writeln!(
                s,
                "{:<9} {:<40} {:>7} {:>8} {:>9} {:>9} {:>9} {:>8} {:>7}",
                mode.name(),
                file,
                opt(r.temperature_c, 0),
                hms(r.duration_s),
                opt(r.distance_km, 2),
                opt(r.fuel_ml, 1),
                opt(r.l_per_100km, 2),
                average,
                opt(r.eco_score_percent, 1)
            );
        }
    }
    let _ = writeln!(s);
    for st in [&c.original, &c.vc] {
        let _ = writeln!(
            s,
            "{:<9} l/100 km {}   volume ml {}   distance km {}   duration s {}",
            st.mode.name(),
            spread_text(&st.l_per_100km, 3),
            spread_text(&st.fuel_ml, 1),
            spread_text(&st.distance_km, 2),
            spread_text(&st.duration_s, 0)
        );
    }
    let _ = writeln!(
        s,
        "saving {} %   CO2 saved {} g/100 km (at {} g/l)",
        opt(c.saving_percent, 1),
        opt(c.co2_saved_g_per_100km, 0),
        c.co2_g_per_litre
    );
    let _ = writeln!(s, "{}", c.verdict);
    let _ = writeln!(s);
    let _ = writeln!(s, "At the speed limit");
    for st in [&c.original, &c.vc] {
        let _ = writeln!(
            s,
            "{:<9} ignition {}   throttle {} %   fuel/cycle {} ul",
            st.mode.name(),
            crank_angle_spread(&st.at_limit_ignition_advance_deg, 1),
            opt(st.at_limit_throttle_percent, 1),
            opt(st.at_limit_fuel_per_cycle_ul, 2)
        );
    }
    for (title, bins) in [
        ("speed band km/h", &c.speed_bands),
        ("gradient %", &c.gradient_bins),
    ] {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<16} {:>14} {:>10} {:>14} {:>10} {:>9}",
            title, "original ml/km", "orig km", "vc ml/km", "vc km", "saving %"
        );
        for b in bins.iter() {
            if b.original_km <= 0.0 && b.vc_km <= 0.0 {
                continue;
            }
            let _ = writeln!(
                s,
                "{:<16} {:>14} {:>10.2} {:>14} {:>10.2} {:>9}",
                b.bin,
                opt(b.original_ml_per_km, 1),
                b.original_km,
                opt(b.vc_ml_per_km, 1),
                b.vc_km,
                opt(b.saving_percent, 1)
            );
        }
    }
    for w in &c.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}
