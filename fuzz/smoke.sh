#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 20) each, after building them all once, and
# fails if any target finds a crash. Prints one line per target.
#
#   fuzz/smoke.sh [SECONDS]
#
# Needs only rustup and cargo: it installs the nightly toolchain and cargo-fuzz if missing.
# No seed corpus is committed; the targets' input decoders turn any bytes into mostly
# in-range inputs, so libFuzzer starts from an empty corpus (kept in fuzz/corpus, gitignored).
set -euo pipefail

seconds=${1:-20}
cd "$(dirname "$0")"

if ! rustup run nightly rustc --version >/dev/null 2>&1; then
    rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi

cargo +nightly fuzz build
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
failed=0
for target in $(cargo +nightly fuzz list); do
    log="$logs/$target.log"
    # Same flags as the build above, so this does not rebuild.
    if cargo +nightly fuzz run "$target" -- -max_total_time="$seconds" -timeout=10 >"$log" 2>&1; then
        runs=$(grep -o 'Done [0-9]* runs' "$log" | tail -1 | cut -d' ' -f2)
        echo "$target: ok, ${runs:-?} runs in ${seconds} s"
    else
        echo "$target: FAILED (log follows; the input is saved under fuzz/artifacts/$target)"
        tail -n 60 "$log"
        failed=1
    fi
done
exit "$failed"
