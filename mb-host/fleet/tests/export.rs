//! `export --parquet` over the bundled sample logs: the rides table holds report's figures,
//! one cycles row per injection, 10 Hz samples; exporting again replaces, new rides append;
//! `fleet` reads it back.

use std::path::{Path, PathBuf};

use mb_fleet::dataset::{partition_files, Table};
use mb_fleet::export::export_parquet;
use mb_fleet::fleet::fleet;
use mb_report::report::{analyze_inputs, build_report, AnalysisSettings};
use polars::prelude::*;

fn sample_logs(names: &[&str]) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs");
    names.iter().map(|n| root.join(n)).collect()
}

fn read_table(dir: &Path, table: Table) -> DataFrame {
    let mut all: Option<DataFrame> = None;
    for p in partition_files(&dir.join(table.name())).unwrap() {
        for f in p.files {
            let df = ParquetReader::new(std::fs::File::open(&f).unwrap())
                .finish()
                .unwrap();
            match &mut all {
                None => all = Some(df),
                Some(a) => {
                    a.vstack_mut(&df).unwrap();
                }
            }
        }
    }
    all.expect("a table file")
}

fn files(dir: &Path, table: Table) -> usize {
    partition_files(&dir.join(table.name()))
        .unwrap()
        .iter()
        .map(|p| p.files.len())
        .sum()
}

#[test]
fn export_writes_reports_figures_and_replaces_or_appends_rides() {
    let dir = tempfile::tempdir().unwrap();
    let first = sample_logs(&["s1-original", "s1-vc"]);
    let s = export_parquet(&first, dir.path(), &AnalysisSettings::default()).unwrap();
    assert_eq!((s.added, s.replaced), (2, 0));

    // The rides table is report's: same rides, same figures.
    let report = build_report(&analyze_inputs(&first, &AnalysisSettings::default()).unwrap());
    let rides = read_table(dir.path(), Table::Rides);
    assert_eq!(rides.height(), 2);
    let ride_ids = rides.column("ride_id").unwrap().str().unwrap().clone();
    let fuel = rides.column("fuel_ml").unwrap().f64().unwrap().clone();
    for r in &report.rides {
        let i = rides
            .column("ride")
            .unwrap()
            .str()
            .unwrap()
            .into_iter()
            .position(|f| f == Some(r.file.as_str()))
            .expect("the ride's row");
        assert_eq!(fuel.get(i), r.fuel_ml, "{}", r.file);
        assert!(ride_ids.get(i).unwrap().contains("-s"), "a box session id");
    }
    for column in [
        "schema_version",
        "box_id",
        "ride_month",
        "driving_mode",
        "co2_g",
        "l_per_100km",
    ] {
        assert!(rides.column(column).is_ok(), "rides has {column}");
    }
    assert!(
        rides.column("mode").is_err(),
        "the partition name is not repeated in the files"
    );

    // One cycles row per injection; samples on the 10 Hz grid.
    let cycles = read_table(dir.path(), Table::Cycles);
    let injections: u64 = report.rides.iter().map(|r| r.injections).sum();
    assert_eq!(cycles.height() as u64, injections);
    let samples = read_table(dir.path(), Table::Samples);
    let duration: f64 = report.rides.iter().map(|r| r.duration_s).sum();
    let expected = duration * 10.0;
    assert!(
        (samples.height() as f64 - expected).abs() <= 4.0,
        "{} samples for {duration} s",
        samples.height()
    );

    // Again, with one more ride: the two are replaced, the new one appended, no duplicates.
    let more = sample_logs(&["s1-original", "s1-vc", "s2-vc"]);
    let s = export_parquet(&more, dir.path(), &AnalysisSettings::default()).unwrap();
    assert_eq!((s.added, s.replaced), (1, 2));
    for table in Table::ALL {
        assert_eq!(files(dir.path(), table), 3, "{}", table.name());
    }
    assert_eq!(read_table(dir.path(), Table::Rides).height(), 3);

    // fleet reads it: every ride counted once, the distance is the rides' sum.
    let f = fleet(dir.path()).unwrap();
    assert_eq!(f.rows.iter().map(|r| r.rides).sum::<u64>(), 3);
    let rides = read_table(dir.path(), Table::Rides);
    let distance: f64 = rides
        .column("distance_km")
        .unwrap()
        .f64()
        .unwrap()
        .sum()
        .unwrap();
    let fleet_distance: f64 = f.rows.iter().filter_map(|r| r.distance_km).sum();
    assert!((distance - fleet_distance).abs() < 1e-9 * distance);
}

#[test]
fn fleet_names_a_folder_without_a_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let e = fleet(dir.path()).unwrap_err().to_string();
    assert!(e.contains(&dir.path().display().to_string()), "{e}");
    assert!(e.contains("no fleet dataset"), "{e}");
}

#[test]
fn fleet_refuses_another_schema_version() {
    let dir = tempfile::tempdir().unwrap();
    let part = dir
        .path()
        .join("rides/box=00000000000000a1/date=2026-01-01/mode=vc");
    std::fs::create_dir_all(&part).unwrap();
    let mut df = polars::df!(
        "schema_version" => [99i64],
        "box_id" => ["00000000000000a1"],
        "ride_month" => ["2026-01"],
        "driving_mode" => ["vc"],
        "distance_km" => [1.0],
        "fuel_ml" => [20.0],
        "co2_g" => [46.0],
        "l_per_100km" => [2.0],
    )
    .unwrap();
    ParquetWriter::new(std::fs::File::create(part.join("x.parquet")).unwrap())
        .finish(&mut df)
        .unwrap();
    let e = fleet(dir.path()).unwrap_err().to_string();
    assert!(e.contains("schema version 99"), "{e}");
    assert!(e.contains("mode=vc"), "{e}");
}
