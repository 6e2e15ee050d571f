//! schemas/fleet.sql, run unchanged on Apache DataFusion and on Apache Spark (local mode) over
//! a synthetic fleet dataset, gives the rows `mb-host fleet --json` prints, to relative 1e-9.
//! One dataset and one engine process per engine: Spark's JVM starts once for this binary.

mod common;

use std::path::Path;

use mb_fleet::dataset::DatasetWriter;
use mb_fleet::fleet::fleet;
use mb_fleet::synth::{self, SynthRide};
use mb_report::analysis::Mode;
use serde_json::Value;

/// Two boxes over three months with both modes, plus a box-month with a single VC ride (no
/// interval) and one with original rides only.
fn dataset(dir: &Path) {
    let mut rides = synth::season(36, 2, 3, 120.0);
    let lone = |session, mode, start| SynthRide {
        device_id: 0xbeef,
        session,
        start_unix_s: start,
        mode,
        duration_s: 90.0,
        seed: u64::from(session),
    };
    // 2026-04-10 and 2026-05-12.
    rides.extend([
        lone(1, Mode::Original, 1_775_800_000),
        lone(2, Mode::Original, 1_775_900_000),
        lone(3, Mode::Vc, 1_776_000_000),
        lone(4, Mode::Original, 1_778_600_000),
        lone(5, Mode::Original, 1_778_700_000),
    ]);
    let mut writer = DatasetWriter::open(dir).unwrap();
    for ride in &rides {
        synth::write(&mut writer, ride).unwrap();
    }
}

fn fleet_rows(dir: &Path) -> Vec<Value> {
    let report = fleet(dir).unwrap();
    // What `mb-host fleet --json` prints (cli::run_fleet serialises this report).
    serde_json::to_value(&report).unwrap()["rows"]
        .as_array()
        .unwrap()
        .clone()
}

#[test]
fn the_sql_file_on_datafusion_and_spark_equals_fleet() {
    let dir = tempfile::tempdir().unwrap();
    dataset(dir.path());
    let fleet = fleet_rows(dir.path());
    // The dataset has what the comparison must cover: savings, and rows without one.
    let with_saving = fleet
        .iter()
        .filter(|r| !r["vc_saving_percent"].is_null())
        .count();
    assert!(with_saving >= 12, "{with_saving} rows with a saving");
    assert!(fleet.iter().any(|r| r["vc_saving_percent"].is_null()));
    assert!(
        fleet.iter().any(|r| r["ride_l_per_100km_sd"].is_null()),
        "a lone ride"
    );
    for engine in ["datafusion", "spark"] {
        let Some(run) = common::run_sql(engine, &[dir.path()]) else {
            continue;
        };
        common::assert_rows_equal(engine, &run.results[0].0, &fleet);
    }
}
