//! The HMI's built-in original-mode reference (`hmi::eco::ORIGINAL_MODE_RATES_UL_PER_S`) is
//! the eco reference of the bundled original-mode road cycle, pooled the way `mb-report` pools
//! original rides. This test re-derives it from `sample-logs/road-cycle-original` and fails when
//! the two drift apart by more than [`TOLERANCE`] in any band, printing the table to paste into
//! hmi/src/eco.rs (after the sample logs were regenerated on purpose).

use std::path::Path;

use mb_report::eco::EcoReference;
use mb_report::report::{self, AnalysisSettings};

/// Relative difference allowed per band: the table is printed to 4 significant digits.
const TOLERANCE: f64 = 0.005;

#[test]
fn hmi_reference_is_the_original_road_cycle() {
    let ride = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample-logs/road-cycle-original");
    let rides = report::analyze_inputs(std::slice::from_ref(&ride), &AnalysisSettings::default())
        .unwrap_or_else(|e| panic!("{}: {e:#}", ride.display()));
    let derived = EcoReference::from_rides(rides.iter().map(|r| &r.acc))
        .unwrap_or_else(|| panic!("{}: no original-mode ride with fuel", ride.display()));
    let built_in = hmi::eco::ORIGINAL_MODE_RATES_UL_PER_S;
    let mut table = String::new();
    for rate in derived.model.rate_ul_per_s {
        match rate {
            Some(r) => table.push_str(&format!("    Some({r:.4}),\n")),
            None => table.push_str("    None,\n"),
        }
    }
    let agrees = derived
        .model
        .rate_ul_per_s
        .iter()
        .zip(built_in.iter())
        .all(|(d, b)| match (d, b) {
            (Some(d), Some(b)) => (d - b).abs() <= TOLERANCE * d.abs().max(1e-9),
            (None, None) => true,
            _ => false,
        });
    assert!(
        agrees,
        "hmi::eco::ORIGINAL_MODE_RATES_UL_PER_S {built_in:?} differs from the reference of {}; \
         the derived table:\n{table}",
        ride.display()
    );
}
