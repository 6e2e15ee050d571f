//! Link setup for the bare-metal build only: memory.x goes into OUT_DIR (where cortex-m-rt's
//! link.x looks for it) and the linker scripts are passed to this crate's binaries alone, so no
//! global RUSTFLAGS are needed and the host stub build is untouched.

use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=memory.x");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x into OUT_DIR");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=--nmagic");
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    // defmt's linker script (its build script puts defmt.x on the search path), only when the
    // logger is in: without the `defmt` feature the image has no defmt sections.
    if env::var_os("CARGO_FEATURE_DEFMT").is_some() {
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
        // defmt's macros read the level filter at expansion time and cargo does not track it:
        // rerunning this script on a change rebuilds the crate with the new filter.
        println!("cargo:rerun-if-env-changed=DEFMT_LOG");
    }
}
