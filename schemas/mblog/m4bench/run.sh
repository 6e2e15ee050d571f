#!/usr/bin/env bash
# Build the Cortex-M4 cost bench and run it under QEMU (mps2-an386, -icount shift=0).
# Needs the Debian toolchain of docs/design.md §7 (rustc-web, rust-web-src, lld) and
# qemu-system-arm; plain rustup with the thumbv7em target works too.
set -euo pipefail
cd "$(dirname "$0")"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
if rustup target list --installed 2>/dev/null | grep -q thumbv7em-none-eabihf; then
    cargo run --release --config 'unstable.build-std=[]'
else
    PATH=/usr/bin:$PATH RUSTC_BOOTSTRAP=1 cargo run --release
fi
