//! The report and compare on the bundled sample logs (`sample-logs/`, one folder per ride),
//! checked against other views of the same logs. The lead regenerates these logs when the
//! controller changes, so nothing here is a figure copied from them: both sides are computed.
//!
//! - fuel: the report's fuel of each ride equals the sum of `/engine/injection.fuel_ul` in the
//!   MCAP that `mb-convert` writes for that ride, read back with the `mcap` crate;
//! - distance: the report's distance equals the integral of `/vehicle/velocity.measured_kmh`
//!   over `log_time` in that MCAP, with the report's rule (written out again below, not called):
//!   trapezoids between consecutive velocity messages in log-time order, intervals longer than
//!   `MAX_GAP_S` (1 s) not bridged, zero-length intervals skipped;
//! - compare: the original vs VC road cycles give a positive saving whose size agrees (within
//!   0.1 percentage points) with the marker in docs/simulation.md,
//!   `<!-- sample-logs compare saving_percent: X -->`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use mb_report::analysis::MAX_GAP_S;
use mb_report::compare::{self, Comparison};
use mb_report::report::{self, AnalysisSettings};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn sample_logs() -> PathBuf {
    workspace().join("sample-logs")
}

/// Every ride folder of sample-logs/ (a folder holding logs), sorted.
fn ride_folders() -> Vec<PathBuf> {
    let root = sample_logs();
    let entries = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e} (the bundled sample logs)", root.display()));
    let mut rides: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    rides.sort();
    assert!(!rides.is_empty(), "{}: no ride folders", root.display());
    rides
}

fn name_of(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// What the MCAP of one ride says, computed from its messages.
#[derive(Debug, Default)]
struct McapTotals {
    injections: u64,
    fuel_ul: f64,
    velocity_messages: u64,
    distance_m: f64,
}

fn mcap_totals(path: &Path) -> McapTotals {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let stream = mcap::MessageStream::new(&bytes)
        .unwrap_or_else(|e| panic!("{}: not a readable MCAP: {e}", path.display()));
    let mut totals = McapTotals::default();
    // (log_time ns, measured km/h), sorted below (the converter writes log-time order; a
    // stable sort keeps this independent of that).
    let mut velocity: Vec<(u64, f64)> = Vec::new();
    for (i, m) in stream.enumerate() {
        let m = m.unwrap_or_else(|e| panic!("{}: message {i}: {e}", path.display()));
        let field = |name: &str| -> Option<f64> {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap_or_else(|e| {
                panic!(
                    "{}: {} message at log_time {}: not JSON: {e}",
                    path.display(),
                    m.channel.topic,
                    m.log_time
                )
            });
            v.get(name).and_then(serde_json::Value::as_f64)
        };
        match m.channel.topic.as_str() {
            "/engine/injection" => {
                totals.injections += 1;
                totals.fuel_ul += field("fuel_ul").unwrap_or_else(|| {
                    panic!(
                        "{}: /engine/injection at log_time {} has no numeric fuel_ul",
                        path.display(),
                        m.log_time
                    )
                });
            }
            "/vehicle/velocity" => {
                let v = field("measured_kmh").unwrap_or_else(|| {
                    panic!(
                        "{}: /vehicle/velocity at log_time {} has no numeric measured_kmh",
                        path.display(),
                        m.log_time
                    )
                });
                velocity.push((m.log_time, v));
            }
            _ => {}
        }
    }
    velocity.sort_by_key(|p| p.0);
    totals.velocity_messages = velocity.len() as u64;
    for w in velocity.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        let dt = (t1 - t0) as f64 / 1e9;
        if dt > 0.0 && dt <= MAX_GAP_S {
            totals.distance_m += (v0 + v1) / 2.0 / 3.6 * dt;
        }
    }
    totals
}

fn close(a: f64, b: f64, relative: f64) -> bool {
    (a - b).abs() <= relative * a.abs().max(b.abs()).max(1e-12)
}

/// (a) fuel and (b) distance of every sample ride against its converted MCAP. The rides are
/// checked on two threads (the machine's cores); every mismatch is collected and reported.
#[test]
fn every_sample_ride_fuel_and_distance_equal_the_converted_mcap() {
    let rides = ride_folders();
    let dir = tempfile::tempdir().unwrap();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::<String>::new());
    let check = |ride: &Path| -> Vec<String> {
        let name = name_of(ride);
        let mut bad = Vec::new();
        let out = dir.path().join(format!("{name}.mcap"));
        let options = mb_convert::ConvertOptions {
            progress: false,
            compression_threads: Some(0),
            ..mb_convert::ConvertOptions::new(&out)
        };
        let summary = mb_convert::convert(&[ride], &options, &mut |_| {})
            .unwrap_or_else(|e| panic!("{name}: convert: {e}"));
        if summary.data_loss() {
            bad.push(format!(
                "{name}: conversion lost data: {:?}",
                summary.issues
            ));
        }
        let mcap = mcap_totals(&out);

        let analyzed = report::analyze_inputs(&[ride.to_path_buf()], &AnalysisSettings::default())
            .unwrap_or_else(|e| panic!("{name}: report: {e:#}"));
        let built = report::build_report(&analyzed);
        if built.rides.len() != 1 {
            bad.push(format!(
                "{name}: {} rides (sessions) in one sample folder, expected 1",
                built.rides.len()
            ));
            return bad;
        }
        let r = &built.rides[0];

        // (a) fuel.
        if mcap.injections == 0 {
            bad.push(format!(
                "{name}: the MCAP has no /engine/injection messages"
            ));
        }
        if r.injections != mcap.injections {
            bad.push(format!(
                "{name}: report counts {} injections, the MCAP {}",
                r.injections, mcap.injections
            ));
        }
        let mcap_ml = mcap.fuel_ul / 1000.0;
        match r.fuel_ml {
            Some(ml) if close(ml, mcap_ml, 1e-9) => {}
            other => bad.push(format!(
                "{name}: report fuel {other:?} ml, sum of /engine/injection.fuel_ul {mcap_ml} ml"
            )),
        }

        // (b) distance.
        if mcap.velocity_messages < 2 || mcap.distance_m <= 0.0 {
            bad.push(format!(
                "{name}: MCAP velocity: {} messages, {} m",
                mcap.velocity_messages, mcap.distance_m
            ));
        }
        let mcap_km = mcap.distance_m / 1000.0;
        match r.distance_km {
            Some(km) if close(km, mcap_km, 1e-6) => {}
            other => bad.push(format!(
                "{name}: report distance {other:?} km, integral of /vehicle/velocity.measured_kmh {mcap_km} km"
            )),
        }
        eprintln!(
            "{name}: fuel {:.3} ml (MCAP {mcap_ml:.3}), distance {:.4} km (MCAP {mcap_km:.4}), {} injections",
            r.fuel_ml.unwrap_or(f64::NAN),
            r.distance_km.unwrap_or(f64::NAN),
            mcap.injections
        );
        let _ = std::fs::remove_file(&out);
        bad
    };
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(ride) = rides.get(i) else { break };
                let bad = check(ride);
                failures.lock().unwrap().extend(bad);
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The original and VC road cycles, analysed once for the compare tests.
fn road_cycle_comparison() -> &'static Comparison {
    static CELL: OnceLock<Comparison> = OnceLock::new();
    CELL.get_or_init(|| {
        let analyze = |folder: &str| {
            let p = sample_logs().join(folder);
            report::analyze_inputs(std::slice::from_ref(&p), &AnalysisSettings::default())
                .unwrap_or_else(|e| panic!("{}: {e:#}", p.display()))
        };
        let original = analyze("road-cycle-original");
        let vc = analyze("road-cycle-vc");
        compare::compare(&original, &vc)
    })
}

#[test]
fn road_cycle_compare_saves_fuel() {
    let c = road_cycle_comparison();
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    assert_eq!((c.original.n, c.vc.n), (1, 1));
    let saving = c.saving_percent.expect("saving_percent");
    assert!(saving > 0.0, "VC saves {saving} % on the road cycle");
    assert!(c.co2_saved_g_per_100km.is_some_and(|g| g > 0.0));
}

/// The marker's text before the number.
const MARKER: &str = "<!-- sample-logs compare saving_percent:";

/// The number of the single `<!-- sample-logs compare saving_percent: X -->` line of `text`.
fn parse_marker(text: &str) -> Result<f64, String> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(MARKER))
        .collect();
    let (i, line) = match lines[..] {
        [one] => one,
        [] => return Err(format!("no line with `{MARKER} X -->`")),
        _ => {
            let at: Vec<String> = lines.iter().map(|(i, _)| (i + 1).to_string()).collect();
            return Err(format!("marker on several lines ({})", at.join(", ")));
        }
    };
    let rest = &line[line.find(MARKER).unwrap_or(0) + MARKER.len()..];
    let value = rest
        .split("-->")
        .next()
        .filter(|_| rest.contains("-->"))
        .map(str::trim)
        .ok_or_else(|| format!("line {}: marker not closed with `-->`", i + 1))?;
    value
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("line {}: `{value}` is not a number", i + 1))
}

#[test]
fn marker_parser() {
    let doc = "# x\n\n<!-- sample-logs compare saving_percent: 19.1 -->\nmore\n";
    assert_eq!(parse_marker(doc), Ok(19.1));
    assert_eq!(
        parse_marker("a <!-- sample-logs compare saving_percent:-3.25--> b"),
        Ok(-3.25)
    );
    assert!(parse_marker("no marker").unwrap_err().contains("no line"));
    let two = format!("{MARKER} 1 -->\n{MARKER} 2 -->\n");
    assert!(parse_marker(&two)
        .unwrap_err()
        .contains("several lines (1, 2)"));
    assert!(parse_marker(&format!("{MARKER} 19.1"))
        .unwrap_err()
        .contains("not closed"));
    assert!(parse_marker(&format!("{MARKER} about 19 -->"))
        .unwrap_err()
        .contains("not a number"));
}

/// (c) The saving's size is what the simulator's documentation states for the sample logs.
#[test]
fn road_cycle_compare_saving_matches_docs_simulation_md() {
    let path = workspace().join("docs/simulation.md");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let stated = parse_marker(&text).unwrap_or_else(|e| {
        panic!(
            "docs/simulation.md: {e}. The simulator's documentation must state the saving of \
             `mb-host compare --original sample-logs/road-cycle-original --vc \
             sample-logs/road-cycle-vc` (the recorded 25.2 km, not the full ride) as one line \
             `{MARKER} <percent> -->`, e.g. `{MARKER} 19.1 -->`"
        )
    });
    assert!(
        stated > 0.0,
        "docs/simulation.md states saving_percent {stated}"
    );
    let saving = road_cycle_comparison()
        .saving_percent
        .expect("saving_percent");
    assert!(saving > 0.0, "compare saving {saving} %");
    assert!(
        (saving - stated).abs() <= 0.1,
        "compare on sample-logs/road-cycle-{{original,vc}} saves {saving:.3} %, docs/simulation.md \
         (`{MARKER} {stated} -->`) states {stated} %: more than 0.1 percentage points apart"
    );
}

/// `text` with every number that directly precedes `unit` (e.g. ` deg BTDC`), as written.
fn numbers_before<'a>(text: &'a str, unit: &str) -> Vec<&'a str> {
    let mut found = Vec::new();
    let mut rest = 0;
    while let Some(i) = text[rest..].find(unit) {
        let end = rest + i;
        let start = text[..end]
            .rfind(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+'))
            .map_or(0, |j| j + 1);
        found.push(&text[start..end]);
        rest = end + unit.len();
    }
    found
}

/// What the user reads: ignition timing as the paper writes it (`13.6 deg ATDC`, never
/// `-13.6 deg BTDC`), no `-0.0`, and the rear/TSS line naming the distance it compares over.
#[test]
fn printed_report_and_compare_read_unambiguously() {
    let folders: Vec<PathBuf> = ["s1-original", "s1-vc", "step-test-original", "step-test-vc"]
        .iter()
        .map(|f| sample_logs().join(f))
        .collect();
    let rides = report::analyze_inputs(&folders, &AnalysisSettings::default())
        .unwrap_or_else(|e| panic!("{e:#}"));
    let built = report::build_report(&rides);
    let report_text = report::render_text(&built);
    let compare_text = compare::render_text(road_cycle_comparison());
    for (what, text) in [("report", &report_text), ("compare", &compare_text)] {
        for unit in [" deg BTDC", " deg ATDC", " deg at TDC"] {
            let numbers = numbers_before(text, unit);
            for n in &numbers {
                assert!(
                    !n.starts_with('-') && !n.starts_with('+') && n.parse::<f64>().is_ok(),
                    "{what}: `{n}{unit}` (a signed or malformed angle) in\n{text}"
                );
            }
        }
        let angles = [" deg BTDC", " deg ATDC", " deg at TDC"]
            .iter()
            .map(|u| numbers_before(text, u).len())
            .sum::<usize>();
        assert!(angles >= 2, "{what}: no ignition timing printed in\n{text}");
        assert!(!text.contains("-0.0"), "{what}: `-0.0` printed in\n{text}");
    }
    assert!(
        numbers_before(&compare_text, " deg ATDC").len() == 1,
        "compare: the original road cycle's ignition is retarded (after TDC) at the limit:\n{compare_text}"
    );
    for r in &built.rides {
        let front = r
            .rear_covered_front_distance_km
            .unwrap_or_else(|| panic!("{}: the sample logs record the rear (TSS) speed", r.file));
        let line = report_text
            .lines()
            .find(|l| l.contains(&format!("vs front {front:.3} km over the part")))
            .unwrap_or_else(|| {
                panic!(
                    "{}: no line names the {front:.3} km over which rear/TSS and front are compared:\n{report_text}",
                    r.file
                )
            });
        assert!(line.trim_start().starts_with("rear/TSS"), "{line}");
        assert!(line.contains("where the rear speed was valid"), "{line}");
    }
}
