#!/usr/bin/env bash
# relic blender import of a ~1,000,000-vertex restoration .blend with 12 pose steps (a keyed
# action), beside Blender's own time to open the file and evaluate the 12 steps.
# The scene: the demo rib (relic demo --vertices N), its armature posed in 12 steps, written out
# by relic blender export and built into a .blend by Blender (tests/blender/build_scene.py).
# Run from the repository root: bash benches/blender_import.sh [VERTICES]
# (RELIC=path/to/relic to time another build; RELIC_BLENDER=path/to/blender for another Blender)
set -euo pipefail
n=${1:-1000000}
root=$PWD
blender=${RELIC_BLENDER:-blender}
if [ -n "${RELIC:-}" ]; then relic=$RELIC; else cargo build --release -q; relic=$root/target/release/relic; fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$relic" -q demo rib --vertices "$n" >/dev/null
segs=$("$relic" -C rib rig show --json | python3 -c 'import json,sys; print(" ".join(s["name"] for s in json.load(sys.stdin)["segments"]))')
read -r -a seg <<<"$segs"
for k in $(seq 1 12); do
  s=${seg[$(( (k - 1) % ${#seg[@]} ))]}
  "$relic" -q -C rib pose "$s" --translate "0.$k,0,0" -m "step $k: $s" >/dev/null
done
"$relic" -q -C rib blender export -o "$work/case" >/dev/null 2>&1
# The last 12 pose steps of the history become the .blend's action.
python3 - "$work/case/steps.json" <<'PY'
import json, sys
p = sys.argv[1]
d = json.load(open(p))
d["steps"] = [dict(s, index=i + 1) for i, s in enumerate(d["steps"][-12:])]
json.dump(d, open(p, "w"))
PY
t0=$(date +%s.%N)
"$blender" -b --factory-startup --python-exit-code 1 --python "$root/tests/blender/build_scene.py" -- \
  "$work/case" action "$work/rib.blend" | grep relic-build
t1=$(date +%s.%N)
mkdir imported
t2=$(date +%s.%N)
"$relic" -q -C imported blender import "$work/rib.blend" --blender "$(command -v "$blender")" >/dev/null
t3=$(date +%s.%N)
"$blender" -b --factory-startup "$work/rib.blend" --python-exit-code 1 --python \
  "$root/benches/blender_eval_steps.py" -- delineation | grep relic-bench
t4=$(date +%s.%N)
# The Blender half of the import alone: the embedded script reading the file into the layout.
mkdir extracted
"$blender" -b --factory-startup "$work/rib.blend" --python-exit-code 1 --python \
  "$root/src/blender/scripts/extract.py" -- "$work/extracted" "" "" "" >/dev/null
t5=$(date +%s.%N)
echo "scene: $(du -b rib.blend | cut -f1) bytes, $("$relic" -C imported log --oneline | grep -c 'frame ') steps imported"
printf 'building the .blend in Blender: %.2f s\n' "$(echo "$t1 - $t0" | bc)"
printf 'relic blender import (Blender reads the file, relic records and checks every step): %.2f s\n' "$(echo "$t3 - $t2" | bc)"
printf '  of which Blender running the extract script: %.2f s\n' "$(echo "$t5 - $t4" | bc)"
printf 'Blender alone: open the file and evaluate the 12 steps: %.2f s\n' "$(echo "$t4 - $t3" | bc)"
