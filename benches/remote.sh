#!/usr/bin/env bash
# Push and clone of the demo history (1,000,000-vertex rib) through a local bare git repository,
# beside a git repository holding one binary STL per step (the practice relic replaces).
# Run from the repository root: bash benches/remote.sh [VERTICES]
set -euo pipefail
n=${1:-1000000}
cargo build --release -q
relic=$PWD/target/release/relic
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$relic" -q demo rib --vertices "$n" >/dev/null
git init -q --bare rib.git
"$relic" -q -C rib remote add origin "$work/rib.git"
t0=$(date +%s.%N); "$relic" -q -C rib push >/dev/null; t1=$(date +%s.%N)
"$relic" -q clone "$work/rib.git" copy >/dev/null; t2=$(date +%s.%N)
steps=$("$relic" -C rib log --oneline | wc -l)
echo "history: $steps commits of a $n-vertex rib"
printf 'push to a bare repository: %.2f s\n' "$(echo "$t1 - $t0" | bc)"
printf 'clone (every object checked, every commit re-evaluated): %.2f s\n' "$(echo "$t2 - $t1" | bc)"
echo "bare repository: $(du -sb rib.git | cut -f1) bytes"
mkdir stl && cd stl && git init -q
for rev in $("$relic" -C ../rib log --oneline | awk '{print $1}' | tac); do
  "$relic" -q -C ../rib export "$rev" -o "$PWD/step.stl" >/dev/null 2>&1
  git add step.stl && git -c user.name=b -c user.email=b@b commit -q --allow-empty -m "$rev"
done
git gc -q --aggressive
echo "one binary STL per step, git add + commit + gc: $(du -sb .git | cut -f1) bytes"
