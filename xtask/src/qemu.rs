//! `cargo xtask qemu`: the firmware logic on the Cortex-M4F instruction set under QEMU.
//!
//! 1. Cross-builds `xtask/qemu-tests` for `thumbv7em-none-eabihf` (profile `firmware`, the same
//!    toolchain choice as `cargo xtask cross`) and runs it on QEMU's `mps2-an386` with
//!    `-icount shift=0` (deterministic: one instruction = 1 ns of virtual time) and a timeout.
//! 2. Runs the same crate on the host.
//! 3. Fails if any target test failed (naming it), if the target's reference run differs from
//!    the host's in any output bit (naming the first differing step), or if a cost is over its
//!    budget; prints instructions per control period and per logged record, and the control
//!    task's stack, against their budgets.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::boards::Board;
use crate::cross::{self, Recipe};

/// The test image, built like a board (4 MiB code and RAM on mps2-an386).
const IMAGE: Board = Board {
    name: "qemu-tests",
    package: "qemu-tests",
    chip: "QEMU mps2-an386",
    flash_bytes: 4 * 1024 * 1024,
    ram_bytes: 4 * 1024 * 1024,
};

/// Both MCUs run at 170 MHz; the control loop runs every 20 ms.
pub const CPU_HZ: u64 = 170_000_000;
pub const CONTROL_PERIOD_MS: u64 = 20;
/// Cycles available per control period: 170 MHz x 20 ms.
pub const CONTROL_BUDGET_CYCLES: u64 = CPU_HZ * CONTROL_PERIOD_MS / 1000;
/// The main ECU's RAM (STM32G431KB).
pub const G431_RAM_BYTES: u64 = 32 * 1024;

pub const DEFAULT_TIMEOUT_S: u64 = 600;

pub struct Options {
    pub recipe: Option<Recipe>,
    pub timeout: Duration,
}

pub fn parse_options(args: &[String]) -> Result<Options, String> {
    let mut options = Options {
        recipe: None,
        timeout: Duration::from_secs(DEFAULT_TIMEOUT_S),
    };
    let mut iter = args.iter();
    while let Some(arg) = iter.next() {
        let mut value = |name: &str| iter.next().ok_or_else(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--recipe" => {
                let v = value("--recipe")?;
                options.recipe = Recipe::parse(v)
                    .ok_or_else(|| format!("unknown recipe `{v}` (auto, rustup, debian)"))?;
            }
            "--timeout" => {
                let v = value("--timeout")?;
                let secs: u64 = v
                    .parse()
                    .map_err(|_| format!("--timeout takes seconds, not `{v}`"))?;
                options.timeout = Duration::from_secs(secs.max(1));
            }
            other => return Err(format!("unknown option `{other}`")),
        }
    }
    Ok(options)
}

/// `key=value` fields of a protocol line after its first `skip` words.
pub fn fields(line: &str, skip: usize) -> BTreeMap<&str, &str> {
    line.split_whitespace()
        .skip(skip)
        .filter_map(|w| w.split_once('='))
        .collect()
}

fn num(f: &BTreeMap<&str, &str>, key: &str, line: &str) -> Result<u64, String> {
    f.get(key)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("no number `{key}` in `{line}`"))
}

/// What one run of the test binary printed.
#[derive(Debug, Default)]
pub struct RunOutput {
    pub passed: Vec<String>,
    /// The failing test and the failure message, if one failed.
    pub failed: Option<(String, String)>,
    pub equivalence: Option<String>,
    /// `trace` lines, without the keyword and step number, by step.
    pub trace: Vec<String>,
    pub costs: BTreeMap<String, Cost>,
    pub loads: BTreeMap<String, Load>,
    pub stack: Option<Stack>,
    pub result_line: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cost {
    pub calls: u64,
    pub total: u64,
    pub mean: u64,
    pub max: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Load {
    pub seconds: u64,
    pub records: u64,
    pub blocks: u64,
    pub dropped: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stack {
    pub used: u64,
    pub painted: u64,
    pub mecu_state: u64,
}

pub fn parse_output(text: &str) -> Result<RunOutput, String> {
    let mut out = RunOutput::default();
    let mut pending_fail: Option<String> = None;
    // A panic message runs over several lines, up to `failed test:`.
    let mut in_failure = false;
    for line in text.lines() {
        if in_failure && !line.starts_with("failed test: ") {
            let why = match out.failed.as_mut() {
                Some((_, why)) => why,
                None => pending_fail.get_or_insert_with(String::new),
            };
            why.push(' ');
            why.push_str(line.trim());
            continue;
        }
        in_failure = false;
        if let Some(rest) = line.strip_prefix("test ") {
            if let Some(name) = rest.strip_suffix(" ... ok") {
                out.passed.push(name.to_string());
            } else if let Some((name, why)) = rest.split_once(" ... FAILED: ") {
                out.failed = Some((name.to_string(), why.to_string()));
                in_failure = true;
            }
        } else if let Some(why) = line.strip_prefix("FAILED: ") {
            pending_fail = Some(why.to_string());
            in_failure = true;
        } else if let Some(name) = line.strip_prefix("failed test: ") {
            let why = out
                .failed
                .take()
                .map(|(_, w)| w)
                .or(pending_fail.take())
                .unwrap_or_default();
            out.failed = Some((name.to_string(), why));
        } else if line.starts_with("equivalence ") {
            out.equivalence = Some(line.to_string());
        } else if let Some(rest) = line.strip_prefix("trace ") {
            let (step, values) = rest
                .split_once(' ')
                .ok_or_else(|| format!("bad trace line `{line}`"))?;
            let step: usize = step
                .parse()
                .map_err(|_| format!("bad trace step in `{line}`"))?;
            if step != out.trace.len() {
                return Err(format!(
                    "trace step {step} out of order (expected {})",
                    out.trace.len()
                ));
            }
            out.trace.push(values.to_string());
        } else if line.starts_with("cost ") {
            let name = line.split_whitespace().nth(1).unwrap_or_default();
            let f = fields(line, 2);
            out.costs.insert(
                name.to_string(),
                Cost {
                    calls: num(&f, "calls", line)?,
                    total: num(&f, "total", line)?,
                    mean: num(&f, "mean", line)?,
                    max: num(&f, "max", line)?,
                },
            );
        } else if line.starts_with("load ") {
            let name = line.split_whitespace().nth(1).unwrap_or_default();
            let f = fields(line, 2);
            out.loads.insert(
                name.to_string(),
                Load {
                    seconds: num(&f, "seconds", line)?,
                    records: num(&f, "records", line)?,
                    blocks: num(&f, "blocks", line)?,
                    dropped: num(&f, "dropped", line)?,
                },
            );
        } else if line.starts_with("stack control ") {
            let f = fields(line, 2);
            out.stack = Some(Stack {
                used: num(&f, "used", line)?,
                painted: num(&f, "painted", line)?,
                mecu_state: num(&f, "mecu_state", line)?,
            });
        } else if line.starts_with("result: ") {
            out.result_line = Some(line.to_string());
        }
    }
    Ok(out)
}

/// Describe one trace line's values (f32 bit patterns shown as numbers too).
fn describe_trace(values: &str) -> String {
    let f = fields(values, 0);
    let float = |key: &str| {
        f.get(key)
            .and_then(|v| u32::from_str_radix(v, 16).ok())
            .map(|bits| format!("{} ({:?})", f.get(key).unwrap_or(&""), f32::from_bits(bits)))
            .unwrap_or_default()
    };
    format!(
        "t_ms={} throttle={} tss_hz={} class={} relay={} frames={}",
        f.get("t_ms").unwrap_or(&"?"),
        float("throttle"),
        float("tss_hz"),
        f.get("class").unwrap_or(&"?"),
        f.get("relay").unwrap_or(&"?"),
        f.get("frames").unwrap_or(&"?"),
    )
}

/// The equivalence verdict: identical summary and traces, or the first difference.
pub fn compare(host: &RunOutput, target: &RunOutput) -> Result<usize, String> {
    let (Some(h), Some(t)) = (&host.equivalence, &target.equivalence) else {
        return Err("a run printed no equivalence line".into());
    };
    if host.trace.is_empty() {
        return Err("the host printed no trace".into());
    }
    if let Some(step) = (0..host.trace.len().max(target.trace.len()))
        .find(|&i| host.trace.get(i) != target.trace.get(i))
    {
        let show = |o: &RunOutput| {
            o.trace
                .get(step)
                .map_or("(no such step)".to_string(), |v| describe_trace(v))
        };
        return Err(format!(
            "host and target differ first at control step {step}:\n  host:   {}\n  target: {}",
            show(host),
            show(target)
        ));
    }
    if h != t {
        return Err(format!(
            "equivalence summaries differ:\n  host:   {h}\n  target: {t}"
        ));
    }
    Ok(host.trace.len())
}

/// One row of the cost report.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetRow {
    pub what: String,
    pub measured: String,
    pub budget: String,
    pub share_percent: f64,
}

/// Cost and stack against their budgets (instructions counted against cycles: an
/// instruction takes at least one cycle, so the share is a lower bound; see the README).
pub fn budget_rows(target: &RunOutput) -> Result<Vec<BudgetRow>, String> {
    let cost = |name: &str| {
        target
            .costs
            .get(name)
            .copied()
            .ok_or_else(|| format!("the target printed no `cost {name}` line"))
    };
    let load = |name: &str| {
        target
            .loads
            .get(name)
            .copied()
            .ok_or_else(|| format!("the target printed no `load {name}` line"))
    };
    let mut rows = Vec::new();
    let period = cost("control.period")?;
    let step = cost("control.step")?;
    let budget = CONTROL_BUDGET_CYCLES as f64;
    rows.push(BudgetRow {
        what: "vc-ecu control period, worst (frames+edges+step)".into(),
        measured: format!("{} insns", period.max),
        budget: format!("{CONTROL_BUDGET_CYCLES} cycles (170 MHz x 20 ms)"),
        share_percent: 100.0 * period.max as f64 / budget,
    });
    rows.push(BudgetRow {
        what: "vc-ecu control period, mean".into(),
        measured: format!("{} insns", period.mean),
        budget: format!("{CONTROL_BUDGET_CYCLES} cycles"),
        share_percent: 100.0 * period.mean as f64 / budget,
    });
    rows.push(BudgetRow {
        what: "vc-ecu Mecu::step, worst".into(),
        measured: format!("{} insns", step.max),
        budget: format!("{CONTROL_BUDGET_CYCLES} cycles"),
        share_percent: 100.0 * step.max as f64 / budget,
    });
    for (name, what) in [
        ("log.blockwriter_push", "mb-log BlockWriter::push"),
        (
            "log.acquisition",
            "mb-firmware Acquisition -> Recorder -> queue",
        ),
    ] {
        let l = load(name)?;
        let c = cost(name)?;
        if l.records == 0 || l.seconds == 0 {
            return Err(format!("`load {name}` logged no records"));
        }
        let per_record = c.total as f64 / l.records as f64;
        let rate = l.records as f64 / l.seconds as f64;
        rows.push(BudgetRow {
            what: format!("{what}, per record at {rate:.0} records/s"),
            measured: format!("{per_record:.0} insns ({:.2} M/s)", per_record * rate / 1e6),
            budget: format!("{:.0} cycles/record (170 MHz / rate)", CPU_HZ as f64 / rate),
            share_percent: 100.0 * per_record * rate / CPU_HZ as f64,
        });
    }
    let stack = target
        .stack
        .ok_or("the target printed no `stack control` line")?;
    rows.push(BudgetRow {
        what: format!(
            "vc-ecu control task stack (incl. {} B of Mecu)",
            stack.mecu_state
        ),
        measured: format!("{} bytes", stack.used),
        budget: format!("{G431_RAM_BYTES} bytes RAM (STM32G431KB)"),
        share_percent: 100.0 * stack.used as f64 / G431_RAM_BYTES as f64,
    });
    Ok(rows)
}

fn print_rows(rows: &[BudgetRow]) {
    println!();
    println!(
        "=== cost on the Cortex-M4F (QEMU -icount shift=0: 1 instruction = 1 ns of virtual time)"
    );
    for r in rows {
        println!(
            "  {:<58} {:>24} {:>6.2} % of {}",
            r.what, r.measured, r.share_percent, r.budget
        );
    }
}

/// Run `cmd`, echo its stdout lines (but not `trace` lines) and return the whole of it; kill
/// it after `timeout`.
fn run_with_output(
    mut cmd: Command,
    what: &str,
    timeout: Duration,
) -> Result<(bool, String), String> {
    cmd.stdout(Stdio::piped()).stdin(Stdio::null());
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("cannot run {what} ({:?}): {e}", cmd.get_program()))?;
    let stdout = child.stdout.take().ok_or("no stdout pipe")?;
    let (tx, rx) = mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let started = Instant::now();
    let mut text = String::new();
    let mut traces = 0usize;
    let mut echo = |line: String, text: &mut String| {
        if line.starts_with("trace ") {
            traces += 1;
        } else {
            println!("  [{what}] {line}");
        }
        text.push_str(&line);
        text.push('\n');
    };
    loop {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(line) => echo(line, &mut text),
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if started.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            let _ = reader.join();
            let last = text
                .lines()
                .rev()
                .find(|l| l.starts_with("test "))
                .unwrap_or("(no test started)");
            return Err(format!(
                "{what} timed out after {} s; last test line: {last}",
                timeout.as_secs()
            ));
        }
    }
    let _ = reader.join();
    let status = child
        .wait()
        .map_err(|e| format!("waiting for {what}: {e}"))?;
    println!("  [{what}] ({traces} trace lines)");
    Ok((status.success(), text))
}

fn qemu_command(elf: &Path) -> Command {
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic"])
        .args(["-semihosting-config", "enable=on,target=native"])
        // Deterministic virtual time: 2^0 ns per instruction, no sleeping on idle.
        .args(["-icount", "shift=0,sleep=off"])
        .args(["-monitor", "none", "-serial", "none"])
        .arg("-kernel")
        .arg(elf);
    cmd
}

/// Verdict on one run: all tests passed, or the failing test named.
fn check_tests(run: &RunOutput, what: &str, exit_ok: bool) -> Result<(), String> {
    if let Some((name, why)) = &run.failed {
        return Err(format!("{what}: test {name} FAILED: {why}"));
    }
    if !exit_ok {
        return Err(format!("{what} exited with a failure status"));
    }
    if run.passed.is_empty() || run.result_line.is_none() {
        return Err(format!("{what} ran no test or did not finish"));
    }
    Ok(())
}

pub fn run(workspace: &Path, args: &[String]) -> Result<(), String> {
    let options = parse_options(args)?;
    let recipe = cross::choose_recipe(options.recipe)?;

    let report = cross::build(workspace, &IMAGE, recipe)?;
    cross::print_reports(std::slice::from_ref(&report));
    let elf = cross::elf_path(workspace, &IMAGE);

    if Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .status()
        .is_err()
    {
        return Err(
            "qemu-system-arm not found: apt-get install -y --no-install-recommends \
                    qemu-system-arm"
                .into(),
        );
    }
    println!("\n=== target: {}", elf.display());
    let (target_ok, target_text) = run_with_output(qemu_command(&elf), "qemu", options.timeout)?;
    let target = parse_output(&target_text)?;
    check_tests(&target, "target (QEMU)", target_ok)?;

    println!("\n=== host");
    let mut host_cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    host_cmd
        .current_dir(workspace)
        .args(["run", "--quiet", "--package", "qemu-tests"]);
    let (host_ok, host_text) = run_with_output(host_cmd, "host", options.timeout)?;
    let host = parse_output(&host_text)?;
    check_tests(&host, "host", host_ok)?;

    let steps = compare(&host, &target)?;
    println!(
        "\n=== equivalence: {steps} control steps bit-identical on host and Cortex-M4F \
         (throttle, TSS frequency, fail-safe class, relay, every frame); {}",
        target.equivalence.as_deref().unwrap_or_default()
    );

    let rows = budget_rows(&target)?;
    print_rows(&rows);
    let over: Vec<_> = rows
        .iter()
        .filter(|r| r.share_percent > 100.0)
        .map(|r| r.what.clone())
        .collect();
    if let Some(l) = target.loads.values().find(|l| l.dropped > 0) {
        return Err(format!("the full-load run dropped {} records", l.dropped));
    }
    if !over.is_empty() {
        return Err(format!("over budget: {}", over.join("; ")));
    }
    println!(
        "\nqemu: {} passed, 0 failed",
        target.passed.len() + 1 // the equivalence check
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TARGET: &str = "\
qemu-tests on thumbv7em-none-eabihf
test target::meter ... ok
test vc_ecu::a ... ok
equivalence steps=2 digest=8dfa3328 max_speed_centi_kmh=4512 class3_steps=97
trace 0 t_ms=0 throttle=00000000 tss_hz=00000000 class=0 relay=0 frames=11111111
trace 1 t_ms=20 throttle=42c80000 tss_hz=45000000 class=0 relay=0 frames=22222222
cost control.step calls=2 total=60000 mean=30000 max=31000
cost control.period calls=2 total=100000 mean=50000 max=63080
stack control used=2040 painted=65536 mecu_state=1504 ram_budget=32768
load log.blockwriter_push seconds=2 records=22446 blocks=572 dropped=0
cost log.blockwriter_push calls=22446 total=7769760 mean=346 max=6720
load log.acquisition seconds=2 records=22434 blocks=571 dropped=0
cost log.acquisition calls=36072 total=24132880 mean=669 max=25880
result: 2 passed, 0 failed
";

    #[test]
    fn parses_the_protocol() {
        let out = parse_output(TARGET).unwrap();
        assert_eq!(out.passed, ["target::meter", "vc_ecu::a"]);
        assert!(out.failed.is_none());
        assert_eq!(out.trace.len(), 2);
        assert_eq!(out.costs["control.period"].max, 63_080);
        assert_eq!(out.loads["log.acquisition"].records, 22_434);
        assert_eq!(out.stack.unwrap().used, 2040);
    }

    #[test]
    fn a_failed_target_test_is_named() {
        let text = "test vc_ecu::a ... ok\ntest vc_ecu::b ... FAILED: panicked at x.rs:3:5:\n\
                    assertion failed: v > 1\nfailed test: vc_ecu::b\nresult: 1 passed, 1 failed\n";
        let out = parse_output(text).unwrap();
        let err = check_tests(&out, "target", false).unwrap_err();
        assert!(err.contains("vc_ecu::b"), "{err}");
        assert!(err.contains("x.rs:3:5"), "{err}");
        assert!(err.contains("assertion failed: v > 1"), "{err}");
        // A run that printed nothing is not a pass either.
        let empty = parse_output("").unwrap();
        assert!(check_tests(&empty, "target", true).is_err());
    }

    #[test]
    fn equal_traces_pass_and_the_first_difference_is_reported() {
        let host = parse_output(TARGET).unwrap();
        let target = parse_output(TARGET).unwrap();
        assert_eq!(compare(&host, &target), Ok(2));
        let changed = TARGET.replace("throttle=42c80000", "throttle=42c80001");
        let target = parse_output(&changed).unwrap();
        let err = compare(&host, &target).unwrap_err();
        assert!(err.contains("control step 1"), "{err}");
        assert!(err.contains("100.0"), "host value shown as a float: {err}");
        // A missing step counts as a difference too.
        let short = TARGET.replace(
            "trace 1 t_ms=20 throttle=42c80000 tss_hz=45000000 class=0 relay=0 frames=22222222\n",
            "",
        );
        let err = compare(&host, &parse_output(&short).unwrap()).unwrap_err();
        assert!(err.contains("control step 1"), "{err}");
    }

    #[test]
    fn budget_shares() {
        let rows = budget_rows(&parse_output(TARGET).unwrap()).unwrap();
        assert_eq!(CONTROL_BUDGET_CYCLES, 3_400_000);
        let worst = &rows[0];
        assert!((worst.share_percent - 100.0 * 63_080.0 / 3_400_000.0).abs() < 1e-9);
        let stack = rows.last().unwrap();
        assert!((stack.share_percent - 100.0 * 2040.0 / 32768.0).abs() < 1e-9);
        // Logger: 24 132 880 insns for 22 434 records in 2 s = 1076 per record.
        let acquisition = &rows[4];
        let expected = 100.0 * 24_132_880.0 / 2.0 / 170e6;
        assert!(
            (acquisition.share_percent - expected).abs() < 1e-9,
            "{acquisition:?}"
        );
    }

    #[test]
    fn options() {
        let o = parse_options(&["--timeout".into(), "30".into()]).unwrap();
        assert_eq!(o.timeout, Duration::from_secs(30));
        assert!(parse_options(&["--recipe".into(), "gcc".into()]).is_err());
        assert!(parse_options(&["--fast".into()]).is_err());
    }
}
