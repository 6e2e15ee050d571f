//! Throttle linearisation: the velocity controller's output is an *air-charge demand*, and
//! this map turns it into a throttle-valve opening.
//!
//! Why: a butterfly in series with the engine's own flow restriction is strongly progressive.
//! At cruising engine speed ~60 % valve already gives ~90 % of the full-throttle charge, so a
//! PI that commands the valve directly sees a plant whose gain collapses above ~60 %: during
//! the slow approach to 45 km/h the output never saturates, conditional integration never
//! stops the integrator, and it arrives with far more throttle than the ~50 % that holds the
//! limit (0.6 km/h overshoot in S1, 0.85 km/h at the full-grip step, see the crate README).
//! The paper's simulation used a linear throttle, so its gains were tuned for a linear plant;
//! commanding the charge and inverting the valve characteristic restores that. This is the
//! usual torque-/charge-based throttle structure of engine controllers.
//!
//! The characteristic ([`VALVE_CHARACTERISTIC`]) is a calibration of the vehicle: valve opening
//! against relative air charge at cruising engine speed. Above [`FULL_POWER_DEMAND_PCT`] the
//! valve opens fully, because the last few percent of charge need the last quarter of valve
//! travel and the controller would otherwise never reach full power.
//!
//! Determinism: piecewise-linear interpolation with `+ - * /` only (host and Cortex-M4F agree
//! bit for bit).

/// One point of the valve characteristic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CharacteristicPoint {
    /// Air charge per cycle relative to full throttle at the same engine speed, %.
    pub charge_pct: f32,
    /// Throttle-valve opening that gives it, %.
    pub valve_pct: f32,
}

const fn pt(charge_pct: f32, valve_pct: f32) -> CharacteristicPoint {
    CharacteristicPoint {
        charge_pct,
        valve_pct,
    }
}

/// Valve opening against relative air charge at 7000 rpm (the CVT's cruising speed near the
/// limit), strictly increasing in both columns, from (0, 0) to (100, 100).
///
/// Source (choice): the butterfly-plus-engine series-orifice relation of docs/simulation.md
/// (flow area `1 - cos(x * 90 deg)` with 0.8 % leakage, engine-to-throttle area ratio 0.3),
/// inverted numerically and rounded to 0.1 %. On the scooter it is measured once: hold engine
/// speed on a roller dyno and record manifold pressure (or air mass) over valve opening.
/// `mb-sim` checks that it matches its nominal engine (its robustness matrix runs the
/// controller on engines that differ from it).
pub const VALVE_CHARACTERISTIC: [CharacteristicPoint; 14] = [
    pt(0.0, 0.0),
    pt(5.0, 7.2),
    pt(10.0, 13.1),
    pt(20.0, 20.4),
    pt(30.0, 26.1),
    pt(40.0, 31.2),
    pt(50.0, 36.1),
    pt(60.0, 41.4),
    pt(70.0, 47.5),
    pt(80.0, 55.2),
    pt(90.0, 67.1),
    pt(95.0, 77.6),
    pt(98.0, 88.2),
    pt(100.0, 100.0),
];

/// Demand at and above which the valve is fully open, % (choice). The characteristic is
/// stretched so that this demand maps to 100 % charge. Measured in the closed loop of `mb-sim`
/// (vc-ecu README, "Closed-loop overshoot"): 100 leaves S1 10 % slower than the original
/// (15.9 s against 14.1 s to 44 km/h); 90 overshoots the 45 km/h step by 0.35 km/h.
pub const FULL_POWER_DEMAND_PCT: f32 = 95.0;

/// Throttle-valve opening, %, for an air-charge demand in %. Monotonic, 0 -> 0, at and above
/// [`FULL_POWER_DEMAND_PCT`] -> 100; NaN reads 0 (closed).
pub fn valve_for_demand(demand_pct: f32) -> f32 {
    let charge = demand_pct * (100.0 / FULL_POWER_DEMAND_PCT);
    interpolate(charge, |p| p.charge_pct, |p| p.valve_pct)
}

/// The characteristic read the other way: relative air charge, %, for a valve opening in %
/// (for diagnostics and test plants). NaN reads 0.
pub fn charge_for_valve(valve_pct: f32) -> f32 {
    interpolate(valve_pct, |p| p.valve_pct, |p| p.charge_pct)
}

/// Piecewise-linear lookup in [`VALVE_CHARACTERISTIC`] from one column to the other. Both
/// columns run from 0 to 100: below (and NaN) reads 0, above reads 100.
fn interpolate(
    x: f32,
    input: fn(&CharacteristicPoint) -> f32,
    output: fn(&CharacteristicPoint) -> f32,
) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    let mut prev = &VALVE_CHARACTERISTIC[0];
    for p in &VALVE_CHARACTERISTIC[1..] {
        if x <= input(p) {
            let f = (x - input(prev)) / (input(p) - input(prev));
            return output(prev) + f * (output(p) - output(prev));
        }
        prev = p;
    }
    100.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn characteristic_is_strictly_increasing_from_origin_to_full() {
        let c = &VALVE_CHARACTERISTIC;
        assert_eq!(c[0], pt(0.0, 0.0));
        assert_eq!(c[c.len() - 1], pt(100.0, 100.0));
        for w in c.windows(2) {
            assert!(w[1].charge_pct > w[0].charge_pct, "{w:?}");
            assert!(w[1].valve_pct > w[0].valve_pct, "{w:?}");
        }
    }

    #[test]
    fn hand_computed_points() {
        // Demand 47.5 % -> charge 50 % -> 36.1 % valve (a table point).
        assert!((valve_for_demand(47.5) - 36.1).abs() < 1e-4);
        // Demand 76 % -> charge 80 % -> 55.2 %.
        assert!((valve_for_demand(76.0) - 55.2).abs() < 1e-4);
        // Demand 80.75 % -> charge 85 %, half-way between 55.2 and 67.1.
        assert!((valve_for_demand(80.75) - 61.15).abs() < 1e-3);
        assert_eq!(valve_for_demand(FULL_POWER_DEMAND_PCT), 100.0);
        assert_eq!(valve_for_demand(100.0), 100.0);
        assert_eq!(valve_for_demand(0.0), 0.0);
    }

    #[test]
    fn monotonic_bounded_and_safe_on_any_input() {
        let mut last = 0.0;
        for i in 0..=2000 {
            let d = i as f32 * 0.06 - 10.0;
            let v = valve_for_demand(d);
            assert!((0.0..=100.0).contains(&v), "{d} -> {v}");
            assert!(v >= last, "not monotonic at {d}");
            last = v;
        }
        assert_eq!(valve_for_demand(f32::NAN), 0.0);
        assert_eq!(valve_for_demand(f32::INFINITY), 100.0);
        assert_eq!(valve_for_demand(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn charge_for_valve_inverts_the_characteristic() {
        for p in VALVE_CHARACTERISTIC {
            assert!(
                (charge_for_valve(p.valve_pct) - p.charge_pct).abs() < 1e-3,
                "{p:?}"
            );
        }
        // Below full-power demand the map and its inverse compose to the stretch factor.
        for d in [3.0f32, 20.0, 47.5, 70.0, 90.0] {
            let c = charge_for_valve(valve_for_demand(d));
            assert!(
                (c - d * 100.0 / FULL_POWER_DEMAND_PCT).abs() < 1e-3,
                "{d} -> {c}"
            );
        }
        assert_eq!(charge_for_valve(f32::NAN), 0.0);
        assert_eq!(charge_for_valve(150.0), 100.0);
    }

    #[test]
    fn low_demand_opens_more_than_linear_and_high_demand_saturates_early() {
        // Progressive butterfly: small charge needs relatively more valve ...
        assert!(valve_for_demand(5.0) > 5.0);
        // ... and most of the charge is there well before the valve is fully open.
        assert!(valve_for_demand(70.0) < 55.0);
    }
}
