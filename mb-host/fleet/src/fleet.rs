//! `mb-host fleet DIR`: per box, per month and per mode the distance, fuel, l/100 km and CO2 of
//! a fleet dataset's rides, and each box-month's VC saving with its Welch interval.
//!
//! The rides table is read one partition at a time (a polars lazy scan of the partition's
//! files, grouped and reduced to sums and moments there), and the partitions' results are
//! merged: memory holds one partition plus one small record per group, whatever the size of
//! the dataset. polars' own streaming engine would do the same inside one query, but in this
//! polars version it reads Parquet only through its cloud layer (object_store, reqwest), which
//! `mb-host` does not link (see the crate README).
//!
//! `schemas/fleet.sql` is the same aggregation for SQL engines; the tests run it on DataFusion
//! and Spark and require the same numbers.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use polars::prelude::*;
use polars_lazy::prelude::*;
use serde::Serialize;

use crate::dataset::{partition_files, Partition, Table, SCHEMA_VERSION};
use crate::error::{Error, Result};
use crate::welch::{saving, Moments, Saving, CONFIDENCE};

/// Sums and moments of one (box, month, mode) group.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct GroupAcc {
    rides: u64,
    distance: Sum,
    fuel_ml: Sum,
    co2_g: Sum,
    /// Fuel and distance of the rides that have both (for l/100 km).
    fuel_with_distance_ml: Sum,
    distance_with_fuel_km: Sum,
    /// Per-ride l/100 km.
    ride_l_per_100km: Moments,
}

/// A sum over the non-null values, and their count (an all-null sum is null, as in SQL).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Sum {
    n: u64,
    sum: f64,
}

impl Sum {
    fn add(&mut self, other: Sum) {
        self.n += other.n;
        self.sum += other.sum;
    }

    fn value(self) -> Option<f64> {
        (self.n > 0).then_some(self.sum)
    }
}

impl GroupAcc {
    fn merge(&mut self, other: &GroupAcc) {
        self.rides += other.rides;
        self.distance.add(other.distance);
        self.fuel_ml.add(other.fuel_ml);
        self.co2_g.add(other.co2_g);
        self.fuel_with_distance_ml.add(other.fuel_with_distance_ml);
        self.distance_with_fuel_km.add(other.distance_with_fuel_km);
        self.ride_l_per_100km = self.ride_l_per_100km.merge(other.ride_l_per_100km);
    }
}

/// One (box, month, mode) group of the fleet table, with its box-month's VC saving.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FleetRow {
    pub box_id: String,
    /// `yyyy-mm` (UTC), or `unknown`.
    pub ride_month: String,
    pub driving_mode: String,
    pub rides: u64,
    pub distance_km: Option<f64>,
    pub fuel_l: Option<f64>,
    /// Total fuel over total distance of the rides that have both.
    pub l_per_100km: Option<f64>,
    pub co2_kg: Option<f64>,
    /// Rides with a l/100 km figure, and their mean and standard deviation.
    pub ride_l_per_100km_n: u64,
    pub ride_l_per_100km_mean: Option<f64>,
    pub ride_l_per_100km_sd: Option<f64>,
    /// The box-month's VC saving (the same on each of its modes' rows); null unless both modes
    /// have at least two rides with a spread.
    pub vc_saving_percent: Option<f64>,
    pub vc_saving_ci_low_percent: Option<f64>,
    pub vc_saving_ci_high_percent: Option<f64>,
    pub welch_t: Option<f64>,
    pub welch_df: Option<f64>,
}

/// The fleet table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FleetReport {
    pub schema_version: i64,
    /// Two-sided level of the saving intervals.
    pub confidence: f64,
    /// Partitions (box, date, mode folders) read.
    pub partitions: usize,
    /// Rows sorted by box, month, mode.
    pub rows: Vec<FleetRow>,
}

type GroupKey = (String, String, String);

/// Aggregates the dataset at `dir` (the folder `export --parquet` wrote).
pub fn fleet(dir: &Path) -> Result<FleetReport> {
    let partitions = partition_files(&dir.join(Table::Rides.name()))?;
    if partitions.is_empty() {
        return Err(Error::NoDataset {
            path: dir.to_path_buf(),
        });
    }
    let mut groups: BTreeMap<GroupKey, GroupAcc> = BTreeMap::new();
    for partition in &partitions {
        for (key, acc) in aggregate_partition(partition)? {
            groups.entry(key).or_default().merge(&acc);
        }
    }
    Ok(FleetReport {
        schema_version: SCHEMA_VERSION,
        confidence: CONFIDENCE,
        partitions: partitions.len(),
        rows: rows(&groups),
    })
}

const KEYS: [&str; 3] = ["box_id", "ride_month", "driving_mode"];

/// The group sums and moments of one partition: a lazy scan of its files, reduced by polars.
fn aggregate_partition(partition: &Partition) -> Result<Vec<(GroupKey, GroupAcc)>> {
    let table_error = |source| Error::Table {
        path: Some(partition.dir.clone()),
        source,
    };
    let files: Vec<PlRefPath> = partition
        .files
        .iter()
        .map(|p| PlRefPath::from(p.to_string_lossy().as_ref()))
        .collect();
    let args = ScanArgsParquet {
        hive_options: HiveOptions {
            // The identity columns are in the files (see `dataset`).
            enabled: Some(false),
            ..HiveOptions::default()
        },
        ..ScanArgsParquet::default()
    };
    let both = |a: &str, b: &str| col(a).filter(col(b).is_not_null());
    let df = LazyFrame::scan_parquet_files(files.into_iter().collect(), args)
        .and_then(|lf| {
            lf.group_by(KEYS.map(col))
                .agg([
                    len().alias("rides"),
                    col("schema_version").min().alias("version_min"),
                    col("schema_version").max().alias("version_max"),
                    col("distance_km").sum().alias("distance_sum"),
                    col("distance_km").count().alias("distance_n"),
                    col("fuel_ml").sum().alias("fuel_sum"),
                    col("fuel_ml").count().alias("fuel_n"),
                    col("co2_g").sum().alias("co2_sum"),
                    col("co2_g").count().alias("co2_n"),
                    both("fuel_ml", "distance_km").sum().alias("fuel_both_sum"),
                    both("fuel_ml", "distance_km").count().alias("both_n"),
                    both("distance_km", "fuel_ml")
                        .sum()
                        .alias("distance_both_sum"),
                    col("l_per_100km").count().alias("lpk_n"),
                    col("l_per_100km").mean().alias("lpk_mean"),
                    col("l_per_100km").var(1).alias("lpk_var"),
                ])
                .collect()
        })
        .map_err(table_error)?;
    read_groups(&df, &partition.dir).map_err(|e| match e {
        Error::Table { path: None, source } => table_error(source),
        e => e,
    })
}

fn read_groups(df: &DataFrame, dir: &Path) -> Result<Vec<(GroupKey, GroupAcc)>> {
    let text = |name: &str| -> Result<Vec<String>> {
        Ok(df
            .column(name)?
            .str()?
            .into_iter()
            .map(|v| v.unwrap_or_default().to_string())
            .collect())
    };
    let number = |name: &str| -> Result<Vec<Option<f64>>> {
        let c = df.column(name)?.cast(&DataType::Float64)?;
        Ok(c.f64()?.into_iter().collect())
    };
    let count = |name: &str| -> Result<Vec<u64>> {
        Ok(number(name)?
            .into_iter()
            .map(|v| v.unwrap_or(0.0) as u64)
            .collect())
    };
    let (boxes, months, modes) = (text(KEYS[0])?, text(KEYS[1])?, text(KEYS[2])?);
    let (vmin, vmax) = (number("version_min")?, number("version_max")?);
    let rides = count("rides")?;
    let sum = |s: &str, n: &str| -> Result<Vec<Sum>> {
        Ok(number(s)?
            .into_iter()
            .zip(count(n)?)
            .map(|(sum, n)| Sum {
                n,
                sum: sum.unwrap_or(0.0),
            })
            .collect())
    };
    let (distance, fuel, co2) = (
        sum("distance_sum", "distance_n")?,
        sum("fuel_sum", "fuel_n")?,
        sum("co2_sum", "co2_n")?,
    );
    let (fuel_both, distance_both) = (
        sum("fuel_both_sum", "both_n")?,
        sum("distance_both_sum", "both_n")?,
    );
    let (lpk_n, lpk_mean, lpk_var) = (count("lpk_n")?, number("lpk_mean")?, number("lpk_var")?);
    let mut out = Vec::with_capacity(df.height());
    for i in 0..df.height() {
        for v in [vmin[i], vmax[i]] {
            let found = v.map_or(-1, |v| v as i64);
            if found != SCHEMA_VERSION {
                return Err(Error::SchemaVersion {
                    path: dir.to_path_buf(),
                    found,
                    expected: SCHEMA_VERSION,
                });
            }
        }
        let acc = GroupAcc {
            rides: rides[i],
            distance: distance[i],
            fuel_ml: fuel[i],
            co2_g: co2[i],
            fuel_with_distance_ml: fuel_both[i],
            distance_with_fuel_km: distance_both[i],
            ride_l_per_100km: Moments::from_var(
                lpk_n[i],
                lpk_mean[i].unwrap_or(0.0),
                lpk_var[i].unwrap_or(0.0),
            ),
        };
        out.push(((boxes[i].clone(), months[i].clone(), modes[i].clone()), acc));
    }
    Ok(out)
}

/// Final figures of every group, with each box-month's saving.
fn rows(groups: &BTreeMap<GroupKey, GroupAcc>) -> Vec<FleetRow> {
    let moments_of = |b: &str, m: &str, mode: &str| {
        groups
            .get(&(b.to_string(), m.to_string(), mode.to_string()))
            .map(|g| g.ride_l_per_100km)
    };
    groups
        .iter()
        .map(|((box_id, month, mode), g)| {
            let s: Option<Saving> = match (
                moments_of(box_id, month, "original"),
                moments_of(box_id, month, "vc"),
            ) {
                (Some(o), Some(v)) => saving(&o, &v),
                _ => None,
            };
            let l_per_100km = match (
                g.fuel_with_distance_ml.value(),
                g.distance_with_fuel_km.value(),
            ) {
                (Some(f), Some(d)) if d != 0.0 => Some(f / (10.0 * d)),
                _ => None,
            };
            let m = g.ride_l_per_100km;
            FleetRow {
                box_id: box_id.clone(),
                ride_month: month.clone(),
                driving_mode: mode.clone(),
                rides: g.rides,
                distance_km: g.distance.value(),
                fuel_l: g.fuel_ml.value().map(|x| x / 1000.0),
                l_per_100km,
                co2_kg: g.co2_g.value().map(|x| x / 1000.0),
                ride_l_per_100km_n: m.n,
                ride_l_per_100km_mean: (m.n > 0).then_some(m.mean),
                ride_l_per_100km_sd: m.var().map(f64::sqrt),
                vc_saving_percent: s.map(|s| s.percent),
                vc_saving_ci_low_percent: s.map(|s| s.ci_low_percent),
                vc_saving_ci_high_percent: s.map(|s| s.ci_high_percent),
                welch_t: s.map(|s| s.t),
                welch_df: s.map(|s| s.df),
            }
        })
        .collect()
}

/// The fleet table as text: one line per group, then each box-month's saving.
pub fn render_text(report: &FleetReport) -> String {
    let opt = |x: Option<f64>, d: usize| x.map_or("-".to_string(), |x| format!("{x:.d$}"));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<16} {:<7} {:<8} {:>5} {:>10} {:>9} {:>8} {:>8} {:>14}",
        "box", "month", "mode", "rides", "km", "fuel l", "l/100km", "CO2 kg", "ride l/100km"
    );
    for r in &report.rows {
        let spread = match (r.ride_l_per_100km_mean, r.ride_l_per_100km_sd) {
            (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
            (Some(m), None) => format!("{m:.3}"),
            _ => "-".to_string(),
        };
        let _ = writeln!(
            out,
            "{:<16} {:<7} {:<8} {:>5} {:>10} {:>9} {:>8} {:>8} {:>14}",
            r.box_id,
            r.ride_month,
            r.driving_mode,
            r.rides,
            opt(r.distance_km, 1),
            opt(r.fuel_l, 2),
            opt(r.l_per_100km, 3),
            opt(r.co2_kg, 2),
            spread
        );
    }
    let _ = writeln!(out);
    let mut last: Option<(&str, &str)> = None;
    for r in &report.rows {
        let key = (r.box_id.as_str(), r.ride_month.as_str());
        if last == Some(key) {
            continue;
        }
        last = Some(key);
        let line = match (
            r.vc_saving_percent,
            r.vc_saving_ci_low_percent,
            r.vc_saving_ci_high_percent,
            r.welch_t,
            r.welch_df,
        ) {
            (Some(p), Some(lo), Some(hi), Some(t), Some(df)) => format!(
                "VC saving {p:.1} % ({:.0} % CI {lo:.1} .. {hi:.1} %; Welch t {t:.2}, df {df:.1})",
                report.confidence * 100.0
            ),
            _ => "VC saving -: needs two or more rides of each mode".to_string(),
        };
        let _ = writeln!(out, "{} {}: {line}", key.0, key.1);
    }
    let _ = writeln!(out, "{} partition(s)", report.partitions);
    out
}
