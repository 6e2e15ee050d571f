//! The fault and attack table of docs/safety.md, as `mb-host simulate faults` prints it (same
//! runs, same seed), without building the whole host tool:
//! `cargo run --release -p mb-sim --example fault_table`.

fn main() {
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let outcomes = mb_sim::fault_table::run_all(1, threads);
    print!("{}", mb_sim::fault_table::table(&outcomes));
    for v in outcomes.iter().filter_map(mb_sim::fault_table::violation) {
        println!("  {v}");
    }
}
