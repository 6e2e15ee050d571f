//! `cargo xtask demo`: the README's main job on the bundled sample logs. It builds `mb-host`
//! (release, with cargo's progress shown: the first build takes minutes), then runs the same
//! `mb-host` commands a user would (convert, report, compare), each printed first as a line to
//! paste into a shell at the workspace root, so it doubles as an end-to-end smoke test of the
//! release binary. It ends with the elapsed time.

use std::borrow::Cow;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The rides `mb-host simulate all` bundles in `sample-logs/`, one folder each.
fn sample_rides(sample_logs: &Path) -> Result<Vec<String>, String> {
    let entries = std::fs::read_dir(sample_logs).map_err(|e| {
        format!(
            "{}: {e} (regenerate with `mb-host simulate all -o sample-logs`)",
            sample_logs.display()
        )
    })?;
    let mut rides: Vec<String> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    rides.sort();
    if rides.is_empty() {
        return Err(format!("{}: no ride folders", sample_logs.display()));
    }
    Ok(rides)
}

/// `word` as one shell word: unchanged when it has no special characters, else single-quoted.
fn shell_word(word: &str) -> Cow<'_, str> {
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        Cow::Borrowed(word)
    } else {
        Cow::Owned(format!("'{}'", word.replace('\'', r"'\''")))
    }
}

/// The command as a line to paste into a shell at the workspace root.
fn shell_line(program: &Path, args: &[OsString]) -> String {
    std::iter::once(program.as_os_str())
        .chain(args.iter().map(OsString::as_os_str))
        .map(|a| shell_word(&a.to_string_lossy()).into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}

/// `path` relative to the workspace when it is inside it (the commands run there).
fn shown(workspace: &Path, path: &Path) -> PathBuf {
    path.strip_prefix(workspace).unwrap_or(path).to_path_buf()
}

/// `cargo build --release -p mb-host` with cargo's own progress output; returns the binary.
fn build_mb_host(workspace: &Path) -> Result<PathBuf, String> {
    let args: Vec<OsString> = ["build", "--release", "-p", "mb-host"]
        .map(OsString::from)
        .into();
    let line = shell_line(Path::new("cargo"), &args);
    println!("$ {line}    # the first build takes several minutes (polars)");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(workspace)
        .args(&args)
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err(format!("`{line}` failed ({status})"));
    }
    let exe = crate::cross::target_dir(workspace)
        .join("release")
        .join(format!("mb-host{}", std::env::consts::EXE_SUFFIX));
    if exe.is_file() {
        Ok(shown(workspace, &exe))
    } else {
        Err(format!("{}: not built", exe.display()))
    }
}

/// Runs the release `mb-host` with ARGS in the workspace, echoed first so a reader can repeat it.
fn mb_host(workspace: &Path, exe: &Path, args: &[OsString]) -> Result<(), String> {
    let line = shell_line(exe, args);
    println!("\n$ {line}");
    let status = Command::new(workspace.join(exe))
        .current_dir(workspace)
        .args(args)
        .status()
        .map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("`{line}` failed ({status})"))
    }
}

/// `1 min 05 s`, `12.3 s`.
fn duration_text(d: Duration) -> String {
    let secs = d.as_secs_f64();
    if secs < 60.0 {
        format!("{secs:.1} s")
    } else {
        let whole = d.as_secs();
        format!("{} min {:02} s", whole / 60, whole % 60)
    }
}

pub fn run(workspace: &Path, args: &[String]) -> Result<(), String> {
    if let Some(extra) = args.first() {
        return Err(format!("demo takes no options (got `{extra}`)"));
    }
    let started = Instant::now();
    let rides = sample_rides(&workspace.join("sample-logs"))?;
    // Relative paths: the printed commands are the ones run, from the workspace root.
    let sample_logs = Path::new("sample-logs");
    let out = Path::new("target").join("demo");
    let out_abs = workspace.join(&out);
    std::fs::create_dir_all(&out_abs).map_err(|e| format!("{}: {e}", out_abs.display()))?;

    let exe = build_mb_host(workspace)?;
    let built = started.elapsed();
    println!(
        "built in {}; the commands below run in {}",
        duration_text(built),
        workspace.display()
    );
    for ride in &rides {
        mb_host(
            workspace,
            &exe,
            &[
                "convert".into(),
                sample_logs.join(ride).into(),
                "-o".into(),
                out.join(format!("{ride}.mcap")).into(),
            ],
        )?;
    }
    for ride in &rides {
        mb_host(
            workspace,
            &exe,
            &["report".into(), sample_logs.join(ride).into()],
        )?;
    }
    mb_host(
        workspace,
        &exe,
        &[
            "compare".into(),
            "--original".into(),
            sample_logs.join("road-cycle-original").into(),
            "--vc".into(),
            sample_logs.join("road-cycle-vc").into(),
            "--out".into(),
            out.join("report").into(),
        ],
    )?;
    println!(
        "\nMCAP files (open in Foxglove with mb-host/foxglove-layout.json), tables and plots: {}",
        out_abs.display()
    );
    let total = started.elapsed();
    println!(
        "demo done in {} (build {}, mb-host commands {})",
        duration_text(total),
        duration_text(built),
        duration_text(total.saturating_sub(built))
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_print_as_shell_lines() {
        let args: Vec<OsString> = ["convert", "sample-logs/s1 vc", "-o", "it's.mcap"]
            .map(OsString::from)
            .into();
        assert_eq!(
            shell_line(Path::new("target/release/mb-host"), &args),
            r"target/release/mb-host convert 'sample-logs/s1 vc' -o 'it'\''s.mcap'"
        );
        assert_eq!(shell_word(""), "''");
    }

    #[test]
    fn durations_read_naturally() {
        assert_eq!(duration_text(Duration::from_millis(12_340)), "12.3 s");
        assert_eq!(duration_text(Duration::from_secs(125)), "2 min 05 s");
    }
}
