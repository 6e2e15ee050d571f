//! A small robustness matrix (two plants, both threads): every scenario is run, each figure
//! agrees with a direct run of the same plant, and each worst value names the case that set it.
//! The full matrix is `mb-host simulate robustness` (or the `robustness_matrix` example).

use mb_sim::analysis::{max_speed, time_to};
use mb_sim::params::SimParams;
use mb_sim::recorder::NullSink;
use mb_sim::robustness::{self, Case, Matrix, MatrixScenario, RobustnessOptions};
use mb_sim::scenario;
use mb_sim::sim::{run, SimConfig};
use mb_sim::Mode;
use vc_ecu::params::PiParamSet;

fn small_matrix() -> RobustnessOptions {
    RobustnessOptions {
        matrix: Matrix {
            seeds: vec![2],
            rider_kg: vec![110.0],
            head_wind_m_s: vec![-4.0, 0.0],
            butterfly_pct: vec![15.0],
        },
        base: SimParams::default(),
        pi_set: PiParamSet::Road,
        threads: 2,
    }
}

#[test]
fn small_matrix_figures_match_direct_runs_and_name_their_worst_case() {
    let opts = small_matrix();
    let results = robustness::run_matrix(&opts);
    assert_eq!(results.len(), 2);
    assert_eq!(results[0].case.head_wind_m_s, -4.0, "results in case order");
    assert_eq!(results[1].case.head_wind_m_s, 0.0);

    // S1 of the tail-wind case, simulated directly with the same plant.
    let case: Case = results[0].case;
    let params = case.params(&SimParams::default());
    let direct = |mode| {
        let mut c = SimConfig::new(scenario::s1(), mode, case.seed);
        c.params = params.clone();
        run(&c, &mut NullSink::default())
    };
    let vc = direct(Mode::Vc);
    let orig = direct(Mode::Original);
    let s1 = results[0]
        .figures
        .iter()
        .find(|(s, _)| *s == MatrixScenario::S1)
        .map(|(_, f)| *f)
        .unwrap_or_else(|| panic!("no S1 figures"));
    assert_eq!(
        s1.v_max_kmh,
        max_speed(&vc.samples, f64::NEG_INFINITY, f64::INFINITY)
    );
    assert_eq!(s1.s1_time_vc_s, time_to(&vc.samples, 0.0, 44.0));
    assert_eq!(s1.s1_time_original_s, time_to(&orig.samples, 0.0, 44.0));
    // The plant is not the calibration's mirror: with the same rider and butterfly, the tail
    // wind makes the open-valve ride of original mode faster than in still air.
    let still_air = results[1]
        .figures
        .iter()
        .find(|(s, _)| *s == MatrixScenario::S1)
        .and_then(|(_, f)| f.s1_time_original_s)
        .unwrap_or(f64::INFINITY);
    let tail_wind = s1.s1_time_original_s.unwrap_or(f64::INFINITY);
    assert!(tail_wind < still_air - 0.5, "{tail_wind} vs {still_air}");

    // Each worst value is the largest over the cases and names its case.
    let summary = robustness::summarise(&results);
    assert_eq!(summary.len(), 4);
    for s in &summary {
        let of = |r: &robustness::CaseResult| {
            r.figures
                .iter()
                .find(|(fs, _)| *fs == s.scenario)
                .map(|(_, f)| f.v_max_kmh)
                .unwrap_or(f64::NAN)
        };
        let worst = s.v_max_kmh.unwrap_or_else(|| panic!("{s:?}"));
        let (a, b) = (of(&results[0]), of(&results[1]));
        assert_eq!(worst.value, a.max(b));
        assert_eq!(
            worst.case,
            if a >= b {
                results[0].case
            } else {
                results[1].case
            }
        );
    }

    // The files: a CSV row per case and scenario, JSON that parses with the same summary.
    let csv = robustness::csv(&results);
    assert_eq!(csv.lines().count(), 1 + 2 * 4);
    let json: serde_json::Value =
        serde_json::from_str(&robustness::json(&results)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(json["summary"].as_array().map(Vec::len), Some(4));
    assert_eq!(json["cases"].as_array().map(Vec::len), Some(2));
    let table = robustness::table(&results);
    assert!(table.contains("robustness over 2 cases"), "{table}");
    assert!(table.contains("seed 2 rider 110 kg"), "{table}");
}
