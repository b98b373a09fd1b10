#!/usr/bin/env bash
# Fuzzes the scenario parser and the `puma-plant model` input line with cargo-fuzz (libFuzzer),
# for a bounded time each, on the corpus kept in fuzz/corpus (which grows with what it finds).
#
#   tools/fuzz.sh [SECONDS]     (default 60 per target)
#
# cargo-fuzz needs nightly compiler flags; on a stable toolchain RUSTC_BOOTSTRAP=1 allows them.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds=${1:-60}
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked
for target in scenario_file model_line; do
    echo "fuzz.sh: $target for ${seconds} s" >&2
    RUSTC_BOOTSTRAP=1 cargo fuzz run -O "$target" "$PWD/corpus/$target" -- -max_total_time="$seconds" -max_len=8192
done
