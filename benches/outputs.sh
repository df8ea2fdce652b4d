#!/usr/bin/env bash
# The publication outputs on the demo history (a 1,000,000-vertex rib by default): relic render
# at 1600x1200, relic animate (.glb), relic report (HTML with pictures and the embedded
# retroanimation) and relic animate --frames, with their times and sizes. Timings, not tests.
# Run from the repository root: bash benches/outputs.sh [VERTICES]
set -euo pipefail
n=${1:-1000000}
cargo build --release -q
relic=${CARGO_TARGET_DIR:-$PWD/target}/release/relic
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$relic" -q demo rib --vertices "$n" >/dev/null
cd rib
steps=$("$relic" log --oneline | wc -l)
echo "history: $steps commits of a $n-vertex rib ($(nproc) threads)"
timed() { # label, command...
  local label=$1; shift
  local t0 t1
  t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N)
  printf '%-48s %7.2f s\n' "$label" "$(echo "$t1 - $t0" | bc)"
}
size() { printf '%-48s %7.1f MB (%s bytes)\n' "$1" "$(echo "$(stat -c %s "$2") / 1000000" | bc -l)" "$(stat -c %s "$2")"; }
timed "relic render 1600x1200 (iso, bone)" "$relic" -q render -o "$work/r.png"
timed "relic render 1600x1200 --color tension" "$relic" -q render --color tension -o "$work/t.png"
timed "relic animate -o FILE.glb" "$relic" -q animate -o "$work/a.glb"
size "  .glb" "$work/a.glb"
timed "relic report (html)" "$relic" -q report -o "$work/report"
size "  index.html" "$work/report/index.html"
if "$relic" animate --help | grep -q -- --frames; then
  timed "relic animate --frames DIR --fps 2 (960x720)" "$relic" -q animate -o "$work/b.glb" --frames "$work/frames" --fps 2
  echo "  frames: $(ls "$work/frames" | wc -l)"
fi
