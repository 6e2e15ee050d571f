//! The closed-loop figures of the paper's scenarios for the current vc-ecu controller, in one
//! screen: S1 overshoot and time to 44 km/h, every step-test step, S2, S3 and (with `road`) the
//! road-cycle saving. For evaluating controller changes and the plant sensitivity
//! (docs/simulation.md, "Sensitivity to the calibration").
//!
//! `cargo run --release -p mb-sim --example closed_loop_figures [-- road]`
//! Environment: `SEED=N` (default 1), `SET=sim` (the paper's simulation PI set),
//! `BETA=x` (the simulated engine's throttle/engine area ratio; the MECU calibration stays).
use mb_sim::analysis::{max_speed, mean, step_results, steps, time_to};
use mb_sim::recorder::NullSink;
use mb_sim::scenario::{self, S2_SLOPE_AT_S, S3_SLOPE_END_S};
use mb_sim::sim::{run, RunOutput, SimConfig};
use mb_sim::Mode;
fn sim(name: &str, mode: Mode) -> RunOutput {
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let s = scenario::by_name(name, seed).unwrap();
    let mut c = SimConfig::new(s, mode, seed);
    if let Some(b) = std::env::var("BETA").ok().and_then(|v| v.parse().ok()) {
        c.params.engine.beta = b;
    }
    if std::env::var("SET").is_ok_and(|v| v == "sim") {
        c.pi_set = vc_ecu::params::PiParamSet::Sim;
    }
    run(&c, &mut NullSink::default())
}
fn main() {
    let road = std::env::args().any(|a| a == "road");

    let o = sim("s1", Mode::Original);
    let v = sim("s1", Mode::Vc);
    println!(
        "S1 ovs vc {:.3} orig {:.3} t44 orig {:.2} vc {:.2} thr_vc {:.1} fuel ratio {:.2}",
        max_speed(&v.samples, 0.0, 40.0) - 45.0,
        max_speed(&o.samples, 0.0, 40.0) - 45.0,
        time_to(&o.samples, 0.0, 44.0).unwrap_or(-1.0),
        time_to(&v.samples, 0.0, 44.0).unwrap_or(-1.0),
        mean(&v.samples, 30.0, 40.0, |s| s.throttle_pct),
        mean(&v.samples, 30.0, 40.0, |s| s.fuel_mg_per_cycle)
            / mean(&o.samples, 30.0, 40.0, |s| s.fuel_mg_per_cycle)
    );
    let st = sim("step-test", Mode::Vc);
    let sc = scenario::step_test();
    let mut worst_o: f64 = -9.0;
    let mut worst_s: f64 = 0.0;
    for r in step_results(&st.samples, &steps(&sc, 45.0), 3.0) {
        print!(
            "[{:.0}: o{:.2} s{:.2}] ",
            r.step.target_kmh, r.overshoot_kmh, r.settled_within_kmh
        );
        if r.step.target_kmh > 11.0 {
            worst_o = worst_o.max(r.overshoot_kmh);
            worst_s = worst_s.max(r.settled_within_kmh);
        }
    }
    println!(
        "\nSTEP worst overshoot {:.3} worst settle {:.3} max {:.2}",
        worst_o,
        worst_s,
        max_speed(&st.samples, -10.0, 1e9)
    );
    let o2 = sim("s2", Mode::Original);
    let v2 = sim("s2", Mode::Vc);
    let from = S2_SLOPE_AT_S + 5.0;
    println!(
        "S2 ovs vc {:.3} orig {:.3} thr_vc {:.1} fuel x{:.2} end {:.2}",
        max_speed(&v2.samples, S2_SLOPE_AT_S, 30.0) - 45.0,
        max_speed(&o2.samples, S2_SLOPE_AT_S, 30.0) - 45.0,
        mean(&v2.samples, from, from + 10.0, |s| s.throttle_pct),
        mean(&o2.samples, from, from + 10.0, |s| s.fuel_mg_per_cycle)
            / mean(&v2.samples, from, from + 10.0, |s| s.fuel_mg_per_cycle),
        mean(&v2.samples, 22.0, 25.0, |s| s.v_kmh)
    );
    let o3 = sim("s3", Mode::Original);
    let v3 = sim("s3", Mode::Vc);
    println!(
        "S3 ovs vc {:.3} orig {:.3} end {:.2}",
        max_speed(&v3.samples, 0.0, S3_SLOPE_END_S + 5.0) - 45.0,
        max_speed(&o3.samples, 0.0, S3_SLOPE_END_S + 5.0) - 45.0,
        mean(&v3.samples, 35.0, 40.0, |s| s.v_kmh)
    );
    if road {
        let a = sim("road-cycle", Mode::Original);
        let b = sim("road-cycle", Mode::Vc);
        println!(
            "ROAD orig {:.3} vc {:.3} saving {:.1}%",
            a.summary.l_per_100km(),
            b.summary.l_per_100km(),
            100.0 * (1.0 - b.summary.fuel_ml / a.summary.fuel_ml)
        );
    }
}
