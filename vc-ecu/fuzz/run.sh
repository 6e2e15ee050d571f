#!/usr/bin/env bash
# Run the Mecu fuzz target for a bounded time: `run.sh SECONDS` (default 60).
# Needs the nightly toolchain and cargo-fuzz (installed here if missing).
set -euo pipefail
SECONDS_TOTAL="${1:-60}"
HERE="$(cd "$(dirname "$0")" && pwd)"
cd "$HERE"
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HERE/target}"
CORPUS="$HERE/corpus/mecu"
mkdir -p "$CORPUS"
echo "== fuzz mecu for ${SECONDS_TOTAL}s"
cargo +nightly fuzz run mecu "$CORPUS" -- \
    -max_total_time="$SECONDS_TOTAL" -max_len=16384 -rss_limit_mb=2048 -print_final_stats=1
