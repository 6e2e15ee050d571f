//! Engine, centrifugal clutch and CVT: wheel power, engine speed, air and fuel per cycle.
//!
//! Mean-value model (see docs/simulation.md for the derivation):
//!
//! * `phi(x, n)`: charge (air per cycle) as a fraction of the full-throttle charge, from the
//!   throttle opening x in 0..1 and the engine speed n. Throttle and engine are two orifices in
//!   series: `A_thr(x) = leak + (1 - leak)(1 - cos(x * 90 deg))` (butterfly), engine area
//!   `beta * n / n_ref`, flow `~ 1/sqrt(1 + (beta/A_thr)^2)`, normalised to x = 1.
//! * Indicated power `eta_spark * phi * P_gross * n / n_ref`, friction+pumping
//!   `(FMEP(n) + PMEP (1 - phi)) V_d n / 120`, where `P_gross` is pinned so that full throttle
//!   at MBT reproduces the wheel polynomial P(v) exactly.
//! * Drive: engine power times the CVT efficiency reaches the wheel; in overrun the wheel
//!   drives the engine through the CVT (absorbing `P_engine / eta_cvt`) while the clutch is
//!   engaged (engine braking).

use crate::params::{interp, SimParams};

/// Wheel power at full throttle and MBT ignition, W (Eq. 5's P(v), km/h in).
pub fn wot_wheel_power_w(p: &SimParams, v_kmh: f64) -> f64 {
    let wp = &p.wheel_power;
    let v = v_kmh.max(0.0);
    let kw = if v <= wp.peak_kmh {
        let u = v / wp.peak_kmh;
        wp.peak_kw * (wp.rise[0] * u + wp.rise[1] * u * u + wp.rise[2] * u * u * u)
    } else {
        let fall = |v: f64| {
            let w = v - wp.peak_kmh;
            wp.peak_kw + wp.fall[0] * w * w + wp.fall[1] * w * w * w
        };
        if v <= wp.fit_max_kmh {
            fall(v)
        } else {
            fall(wp.fit_max_kmh) + wp.beyond_slope_kw_per_kmh * (v - wp.fit_max_kmh)
        }
    };
    kw.max(0.0) * 1000.0
}

/// Full-throttle MBT wheel force, N, finite at standstill (the rising branch divided by v).
pub fn wot_wheel_force_n(p: &SimParams, v_ms: f64) -> f64 {
    let wp = &p.wheel_power;
    let v_kmh = v_ms * 3.6;
    if v_kmh <= wp.peak_kmh {
        let u = v_kmh.max(0.0) / wp.peak_kmh;
        let v_peak_ms = wp.peak_kmh / 3.6;
        wp.peak_kw * 1000.0 / v_peak_ms * (wp.rise[0] + wp.rise[1] * u + wp.rise[2] * u * u)
    } else {
        wot_wheel_power_w(p, v_kmh) / v_ms
    }
}

/// Butterfly flow area as a fraction of the nominal open bore (`butterfly_area_scale` scales
/// the opened part).
fn throttle_area(p: &SimParams, x: f64) -> f64 {
    let leak = p.engine.throttle_leak_area;
    let x = x.clamp(0.0, 1.0);
    let opened = (1.0 - leak) * (1.0 - (x * core::f64::consts::FRAC_PI_2).cos());
    leak + p.engine.butterfly_area_scale.max(0.0) * opened
}

fn series_flow(p: &SimParams, x: f64, rpm: f64) -> f64 {
    let beta = p.engine.beta * rpm.max(1.0) / p.engine.beta_ref_rpm;
    let ratio = beta / throttle_area(p, x);
    1.0 / (1.0 + ratio * ratio).sqrt()
}

/// Charge fraction phi: air per cycle relative to full throttle at the same engine speed.
pub fn charge_fraction(p: &SimParams, throttle: f64, rpm: f64) -> f64 {
    series_flow(p, throttle, rpm) / series_flow(p, 1.0, rpm)
}

/// Full-throttle air mass per cycle, mg.
pub fn wot_air_mg(p: &SimParams, rpm: f64) -> f64 {
    let ve = interp(&p.engine.ve_rpm, &p.engine.ve, rpm);
    // rho kg/m^3 == mg/cm^3.
    ve * p.vehicle.air_density_kg_m3 * p.engine.displacement_cm3
}

/// Motoring (friction + pumping) power of the engine, W.
pub fn motoring_power_w(p: &SimParams, rpm: f64, phi: f64) -> f64 {
    let e = &p.engine;
    let mep_bar =
        e.fmep_bar[0] + e.fmep_bar[1] * rpm / 1000.0 + e.pumping_bar * (1.0 - phi).clamp(0.0, 1.0);
    // bar * cm^3 = 0.1 J per cycle; cycles per second = rpm / 120.
    mep_bar * e.displacement_cm3 * 0.1 * rpm.max(0.0) / 120.0
}

/// Spark efficiency: torque factor of an advance relative to MBT (Cook-Powell quadratic).
pub fn spark_efficiency(p: &SimParams, advance_deg: f64, mbt_deg: f64) -> f64 {
    let d = advance_deg - mbt_deg;
    (1.0 - p.ignition.spark_loss_per_deg2 * d * d).max(0.0)
}

/// The EC's base (unrestricted) ignition map, deg BTDC.
pub fn base_advance_deg(p: &SimParams, rpm: f64) -> f64 {
    interp(&p.ignition.map_rpm, &p.ignition.map_advance_deg, rpm)
}

/// Minimum advance for best torque, deg BTDC.
pub fn mbt_advance_deg(p: &SimParams, rpm: f64) -> f64 {
    interp(&p.ignition.mbt_rpm, &p.ignition.mbt_advance_deg, rpm)
}

/// Torque of an advance relative to the EC's base map at the same speed (P(v) is measured
/// with the base map, so this is the factor applied to it).
pub fn relative_spark_efficiency(p: &SimParams, advance_deg: f64, rpm: f64) -> f64 {
    let mbt = mbt_advance_deg(p, rpm);
    let base = spark_efficiency(p, base_advance_deg(p, rpm), mbt);
    if base > 0.0 {
        spark_efficiency(p, advance_deg, mbt) / base
    } else {
        0.0
    }
}

/// Engine speed the CVT would impose at this road speed and throttle (clutch locked), rpm.
pub fn cvt_rpm(p: &SimParams, v_kmh: f64, throttle: f64) -> f64 {
    let c = &p.cvt;
    let x = throttle.clamp(0.0, 1.0);
    let shift = c.shift_rpm_closed + (c.shift_rpm_wot - c.shift_rpm_closed) * x;
    let v = v_kmh.max(0.0);
    (v * c.top_rpm_per_kmh).max((v * c.low_rpm_per_kmh).min(shift))
}

/// Kinematic engine-speed target: the clutch slips (engine held at its slip speed) until the
/// drum catches up; idle as the floor. rpm.
pub fn target_rpm(p: &SimParams, v_kmh: f64, throttle: f64) -> f64 {
    let x = throttle.clamp(0.0, 1.0);
    let slip = p.engine.idle_rpm + (p.cvt.slip_rpm_wot - p.engine.idle_rpm) * x;
    cvt_rpm(p, v_kmh, throttle).max(slip).max(p.engine.idle_rpm)
}

/// True when the clutch is locked: the drum (CVT input) turns at least as fast as the engine's
/// slip speed for this throttle.
pub fn clutch_locked(p: &SimParams, v_kmh: f64, throttle: f64) -> bool {
    let x = throttle.clamp(0.0, 1.0);
    let slip = p.engine.idle_rpm + (p.cvt.slip_rpm_wot - p.engine.idle_rpm) * x;
    cvt_rpm(p, v_kmh, throttle) >= slip
}

/// Fraction of clutch engagement for engine braking (0 open .. 1 locked), from the drum speed.
pub fn clutch_engagement(p: &SimParams, v_kmh: f64) -> f64 {
    let drum = v_kmh.max(0.0) * p.cvt.low_rpm_per_kmh;
    let c = &p.cvt;
    ((drum - c.clutch_in_rpm) / (c.clutch_lock_rpm - c.clutch_in_rpm)).clamp(0.0, 1.0)
}

/// One evaluation of the powertrain.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PowertrainOutput {
    /// Force at the rear wheel contact patch, N (negative: engine braking).
    pub wheel_force_n: f64,
    /// Engine brake power, W (negative in overrun).
    pub engine_power_w: f64,
    /// Charge fraction phi.
    pub charge_fraction: f64,
    /// Air mass per cycle, mg.
    pub air_mg: f64,
    /// Fuel mass per cycle at lambda = 1, mg.
    pub fuel_mg: f64,
    /// Spark efficiency used.
    pub spark_efficiency: f64,
    /// MBT advance at this engine speed, deg BTDC.
    pub mbt_deg: f64,
}

/// Evaluate the powertrain at road speed `v_ms`, throttle opening `throttle` (0..1), actual
/// engine speed `rpm` and ignition advance `advance_deg` (deg BTDC; negative = after TDC).
/// `spark_efficiency` in the output is relative to the EC's base map.
pub fn evaluate(
    p: &SimParams,
    v_ms: f64,
    throttle: f64,
    rpm: f64,
    advance_deg: f64,
) -> PowertrainOutput {
    let v_kmh = v_ms.max(0.0) * 3.6;
    let phi = charge_fraction(p, throttle, rpm);
    let mbt = mbt_advance_deg(p, rpm);
    let eta = relative_spark_efficiency(p, advance_deg, rpm);
    let air = phi * wot_air_mg(p, rpm);
    let fuel = air / p.engine.afr_stoich;

    // Reference point: full throttle at this speed, but never inside the clutch-slip range
    // (there the wheel sees the slipping clutch, not the engine's power).
    let v_ref_kmh = v_kmh.max(p.wheel_power.peak_kmh);
    let n_ref = target_rpm(p, v_ref_kmh, 1.0);
    let p_brake_wot_ref = wot_wheel_power_w(p, v_ref_kmh) / p.cvt.efficiency;
    let p_gross_ref = p_brake_wot_ref + motoring_power_w(p, n_ref, 1.0);
    let p_engine = eta * phi * p_gross_ref * rpm / n_ref - motoring_power_w(p, rpm, phi);

    let eta_cvt = p.cvt.efficiency;
    let locked = clutch_locked(p, v_kmh, throttle);
    let wheel_force_n = if !locked {
        // Slipping centrifugal clutch: the engine's torque reaches the wheel through the lowest
        // ratio (the engine runs faster than the drum; no engine braking).
        let omega = rpm.max(1.0) * core::f64::consts::TAU / 60.0;
        let torque = p_engine.max(0.0) / omega;
        let g_low = p.cvt.low_rpm_per_kmh * 3.6 * core::f64::consts::TAU / 60.0;
        let shape = wot_wheel_force_n(p, v_ms) / wot_wheel_force_n(p, p.wheel_power.peak_kmh / 3.6);
        eta_cvt * torque * g_low * shape
    } else if p_engine >= 0.0 {
        eta_cvt * p_engine / v_ms.max(0.1)
    } else if v_ms > 0.05 {
        clutch_engagement(p, v_kmh) * p_engine / eta_cvt / v_ms
    } else {
        0.0
    };
    PowertrainOutput {
        wheel_force_n,
        engine_power_w: p_engine,
        charge_fraction: phi,
        air_mg: air,
        fuel_mg: fuel,
        spark_efficiency: eta,
        mbt_deg: mbt,
    }
}

/// Road load (air + rolling) at a steady speed on level road in still air, N (Eq. 4 without
/// the inertia terms).
pub fn road_load_n(p: &SimParams, v_ms: f64) -> f64 {
    let vp = &p.vehicle;
    0.5 * vp.air_density_kg_m3 * vp.drag_coefficient * vp.frontal_area_m2 * v_ms * v_ms
        + vp.rolling_coefficient * p.mass_kg() * crate::params::G
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kmh(v: f64) -> f64 {
        v / 3.6
    }

    #[test]
    fn road_load_at_45_is_about_74_newton() {
        let p = SimParams::default();
        let f = road_load_n(&p, kmh(45.0));
        assert!((f - 74.0).abs() < 1.5, "{f}");
    }

    #[test]
    fn wheel_power_rises_to_the_clutch_point_then_falls() {
        let p = SimParams::default();
        let peak = wot_wheel_power_w(&p, 15.0);
        assert!(peak <= 2500.0);
        assert!(wot_wheel_power_w(&p, 10.0) < peak);
        assert!(wot_wheel_power_w(&p, 30.0) < peak);
        assert!(wot_wheel_power_w(&p, 45.0) < wot_wheel_power_w(&p, 30.0));
        assert!(wot_wheel_power_w(&p, 60.0) < wot_wheel_power_w(&p, 50.0));
        // force continuous at the peak
        let below = wot_wheel_force_n(&p, kmh(14.999));
        let above = wot_wheel_force_n(&p, kmh(15.001));
        assert!((below - above).abs() < 1.0);
    }

    #[test]
    fn unrestricted_top_speed_is_above_the_limit() {
        let p = SimParams::default();
        let v_top = (300..800)
            .map(|i| f64::from(i) / 10.0)
            .find(|&v| wot_wheel_power_w(&p, v) < road_load_n(&p, kmh(v)) * kmh(v))
            .unwrap_or(0.0);
        assert!(v_top > 45.5 && v_top < 60.0, "{v_top}");
    }

    #[test]
    fn full_throttle_mbt_reproduces_the_polynomial() {
        let p = SimParams::default();
        for v in [20.0, 30.0, 45.0, 50.0] {
            let n = target_rpm(&p, v, 1.0);
            let out = evaluate(&p, kmh(v), 1.0, n, base_advance_deg(&p, n));
            let expected = wot_wheel_power_w(&p, v) / kmh(v);
            assert!(
                (out.wheel_force_n - expected).abs() < 1e-6 * expected.max(1.0),
                "{v}"
            );
        }
    }

    #[test]
    fn engine_braking_at_7000_rpm_is_in_the_spec_range() {
        let p = SimParams::default();
        let n = target_rpm(&p, 45.0, 0.0);
        assert!((n - 7000.0).abs() < 50.0, "{n}");
        let motoring = motoring_power_w(&p, n, 0.0);
        assert!((600.0..=900.0).contains(&motoring), "{motoring}");
        let mep = motoring / (p.engine.displacement_cm3 * 0.1 * n / 120.0);
        assert!((2.0..=3.0).contains(&mep), "{mep}");
        let out = evaluate(&p, kmh(45.0), 0.0, n, base_advance_deg(&p, n));
        assert!(out.wheel_force_n < -40.0, "{}", out.wheel_force_n);
    }

    #[test]
    fn fuel_per_cycle_is_plausible_at_full_throttle() {
        let p = SimParams::default();
        let out = evaluate(&p, kmh(45.0), 1.0, 7000.0, 5.0);
        assert!((3.0..4.0).contains(&out.fuel_mg), "{}", out.fuel_mg);
    }

    #[test]
    fn throttle_to_charge_is_monotonic_and_nonlinear() {
        let p = SimParams::default();
        let mut last = 0.0;
        for i in 0..=100 {
            let phi = charge_fraction(&p, f64::from(i) / 100.0, 7000.0);
            assert!(phi >= last);
            last = phi;
        }
        // half opening gives far more than half the charge at 7000 rpm
        assert!(charge_fraction(&p, 0.5, 7000.0) > 0.7);
    }

    #[test]
    fn a_leaner_butterfly_needs_more_valve_for_the_same_charge() {
        let nominal = SimParams::default();
        let mut lean = nominal.clone();
        lean.engine.butterfly_area_scale = 0.85;
        for x in [0.1, 0.3, 0.5] {
            let (n, l) = (
                charge_fraction(&nominal, x, 7000.0),
                charge_fraction(&lean, x, 7000.0),
            );
            assert!(l < 0.97 * n, "{x}: {l} vs {n}");
        }
        // Full throttle is full charge for either (P(v) is the engine's full-throttle power).
        assert!((charge_fraction(&lean, 1.0, 7000.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cook_powell_losses_match_the_cited_figures() {
        let p = SimParams::default();
        let loss = |d: f64| 1.0 - spark_efficiency(&p, -d, 0.0);
        assert!((loss(10.0) - 0.02).abs() < 0.005);
        assert!((0.07..=0.085).contains(&loss(20.0)));
        assert!((0.15..=0.19).contains(&loss(30.0)));
    }
}
