//! `cargo xtask cross`: build the board binaries for the Cortex-M4F target with the `firmware`
//! profile and check their flash and RAM use against the chip.
//!
//! Two ways to get a `core` for `thumbv7em-none-eabihf` (docs/design.md §7):
//! - rustup's precompiled target, when `rustup target add thumbv7em-none-eabihf` worked: plain
//!   `cargo build --target thumbv7em-none-eabihf`;
//! - otherwise Debian's toolchain (`rustc-web cargo-web rust-web-src lld`, under /usr/bin),
//!   which builds `core` from source with `-Zbuild-std=core` and links with `ld.lld`.
//!
//! The linker is chosen through `CARGO_TARGET_<TRIPLE>_LINKER`, not RUSTFLAGS, so the per-crate
//! link arguments that the board build scripts emit (`-Tlink.x`, `-Tdefmt.x`) are never
//! overridden.
//!
//! Each board has two images ([`Image`]): the release image, whose size is checked, and the
//! `defmt` image (RTT log lines, panic messages) that `cargo xtask flash` runs. `cargo xtask
//! cross` builds the `defmt` image first, as a check that it builds and to show its size, then
//! the release image, so the ELF left in the target directory is the release one.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::boards::{Board, MIN_HEADROOM_PERCENT, TARGET};
use crate::size::{self, headroom_percent, Kib, Sizes};

pub const PROFILE: &str = "firmware";

const DEBIAN_BIN: &str = "/usr/bin";
const LINKER_ENV: &str = "CARGO_TARGET_THUMBV7EM_NONE_EABIHF_LINKER";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recipe {
    /// The active (rustup) toolchain has the target's precompiled `core`.
    Rustup,
    /// Debian's /usr/bin toolchain builds `core` from rust-web-src.
    Debian,
}

impl Recipe {
    pub fn parse(value: &str) -> Option<Option<Recipe>> {
        match value {
            "auto" => Some(None),
            "rustup" => Some(Some(Recipe::Rustup)),
            "debian" => Some(Some(Recipe::Debian)),
            _ => None,
        }
    }
}

/// True if `rustc` (the active toolchain) ships a precompiled `core` for `target`.
fn has_precompiled_core(rustc: &Path, target: &str) -> bool {
    let Ok(out) = Command::new(rustc)
        .args(["--print", "target-libdir", "--target", target])
        .output()
    else {
        return false;
    };
    if !out.status.success() {
        return false;
    }
    let libdir = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    std::fs::read_dir(libdir)
        .map(|entries| {
            entries.flatten().any(|entry| {
                let name = entry.file_name();
                let name = name.to_string_lossy();
                name.starts_with("libcore-") && name.ends_with(".rlib")
            })
        })
        .unwrap_or(false)
}

/// Debian's toolchain is usable if its cargo, rustc, the `core` sources and ld.lld are there.
fn debian_toolchain_problem() -> Option<String> {
    let bin = Path::new(DEBIAN_BIN);
    for tool in ["cargo", "rustc", "ld.lld"] {
        if !bin.join(tool).exists() {
            return Some(format!("{} is missing", bin.join(tool).display()));
        }
    }
    let sysroot = match Command::new(bin.join("rustc"))
        .args(["--print", "sysroot"])
        .output()
    {
        Ok(out) if out.status.success() => {
            PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
        }
        _ => return Some(format!("{}/rustc does not run", bin.display())),
    };
    let core_src = sysroot.join("lib/rustlib/src/rust/library/core");
    if !core_src.exists() {
        return Some(format!("{} is missing (rust-web-src)", core_src.display()));
    }
    None
}

pub fn choose_recipe(forced: Option<Recipe>) -> Result<Recipe, String> {
    if let Some(recipe) = forced {
        return Ok(recipe);
    }
    if has_precompiled_core(Path::new("rustc"), TARGET) {
        return Ok(Recipe::Rustup);
    }
    match debian_toolchain_problem() {
        None => Ok(Recipe::Debian),
        Some(problem) => Err(format!(
            "no toolchain can build {TARGET}: the active rustc has no precompiled core \
             (`rustup target add {TARGET}`), and Debian's toolchain is not usable ({problem}); \
             install it with `apt-get install -y --no-install-recommends rustc-web cargo-web \
             rust-web-src lld`"
        )),
    }
}

pub fn target_dir(workspace: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|dir| {
            if dir.is_absolute() {
                dir
            } else {
                workspace.join(dir)
            }
        })
        .unwrap_or_else(|| workspace.join("target"))
}

pub fn elf_path(workspace: &Path, board: &Board) -> PathBuf {
    target_dir(workspace)
        .join(TARGET)
        .join(PROFILE)
        .join(board.package)
}

/// Which image of a board to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Image {
    /// No logger, panic-halt: the image that is measured and released.
    Release,
    /// The board crate's `defmt` feature: defmt log lines over RTT, panic messages through
    /// panic-probe. `probe-rs run` prints them.
    Defmt,
}

impl Image {
    /// defmt's level filter when the caller set none: the boards log at info and warn.
    pub const DEFAULT_DEFMT_LOG: &'static str = "info";

    fn label(self) -> &'static str {
        match self {
            Image::Release => "",
            Image::Defmt => "+defmt",
        }
    }
}

/// What to run cargo for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Build,
    /// `cargo clippy` on the bare-metal target with `-D warnings`: host clippy only sees the
    /// board crates' stubs.
    Clippy,
}

/// The cargo command that builds (or lints) `image` of `board` with `recipe`.
pub fn build_command(
    workspace: &Path,
    board: &Board,
    recipe: Recipe,
    action: Action,
    image: Image,
) -> Command {
    let mut cmd;
    match recipe {
        Recipe::Rustup => {
            cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
        }
        Recipe::Debian => {
            cmd = Command::new(Path::new(DEBIAN_BIN).join("cargo"));
            let path = std::env::var_os("PATH").unwrap_or_default();
            let mut dirs = vec![PathBuf::from(DEBIAN_BIN)];
            dirs.extend(std::env::split_paths(&path));
            cmd.env("PATH", std::env::join_paths(dirs).expect("PATH entries"))
                .env("RUSTC_BOOTSTRAP", "1")
                // Variables set by rustup or by the cargo running xtask would pull the rustup
                // toolchain back in.
                .env_remove("RUSTUP_TOOLCHAIN")
                .env_remove("RUSTC")
                .env_remove("RUSTDOC")
                .env_remove("CARGO");
            if std::env::var_os(LINKER_ENV).is_none() {
                cmd.env(LINKER_ENV, "ld.lld");
            }
        }
    }
    let verb = match action {
        Action::Build => "build",
        Action::Clippy => "clippy",
    };
    cmd.current_dir(workspace)
        .args([verb, "--package", board.package, "--profile", PROFILE])
        .args(["--target", TARGET]);
    if recipe == Recipe::Debian {
        cmd.arg("-Zbuild-std=core");
    }
    if image == Image::Defmt {
        cmd.args(["--features", "defmt"]);
        if std::env::var_os("DEFMT_LOG").is_none() {
            cmd.env("DEFMT_LOG", Image::DEFAULT_DEFMT_LOG);
        }
    }
    if action == Action::Clippy {
        cmd.args(["--", "-D", "warnings"]);
    }
    cmd
}

/// Lints one board on the bare-metal target, both images (the `defmt` one compiles the
/// logging code that the release image leaves out).
pub fn clippy(workspace: &Path, board: &Board, recipe: Recipe) -> Result<(), String> {
    for image in [Image::Release, Image::Defmt] {
        let mut cmd = build_command(workspace, board, recipe, Action::Clippy, image);
        eprintln!(
            "xtask: clippy {}{} ({recipe:?} recipe): {cmd:?}",
            board.package,
            image.label()
        );
        let status = cmd
            .status()
            .map_err(|e| format!("cannot run {:?}: {e}", cmd.get_program()))?;
        if !status.success() {
            return Err(format!(
                "clippy found problems in {}{} ({status})",
                board.package,
                image.label()
            ));
        }
    }
    Ok(())
}

pub struct Report {
    pub board: Board,
    pub image: Image,
    pub sizes: Sizes,
    pub build_secs: f64,
}

impl Report {
    pub fn flash_headroom(&self) -> f64 {
        headroom_percent(self.sizes.flash(), self.board.flash_bytes)
    }

    pub fn ram_headroom(&self) -> f64 {
        headroom_percent(self.sizes.ram(), self.board.ram_bytes)
    }

    pub fn fits(&self) -> bool {
        self.flash_headroom() >= MIN_HEADROOM_PERCENT && self.ram_headroom() >= MIN_HEADROOM_PERCENT
    }
}

/// Builds the release image of `board`.
pub fn build(workspace: &Path, board: &Board, recipe: Recipe) -> Result<Report, String> {
    build_image(workspace, board, recipe, Image::Release)
}

/// Builds `image` of `board`; its ELF is then at [`elf_path`] (until the next build).
pub fn build_image(
    workspace: &Path,
    board: &Board,
    recipe: Recipe,
    image: Image,
) -> Result<Report, String> {
    let mut cmd = build_command(workspace, board, recipe, Action::Build, image);
    eprintln!(
        "xtask: building {}{} ({recipe:?} recipe): {cmd:?}",
        board.package,
        image.label()
    );
    let started = Instant::now();
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run {:?}: {e}", cmd.get_program()))?;
    let build_secs = started.elapsed().as_secs_f64();
    if !status.success() {
        return Err(format!(
            "cross-build of {}{} failed ({status})",
            board.package,
            image.label()
        ));
    }
    let sizes = size::measure_file(&elf_path(workspace, board))?;
    Ok(Report {
        board: *board,
        image,
        sizes,
        build_secs,
    })
}

pub fn print_reports(reports: &[Report]) {
    println!(
        "{:<18} {:<14} {:>8} {:>7} {:>8} | {:>10} {:>9} {:>9} | {:>9} {:>8} {:>9} | {:>6}",
        "board",
        "chip",
        "text",
        "data",
        "bss",
        "flash",
        "of",
        "headroom",
        "RAM",
        "of",
        "headroom",
        "build"
    );
    for r in reports {
        println!(
            "{:<18} {:<14} {:>8} {:>7} {:>8} | {:>10} {:>9} {:>8.1}% | {:>9} {:>8} {:>8.1}% | {:>5.0}s",
            format!("{}{}", r.board.name, r.image.label()),
            r.board.chip,
            r.sizes.text,
            r.sizes.data,
            r.sizes.bss,
            Kib(r.sizes.flash()).to_string(),
            Kib(r.board.flash_bytes).to_string(),
            r.flash_headroom(),
            Kib(r.sizes.ram()).to_string(),
            Kib(r.board.ram_bytes).to_string(),
            r.ram_headroom(),
            r.build_secs,
        );
    }
    println!(
        "flash = text + data, RAM = data + bss (stack excluded: it takes the free RAM); \
         required headroom >= {MIN_HEADROOM_PERCENT:.0} % on each release image"
    );
    if reports.iter().any(|r| r.image == Image::Defmt) {
        println!(
            "+defmt: the `defmt` image (RTT log lines, panic messages; `cargo xtask flash`), \
             shown for comparison, not checked"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boards::BOARDS;

    fn args(cmd: &Command) -> Vec<String> {
        cmd.get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn debian_recipe_builds_core_and_links_with_lld_without_rustflags() {
        let cmd = build_command(
            Path::new("/ws"),
            &BOARDS[0],
            Recipe::Debian,
            Action::Build,
            Image::Release,
        );
        assert_eq!(cmd.get_program(), Path::new("/usr/bin/cargo"));
        assert!(args(&cmd).contains(&"-Zbuild-std=core".to_string()));
        let envs: Vec<_> = cmd.get_envs().collect();
        assert!(envs
            .iter()
            .any(|(k, v)| *k == "RUSTC_BOOTSTRAP" && v.is_some()));
        assert!(
            !envs.iter().any(|(k, v)| *k == "RUSTFLAGS" && v.is_some()),
            "RUSTFLAGS would override the per-crate link args"
        );
    }

    #[test]
    fn rustup_recipe_is_plain_cargo() {
        let cmd = build_command(
            Path::new("/ws"),
            &BOARDS[1],
            Recipe::Rustup,
            Action::Build,
            Image::Release,
        );
        let a = args(&cmd);
        assert!(!a.iter().any(|x| x.starts_with("-Z")));
        assert!(a.windows(2).any(|w| w == ["--target", TARGET]));
        assert!(a
            .windows(2)
            .any(|w| w == ["--package", "mb-firmware-board"]));
        assert!(a.windows(2).any(|w| w == ["--profile", PROFILE]));
    }

    #[test]
    fn clippy_denies_warnings_on_the_target() {
        let cmd = build_command(
            Path::new("/ws"),
            &BOARDS[0],
            Recipe::Debian,
            Action::Clippy,
            Image::Release,
        );
        let a = args(&cmd);
        assert_eq!(a.first().map(String::as_str), Some("clippy"));
        assert!(a.windows(2).any(|w| w == ["--target", TARGET]));
        assert!(a.ends_with(&["--".into(), "-D".into(), "warnings".into()]));
    }

    #[test]
    fn headroom_verdict() {
        let board = BOARDS[0];
        let report = |text, bss| Report {
            board,
            image: Image::Release,
            sizes: Sizes { text, data: 0, bss },
            build_secs: 0.0,
        };
        assert!(report(96 * 1024, 24 * 1024).fits());
        assert!(!report(96 * 1024 + 1, 0).fits());
        assert!(!report(0, 24 * 1024 + 1).fits());
    }

    #[test]
    fn defmt_image_enables_the_feature_and_a_log_level() {
        let cmd = build_command(
            Path::new("/ws"),
            &BOARDS[0],
            Recipe::Debian,
            Action::Build,
            Image::Defmt,
        );
        assert!(args(&cmd).windows(2).any(|w| w == ["--features", "defmt"]));
        if std::env::var_os("DEFMT_LOG").is_none() {
            assert!(cmd
                .get_envs()
                .any(|(k, v)| k == "DEFMT_LOG" && v == Some(Image::DEFAULT_DEFMT_LOG.as_ref())));
        }
        let release = build_command(
            Path::new("/ws"),
            &BOARDS[0],
            Recipe::Debian,
            Action::Build,
            Image::Release,
        );
        assert!(!args(&release).iter().any(|a| a == "--features"));
    }

    #[test]
    fn recipe_names() {
        assert_eq!(Recipe::parse("debian"), Some(Some(Recipe::Debian)));
        assert_eq!(Recipe::parse("auto"), Some(None));
        assert_eq!(Recipe::parse("gcc"), None);
    }
}
