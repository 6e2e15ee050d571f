//! The paper's results (docs/design.md §6), computed from simulated runs of the real
//! vc-ecu code in closed loop. Paper figures are targets; every number here comes out of a run.
//! docs/simulation.md puts the figures next to the paper's and discusses where they differ.

use mb_sim::analysis::{max_speed, mean, step_results, steps, time_to};
use mb_sim::recorder::NullSink;
use mb_sim::scenario::{self, S2_SLOPE_AT_S, S3_SLOPE_END_S};
use mb_sim::sim::{run, RunOutput, SimConfig};
use mb_sim::Mode;

const LIMIT: f64 = 45.0;

fn simulate(name: &str, mode: Mode) -> RunOutput {
    let s = scenario::by_name(name, 1).unwrap_or_else(|| panic!("scenario {name}"));
    run(&SimConfig::new(s, mode, 1), &mut NullSink::default())
}

#[test]
fn step_test_vc_never_exceeds_the_limit_and_settles() {
    let out = simulate("step-test", Mode::Vc);
    let s = scenario::step_test();
    assert!(max_speed(&out.samples, -10.0, 1e9) <= LIMIT + 1.0);
    for r in step_results(&out.samples, &steps(&s, LIMIT), 3.0) {
        if r.step.target_kmh > 11.0 {
            assert!(r.settled_within_kmh <= 0.3, "{r:?}");
        }
    }
}

#[test]
fn step_test_vc_overshoot_at_most_0_3_above_11_kmh() {
    let out = simulate("step-test", Mode::Vc);
    let s = scenario::step_test();
    // "Never above 45 km/h" read with the same 0.3 km/h tolerance as every other step: the
    // full-grip step is the step to 45 km/h.
    assert!(max_speed(&out.samples, -10.0, 1e9) <= LIMIT + 0.3);
    for r in step_results(&out.samples, &steps(&s, LIMIT), 3.0) {
        if r.step.target_kmh > 11.0 {
            assert!(r.overshoot_kmh <= 0.3, "{r:?}");
        }
    }
}

#[test]
fn s1_equal_acceleration_half_throttle_and_less_fuel_in_vc() {
    let orig = simulate("s1", Mode::Original);
    let vc = simulate("s1", Mode::Vc);
    let t_orig = time_to(&orig.samples, 0.0, 44.0).unwrap_or(f64::INFINITY);
    let t_vc = time_to(&vc.samples, 0.0, 44.0).unwrap_or(f64::INFINITY);
    assert!(t_orig.is_finite() && t_vc.is_finite());
    assert!(
        (t_vc - t_orig).abs() <= 0.1 * t_orig,
        "time to 44 km/h: orig {t_orig} vc {t_vc}"
    );
    // Original overshoots the limit.
    assert!(max_speed(&orig.samples, 0.0, 40.0) > LIMIT + 0.1);
    // At top speed (last 10 s): original fully open, VC roughly half, less fuel per cycle.
    let thr_orig = mean(&orig.samples, 30.0, 40.0, |s| s.throttle_pct);
    let thr_vc = mean(&vc.samples, 30.0, 40.0, |s| s.throttle_pct);
    assert!(thr_orig > 95.0, "{thr_orig}");
    assert!((30.0..=70.0).contains(&thr_vc), "{thr_vc}");
    let fuel_orig = mean(&orig.samples, 30.0, 40.0, |s| s.fuel_mg_per_cycle);
    let fuel_vc = mean(&vc.samples, 30.0, 40.0, |s| s.fuel_mg_per_cycle);
    assert!(fuel_vc < 0.9 * fuel_orig, "{fuel_vc} vs {fuel_orig}");
    // The original EC holds the limit by retarding the ignition after TDC; VC keeps the map.
    let adv_orig = mean(&orig.samples, 30.0, 40.0, |s| s.advance_deg);
    let adv_vc = mean(&vc.samples, 30.0, 40.0, |s| s.advance_deg);
    assert!(adv_orig < -5.0 && adv_vc > 0.0, "{adv_orig} {adv_vc}");
}

#[test]
fn s1_vc_does_not_overshoot() {
    let vc = simulate("s1", Mode::Vc);
    assert!(max_speed(&vc.samples, 0.0, 40.0) <= LIMIT + 0.3);
}

#[test]
fn s2_vc_closes_the_throttle_while_original_stays_open_and_injects_more() {
    let orig = simulate("s2", Mode::Original);
    let vc = simulate("s2", Mode::Vc);
    let from = S2_SLOPE_AT_S + 5.0;
    let thr_vc = mean(&vc.samples, from, from + 10.0, |s| s.throttle_pct);
    let thr_orig = mean(&orig.samples, from, from + 10.0, |s| s.throttle_pct);
    assert!(thr_vc < 15.0, "{thr_vc}");
    assert!(thr_orig > 95.0, "{thr_orig}");
    let f_vc = mean(&vc.samples, from, from + 10.0, |s| s.fuel_mg_per_cycle);
    let f_orig = mean(&orig.samples, from, from + 10.0, |s| s.fuel_mg_per_cycle);
    assert!(f_orig > 3.0 * f_vc, "{f_orig} vs {f_vc}");
    // VC comes back to the limit on the slope; the original cannot (full throttle, gravity).
    let end_vc = mean(&vc.samples, 22.0, 25.0, |s| s.v_kmh);
    assert!((end_vc - LIMIT).abs() < 0.5, "{end_vc}");
    assert!(max_speed(&vc.samples, 0.0, 30.0) < max_speed(&orig.samples, 0.0, 30.0));
}

#[test]
fn s2_vc_overshoot_at_most_1_kmh() {
    let vc = simulate("s2", Mode::Vc);
    assert!(max_speed(&vc.samples, S2_SLOPE_AT_S, 30.0) <= LIMIT + 1.0);
}

#[test]
fn s3_vc_overshoot_smaller_than_original() {
    let orig = simulate("s3", Mode::Original);
    let vc = simulate("s3", Mode::Vc);
    let o = max_speed(&orig.samples, 0.0, S3_SLOPE_END_S + 5.0) - LIMIT;
    let v = max_speed(&vc.samples, 0.0, S3_SLOPE_END_S + 5.0) - LIMIT;
    assert!(v < o, "vc {v} orig {o}");
    // After the slope both come back to the limit.
    let end_vc = mean(&vc.samples, 35.0, 40.0, |s| s.v_kmh);
    assert!((end_vc - LIMIT).abs() < 1.0, "{end_vc}");
}

/// The MECU's valve characteristic (vc_ecu::throttle_map) is a calibration of the nominal
/// engine: it matches the default plant's charge at the speed it was taken at. A plant that
/// differs (`[engine] butterfly_area_scale`, `beta`) no longer matches it, and the robustness
/// matrix (`mb_sim::robustness`) measures the controller on such plants.
#[test]
fn mecu_valve_characteristic_is_a_calibration_of_the_nominal_engine() {
    let nominal = mb_sim::params::SimParams::default();
    let mut lean = nominal.clone();
    lean.engine.butterfly_area_scale = 0.85;
    let mut worst_lean: f64 = 0.0;
    for pt in vc_ecu::throttle_map::VALVE_CHARACTERISTIC {
        let valve = f64::from(pt.valve_pct) / 100.0;
        let charge = 100.0 * mb_sim::powertrain::charge_fraction(&nominal, valve, 7000.0);
        // The engine leaks 2.8 % of full charge through the closed valve.
        let expected = f64::from(pt.charge_pct).max(2.8);
        assert!(
            (charge - expected).abs() < 0.5,
            "{pt:?}: nominal engine gives {charge:.2} %"
        );
        let lean_charge = 100.0 * mb_sim::powertrain::charge_fraction(&lean, valve, 7000.0);
        worst_lean = worst_lean.max(expected - lean_charge);
    }
    // A 15 % leaner butterfly passes clearly less air than calibrated at part throttle.
    assert!(worst_lean > 3.0, "{worst_lean}");
}

#[test]
fn road_cycle_vc_consumes_less_and_both_are_plausible() {
    let orig = simulate("road-cycle", Mode::Original);
    let vc = simulate("road-cycle", Mode::Vc);
    for out in [&orig, &vc] {
        assert!(
            (out.summary.distance_m - 50_400.0).abs() < 100.0,
            "{}",
            out.summary.distance_m
        );
        let l = out.summary.l_per_100km();
        assert!((1.5..=3.0).contains(&l), "{l}");
    }
    assert!(vc.summary.fuel_ml < orig.summary.fuel_ml);
}
