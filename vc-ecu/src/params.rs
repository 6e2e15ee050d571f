//! Vehicle and controller parameters, in one place.
//!
//! Every constant names its source: `(paper)` is the paper's value (Kreß et al., "Fuel Saving
//! Effect and Performance of Velocity Control for Modern Combustion-Powered Scooters", section
//! "System development" and its tables), `(choice)` is a documented choice of this crate where the
//! paper gives no number. The simulator (`mb-sim`) and the host tools import the vehicle constants
//! from here so that the whole project uses the same numbers.

/// Wheel radius r in m (paper, table "simulation related properties").
pub const WHEEL_RADIUS_M: f32 = 0.226;

/// Wheel circumference `D_wheel = 2 * pi * r` in m (derived; 1.41999 m, the paper's "D_wheel").
///
/// The paper calls the circumference `D_wheel`; Eq. 1 and Eq. 2 use it as the distance of one
/// wheel revolution.
pub const WHEEL_CIRCUMFERENCE_M: f32 = 2.0 * core::f32::consts::PI * WHEEL_RADIUS_M;

/// Steps of the front-wheel encoder disc, `n_steps` (paper).
pub const ENCODER_STEPS: u32 = 48;

/// Distance travelled per encoder step, `d_step = D_wheel / n_steps`, in m (derived).
pub const DISTANCE_PER_STEP_M: f32 = WHEEL_CIRCUMFERENCE_M / ENCODER_STEPS as f32;

/// Frequency of the wheel-speed capture timer in Hz: pulse widths arrive in 1 MHz ticks (paper).
pub const WSS_TIMER_HZ: u32 = 1_000_000;

/// Second-stage transmission ratio between clutch bell and rear wheel, `i_gear` (paper).
pub const I_GEAR: u32 = 13;

/// Number of poles on the clutch bell seen by the inductive TSS, `n_pole` (paper).
pub const N_POLE: u32 = 4;

/// Legal speed limit of the vehicle class and the controller's `v_max`, km/h (paper).
///
/// The paper uses `v_max` in Eqs. 6-8 without a number; this crate takes the legal limit, which
/// is also the set velocity at full grip, so the gains reach their table maxima at the limit.
pub const V_MAX_KMH: f32 = 45.0;

/// Control cycle of the velocity controller in microseconds (paper: 20 ms).
pub const CONTROL_PERIOD_US: u64 = 20_000;

/// Control cycle in seconds (paper: 20 ms).
pub const CONTROL_PERIOD_S: f32 = 0.02;

/// Parameters of the adaptive PI controller (Eqs. 6-10), one column pair of the paper's table.
///
/// Gains are in % throttle per km/h (P) and % throttle per (km/h x sample) (I); see
/// [`crate::velocity_controller`] for the integrator units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PiParams {
    /// Eq. 6 `KP_min`, %/(km/h).
    pub kp_min: f32,
    /// Eq. 6 `KP_max`, %/(km/h).
    pub kp_max: f32,
    /// Eq. 7 `KI_min`, %/(km/h * sample).
    pub ki_min: f32,
    /// Eq. 7 `KI_max`, %/(km/h * sample).
    pub ki_max: f32,
    /// Eq. 7 offset `Os` of the I-gain line, km/h.
    pub ki_offset_kmh: f32,
    /// Eq. 8 `KT_min`, km/h.
    pub kt_min: f32,
    /// Eq. 8 `KT_max`, km/h.
    pub kt_max: f32,
    /// `Os` listed in the table's T_I column (3.0 km/h). Eq. 8 as printed has no offset, and
    /// this crate implements Eq. 8 as printed, so the value is kept for traceability only.
    pub kt_offset_kmh_unused: f32,
    /// Limits of the P term K_P * dev, % ("limit %" row, P column: -100/100).
    pub p_term_min: f32,
    /// See [`PiParams::p_term_min`].
    pub p_term_max: f32,
    /// Limits of the I term K_I * sum(dev), % ("limit %" row, I column: 0/100). The integrator
    /// state is clamped so that this term stays inside these limits (anti-windup).
    pub i_term_min: f32,
    /// See [`PiParams::i_term_min`].
    pub i_term_max: f32,
    /// Limits of the threshold T_I ("limit %" row, T_I column: 0/100, read as km/h bounds;
    /// Eq. 8 stays within 1.3..6.84 km/h so the bound never binds).
    pub t_i_min: f32,
    /// See [`PiParams::t_i_min`].
    pub t_i_max: f32,
    /// Overspeed beyond which the integrator is reset, km/h (choice, not in the paper's
    /// table: Eq. 9's band made asymmetric so that the throttle closes at once on a sudden
    /// downhill; 0.5 km/h lies just above the paper's 0.3 km/h overshoot tolerance, so a
    /// controller within its requirement never trips it on level road).
    pub overspeed_reset_kmh: f32,
}

/// Controller parameters found in simulation (paper table, columns P, I_sim, T_I,sim).
pub const PI_SIM: PiParams = PiParams {
    kp_min: 2.1,
    kp_max: 16.0,
    ki_min: 0.02,
    ki_max: 0.07,
    ki_offset_kmh: 3.0,
    kt_min: 1.44,
    kt_max: 6.84,
    kt_offset_kmh_unused: 3.0,
    p_term_min: -100.0,
    p_term_max: 100.0,
    i_term_min: 0.0,
    i_term_max: 100.0,
    t_i_min: 0.0,
    t_i_max: 100.0,
    overspeed_reset_kmh: 0.5,
};

/// Controller parameters optimised for driveability in the road test (paper table, columns P,
/// I, T_I).
pub const PI_ROAD: PiParams = PiParams {
    kp_min: 2.1,
    kp_max: 16.0,
    ki_min: 0.01,
    ki_max: 0.075,
    ki_offset_kmh: 3.0,
    kt_min: 1.3,
    kt_max: 6.3,
    kt_offset_kmh_unused: 3.0,
    p_term_min: -100.0,
    p_term_max: 100.0,
    i_term_min: 0.0,
    i_term_max: 100.0,
    t_i_min: 0.0,
    t_i_max: 100.0,
    overspeed_reset_kmh: 0.5,
};

/// Which column pair of the controller table is in use; selectable at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PiParamSet {
    /// Simulation-tuned gains (`I_sim`, `T_I,sim`).
    Sim,
    /// Road-tuned gains (`I`, `T_I`); the default because it is what the scooter drove with.
    #[default]
    Road,
}

impl PiParamSet {
    /// The parameter values of this set.
    pub const fn params(self) -> PiParams {
        match self {
            PiParamSet::Sim => PI_SIM,
            PiParamSet::Road => PI_ROAD,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Velocity controller additions around Eqs. 6-10 (choices; measured in docs/simulation.md,
// "Robustness")
// ---------------------------------------------------------------------------------------------

/// Time constant of the controller's estimate of the measured acceleration, s (choice: long
/// enough to smooth the wheel-speed quantisation, short against the seconds of an approach).
pub const PI_ACCEL_FILTER_S: f32 = 0.2;

/// Eq. 9 band, underspeed side: outside the band the integrator still runs while the scooter
/// accelerates slower than this, km/h per s (choice). Without it a load larger than
/// calibrated (head wind, uphill, heavy rider) can hold the scooter where the P term alone
/// balances it, more than T_I below the set velocity, for ever.
pub const PI_STALL_ACCEL_KMH_S: f32 = 0.3;

/// Approach hold: inside the band the integrator is held (not summed) while the measured
/// acceleration would close the deviation within this time, s (choice). The integrator then
/// charges only for the deviation the P term cannot close, not over the whole approach.
pub const PI_APPROACH_HORIZON_S: f32 = 2.0;

/// Steady-state air-charge demand (the demand side of [`crate::throttle_map`], %) that holds
/// the nominal scooter (80 kg rider, still air, level road, the calibrated engine) at a speed,
/// km/h: the road-load calibration the velocity controller feeds forward, so that Eq. 10's
/// integrator only trims the residual of an actual load that differs from it.
///
/// Source (choice): the valve openings at the end of each step of the nominal step test in
/// `mb-sim` with Eq. 10 alone (20, 30, 40, 45 km/h: 22.1, 28.3, 40.8, 50.4 %; the 10 km/h step
/// ended at 9.7 km/h with 18.7 %) read back through the valve characteristic, at the demand's
/// 95 % full-power scale. On the scooter it is measured once like the characteristic: hold each speed
/// on level road in still air and record the valve opening.
pub const ROAD_LOAD_DEMAND: [(f32, f32); 6] = [
    (0.0, 0.0),
    (10.0, 16.8),
    (20.0, 21.8),
    (30.0, 32.6),
    (40.0, 55.9),
    (45.0, 70.1),
];

/// Share of [`ROAD_LOAD_DEMAND`] fed forward (choice, 1 = the whole nominal road load).
pub const PI_FEED_FORWARD_SHARE: f32 = 1.0;

/// Above the set velocity the feed-forward fades linearly to nothing at this overspeed, km/h
/// (choice: the requirement's overshoot tolerance, so that a load lighter than calibrated, a
/// tail wind or a light rider, cannot hold the scooter more than that above the set velocity
/// while the integrator trims the excess; it acts as a steeper P term on the overspeed side).
pub const PI_FEED_FORWARD_FADE_KMH: f32 = 0.3;

// ---------------------------------------------------------------------------------------------
// Wheel speed (choices; see the crate README for the reasoning)
// ---------------------------------------------------------------------------------------------

/// Capacity of the per-sensor pulse-width ring buffer: the largest moving-average window s_A
/// (choice). At 45 km/h one step lasts 2.37 ms, so 16 steps span 38 ms.
pub const WSS_MAX_WINDOW: usize = 16;

/// The adaptive window s_A takes the most recent pulses whose widths add up to at most this
/// time, but at least one pulse (choice: one control period, so the average never lags more
/// than about half a control cycle; at 45 km/h s_A = 8, below 5.3 km/h s_A = 1).
pub const WSS_WINDOW_US: u32 = 20_000;

/// No edge for this long means standstill (choice). 200 ms is one step at 0.53 km/h, so speeds
/// below that read as 0.
pub const WSS_STANDSTILL_TIMEOUT_US: u64 = 200_000;

/// Pulse widths shorter than this are rejected as glitches (choice): 700 us is one step at
/// 152 km/h, three times anything the scooter reaches.
pub const WSS_MIN_PULSE_US: u32 = 700;

/// Cross-check of the two front sensors: absolute part of the allowed disagreement, km/h
/// (choice). The bound is `max(WSS_XCHECK_ABS_KMH, WSS_XCHECK_REL * max(v_a, v_b))`.
pub const WSS_XCHECK_ABS_KMH: f32 = 1.5;

/// Cross-check of the two front sensors: relative part of the allowed disagreement (choice).
pub const WSS_XCHECK_REL: f32 = 0.08;

/// A disagreement beyond the bound must persist this long before fail-safe ID 4 (choice: ten
/// control cycles, so one missing or doubled pulse never trips it).
pub const WSS_XCHECK_TIME_US: u64 = 200_000;

/// Both front sensors reading standstill while the rear TSS reads more than this speed is a
/// WSS fault (ID 4) once it lasts [`WSS_REAR_PLAUSIBILITY_TIME_US`] (choice).
pub const WSS_REAR_PLAUSIBILITY_KMH: f32 = 15.0;

/// See [`WSS_REAR_PLAUSIBILITY_KMH`] (choice: 0.5 s; shorter would trip on a brief front-wheel
/// lock when braking, longer leaves the controller seeing 0 km/h too long).
pub const WSS_REAR_PLAUSIBILITY_TIME_US: u64 = 500_000;

/// Rear TSS pulses per rear-wheel revolution: `i_gear * n_pole` (physical model: 4 poles on
/// the clutch bell, which turns 13 times per wheel revolution). See
/// [`crate::tss_emulation`] for how this relates to Eq. 2.
pub const TSS_PULSES_PER_WHEEL_REV: u32 = I_GEAR * N_POLE;

/// The inductive TSS is not usable at low speed (paper); slip/lock detection only runs when
/// the front speed is above this, km/h (choice).
pub const SLIP_MIN_SPEED_KMH: f32 = 10.0;

/// Rear faster than front by more than this fraction (plus 1 km/h) is rear wheel slip (choice).
pub const SLIP_REL: f32 = 0.15;

/// Rear slower than front by more than this fraction (plus 1 km/h) is a rear wheel lock (choice).
pub const LOCK_REL: f32 = 0.30;

// ---------------------------------------------------------------------------------------------
// Set velocity, cruise, driving mode (choices)
// ---------------------------------------------------------------------------------------------

/// Grip positions at or below this are "grip at rest" and give set velocity 0, % (choice:
/// covers the return-spring play and sensor offset of the TPS).
pub const GRIP_DEAD_BAND_PCT: f32 = 3.0;

/// Grip positions at or above this give the full set velocity v_max, % (choice: the grip end
/// stop is reached reliably without pressing into it).
pub const GRIP_FULL_PCT: f32 = 98.0;

/// Cruise control cannot be set below this speed, km/h (choice: the paper reports unsteady
/// settling below about 11 km/h because of the centrifugal clutch).
pub const CRUISE_MIN_KMH: f32 = 15.0;

/// The grip held open but below the cruise speed for this long cancels cruise (choice: longer
/// than the grip's spring-back through that band when the rider lets go).
pub const CRUISE_GRIP_CANCEL_US: u64 = 300_000;

/// Driving-mode changes are applied only below this speed with the grip at rest, km/h (choice).
pub const MODE_CHANGE_MAX_KMH: f32 = 0.5;

// ---------------------------------------------------------------------------------------------
// Fail-safe (choices)
// ---------------------------------------------------------------------------------------------

/// After power-up, nodes get this long to send their first valid frame before a missing node
/// counts as a timeout (choice).
pub const STARTUP_GRACE_US: u64 = 1_000_000;

/// Consecutive corrupt frames (checksum, alive counter, range) from one message before it is
/// in error even if valid frames keep arriving in between less often (choice).
pub const MAX_BAD_FRAMES_IN_ROW: u8 = 3;

/// Consecutive good frames needed after a communication error before it is considered gone
/// (choice).
pub const GOOD_FRAMES_TO_RECOVER: u8 = 5;

/// A class 2 or 3 cause must be absent for this long before the error may clear (choice).
pub const RECOVERY_TIME_US: u64 = 1_000_000;

/// The TVA must reach the commanded position within this band, % (choice).
pub const TVA_TRACKING_BAND_PCT: f32 = 10.0;

/// ... within this time (choice: the TVA positions within 60 ms (paper); five times that).
pub const TVA_TRACKING_TIME_US: u64 = 300_000;

/// The watchdog may be fed only if the last control step is at most this old (choice: two
/// control periods).
pub const WATCHDOG_MAX_STEP_AGE_US: u64 = 2 * CONTROL_PERIOD_US;
