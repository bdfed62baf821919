#!/usr/bin/env bash
# Fuzz parse + validate + ROSS import + model build + ROSS export. Seeds: the paper's problem and every
# bad-input file. Needs `cargo install cargo-fuzz`; libFuzzer's sanitizer
# flags are nightly-only, RUSTC_BOOTSTRAP lets the stable toolchain take them.
# Usage: fuzz/run.sh [seconds]   (default 600). The timeout is 30 s because
# instrumentation makes the largest dense models (refine 50) 30x slower.
set -euo pipefail
cd "$(dirname "$0")"
mkdir -p corpus/parse_build
cp ../problems/*.toml ../tests/bad_inputs/*.toml corpus/parse_build/
# ROSS rotors (the import), without ROSS's results
for f in ../tests/ross/*.toml ../tests/ross/*.json; do
    case "$f" in *.results.json) ;; *) cp "$f" corpus/parse_build/ ;; esac
done
RUSTC_BOOTSTRAP=1 cargo fuzz run -O parse_build corpus/parse_build -- \
    -max_total_time="${1:-600}" -timeout=30 -rss_limit_mb=3000 -max_len=20000
