//! Development probe: run a scenario and print a coarse time series.
use mb_sim::{recorder::NullSink, scenario, sim, Mode};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("s1", String::as_str);
    let mode = args
        .get(2)
        .and_then(|m| <Mode as clap::ValueEnum>::from_str(m, false).ok())
        .unwrap_or(Mode::Vc);
    let every: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(25);
    let Some(s) = scenario::by_name(name, 1) else {
        return;
    };
    let mut cfg = sim::SimConfig::new(s, mode, 1);
    if let Some(path) = args.get(4) {
        cfg.params =
            mb_sim::params::SimParams::from_file(std::path::Path::new(path)).unwrap_or_default();
    }
    if args.get(5).is_some_and(|s| s == "sim") {
        cfg.pi_set = vc_ecu::params::PiParamSet::Sim;
    }
    let out = sim::run(&cfg, &mut NullSink::default());
    println!("t      v      vmeas  vset   grip  thrC  thr   rpm   adv   ret  fuel  grad  drive");
    for x in out.samples.iter().step_by(every) {
        println!(
            "{:6.2} {:6.2} {:6.2} {:6.2} {:5.1} {:5.1} {:5.1} {:5.0} {:5.1} {:5.1} {:5.2} {:5.1} {:6.1}",
            x.t_s, x.v_kmh, x.v_meas_kmh, x.v_set_kmh, x.grip_pct, x.throttle_cmd_pct, x.throttle_pct, x.rpm,
            x.advance_deg, x.retard_deg, x.fuel_mg_per_cycle, x.gradient_pct, x.drive_n
        );
    }
    println!("{:?}", out.summary);
    println!("l/100km {:.3}", out.summary.l_per_100km());
}
