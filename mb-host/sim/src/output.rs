//! Runs that write files: the `mb-host simulate` command, the controller trace, and the bundled
//! sample logs (`mb-host simulate all -o sample-logs`).

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::SimError;
pub use crate::measurement_box::{header_template, SIM_DEVICE_ID};
use crate::params::SimParams;
use crate::recorder::CardFiles;
use crate::scenario;
use crate::sim::{run, RunOutput, SimConfig, TraceEvent, LONG_RIDE_MB_CONFIG};
use crate::Mode;

/// The stored road cycle's recording covers this much of the 50.4 km, m (town, country, town
/// and part of the second country block).
pub const SAMPLE_ROAD_CYCLE_RECORDED_M: f64 = 25_200.0;

/// Seed of the bundled sample logs.
pub const SAMPLE_SEED: u64 = 1;

/// What `simulate` was asked for.
#[derive(Clone, Debug)]
pub struct SimulateRequest {
    /// Scenario name (see [`scenario::NAMES`]).
    pub scenario: String,
    /// Driving mode.
    pub mode: Mode,
    /// Output directory (card layout below it).
    pub out_dir: PathBuf,
    /// Seed.
    pub seed: u64,
    /// TOML parameter override.
    pub params: Option<PathBuf>,
    /// Card config text file (`MBCONFIG.TXT` format) instead of the default.
    pub mb_config: Option<PathBuf>,
    /// Write the controller's input/output sequence here (CSV).
    pub trace: Option<PathBuf>,
    /// Use the paper's simulation-tuned PI set instead of the road set.
    pub pi_sim: bool,
    /// Faults and attacks to inject ([`crate::faults`]).
    pub faults: Vec<crate::faults::FaultSpec>,
}

/// Build the run configuration of a request.
pub fn config_for(req: &SimulateRequest) -> Result<SimConfig, SimError> {
    let s =
        scenario::by_name(&req.scenario, req.seed).ok_or_else(|| SimError::UnknownScenario {
            name: req.scenario.clone(),
        })?;
    let mut cfg = SimConfig::new(s, req.mode, req.seed);
    if let Some(path) = &req.params {
        cfg.params = SimParams::from_file(path)?;
    }
    if let Some(path) = &req.mb_config {
        let text = fs::read_to_string(path).map_err(|source| SimError::Read {
            path: path.clone(),
            source,
        })?;
        cfg.set_mb_config(&text)
            .map_err(|source| SimError::MbConfig {
                origin: path.display().to_string(),
                source,
            })?;
    }
    if req.pi_sim {
        cfg.pi_set = vc_ecu::params::PiParamSet::Sim;
    }
    cfg.trace = req.trace.is_some();
    cfg.faults.clone_from(&req.faults);
    Ok(cfg)
}

/// Run `cfg` and write the box's recording below `out_dir` (session `cfg.session`). Returns
/// the run and files.
pub fn run_to_dir(cfg: &SimConfig, out_dir: &Path) -> Result<(RunOutput, Vec<PathBuf>), SimError> {
    let mut card = CardFiles::new(out_dir);
    let out = run(cfg, &mut card);
    if out.summary.dropped > 0 {
        return Err(SimError::RecorderDropped {
            dir: out_dir.to_path_buf(),
            count: out.summary.dropped,
        });
    }
    // The card's I/O errors name the file they are about.
    let files = card.finish().map_err(|source| SimError::Write {
        path: out_dir.to_path_buf(),
        source,
    })?;
    Ok((out, files))
}

/// Write a controller trace as CSV.
pub fn write_trace(path: &Path, trace: &[TraceEvent]) -> Result<(), SimError> {
    let mut text = String::with_capacity(trace.len() * 32);
    text.push_str(TraceEvent::CSV_HEADER);
    text.push('\n');
    for t in trace {
        text.push_str(&t.csv());
        text.push('\n');
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(|source| SimError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    fs::write(path, text).map_err(|source| SimError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// One line per run for the terminal.
pub fn summary_line(name: &str, mode: Mode, out: &RunOutput) -> String {
    let s = &out.summary;
    let mut line = format!(
        "{name} {}: {:.1} s, {:.3} km, {:.1} ml, {:.3} l/100 km, v_max {:.2} km/h; recorded {:.3} km, {:.1} ml, {} records",
        mode.name(),
        s.duration_s,
        s.distance_m / 1000.0,
        s.fuel_ml,
        s.l_per_100km(),
        s.v_max_kmh,
        s.recorded_distance_m / 1000.0,
        s.recorded_fuel_ml,
        s.records
    );
    if s.recorded_distance_m > 0.0 {
        let _ = write!(
            line,
            " ({:.3} l/100 km)",
            s.recorded_fuel_ml / 1000.0 / (s.recorded_distance_m / 100_000.0)
        );
    }
    line
}

/// The `simulate` command. Scenario `all` writes the sample-log set into `out_dir`.
pub fn simulate(req: &SimulateRequest) -> Result<String, SimError> {
    if req.scenario == "all" {
        return write_sample_logs(&req.out_dir);
    }
    let cfg = config_for(req)?;
    let (out, files) = run_to_dir(&cfg, &req.out_dir)?;
    if let Some(path) = &req.trace {
        write_trace(path, &out.trace)?;
    }
    let mut msg = summary_line(&req.scenario, req.mode, &out);
    for o in &out.faults {
        let _ = write!(msg, "\n  {}", crate::fault_table::outcome_line(o));
    }
    for f in files {
        let _ = write!(msg, "\n  {}", f.display());
    }
    Ok(msg)
}

/// Start-time spacing of the bundled rides, s: ride `k` (session `k`) powers up `2 (k - 1)`
/// hours after the first, so the longest (the road cycle, ~1.7 h) does not overlap the next.
pub const SAMPLE_RIDE_SPACING_S: u64 = 2 * 3600;

/// The sample-log set: every scenario in both modes, seed [`SAMPLE_SEED`], into
/// `<dir>/<scenario>-<mode>/`. The road cycle is simulated in full but, to fit the folder's size
/// budget, recorded with [`LONG_RIDE_MB_CONFIG`] and only for its first
/// [`SAMPLE_ROAD_CYCLE_RECORDED_M`] (the rider stops the recording there). Writes
/// `<dir>/SUMMARY.txt` (full-ride and recorded-part totals) too.
pub fn write_sample_logs(dir: &Path) -> Result<String, SimError> {
    let mut summary =
        String::from("# mb-host simulate all: totals of each bundled ride (seed 1)\n");
    let mut session = 0;
    for name in scenario::NAMES {
        for mode in [Mode::Original, Mode::Vc] {
            // One card, one ride after another: its own session, its own start time (the
            // host would merge two rides with the same device, session and start).
            session += 1;
            let sub = dir.join(format!("{name}-{}", mode.name()));
            if sub.exists() {
                fs::remove_dir_all(&sub).map_err(|source| SimError::Write {
                    path: sub.clone(),
                    source,
                })?;
            }
            let s =
                scenario::by_name(name, SAMPLE_SEED).ok_or_else(|| SimError::UnknownScenario {
                    name: name.to_string(),
                })?;
            let mut cfg = SimConfig::new(s, mode, SAMPLE_SEED);
            cfg.session = session;
            cfg.rtc_epoch_s += u64::from(session - 1) * SAMPLE_RIDE_SPACING_S;
            if name == "road-cycle" {
                cfg.set_mb_config(LONG_RIDE_MB_CONFIG)
                    .map_err(|source| SimError::MbConfig {
                        origin: "built-in LONG_RIDE_MB_CONFIG".to_string(),
                        source,
                    })?;
                cfg.recording_stop_at_m = Some(SAMPLE_ROAD_CYCLE_RECORDED_M);
            }
            let (out, _) = run_to_dir(&cfg, &sub)?;
            let _ = writeln!(summary, "{}", summary_line(name, mode, &out));
        }
    }
    let path = dir.join("SUMMARY.txt");
    let write_err = |source| SimError::Write {
        path: path.clone(),
        source,
    };
    let mut f = fs::File::create(&path).map_err(write_err)?;
    f.write_all(summary.as_bytes()).map_err(write_err)?;
    Ok(summary)
}
