//! `cargo xtask`: developer and CI tasks that need more than one cargo command.
//!
//! - `cargo xtask cross [--board vc-ecu|mb-firmware|hmi|all] [--recipe auto|rustup|debian]`
//!   cross-builds the board binaries (`firmware` profile, `thumbv7em-none-eabihf`), prints flash
//!   and RAM use and fails if either release image has less than 25 % headroom; it also builds
//!   each board's `defmt` image (the one `flash` runs) and prints its size.
//! - `cargo xtask clippy [--board ...]` lints the board code on the firmware target, with and
//!   without the `defmt` feature.
//! - `cargo xtask flash --board vc-ecu|mb-firmware|hmi [--recipe ...]` builds one board with the
//!   `defmt` feature and runs it on a connected probe with `probe-rs run --chip <chip>`, which
//!   prints the board's log.
//! - `cargo xtask qemu [--recipe ...] [--timeout SECS]` runs `xtask/qemu-tests` on QEMU's
//!   Cortex-M4F and on the host: target tests, equivalence, cost against budgets.
//! - `cargo xtask demo` runs the README's main job on `sample-logs/` (convert, report, compare).

mod boards;
mod cross;
mod demo;
mod qemu;
mod size;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use boards::Board;
use cross::{Image, Recipe};

const USAGE: &str = "\
usage: cargo xtask <task> [options]

tasks:
  cross [--board vc-ecu|mb-firmware|hmi|all] [--recipe auto|rustup|debian]
        cross-build the firmware (profile `firmware`, target thumbv7em-none-eabihf), print
        flash (text+data) and RAM (data+bss) use, fail below 25 % headroom on the release
        images; the `defmt` images (what `flash` runs) are built and shown too
  clippy [--board vc-ecu|mb-firmware|hmi|all] [--recipe auto|rustup|debian]
        clippy with -D warnings on the firmware target, with and without the `defmt` feature
        (host clippy only sees the stubs)
  flash --board vc-ecu|mb-firmware|hmi [--recipe auto|rustup|debian]
        cross-build one board with the `defmt` feature and run it on the attached probe
        (probe-rs run --chip ...), which prints its log (DEFMT_LOG, default info)
  qemu [--recipe auto|rustup|debian] [--timeout SECS]
        logic-crate tests, host-vs-target equivalence and instruction/stack cost on the
        Cortex-M4F under QEMU mps2-an386 (xtask/qemu-tests)
  demo
        the README's main job: convert every ride in sample-logs/ to MCAP (target/demo/),
        report each ride, compare the original and VC road cycles (tables and plots in
        target/demo/report/)
";

struct Options {
    boards: Vec<Board>,
    recipe: Option<Recipe>,
}

fn parse_options(args: &[String], default_board: Option<&str>) -> Result<Options, String> {
    let mut board = default_board.map(str::to_owned);
    let mut recipe = None;
    let mut iter = args.iter();
    while let Some(arg) = iter.next() {
        let mut value = |name: &str| {
            iter.next()
                .cloned()
                .ok_or_else(|| format!("{name} needs a value"))
        };
        match arg.as_str() {
            "--board" => board = Some(value("--board")?),
            "--recipe" => {
                let v = value("--recipe")?;
                recipe = Recipe::parse(&v)
                    .ok_or_else(|| format!("unknown recipe `{v}` (auto, rustup, debian)"))?;
            }
            other => return Err(format!("unknown option `{other}`")),
        }
    }
    let board = board.ok_or("--board is required")?;
    let boards = boards::select(&board)
        .ok_or_else(|| format!("unknown board `{board}` (vc-ecu, mb-firmware, all)"))?;
    Ok(Options { boards, recipe })
}

fn workspace_root() -> PathBuf {
    // xtask/ sits directly under the workspace root.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn cross(args: &[String]) -> Result<(), String> {
    let options = parse_options(args, Some("all"))?;
    let workspace = workspace_root();
    let recipe = cross::choose_recipe(options.recipe)?;
    let mut reports = Vec::new();
    for board in &options.boards {
        // The `defmt` image first (does it still build, and how large), the release image last,
        // so the ELF left behind is the release one.
        let defmt = cross::build_image(&workspace, board, recipe, Image::Defmt)?;
        reports.push(cross::build(&workspace, board, recipe)?);
        reports.push(defmt);
    }
    cross::print_reports(&reports);
    let short: Vec<_> = reports
        .iter()
        .filter(|r| r.image == Image::Release && !r.fits())
        .map(|r| r.board.name)
        .collect();
    if short.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "less than {:.0} % flash or RAM headroom: {}",
            boards::MIN_HEADROOM_PERCENT,
            short.join(", ")
        ))
    }
}

fn clippy(args: &[String]) -> Result<(), String> {
    let options = parse_options(args, Some("all"))?;
    let workspace = workspace_root();
    let recipe = cross::choose_recipe(options.recipe)?;
    let failed: Vec<_> = options
        .boards
        .iter()
        .filter_map(|board| cross::clippy(&workspace, board, recipe).err())
        .collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(failed.join("; "))
    }
}

fn flash(args: &[String]) -> Result<(), String> {
    let options = parse_options(args, None)?;
    let [board] = options.boards.as_slice() else {
        return Err("flash takes exactly one board".into());
    };
    let workspace = workspace_root();
    let recipe = cross::choose_recipe(options.recipe)?;
    // The `defmt` image: `probe-rs run` decodes its log lines and panic messages from RTT.
    let report = cross::build_image(&workspace, board, recipe, Image::Defmt)?;
    cross::print_reports(std::slice::from_ref(&report));
    let elf = cross::elf_path(&workspace, board);
    eprintln!(
        "xtask: probe-rs run --chip {} {} (defmt log below; Ctrl-C detaches)",
        board.chip,
        elf.display()
    );
    let status = Command::new("probe-rs")
        .args(["run", "--chip", board.chip])
        .arg(&elf)
        .status()
        .map_err(|e| {
            format!(
                "cannot run probe-rs ({e}); install it (`cargo install probe-rs-tools`) or flash \
                 {} with your own tool",
                elf.display()
            )
        })?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("probe-rs failed ({status})"))
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("cross") => cross(&args[1..]),
        Some("clippy") => clippy(&args[1..]),
        Some("flash") => flash(&args[1..]),
        Some("qemu") => qemu::run(&workspace_root(), &args[1..]),
        Some("demo") => demo::run(&workspace_root(), &args[1..]),
        Some("help" | "--help" | "-h") | None => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown task `{other}`\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask: error: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(args: &[&str]) -> Vec<String> {
        args.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn cross_defaults_to_all_boards() {
        let options = parse_options(&[], Some("all")).unwrap();
        assert_eq!(options.boards.len(), boards::BOARDS.len());
        assert_eq!(options.recipe, None);
    }

    #[test]
    fn parses_board_and_recipe() {
        let options =
            parse_options(&strings(&["--board", "vc-ecu", "--recipe", "debian"]), None).unwrap();
        assert_eq!(options.boards[0].package, "vc-ecu-board");
        assert_eq!(options.recipe, Some(Recipe::Debian));
    }

    #[test]
    fn rejects_bad_options() {
        assert!(parse_options(&[], None).is_err());
        assert!(parse_options(&strings(&["--board"]), None).is_err());
        assert!(parse_options(&strings(&["--board", "dashboard"]), None).is_err());
        assert!(parse_options(&strings(&["--fast"]), Some("all")).is_err());
    }
}
