#!/usr/bin/env bash
# Sweep throughput and memory benchmark (engine-level, real binary, real files):
#   - episodes per second of the smoke sweep with 1 and 2 threads (and the ratio);
#   - peak resident memory of the smoke sweep and of a 10x longer one (120 replicates).
# Usage: bash benches/sweep.sh [PATH/TO/driftsweep]   (default: builds with cargo --release)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/driftsweep-target}"
if [ $# -ge 1 ]; then BIN=$(realpath "$1"); else cargo build --release -q; BIN="$CARGO_TARGET_DIR/release/driftsweep"; fi
TMP=$(mktemp -d /tmp/driftsweep-bench.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
sed -e 's/^name = "smoke"/name = "smoke_10x"/' -e 's/^replicates = 12/replicates = 120/' \
    -e "s#\"scenes/#\"$ROOT/sweeps/scenes/#g" sweeps/smoke.toml > "$TMP/smoke_10x.toml"

run() { # name sweep threads -> prints "seconds peak_kib"
    /usr/bin/time -f "%e %M" -o "$TMP/$1.time" "$BIN" sweep "$2" --threads "$3" --out "$TMP/$1" >/dev/null 2>&1
    cat "$TMP/$1.time"
}
units() { grep -c . "$TMP/$1/timings.csv" | awk '{print $1 - 1}'; }

read -r t1 m1 < <(run smoke_t1 sweeps/smoke.toml 1)
read -r t2 m2 < <(run smoke_t2 sweeps/smoke.toml 2)
read -r t10 m10 < <(run smoke10_t2 "$TMP/smoke_10x.toml" 2)
n=$(units smoke_t1); n10=$(units smoke10_t2)
awk -v n="$n" -v n10="$n10" -v t1="$t1" -v t2="$t2" -v t10="$t10" -v m1="$m1" -v m2="$m2" -v m10="$m10" 'BEGIN {
    printf "smoke sweep, %d episodes:   1 thread %.1f s (%.2f episodes/s), 2 threads %.1f s (%.2f episodes/s): speed-up %.2fx\n", n, t1, n/t1, t2, n/t2, t1/t2;
    printf "peak RSS: smoke (2 threads) %.1f MiB; 10x sweep, %d episodes, %.1f s (%.2f episodes/s): %.1f MiB (ratio %.2f)\n", m2/1024, n10, t10, n10/t10, m10/1024, m10/m2;
}'
