//! The folder of third-party CAN captures (`x250-candump.log`, `x250-candump2.log`,
//! `cangen-vcan0.log`, ...) that some tests read. They are not in the repository: the folder
//! comes from the environment variable [`VAR`], and nowhere else.
//!
//! The rule, the same for every test: without the variable a test prints a `SKIPPED` line and
//! returns; in CI (`CI` set, not empty, `0` or `false`) a missing variable fails the test, and
//! so does a variable naming something that is not a folder, anywhere.

use std::path::PathBuf;

/// The environment variable naming the folder.
pub const VAR: &str = "MB_REALWORLD_DIR";

/// The candump captures in the folder that the host tests read.
pub const CANDUMPS: [&str; 3] = ["x250-candump.log", "x250-candump2.log", "cangen-vcan0.log"];

/// True when `CI` says this is a CI run (set, and not empty, `0` or `false`).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| {
        let v = v.trim();
        !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false")
    })
}

/// The capture folder, or None after printing `SKIPPED: <test>: ...` when [`VAR`] is unset
/// outside CI. Panics in CI when it is unset, and whenever it is set but not a folder. A test
/// starts with `let Some(dir) = realworld::dir("its_name") else { return };`.
pub fn dir(test: &str) -> Option<PathBuf> {
    match resolve(std::env::var_os(VAR).map(PathBuf::from), in_ci()) {
        Ok(dir) => dir,
        Err(message) => panic!("{test}: {message}"),
    }
    .or_else(|| {
        eprintln!("SKIPPED: {test}: {VAR} is not set (the folder of the real-world captures)");
        None
    })
}

/// [`CANDUMPS`] as (name, path) in the folder; none when [`dir`] skips the test.
pub fn candumps(test: &str) -> Vec<(&'static str, PathBuf)> {
    dir(test).map_or_else(Vec::new, |dir| {
        CANDUMPS
            .iter()
            .map(|&name| (name, dir.join(name)))
            .collect()
    })
}

/// The rule itself: `Ok(Some(folder))`, `Ok(None)` to skip, `Err(why)` to fail.
fn resolve(value: Option<PathBuf>, ci: bool) -> Result<Option<PathBuf>, String> {
    match value.filter(|v| !v.as_os_str().is_empty()) {
        Some(dir) if dir.is_dir() => Ok(Some(dir)),
        Some(dir) => Err(format!("{VAR}={} is not a folder", dir.display())),
        None if ci => Err(format!(
            "{VAR} is not set; in CI it must name the folder of the real-world captures"
        )),
        None => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unset_skips_locally_and_fails_in_ci() {
        assert_eq!(resolve(None, false), Ok(None));
        assert_eq!(resolve(Some(PathBuf::new()), false), Ok(None));
        assert!(resolve(None, true).unwrap_err().contains(VAR));
    }

    #[test]
    fn a_set_variable_must_name_a_folder() {
        let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        assert_eq!(resolve(Some(here.clone()), true), Ok(Some(here.clone())));
        assert!(resolve(Some(here.join("no-such-folder")), false).is_err());
        assert!(resolve(Some(here.join("Cargo.toml")), true).is_err());
    }
}
