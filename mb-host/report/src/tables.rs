//! Per-cycle and per-ride tables as polars DataFrames, exported as CSV and Parquet.
//!
//! Ignition columns are signed, named `..._deg_btdc`: degrees before top dead centre, negative =
//! after TDC (the printed report writes `13.6 deg ATDC` for -13.6). Their spread
//! (`at_limit_ignition_advance_std_deg`) is unsigned.

use std::fs::File;
use std::path::Path;

use crate::error::{Error, Result};
use polars::prelude::*;

use crate::analysis::{bin_index, bin_labels, Mode, SPEED_BAND_EDGES_KMH};
use crate::report::{AnalyzedRide, RideSummary};

fn col_f64(name: &str, v: Vec<f64>) -> Column {
    Series::new(name.into(), v).into_column()
}

fn col_opt(name: &str, v: Vec<Option<f64>>) -> Column {
    Series::new(name.into(), v).into_column()
}

fn col_str(name: &str, v: Vec<String>) -> Column {
    Series::new(name.into(), v).into_column()
}

/// One row per injection (= per four-stroke cycle) of every ride, with the state at that
/// instant. Needs rides analysed with series kept.
pub fn cycles_frame(rides: &[AnalyzedRide]) -> Result<DataFrame> {
    let n: usize = rides.iter().map(|r| r.series.cycles.len()).sum();
    let labels = bin_labels(&SPEED_BAND_EDGES_KMH);
    let mut ride = Vec::with_capacity(n);
    let mut mode = Vec::with_capacity(n);
    let mut band = Vec::with_capacity(n);
    let (mut t, mut pulse, mut batt, mut fuel, mut fuel_mg) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let (mut vel, mut set, mut rpm, mut valve, mut grip, mut adv, mut grad) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for r in rides {
        let density = r.calibration.fuel.density_15c_kg_per_l;
        for c in &r.series.cycles {
            ride.push(r.file.clone());
            mode.push(c.mode.map_or("unknown", Mode::name).to_string());
            band.push(
                labels
                    .get(bin_index(
                        &SPEED_BAND_EDGES_KMH,
                        c.velocity_kmh.unwrap_or(0.0),
                    ))
                    .cloned()
                    .unwrap_or_default(),
            );
            t.push(c.t_s);
            pulse.push(c.pulse_us);
            batt.push(c.battery_v);
            fuel.push(c.fuel_ul);
            fuel_mg.push(c.fuel_ul * density);
            vel.push(c.velocity_kmh);
            set.push(c.set_kmh);
            rpm.push(c.rpm);
            valve.push(c.valve_percent);
            grip.push(c.grip_percent);
            adv.push(c.advance_deg);
            grad.push(c.gradient_percent);
        }
    }
    let df = DataFrame::new_infer_height(vec![
        col_str("ride", ride),
        col_str("mode", mode),
        col_f64("t_s", t),
        col_opt("velocity_kmh", vel),
        col_opt("set_kmh", set),
        col_str("speed_band_kmh", band),
        col_opt("rpm", rpm),
        col_opt("throttle_valve_percent", valve),
        col_opt("grip_percent", grip),
        col_f64("pulse_us", pulse),
        col_f64("battery_v", batt),
        col_f64("fuel_ul", fuel),
        col_f64("fuel_mg", fuel_mg),
        col_opt("ignition_advance_deg_btdc", adv),
        col_opt("gradient_percent", grad),
    ])?;
    Ok(df)
}

/// Fuel, cycles and mean pulse per ride, mode and speed band: a polars group-by over the
/// per-cycle table. The eager aggregations are deprecated in favour of `lazy`, which this crate
/// avoids on purpose (with `parquet` it pulls cloud/network crates in, polars issue 25921).
#[allow(deprecated)]
pub fn speed_band_frame(cycles: &DataFrame) -> Result<DataFrame> {
    let keys = ["ride", "mode", "speed_band_kmh"];
    let fuel = cycles.group_by_stable(keys)?.select(["fuel_ul"]).sum()?;
    let pulse = cycles
        .group_by_stable(keys)?
        .select(["pulse_us", "ignition_advance_deg_btdc"])
        .mean()?;
    let count = cycles.group_by_stable(keys)?.select(["fuel_ul"]).count()?;
    let mut out = fuel;
    for (frame, skip) in [(pulse, keys.len()), (count, keys.len())] {
        for c in frame.columns().iter().skip(skip) {
            let name = if c.name().ends_with("_count") {
                "cycles".into()
            } else {
                c.name().clone()
            };
            out.with_column(c.clone().with_name(name))?;
        }
    }
    Ok(out)
}

/// One row per ride with the headline figures.
pub fn rides_frame(summaries: &[RideSummary]) -> Result<DataFrame> {
    let s = summaries;
    let f = |g: &dyn Fn(&RideSummary) -> Option<f64>| s.iter().map(g).collect::<Vec<_>>();
    let df = DataFrame::new_infer_height(vec![
        col_str("ride", s.iter().map(|r| r.file.clone()).collect()),
        col_str("session", s.iter().map(|r| r.ride.clone()).collect()),
        col_str(
            "mode",
            s.iter()
                .map(|r| r.mode.map_or("unknown", Mode::name).to_string())
                .collect(),
        ),
        col_str(
            "start_utc",
            s.iter()
                .map(|r| r.start_utc.clone().unwrap_or_default())
                .collect(),
        ),
        col_f64("duration_s", s.iter().map(|r| r.duration_s).collect()),
        col_opt("distance_km", f(&|r| r.distance_km)),
        col_opt("rear_distance_km", f(&|r| r.rear_distance_km)),
        col_opt(
            "rear_covered_front_distance_km",
            f(&|r| r.rear_covered_front_distance_km),
        ),
        col_opt(
            "distance_disagreement_percent",
            f(&|r| r.distance_disagreement_percent),
        ),
        col_opt("fuel_ml", f(&|r| r.fuel_ml)),
        col_opt("l_per_100km", f(&|r| r.l_per_100km)),
        col_opt("co2_g_per_km", f(&|r| r.co2_g_per_km)),
        col_opt("co2_g", f(&|r| r.co2_g)),
        col_f64(
            "injections",
            s.iter().map(|r| r.injections as f64).collect(),
        ),
        col_opt("at_limit_share_percent", f(&|r| r.at_limit_share_percent)),
        col_opt(
            "at_limit_throttle_percent",
            f(&|r| r.at_limit_throttle_percent),
        ),
        col_opt(
            "at_limit_fuel_per_cycle_ul",
            f(&|r| r.at_limit_fuel_per_cycle_ul.mean),
        ),
        col_opt(
            "at_limit_ignition_advance_mean_deg_btdc",
            f(&|r| r.at_limit_ignition_advance_deg.mean),
        ),
        col_opt(
            "at_limit_ignition_advance_std_deg",
            f(&|r| r.at_limit_ignition_advance_deg.std_dev),
        ),
        col_opt(
            "eco_score_percent",
            f(&|r| r.eco.as_ref().map(|e| e.score_percent)),
        ),
        col_str(
            "warnings",
            s.iter().map(|r| r.warnings.join("; ")).collect(),
        ),
    ])?;
    Ok(df)
}

/// Writes a frame as CSV.
pub fn write_csv(df: &mut DataFrame, path: &Path) -> Result<()> {
    let mut file = create(path)?;
    CsvWriter::new(&mut file)
        .include_header(true)
        .finish(df)
        .map_err(|source| Error::Table {
            path: Some(path.to_path_buf()),
            source,
        })
}

fn create(path: &Path) -> Result<File> {
    File::create(path).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a frame as CSV to any writer (stdout for `--csv`).
pub fn write_csv_to(df: &mut DataFrame, out: &mut impl std::io::Write) -> Result<()> {
    CsvWriter::new(out).include_header(true).finish(df)?;
    Ok(())
}

/// Writes a frame as Parquet (zstd).
pub fn write_parquet(df: &mut DataFrame, path: &Path) -> Result<()> {
    let file = create(path)?;
    ParquetWriter::new(file)
        .finish(df)
        .map_err(|source| Error::Table {
            path: Some(path.to_path_buf()),
            source,
        })?;
    Ok(())
}

/// Writes `name.csv` and `name.parquet` into `dir`; returns the paths written.
pub fn export(df: &mut DataFrame, dir: &Path, name: &str) -> Result<Vec<std::path::PathBuf>> {
    let csv = dir.join(format!("{name}.csv"));
    let parquet = dir.join(format!("{name}.parquet"));
    write_csv(df, &csv)?;
    write_parquet(df, &parquet)?;
    Ok(vec![csv, parquet])
}
