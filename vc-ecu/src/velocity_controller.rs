//! Adaptive PI velocity controller, Eqs. 6-10 of the paper, run every 20 ms.
//!
//! * Eq. 6 `K_P = v_sc / v_max * (KP_max - KP_min) + KP_min`
//! * Eq. 7 `K_I = (v_sc - Os) / v_max * (KI_max - KI_min) + KI_min`
//! * Eq. 8 `T_I = v_set / v_max * (KT_max - KT_min) + KT_min`
//! * Eq. 9 `I_enbl = 1` while `|dev| <= T_I`, else `I_enbl = 0` and the integrator is reset
//! * Eq. 10 `Pos_thr = K_P * dev + K_I * I_enbl * sum(dev)`
//!
//! Choices where the paper is ambiguous (each one tested below):
//!
//! * Units: `dev = v_set - v_sc` in km/h; `v_max` = 45 km/h; the output is throttle-valve
//!   opening in %.
//! * Gain scheduling uses `v_sc` clamped to `0..=v_max` (and `v_set` likewise in Eq. 8), so
//!   the gains never leave the table's range at the top; at the bottom Eq. 7's offset still
//!   lowers K_I below KI_min at very low speed, which is what the offset is for.
//! * Integrator: a per-sample sum of dev (km/h x sample, one sample = 20 ms), so K_I is in
//!   % per (km/h x sample). Read as km/h x s the table's K_I (at most 0.075) would take eleven
//!   minutes at 1 km/h deviation to open the throttle to 50 %, which is not a tuned
//!   controller; per sample it takes 13 s, and the I term settles the P-only droop within the
//!   seconds the paper's step tests show. Equivalent K_I in % per km/h/s: K_I / 0.02.
//!   Forward Euler including the current sample: `S[k] = S[k-1] + dev[k]`.
//! * Eq. 9 band: the paper describes an "error band centred around the set point", so the
//!   default gate is `|dev| <= T_I` ([`IntegratorGate::Band`]); the literal signed reading
//!   (`dev <= T_I`, so any overspeed keeps integrating downwards) is available as
//!   [`IntegratorGate::Signed`].
//! * Limits ("limit %" row): the P term is clamped to -100..100 %, the I term to 0..100 %; the
//!   integrator state itself is clamped to `[0, 100 / K_I]` so `K_I * S` never leaves 0..100 %
//!   (anti-windup), and it is not moved further into a saturated output (conditional
//!   integration). `Pos_thr` (the demand, see Output below) is clamped to 0..100 %.
//!
//! * Eq. 9 band, overspeed side (not in the paper): the integrator is also reset while the
//!   vehicle is more than [`PiParams::overspeed_reset_kmh`] (0.5 km/h) above the set velocity,
//!   so on a sudden downhill the throttle closes at once instead of waiting for the integrator
//!   to unwind at K_I x dev per sample (S2: 2.8 km/h overshoot without it, 0.56 with it).
//! * Eq. 9 band, underspeed side (not in the paper): the integrator also runs outside the band
//!   while the scooter is stalled below it (measured acceleration under
//!   [`crate::params::PI_STALL_ACCEL_KMH_S`]), so a load heavier than calibrated cannot hold
//!   it at the P term's equilibrium more than T_I below the set velocity.
//! * Approach hold (not in the paper): inside the band the integrator is held while the
//!   measured acceleration closes the deviation within [`crate::params::PI_APPROACH_HORIZON_S`],
//!   so it charges only for what the P term cannot close instead of over the whole approach
//!   (the windup that made a lighter load than calibrated overshoot). The acceleration is the
//!   measured velocity's difference per control period, first-order filtered
//!   ([`crate::params::PI_ACCEL_FILTER_S`]).
//! * Feed-forward (not in the paper): the demand is Eq. 10 plus the nominal road load at the
//!   set velocity from the MECU's calibration ([`crate::params::ROAD_LOAD_DEMAND`], see
//!   [`feed_forward`]), so the P term hands over from full power to a demand near the
//!   steady-state one and the integrator only trims the residual of a load that differs from
//!   the calibration (its limits apply to feed-forward + I, so it may go negative). Above the
//!   set velocity the feed-forward fades out linearly, gone at
//!   [`crate::params::PI_FEED_FORWARD_FADE_KMH`] (0.3 km/h) of overspeed, so a lighter load
//!   than calibrated cannot hold the scooter over the set point, and the overspeed reset leaves
//!   the P term alone as before.
//! * Output: Eq. 10's `Pos_thr` is read as an air-charge demand and turned into a valve
//!   opening by [`crate::throttle_map`] (the paper's simulation had a linear throttle; the
//!   real butterfly is strongly progressive). Limits and conditional integration apply to the
//!   demand.
//!
//! Closed loop in `mb-sim` (road set, seed 1, nominal plant): S1 overshoot 0.005 km/h, at most
//! 0.008 km/h at any step-test set point of 12 km/h or more, S2 overshoot 0.27 km/h; over the
//! robustness matrix of off-nominal plants at most 0.103 km/h (docs/simulation.md,
//! "Robustness"). Without the
//! linearisation the same gains overshoot 0.6 km/h in S1 and 0.85 km/h at the full-grip step; the crate README
//! compares the alternatives measured in closed loop.
//!
//! Determinism: only +, -, *, / and comparisons on f32, never fused (Rust does not contract
//! `a * b + c` into an FMA unless `mul_add` is written), so host and Cortex-M4F agree bit for
//! bit.

use crate::params::{
    PiParamSet, PiParams, CONTROL_PERIOD_S, PI_ACCEL_FILTER_S, PI_APPROACH_HORIZON_S,
    PI_FEED_FORWARD_FADE_KMH, PI_FEED_FORWARD_SHARE, PI_STALL_ACCEL_KMH_S, ROAD_LOAD_DEMAND,
    V_MAX_KMH,
};
use crate::throttle_map::valve_for_demand;

/// Limits of the demand Pos_thr, %.
pub const THROTTLE_MIN_PCT: f32 = 0.0;
/// See [`THROTTLE_MIN_PCT`].
pub const THROTTLE_MAX_PCT: f32 = 100.0;

/// How Eq. 9's threshold is compared with the deviation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntegratorGate {
    /// `|dev| <= T_I`: the error band centred on the set point, and no more than
    /// [`PiParams::overspeed_reset_kmh`] of overspeed (default).
    #[default]
    Band,
    /// `dev <= T_I` literally: overspeed never resets the integrator.
    Signed,
}

/// Eqs. 6-8 at one operating point.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Gains {
    /// Eq. 6, % per km/h.
    pub kp: f32,
    /// Eq. 7, % per km/h x sample.
    pub ki: f32,
    /// Eq. 8, km/h.
    pub t_i: f32,
}

/// Eqs. 6-8 for measured velocity `v_sc` and set velocity `v_set`, km/h.
pub fn gains(p: &PiParams, v_sc_kmh: f32, v_set_kmh: f32) -> Gains {
    let v_sc = clamp_speed(v_sc_kmh);
    let v_set = clamp_speed(v_set_kmh);
    let kp = v_sc / V_MAX_KMH * (p.kp_max - p.kp_min) + p.kp_min;
    let ki = (v_sc - p.ki_offset_kmh) / V_MAX_KMH * (p.ki_max - p.ki_min) + p.ki_min;
    let t_i = v_set / V_MAX_KMH * (p.kt_max - p.kt_min) + p.kt_min;
    Gains {
        kp,
        ki,
        t_i: t_i.clamp(p.t_i_min, p.t_i_max),
    }
}

/// The demand fed forward at set velocity `v_set_kmh`, %: the calibrated nominal road load
/// ([`ROAD_LOAD_DEMAND`], linear between its points, held beyond them) times
/// [`PI_FEED_FORWARD_SHARE`]. NaN reads 0.
pub fn feed_forward(v_set_kmh: f32) -> f32 {
    let v = clamp_speed(v_set_kmh);
    let mut demand = ROAD_LOAD_DEMAND[ROAD_LOAD_DEMAND.len() - 1].1;
    for w in ROAD_LOAD_DEMAND.windows(2) {
        let ((v0, d0), (v1, d1)) = (w[0], w[1]);
        if v <= v1 {
            demand = d0 + (v - v0) / (v1 - v0) * (d1 - d0);
            break;
        }
    }
    demand * PI_FEED_FORWARD_SHARE
}

fn clamp_speed(v: f32) -> f32 {
    // NaN reads 0 (the `>` fails).
    if v > 0.0 {
        v.min(V_MAX_KMH)
    } else {
        0.0
    }
}

/// Everything one controller step computed (for logging and the CAN state message).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PiStep {
    /// dev = v_set - v_sc, km/h.
    pub dev_kmh: f32,
    /// Gains of Eqs. 6-8.
    pub gains: Gains,
    /// Eq. 9 I_enbl.
    pub integrator_enabled: bool,
    /// Clamped P term, %.
    pub p_term: f32,
    /// Clamped I term, %: the trim of the feed-forward, so it may be negative.
    pub i_term: f32,
    /// The calibrated road load fed forward ([`feed_forward`]), %.
    pub feed_forward_pct: f32,
    /// Pos_thr = feed-forward + P + I, the air-charge demand, 0..100 %.
    pub demand_pct: f32,
    /// The valve opening for that demand ([`crate::throttle_map`]), 0..100 %: the command.
    pub throttle_pct: f32,
}

/// The adaptive PI controller with its integrator state.
#[derive(Clone, Debug)]
pub struct VelocityController {
    set: PiParamSet,
    params: PiParams,
    gate: IntegratorGate,
    /// Sum of dev over samples, km/h x sample.
    integral: f32,
    /// Estimate of the measured acceleration.
    accel: AccelEstimate,
}

/// First-order filtered difference of the measured velocity, km/h per s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct AccelEstimate {
    last_kmh: Option<f32>,
    kmh_per_s: f32,
}

impl AccelEstimate {
    const ALPHA: f32 = CONTROL_PERIOD_S / (PI_ACCEL_FILTER_S + CONTROL_PERIOD_S);

    fn update(&mut self, v_kmh: f32) -> f32 {
        if let Some(last) = self.last_kmh {
            let raw = (v_kmh - last) / CONTROL_PERIOD_S;
            self.kmh_per_s = self.kmh_per_s + Self::ALPHA * (raw - self.kmh_per_s);
        }
        self.last_kmh = Some(v_kmh);
        self.kmh_per_s
    }
}

impl VelocityController {
    /// A controller with the given parameter set, the default gate and an empty integrator.
    pub const fn new(set: PiParamSet) -> Self {
        Self {
            set,
            params: set.params(),
            gate: IntegratorGate::Band,
            integral: 0.0,
            accel: AccelEstimate {
                last_kmh: None,
                kmh_per_s: 0.0,
            },
        }
    }

    /// Switch the parameter set at run time. The integrator state is kept (clamped to the new
    /// limits at the next step), so the switch is bumpless apart from the gain change.
    pub fn set_param_set(&mut self, set: PiParamSet) {
        self.set = set;
        self.params = set.params();
    }

    /// The parameter set in use.
    pub fn param_set(&self) -> PiParamSet {
        self.set
    }

    /// Choose how Eq. 9 compares dev with T_I.
    pub fn set_gate(&mut self, gate: IntegratorGate) {
        self.gate = gate;
    }

    /// Empty the integrator (fail-safe class 3, mode changes, VC inactive).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.accel = AccelEstimate::default();
    }

    /// The integrator state, km/h x sample.
    pub fn integral(&self) -> f32 {
        self.integral
    }

    /// One 20 ms step: set velocity and measured velocity in km/h -> throttle command.
    pub fn step(&mut self, v_set_kmh: f32, v_sc_kmh: f32) -> PiStep {
        let p = &self.params;
        if !v_set_kmh.is_finite() || !v_sc_kmh.is_finite() {
            self.reset();
            return PiStep::default();
        }
        let dev = v_set_kmh - v_sc_kmh;
        let g = gains(p, v_sc_kmh, v_set_kmh);
        let accel = self.accel.update(v_sc_kmh);
        let enabled = match self.gate {
            IntegratorGate::Band => {
                let stalled_below = dev > g.t_i && accel < PI_STALL_ACCEL_KMH_S;
                (dev.abs() <= g.t_i || stalled_below) && dev >= -p.overspeed_reset_kmh
            }
            IntegratorGate::Signed => dev <= g.t_i,
        };
        // Approach hold: the P term is already closing the deviation.
        let approaching = dev > 0.0 && accel * PI_APPROACH_HORIZON_S >= dev;
        let p_term = (g.kp * dev).clamp(p.p_term_min, p.p_term_max);
        // Above the set velocity the feed-forward fades out, gone at the overshoot tolerance, so
        // a load lighter than calibrated cannot hold the scooter above it.
        let fade = if dev < 0.0 {
            (1.0 + dev / PI_FEED_FORWARD_FADE_KMH).max(0.0)
        } else {
            1.0
        };
        let ff = feed_forward(v_set_kmh) * fade;
        // The I-term limits apply to feed-forward + I: the integrator trims the calibration.
        let (i_lo, i_hi) = (p.i_term_min - ff, p.i_term_max - ff);

        if enabled {
            // State limits that keep K_I * S inside the I-term limits.
            let (lo, hi) = if g.ki > 0.0 {
                (i_lo / g.ki, i_hi / g.ki)
            } else {
                (0.0, 0.0)
            };
            let held = self.integral.clamp(lo, hi);
            let step = if approaching { 0.0 } else { dev };
            let candidate = (held + step).clamp(lo, hi);
            let total = ff + p_term + g.ki * candidate;
            let deeper_high = total > THROTTLE_MAX_PCT && candidate > held;
            let deeper_low = total < THROTTLE_MIN_PCT && candidate < held;
            self.integral = if deeper_high || deeper_low {
                held
            } else {
                candidate
            };
        } else {
            self.integral = 0.0;
        }

        let i_term = (g.ki * self.integral).clamp(i_lo, i_hi);
        let demand = (ff + p_term + i_term).clamp(THROTTLE_MIN_PCT, THROTTLE_MAX_PCT);
        PiStep {
            dev_kmh: dev,
            gains: g,
            integrator_enabled: enabled,
            p_term,
            i_term,
            feed_forward_pct: ff,
            demand_pct: demand,
            throttle_pct: valve_for_demand(demand),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{PI_ROAD, PI_SIM};

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn eq6_to_8_hand_computed() {
        // Road set at v_sc = 22.5 km/h, v_set = 45 km/h.
        let g = gains(&PI_ROAD, 22.5, 45.0);
        // K_P = 0.5 * (16 - 2.1) + 2.1 = 9.05
        assert!(close(g.kp, 9.05), "{g:?}");
        // K_I = (22.5 - 3) / 45 * (0.075 - 0.01) + 0.01 = 0.038166..
        assert!(close(g.ki, 19.5 / 45.0 * 0.065 + 0.01));
        assert!(close(g.ki, 0.0381667));
        // T_I = 1 * (6.3 - 1.3) + 1.3 = 6.3
        assert!(close(g.t_i, 6.3));
        // Sim set at standstill: K_P = KP_min; K_I below KI_min by the offset; T_I = KT_min.
        let s = gains(&PI_SIM, 0.0, 0.0);
        assert!(close(s.kp, 2.1));
        assert!(close(s.ki, -3.0 / 45.0 * 0.05 + 0.02));
        assert!(close(s.t_i, 1.44));
        // At and above v_max: table maxima.
        let top = gains(&PI_SIM, 60.0, 45.0);
        assert!(close(top.kp, 16.0));
        assert!(close(top.ki, 42.0 / 45.0 * 0.05 + 0.02));
        assert!(close(top.t_i, 6.84));
    }

    #[test]
    fn eq10_first_step_hand_computed() {
        let mut c = VelocityController::new(PiParamSet::Road);
        // v_set 30, v_sc 27: dev 3 <= T_I(30) = 30/45*5 + 1.3 = 4.633 -> integrator on.
        let s = c.step(30.0, 27.0);
        let kp = 27.0 / 45.0 * 13.9 + 2.1;
        let ki = 24.0 / 45.0 * 0.065 + 0.01;
        assert!(s.integrator_enabled);
        assert!(close(s.p_term, kp * 3.0));
        assert!(close(c.integral(), 3.0));
        assert!(close(s.i_term, ki * 3.0));
        // Feed-forward at 30 km/h: the calibration's point times the share.
        let ff = 32.6 * PI_FEED_FORWARD_SHARE;
        assert!(close(s.feed_forward_pct, ff));
        assert!(close(s.demand_pct, ff + kp * 3.0 + ki * 3.0));
        assert!(close(
            s.throttle_pct,
            valve_for_demand(ff + kp * 3.0 + ki * 3.0)
        ));
    }

    #[test]
    fn feed_forward_interpolates_the_road_load_calibration() {
        // At the calibration's points, between them, and outside its range.
        for &(v, d) in &ROAD_LOAD_DEMAND {
            assert!(close(feed_forward(v), d * PI_FEED_FORWARD_SHARE), "{v}");
        }
        let mid = (ROAD_LOAD_DEMAND[2].1 + ROAD_LOAD_DEMAND[3].1) / 2.0;
        assert!(close(feed_forward(25.0), mid * PI_FEED_FORWARD_SHARE));
        assert_eq!(feed_forward(-3.0), 0.0);
        assert_eq!(feed_forward(f32::NAN), 0.0);
        assert!(close(feed_forward(60.0), feed_forward(V_MAX_KMH)));
        // Monotonic: a faster set velocity never feeds forward less.
        let mut last = 0.0;
        for i in 0..=450 {
            let ff = feed_forward(i as f32 * 0.1);
            assert!(ff >= last, "{i}");
            last = ff;
        }
    }

    #[test]
    fn feed_forward_fades_out_above_the_set_velocity() {
        let fade = PI_FEED_FORWARD_FADE_KMH;
        let full = feed_forward(40.0);
        let at = |over: f32| VelocityController::new(PiParamSet::Road).step(40.0, 40.0 + over);
        // Within the f32 resolution of a speed near 40 km/h (the deviation is v_set - v_sc).
        let near = |a: f32, b: f32| (a - b).abs() < 1e-3 * full;
        // At and below the set velocity: the whole calibrated load.
        assert!(close(at(0.0).feed_forward_pct, full));
        assert!(close(at(-1.0).feed_forward_pct, full));
        // Linear to nothing at PI_FEED_FORWARD_FADE_KMH over.
        assert!(near(at(fade / 2.0).feed_forward_pct, full / 2.0));
        assert!(near(at(fade * 0.9).feed_forward_pct, full * 0.1));
        assert!(near(at(fade).feed_forward_pct, 0.0));
        assert_eq!(at(fade + 0.1).feed_forward_pct, 0.0);
        assert_eq!(at(fade + 1.0).feed_forward_pct, 0.0);
    }

    #[test]
    fn the_integrator_trims_the_feed_forward_down() {
        // A load lighter than calibrated: held 0.2 km/h above the set velocity, the I term goes
        // negative and lowers the demand below the feed-forward, never below 0 in total.
        let mut c = VelocityController::new(PiParamSet::Road);
        let mut s = c.step(40.0, 40.2);
        for _ in 0..200_000 {
            s = c.step(40.0, 40.2);
            assert!(s.feed_forward_pct + s.i_term >= -1e-3, "{s:?}");
        }
        assert!(s.i_term < 0.0, "{s:?}");
        // Conditional integration stops it where the demand reaches 0 (one sample's step).
        assert!(s.demand_pct < 0.05, "{s:?}");
    }

    #[test]
    fn integrator_is_a_per_sample_sum() {
        let mut c = VelocityController::new(PiParamSet::Sim);
        for _ in 0..50 {
            c.step(20.0, 19.0);
        }
        // 50 samples (1 s) of dev 1 km/h: S = 50 km/h x sample (= 1 km/h x s).
        assert!(close(c.integral(), 50.0), "{}", c.integral());
    }

    #[test]
    fn eq9_reset_beyond_threshold() {
        let mut c = VelocityController::new(PiParamSet::Road);
        for _ in 0..10 {
            c.step(30.0, 29.0);
        }
        assert!(c.integral() > 0.0);
        // Step in set velocity: dev 15 > T_I -> reset, P and the feed-forward only.
        let s = c.step(45.0, 30.0);
        assert!(!s.integrator_enabled);
        assert_eq!(c.integral(), 0.0);
        assert_eq!(s.i_term, 0.0);
        // Overspeed beyond the band resets too (Band gate), the feed-forward with it ...
        for _ in 0..10 {
            c.step(30.0, 29.0);
        }
        let s = c.step(30.0, 40.0);
        assert!(!s.integrator_enabled);
        assert_eq!(c.integral(), 0.0);
        assert_eq!(s.feed_forward_pct, 0.0);
        assert_eq!(s.throttle_pct, 0.0);
        // ... but not with the literal signed reading.
        c.set_gate(IntegratorGate::Signed);
        for _ in 0..200 {
            c.step(30.0, 29.0);
        }
        let before = c.integral();
        let s = c.step(30.0, 40.0);
        assert!(s.integrator_enabled);
        // Not reset; and not unwound either, because the output is saturated at 0 %
        // (conditional integration).
        assert_eq!(c.integral(), before);
        assert_eq!(s.throttle_pct, 0.0);
        // A small overspeed with an unsaturated output unwinds it.
        let s = c.step(30.0, 30.1);
        assert!(s.throttle_pct > 0.0);
        assert!(c.integral() < before);
    }

    #[test]
    fn overspeed_beyond_the_reset_band_dumps_the_integrator() {
        let mut c = VelocityController::new(PiParamSet::Road);
        for _ in 0..500 {
            c.step(45.0, 44.0);
        }
        let charged = c.integral();
        assert!(charged > 0.0);
        // 0.4 km/h over the set velocity: still integrating, unwinding.
        let s = c.step(45.0, 45.4);
        assert!(s.integrator_enabled);
        assert!(c.integral() < charged);
        assert!(s.throttle_pct > 0.0);
        // 0.6 km/h over (> PI_ROAD.overspeed_reset_kmh): reset, the feed-forward has faded
        // out, P alone closes the valve.
        const { assert!(PI_ROAD.overspeed_reset_kmh < 0.6) };
        let s = c.step(45.0, 45.6);
        assert!(!s.integrator_enabled);
        assert_eq!(c.integral(), 0.0);
        assert_eq!(s.feed_forward_pct, 0.0);
        assert_eq!(s.demand_pct, 0.0);
        assert_eq!(s.throttle_pct, 0.0);
    }

    #[test]
    fn stalled_below_the_band_the_integrator_runs() {
        let mut c = VelocityController::new(PiParamSet::Road);
        // dev 5 km/h > T_I(20) = 3.52 km/h at a steady speed: a load the P term alone holds.
        let g = gains(&PI_ROAD, 15.0, 20.0);
        assert!(5.0 > g.t_i);
        let mut last = c.step(20.0, 15.0);
        for _ in 0..100 {
            last = c.step(20.0, 15.0);
        }
        assert!(last.integrator_enabled);
        assert!(close(c.integral(), 101.0 * 5.0), "{}", c.integral());
        // Accelerating towards the set velocity (1 km/h per second and more) outside the band is
        // an approach: Eq. 9 resets as the paper has it.
        let mut c = VelocityController::new(PiParamSet::Road);
        let mut v = 10.0;
        let mut s = c.step(20.0, v);
        for _ in 0..50 {
            v += 0.04; // 2 km/h per s
            s = c.step(20.0, v);
        }
        assert!(!s.integrator_enabled);
        assert_eq!(c.integral(), 0.0);
    }

    #[test]
    fn approach_hold_sums_only_what_the_p_term_does_not_close() {
        let mut c = VelocityController::new(PiParamSet::Road);
        // Inside the band (dev 1.6..2 km/h < T_I) closing at 2 km/h per s: reached within the
        // 2 s horizon, so the integrator is held.
        let mut v = 28.0;
        for _ in 0..10 {
            v += 0.04;
            let s = c.step(30.0, v);
            assert!(s.integrator_enabled);
        }
        // The acceleration estimate needs a few of its time constants to see the approach.
        let before = c.integral();
        for _ in 0..5 {
            v += 0.04;
            c.step(30.0, v);
        }
        assert_eq!(c.integral(), before, "held while approaching");
        // Standing still 1.5 km/h below: nothing closes it, so it sums again.
        for _ in 0..100 {
            c.step(30.0, 28.5);
        }
        assert!(
            c.integral() > before + 100.0,
            "{} vs {before}",
            c.integral()
        );
        // reset() forgets the acceleration too.
        c.reset();
        assert_eq!(c.integral(), 0.0);
        let s = c.step(30.0, 28.5);
        assert!(close(c.integral(), 1.5), "{:?} {}", s, c.integral());
    }

    #[test]
    fn i_term_clamped_and_no_windup() {
        let mut c = VelocityController::new(PiParamSet::Road);
        // Held 1 km/h below set at 40 km/h for a long time (say, a steep hill at full throttle).
        for _ in 0..100_000 {
            let s = c.step(41.0, 40.0);
            let fed = s.feed_forward_pct + s.i_term;
            assert!((0.0..=100.0).contains(&fed), "{s:?}");
            assert!(s.throttle_pct <= 100.0);
        }
        let g = gains(&PI_ROAD, 40.0, 41.0);
        let ff = feed_forward(41.0);
        // Conditional integration stops at saturation: FF + P (kp * 1 km/h) + I <= 100 %.
        assert!(ff + g.kp + g.ki * c.integral() <= 100.0 + 1e-3);
        assert!(ff + g.kp + g.ki * c.integral() >= 100.0 - g.ki * 1.0 - 1e-3);
        // So as soon as the speed is reached the throttle comes off at once (no windup).
        let s = c.step(41.0, 41.5);
        assert!(s.throttle_pct < 100.0);
    }

    #[test]
    fn run_time_parameter_switch() {
        let mut c = VelocityController::new(PiParamSet::Sim);
        let a = c.step(20.0, 19.0);
        c.reset();
        c.set_param_set(PiParamSet::Road);
        assert_eq!(c.param_set(), PiParamSet::Road);
        let b = c.step(20.0, 19.0);
        assert!(a.i_term != b.i_term);
        assert!(close(a.p_term, b.p_term));
    }

    #[test]
    fn non_finite_inputs_close_the_throttle() {
        let mut c = VelocityController::new(PiParamSet::Road);
        c.step(20.0, 19.0);
        let s = c.step(f32::NAN, 10.0);
        assert_eq!(s.throttle_pct, 0.0);
        assert_eq!(c.integral(), 0.0);
    }
}
