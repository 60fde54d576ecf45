#!/usr/bin/env bash
# The bounded-memory benchmark of issue 14 (docs/performance.md, "Statistics in bounded memory"):
# a 10^7-sample study (one controller, 0.5 s horizon) on the CPU path, with its peak resident
# memory and wall time from /usr/bin/time -v.
#
# usage: bench/memory/run.sh [SAMPLES] [OUT_DIR]     (SAMPLES defaults to the study's 10^7)
set -euo pipefail
cd "$(dirname "$0")/../.."
samples=${1:-10000000}
out=${2:-$(mktemp -d)/memory}
cargo build --release --quiet
/usr/bin/time -v ./target/release/auvmc run bench/memory/memory.toml --samples "$samples" \
    --backend cpu --out "$out" --quiet 2> "$out.time" >/dev/null || true
grep -E "Elapsed|Maximum resident" "$out.time"
python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['timings_s'])" "$out/run.json"
