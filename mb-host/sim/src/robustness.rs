//! Robustness of the velocity controller on plants that are not the MECU's calibration: the
//! step test and S1-S3 over a matrix of seeds, rider masses, winds and butterflies, the worst
//! figure of each scenario with the case that set it, and the controller requirement checked
//! over the whole matrix (`mb-host simulate robustness`, docs/simulation.md "Robustness").
//!
//! The MECU keeps its nominal calibration in every case; only the simulated plant changes.

use std::fmt::{self, Write as _};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::Serialize;
use vc_ecu::params::{PiParamSet, V_MAX_KMH};

use crate::analysis::{max_deviation, max_speed, step_results, steps, time_to};
use crate::params::SimParams;
use crate::recorder::NullSink;
use crate::scenario::{self, Scenario};
use crate::sim::{run, RunOutput, SimConfig};
use crate::Mode;

/// The controller requirement (docs/design.md §3.4), checked over the whole matrix.
pub mod requirement {
    /// Largest overshoot above any set point of at least [`MIN_SET_POINT_KMH`], km/h.
    pub const MAX_OVERSHOOT_KMH: f64 = 0.3;
    /// Largest deviation from the set point at the end of a step, km/h.
    pub const MAX_SETTLE_KMH: f64 = 0.3;
    /// Highest speed on level road, km/h (the limit plus the overshoot tolerance).
    pub const MAX_SPEED_KMH: f64 = 45.3;
    /// S1's time to [`S1_TARGET_KMH`] may differ from original mode's by this fraction.
    pub const MAX_S1_TIME_DIFF: f64 = 0.05;
    /// Set points below this are exempt: the centrifugal clutch makes settling unsteady there
    /// (paper: below about 11 km/h).
    pub const MIN_SET_POINT_KMH: f64 = 12.0;
    /// Speed S1's acceleration is timed to, km/h.
    pub const S1_TARGET_KMH: f64 = 44.0;
    /// The settling error is the largest deviation in this last part of a step, s.
    pub const SETTLE_WINDOW_S: f64 = 3.0;
}

/// The scenarios of the matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MatrixScenario {
    /// The controller step test (level road).
    StepTest,
    /// S1, full acceleration on level road.
    S1,
    /// S2, sudden 8 % downhill at the limit.
    S2,
    /// S3, full acceleration on 15 % downhill.
    S3,
}

impl MatrixScenario {
    /// All four, in table order.
    pub const ALL: [MatrixScenario; 4] = [Self::StepTest, Self::S1, Self::S2, Self::S3];

    /// The scenario name (as `mb-host simulate` takes it).
    pub fn name(self) -> &'static str {
        match self {
            Self::StepTest => "step-test",
            Self::S1 => "s1",
            Self::S2 => "s2",
            Self::S3 => "s3",
        }
    }

    /// True on level road, where the requirement applies. On S2 and S3 gravity alone can
    /// exceed what a closed throttle brakes (docs/simulation.md), so they are reported only.
    pub fn level_road(self) -> bool {
        matches!(self, Self::StepTest | Self::S1)
    }

    fn scenario(self) -> Scenario {
        match self {
            Self::StepTest => scenario::step_test(),
            Self::S1 => scenario::s1(),
            Self::S2 => scenario::s2(),
            Self::S3 => scenario::s3(),
        }
    }
}

/// One plant of the matrix.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Case {
    /// Seed of every random stream (sensor noise, tooth errors).
    pub seed: u64,
    /// Rider mass, kg.
    pub rider_kg: f64,
    /// Head wind, m/s (negative: tail wind).
    pub head_wind_m_s: f64,
    /// Butterfly flow area against the calibrated one, % (negative: leaner).
    pub butterfly_pct: f64,
}

impl Case {
    /// `base` with this case's plant properties.
    pub fn params(&self, base: &SimParams) -> SimParams {
        let mut p = base.clone();
        p.vehicle.mass_rider_kg = self.rider_kg;
        p.vehicle.head_wind_m_s = self.head_wind_m_s;
        p.engine.butterfly_area_scale = 1.0 + self.butterfly_pct / 100.0;
        p
    }
}

impl fmt::Display for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "seed {} rider {} kg wind {:+} m/s butterfly {:+} %",
            self.seed, self.rider_kg, self.head_wind_m_s, self.butterfly_pct
        )
    }
}

/// The matrix: every combination of its axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Rider masses, kg.
    pub rider_kg: Vec<f64>,
    /// Head winds, m/s.
    pub head_wind_m_s: Vec<f64>,
    /// Butterfly area deviations, %.
    pub butterfly_pct: Vec<f64>,
}

impl Matrix {
    /// The full matrix: `seeds` seeds from `first_seed`, riders 60/80/110 kg, wind -4/0/+4 m/s,
    /// butterfly -15/0/+15 %.
    pub fn full(first_seed: u64, seeds: u64) -> Self {
        Self {
            seeds: (first_seed..first_seed.saturating_add(seeds)).collect(),
            rider_kg: vec![60.0, 80.0, 110.0],
            head_wind_m_s: vec![-4.0, 0.0, 4.0],
            butterfly_pct: vec![-15.0, 0.0, 15.0],
        }
    }

    /// Every case, seeds outermost.
    pub fn cases(&self) -> Vec<Case> {
        let mut out = Vec::new();
        for &seed in &self.seeds {
            for &rider_kg in &self.rider_kg {
                for &head_wind_m_s in &self.head_wind_m_s {
                    for &butterfly_pct in &self.butterfly_pct {
                        out.push(Case {
                            seed,
                            rider_kg,
                            head_wind_m_s,
                            butterfly_pct,
                        });
                    }
                }
            }
        }
        out
    }
}

/// Options of a matrix run.
#[derive(Clone, Debug)]
pub struct RobustnessOptions {
    /// The matrix.
    pub matrix: Matrix,
    /// Plant parameters the cases start from (the `--params` file, or the defaults).
    pub base: SimParams,
    /// vc-ecu PI parameter set.
    pub pi_set: PiParamSet,
    /// Worker threads (at least 1).
    pub threads: usize,
}

/// The figures of one scenario in one case.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Figures {
    /// Largest overshoot above a set point of at least 12 km/h, km/h (negative: not reached).
    pub overshoot_kmh: f64,
    /// Largest deviation in the last seconds of a step (set point at least 12 km/h), km/h.
    pub settle_kmh: f64,
    /// Highest true speed of the whole run, km/h.
    pub v_max_kmh: f64,
    /// S1 only: time to 44 km/h in VC and in original mode, s (None: not reached in 40 s).
    pub s1_time_vc_s: Option<f64>,
    /// See [`Figures::s1_time_vc_s`].
    pub s1_time_original_s: Option<f64>,
}

impl Figures {
    /// S1's time to 44 km/h in VC relative to original mode (0.05 = 5 % slower); None when
    /// either did not reach it.
    pub fn s1_time_diff(&self) -> Option<f64> {
        match (self.s1_time_vc_s, self.s1_time_original_s) {
            (Some(vc), Some(orig)) if orig > 0.0 => Some(vc / orig - 1.0),
            _ => None,
        }
    }

    /// The requirement's violations in these figures (empty when it holds).
    pub fn violations(&self, scenario: MatrixScenario) -> Vec<String> {
        use requirement::*;
        let mut v = Vec::new();
        if !scenario.level_road() {
            return v;
        }
        if self.overshoot_kmh > MAX_OVERSHOOT_KMH {
            v.push(format!("overshoot {:.3} km/h", self.overshoot_kmh));
        }
        if self.settle_kmh > MAX_SETTLE_KMH {
            v.push(format!("settled only within {:.3} km/h", self.settle_kmh));
        }
        if self.v_max_kmh > MAX_SPEED_KMH {
            v.push(format!("{:.3} km/h", self.v_max_kmh));
        }
        if scenario == MatrixScenario::S1 {
            match (self.s1_time_original_s, self.s1_time_diff()) {
                (Some(_), Some(d)) if d.abs() <= MAX_S1_TIME_DIFF => {}
                (Some(_), Some(d)) => v.push(format!("S1 time to 44 km/h {:+.1} %", 100.0 * d)),
                (Some(_), None) => v.push("S1 never reaches 44 km/h in VC".to_string()),
                (None, _) => {}
            }
        }
        v
    }
}

/// All scenarios of one case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CaseResult {
    /// The plant.
    pub case: Case,
    /// Figures per scenario, in [`MatrixScenario::ALL`] order.
    pub figures: Vec<(MatrixScenario, Figures)>,
}

fn simulate(s: MatrixScenario, mode: Mode, case: &Case, opts: &RobustnessOptions) -> RunOutput {
    let mut c = SimConfig::new(s.scenario(), mode, case.seed);
    c.params = case.params(&opts.base);
    c.pi_set = opts.pi_set;
    run(&c, &mut NullSink::default())
}

/// Figures of one VC run (and, for S1, the original-mode run of the same plant).
fn figures(s: MatrixScenario, vc: &RunOutput, original: Option<&RunOutput>) -> Figures {
    use requirement::*;
    let sc = s.scenario();
    let v_max = max_speed(&vc.samples, f64::NEG_INFINITY, f64::INFINITY);
    let (overshoot, settle) = match s {
        MatrixScenario::StepTest => {
            step_results(&vc.samples, &steps(&sc, V_MAX_KMH.into()), SETTLE_WINDOW_S)
                .iter()
                .filter(|r| r.step.target_kmh >= MIN_SET_POINT_KMH)
                .fold((f64::NEG_INFINITY, 0.0f64), |(o, st), r| {
                    (o.max(r.overshoot_kmh), st.max(r.settled_within_kmh))
                })
        }
        _ => {
            // Full grip from the scenario's t = 0 to its end: the set point is the limit.
            let end = sc.duration_s - sc.t0_s;
            let limit = f64::from(V_MAX_KMH);
            (
                max_speed(&vc.samples, 0.0, end) - limit,
                max_deviation(&vc.samples, end - SETTLE_WINDOW_S, end, limit),
            )
        }
    };
    let (t_vc, t_orig) = match (s, original) {
        (MatrixScenario::S1, Some(o)) => (
            time_to(&vc.samples, 0.0, S1_TARGET_KMH),
            time_to(&o.samples, 0.0, S1_TARGET_KMH),
        ),
        _ => (None, None),
    };
    Figures {
        overshoot_kmh: overshoot,
        settle_kmh: settle,
        v_max_kmh: v_max,
        s1_time_vc_s: t_vc,
        s1_time_original_s: t_orig,
    }
}

/// Run every scenario of one case.
pub fn run_case(case: &Case, opts: &RobustnessOptions) -> CaseResult {
    let figures = MatrixScenario::ALL
        .iter()
        .map(|&s| {
            let vc = simulate(s, Mode::Vc, case, opts);
            let original =
                (s == MatrixScenario::S1).then(|| simulate(s, Mode::Original, case, opts));
            (s, figures(s, &vc, original.as_ref()))
        })
        .collect();
    CaseResult {
        case: *case,
        figures,
    }
}

/// Run the whole matrix on `opts.threads` threads; results in [`Matrix::cases`] order.
pub fn run_matrix(opts: &RobustnessOptions) -> Vec<CaseResult> {
    let cases = opts.matrix.cases();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<CaseResult>>> = Mutex::new(vec![None; cases.len()]);
    std::thread::scope(|scope| {
        for _ in 0..opts.threads.clamp(1, cases.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let r = run_case(case, opts);
                // A poisoned lock means another worker panicked; its panic is re-raised when
                // the scope joins, so this worker just stops.
                let Ok(mut slots) = results.lock() else { break };
                if let Some(slot) = slots.get_mut(i) {
                    *slot = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// A worst value over the matrix and the case that set it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Worst {
    /// The value.
    pub value: f64,
    /// The case.
    pub case: Case,
}

/// The worst figures of one scenario over the matrix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioSummary {
    /// The scenario.
    pub scenario: MatrixScenario,
    /// Largest overshoot, km/h.
    pub overshoot_kmh: Option<Worst>,
    /// Largest settling error, km/h.
    pub settle_kmh: Option<Worst>,
    /// Highest speed, km/h.
    pub v_max_kmh: Option<Worst>,
    /// S1 only: the largest |time to 44 km/h in VC / original - 1|, signed.
    pub s1_time_diff: Option<Worst>,
    /// Cases that violate the requirement (level road only).
    pub failing_cases: usize,
}

fn worse(best: &mut Option<Worst>, value: f64, case: Case, key: impl Fn(f64) -> f64) {
    if best.is_none_or(|b| key(value) > key(b.value)) {
        *best = Some(Worst { value, case });
    }
}

/// The worst value of each figure per scenario.
pub fn summarise(results: &[CaseResult]) -> Vec<ScenarioSummary> {
    MatrixScenario::ALL
        .iter()
        .map(|&s| {
            let mut sum = ScenarioSummary {
                scenario: s,
                overshoot_kmh: None,
                settle_kmh: None,
                v_max_kmh: None,
                s1_time_diff: None,
                failing_cases: 0,
            };
            for r in results {
                for (_, f) in r.figures.iter().filter(|(fs, _)| *fs == s) {
                    worse(&mut sum.overshoot_kmh, f.overshoot_kmh, r.case, |v| v);
                    worse(&mut sum.settle_kmh, f.settle_kmh, r.case, |v| v);
                    worse(&mut sum.v_max_kmh, f.v_max_kmh, r.case, |v| v);
                    if let Some(d) = f.s1_time_diff() {
                        worse(&mut sum.s1_time_diff, d, r.case, f64::abs);
                    }
                    if !f.violations(s).is_empty() {
                        sum.failing_cases += 1;
                    }
                }
            }
            sum
        })
        .collect()
}

/// Every requirement violation, one line each naming the case and scenario.
pub fn violations(results: &[CaseResult]) -> Vec<String> {
    let mut out = Vec::new();
    for r in results {
        for (s, f) in &r.figures {
            for v in f.violations(*s) {
                out.push(format!("{} {}: {v}", s.name(), r.case));
            }
        }
    }
    out
}

fn cell(w: &Option<Worst>, scale: f64, unit: &str) -> String {
    match w {
        Some(w) => format!("{:+.3}{unit} ({})", w.value * scale, w.case),
        None => "n/a".to_string(),
    }
}

/// The printed table: per scenario the worst figures and the cases that set them, then the
/// requirement's verdict.
pub fn table(results: &[CaseResult]) -> String {
    let mut out = String::new();
    let cases = results.len();
    let _ = writeln!(
        out,
        "robustness over {cases} cases (the MECU keeps its nominal calibration)"
    );
    for s in summarise(results) {
        let _ = writeln!(
            out,
            "{}{}:",
            s.scenario.name(),
            if s.scenario.level_road() {
                ""
            } else {
                " (downhill, reported only)"
            }
        );
        let _ = writeln!(
            out,
            "  worst overshoot >= 12 km/h  {}",
            cell(&s.overshoot_kmh, 1.0, " km/h")
        );
        let _ = writeln!(
            out,
            "  worst settling error        {}",
            cell(&s.settle_kmh, 1.0, " km/h")
        );
        let _ = writeln!(
            out,
            "  highest velocity            {}",
            cell(&s.v_max_kmh, 1.0, " km/h")
        );
        if s.scenario == MatrixScenario::S1 {
            let _ = writeln!(
                out,
                "  time to 44 km/h vs original {}",
                cell(&s.s1_time_diff, 100.0, " %")
            );
        }
        if s.scenario.level_road() {
            let _ = writeln!(
                out,
                "  cases failing the requirement: {} of {cases}",
                s.failing_cases
            );
        }
    }
    let failing = violations(results).len();
    let _ =
        write!(
        out,
        "requirement (overshoot <= {} km/h, settled within {} km/h, <= {} km/h, S1 within {} % \
         of original): {}",
        requirement::MAX_OVERSHOOT_KMH,
        requirement::MAX_SETTLE_KMH,
        requirement::MAX_SPEED_KMH,
        100.0 * requirement::MAX_S1_TIME_DIFF,
        if failing == 0 { "holds".to_string() } else { format!("{failing} violations") }
    );
    out
}

/// Every case and scenario as CSV rows (header first).
pub fn csv(results: &[CaseResult]) -> String {
    let mut out = String::from(
        "scenario,seed,rider_kg,head_wind_m_s,butterfly_pct,overshoot_kmh,settle_kmh,v_max_kmh,\
         s1_time_vc_s,s1_time_original_s,meets_requirement\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    for r in results {
        let c = &r.case;
        for (s, f) in &r.figures {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{:.4},{:.4},{:.4},{},{},{}",
                s.name(),
                c.seed,
                c.rider_kg,
                c.head_wind_m_s,
                c.butterfly_pct,
                f.overshoot_kmh,
                f.settle_kmh,
                f.v_max_kmh,
                opt(f.s1_time_vc_s),
                opt(f.s1_time_original_s),
                f.violations(*s).is_empty()
            );
        }
    }
    out
}

/// The summary and every case as JSON.
pub fn json(results: &[CaseResult]) -> String {
    #[derive(Serialize)]
    struct Doc<'a> {
        summary: Vec<ScenarioSummary>,
        violations: Vec<String>,
        cases: &'a [CaseResult],
    }
    let doc = Doc {
        summary: summarise(results),
        violations: violations(results),
        cases: results,
    };
    // Serialising plain numbers, strings and Options cannot fail (non-finite floats become null).
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_matrix_has_every_combination() {
        let m = Matrix::full(1, 10);
        let cases = m.cases();
        assert_eq!(cases.len(), 10 * 3 * 3 * 3);
        assert_eq!(cases[0].seed, 1);
        assert_eq!(cases[cases.len() - 1].seed, 10);
        let p = cases[cases.len() - 1].params(&SimParams::default());
        assert_eq!(p.vehicle.mass_rider_kg, 110.0);
        assert_eq!(p.vehicle.head_wind_m_s, 4.0);
        assert!((p.engine.butterfly_area_scale - 1.15).abs() < 1e-12);
    }

    #[test]
    fn violations_name_each_broken_limit() {
        let f = Figures {
            overshoot_kmh: 0.31,
            settle_kmh: 0.1,
            v_max_kmh: 45.31,
            s1_time_vc_s: Some(15.0),
            s1_time_original_s: Some(14.0),
        };
        let v = f.violations(MatrixScenario::S1);
        assert_eq!(v.len(), 3, "{v:?}");
        assert!(v[2].contains("+7.1 %"), "{v:?}");
        // Downhill scenarios are reported, not judged.
        assert!(f.violations(MatrixScenario::S2).is_empty());
        let ok = Figures {
            overshoot_kmh: 0.3,
            settle_kmh: 0.3,
            v_max_kmh: 45.3,
            s1_time_vc_s: Some(14.6),
            s1_time_original_s: Some(14.0),
        };
        assert!(ok.violations(MatrixScenario::S1).is_empty());
    }
}
