//! End-to-end tests of report / compare / export on synthetic logs written with the real
//! encoders, read back through mb-rides.

use std::path::{Path, PathBuf};

use mb_log::record::RecordKind;
use mb_report::analysis::Mode;
use mb_report::cli::{self, CommonArgs};
use mb_report::report::{self, AnalysisSettings};
use mb_test_support::state_synth::{urban_rural, State, SynthRide};
use scooter_bus::enums::DrivingMode;

fn constant(t: f64) -> State {
    let _ = t;
    State {
        set_kmh: 36.0,
        measured_kmh: 36.0,
        rear_kmh: 36.0,
        valve_percent: 40.0,
        rpm: 6000.0,
        pulse_us: 5000.0,
        advance_deg: 10.0,
        battery_v: 12.0,
        pitch_deg: 0.0,
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn hand_computed_fuel_total_equals_report() {
    let dir = tempfile::tempdir().unwrap();
    let ride = SynthRide::new(10.0, DrivingMode::VelocityControl, 1);
    let records = ride.records(constant);
    let n = records
        .iter()
        .filter(|r| matches!(r.kind, RecordKind::Injection(_)))
        .count() as f64;
    assert!(n > 400.0, "{n} injections");
    let path = write(dir.path(), "ride.mb", &ride.encode(constant));

    let rides = report::analyze_inputs(&[path], &AnalysisSettings::default()).unwrap();
    let built = report::build_report(&rides);
    let r = &built.rides[0];
    // By hand: dead time at 12.0 V is 1.040 ms (rusEFI table); open 5.000 - 1.040 = 3.960 ms;
    // 40 g/min = 2/3 mg/ms -> 2.64 mg; / 0.745 mg/ul = 3.54362 ul per injection.
    let per_injection_ul = (5.000 - 1.040) * (40.0 / 60.0) / 0.745;
    let expected_ml = n * per_injection_ul / 1000.0;
    let fuel_ml = r.fuel_ml.unwrap();
    assert!(
        (fuel_ml - expected_ml).abs() < 1e-6,
        "report {fuel_ml} ml, by hand {expected_ml} ml"
    );
    // 36 km/h for 10 s = 100 m.
    let km = r.distance_km.unwrap();
    assert!((km - 0.1).abs() < 1e-6, "{km}");
    // l/100 km and CO2 from those two.
    let l100 = expected_ml / 1000.0 / 0.1 * 100.0;
    assert!((r.l_per_100km.unwrap() - l100).abs() < 1e-4);
    assert!((r.co2_g_per_km.unwrap() - expected_ml / 1000.0 * 2280.0 / 0.1).abs() < 1e-3);
    assert_eq!(r.mode, Some(Mode::Vc));
    assert!(!r.distance_flagged);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!((built.total.fuel_ml - fuel_ml).abs() < 1e-12);
}

#[test]
fn json_has_required_keys_per_ride_and_total() {
    let dir = tempfile::tempdir().unwrap();
    let ride = SynthRide::new(5.0, DrivingMode::Original, 2);
    let path = write(dir.path(), "a.mb", &ride.encode(constant));
    let rides = report::analyze_inputs(&[path], &AnalysisSettings::default()).unwrap();
    let json = serde_json::to_value(report::build_report(&rides)).unwrap();
    for key in ["distance_km", "fuel_ml", "l_per_100km", "co2_g_per_km"] {
        assert!(
            json["rides"][0][key].is_number(),
            "rides[0].{key}: {}",
            json["rides"][0][key]
        );
        assert!(json["total"][key].is_number(), "total.{key}");
    }
}

#[test]
fn bad_calibration_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let text = mb_rides::calibration::default_toml()
        .replace("\ndelta_p_kpa = 300.0\n", "\ndelta_p_kpa = -1.0\n");
    let path = write(dir.path(), "cal.toml", text.as_bytes());
    let common = CommonArgs {
        calibration: Some(path),
        ..Default::default()
    };
    let err = cli::settings(&common, false).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("injector.delta_p_kpa") && msg.contains("cal.toml"),
        "{msg}"
    );

    // `--co2` takes a preset or a positive number of g/l; anything else is a usage error.
    let err = "lots".parse::<cli::Co2>().unwrap_err().to_string();
    assert!(err.contains("eu-e5") && err.contains("g/l"), "{err}");
    assert!("-3".parse::<cli::Co2>().is_err());
    assert_eq!(
        "2300".parse::<cli::Co2>(),
        Ok(cli::Co2::GramsPerLitre(2300.0))
    );
    let common = CommonArgs {
        co2: Some("epa".parse().unwrap()),
        ..Default::default()
    };
    assert_eq!(
        cli::settings(&common, false).unwrap().co2_g_per_litre,
        Some(2348.0)
    );
}

#[test]
fn empty_log_is_marked_partial() {
    let dir = tempfile::tempdir().unwrap();
    let ride = SynthRide::new(1.0, DrivingMode::Original, 3);
    let bytes = mb_test_support::state_synth::encode_records(&ride.header(), &[]);
    let path = write(dir.path(), "empty.mb", &bytes);
    let rides = report::analyze_inputs(&[path], &AnalysisSettings::default()).unwrap();
    let built = report::build_report(&rides);
    let r = &built.rides[0];
    assert!(r.is_partial());
    assert_eq!(r.fuel_ml, None);
    assert_eq!(r.distance_km, None);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("no injection records")),
        "{:?}",
        r.warnings
    );
    assert!(report::render_text(&built).contains("PARTIAL"));
}

#[test]
fn log_without_injections_is_partial_but_has_distance() {
    let dir = tempfile::tempdir().unwrap();
    let mut ride = SynthRide::new(4.0, DrivingMode::VelocityControl, 4);
    ride.injections = false;
    let path = write(dir.path(), "noinj.mb", &ride.encode(constant));
    let rides = report::analyze_inputs(&[path], &AnalysisSettings::default()).unwrap();
    let built = report::build_report(&rides);
    let r = &built.rides[0];
    assert!(r.distance_km.is_some());
    assert_eq!(r.fuel_ml, None);
    assert_eq!(r.l_per_100km, None);
    assert!(r.is_partial());
    assert_eq!(built.total.l_per_100km, None);
}

#[test]
fn not_a_log_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "notes.txt", b"hello, not a log\n");
    let err = report::analyze_inputs(&[path], &AnalysisSettings::default()).unwrap_err();
    assert!(format!("{err:#}").contains("notes.txt"), "{err:#}");
}

#[test]
fn compare_original_vs_vc_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let orig = SynthRide::new(240.0, DrivingMode::Original, 10);
    let vc = SynthRide::new(240.0, DrivingMode::VelocityControl, 11);
    let po = write(
        dir.path(),
        "orig.mb",
        &orig.encode(urban_rural(DrivingMode::Original)),
    );
    let pv = write(
        dir.path(),
        "vc.mb",
        &vc.encode(urban_rural(DrivingMode::VelocityControl)),
    );
    let settings = AnalysisSettings {
        keep_series: true,
        ..Default::default()
    };
    let o = report::analyze_inputs(&[po], &settings).unwrap();
    let v = report::analyze_inputs(&[pv], &settings).unwrap();
    let c = mb_report::compare::compare(&o, &v);
    // The synthetic VC ride injects 4.8 ms instead of 6.0 ms at the limit, same elsewhere.
    let saving = c.saving_percent.unwrap();
    assert!(saving > 5.0 && saving < 30.0, "{saving}");
    assert!(c.co2_saved_g_per_100km.unwrap() > 0.0);
    assert!(c.verdict.contains("fewer than 2 rides"), "{}", c.verdict);
    let adv_o = c.original.at_limit_ignition_advance_deg.mean.unwrap();
    let adv_v = c.vc.at_limit_ignition_advance_deg.mean.unwrap();
    assert!(
        (adv_o - -16.0).abs() < 0.01 && (adv_v - 5.0).abs() < 0.01,
        "{adv_o} {adv_v}"
    );
    let json = serde_json::to_value(&c).unwrap();
    assert!(json["saving_percent"].is_number());
    // The speed band at the limit shows the saving; urban bands are equal.
    let top = c.speed_bands.last().unwrap();
    assert!(top.saving_percent.unwrap() > 10.0, "{top:?}");

    let out = dir.path().join("out");
    let all: Vec<_> = o.iter().chain(v.iter()).cloned().collect();
    let built = report::build_report(&all);
    let written = cli::export_rides(&all, &built.rides, &out).unwrap();
    for name in [
        "rides.csv",
        "rides.parquet",
        "cycles.csv",
        "cycles.parquet",
        "speed_bands.csv",
        "ride-01.png",
        "ride-02.svg",
        "fuel-vs-speed.png",
    ] {
        let p = out.join(name);
        assert!(written.contains(&p), "{name} not reported");
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{name} missing or empty"
        );
    }
    let cycles_csv = std::fs::read_to_string(out.join("cycles.csv")).unwrap();
    let rows = cycles_csv.lines().count() - 1;
    let injections: u64 = built.rides.iter().map(|r| r.injections).sum();
    assert_eq!(rows as u64, injections);
    let png = std::fs::read(out.join("ride-01.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    mb_report::plots::compare_plot(&c, &out, "compare").unwrap();
    assert!(out.join("compare.png").exists());
}

#[test]
fn report_eco_score_from_original_rides_in_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let orig = SynthRide::new(240.0, DrivingMode::Original, 20);
    let vc = SynthRide::new(240.0, DrivingMode::VelocityControl, 21);
    let po = write(
        dir.path(),
        "o.mb",
        &orig.encode(urban_rural(DrivingMode::Original)),
    );
    let pv = write(
        dir.path(),
        "v.mb",
        &vc.encode(urban_rural(DrivingMode::VelocityControl)),
    );
    let rides = report::analyze_inputs(&[po, pv], &AnalysisSettings::default()).unwrap();
    let built = report::build_report(&rides);
    let by_mode = |m| built.rides.iter().find(|r| r.mode == Some(m)).unwrap();
    let eo = by_mode(Mode::Original).eco.clone().unwrap();
    let ev = by_mode(Mode::Vc).eco.clone().unwrap();
    assert!(eo.score_percent.abs() < 1e-6, "{eo:?}");
    assert!(ev.score_percent > 5.0, "{ev:?}");
}
