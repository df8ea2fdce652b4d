#!/usr/bin/env bash
# The numbers of the transaction layer: commits per second with two writers, peak memory of
# `relic log` on a 4 GiB zstd bomb, and of `relic commit --mesh` staging a 1,000,000-vertex
# edit in memory. Needs /usr/bin/time (Debian package `time`) and python3.
# Run from the repository root: bash benches/safety.sh [COMMITS_PER_WRITER]
# (RELIC=path/to/relic measures that binary instead of a fresh release build).
set -euo pipefail
n=${1:-100}
if [ -z "${RELIC:-}" ]; then
  cargo build --release -q
  relic=$PWD/target/release/relic
else
  relic=$(realpath "$RELIC")
fi
cube=$PWD/fixtures/small/cube_binary.stl
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
export RELIC_AUTHOR="Bench <bench@example.org>"

# Two writers, each recording n smoothing steps in the same repository.
mkdir two && "$relic" -q -C two init "$cube"
writer() { for k in $(seq 1 "$n"); do "$relic" -q -C two smooth --iterations 1 -m "$1 $k" >/dev/null; done; }
t0=$(date +%s.%N)
writer a & a=$!
writer b & b=$!
wait $a $b
t1=$(date +%s.%N)
got=$("$relic" -C two log --oneline | wc -l)
printf 'two writers: %d commits recorded of %d (plus the delineation) in %.2f s: %.1f commits/s\n' \
  "$((got - 1))" "$((2 * n))" "$(echo "$t1 - $t0" | bc)" "$(echo "2 * $n / ($t1 - $t0)" | bc -l)"

# A commit object replaced by 135 KB of zstd that expands to 4 GiB.
mkdir bomb && "$relic" -q -C bomb init "$cube"
head=$("$relic" -C bomb rev-parse HEAD)
python3 - "$work/bomb/.relic/objects/${head:0:2}/${head:2}" <<'EOF'
import struct, sys
total = 4 << 30
head = b"\x81\xa6Commit"
f = bytearray(b"\x28\xb5\x2f\xfd\x00" + bytes([7 << 3]))
def block(last, kind, size):
    return struct.pack("<I", int(last) | (kind << 1) | (size << 3))[:3]
f += block(False, 0, len(head)) + head
left = total - len(head)
while left > 0:
    n = min(left, 128 << 10)
    left -= n
    f += block(left == 0, 1, n) + b"\x00"
open(sys.argv[1], "wb").write(f)
print(f"bomb: {len(f)} bytes on disk, {total} bytes when expanded")
EOF
/usr/bin/time -v "$relic" -C bomb log >/dev/null 2>"$work/bomb.err" || true
grep -m1 '^error' "$work/bomb.err" || true
echo "relic log on the bomb: peak $(awk -F: '/Maximum resident/ {print $2}' "$work/bomb.err" | tr -d ' ') KiB"

# A 1,000,000-vertex edit, staged in memory until its transaction commits.
"$relic" -q demo rib --vertices 1000000 >/dev/null
"$relic" -q -C rib export HEAD -o "$work/rib.stl" >/dev/null
python3 - "$work/rib.stl" <<'EOF'
import struct, sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
# Move the first triangle's first vertex a little: a displacement edit of the whole mesh.
x = struct.unpack_from("<f", b, 84 + 12)[0]
struct.pack_into("<f", b, 84 + 12, x + 0.25)
open(p, "wb").write(b)
EOF
/usr/bin/time -v "$relic" -q -C rib commit --mesh "$work/rib.stl" -m edit >/dev/null 2>"$work/commit.err"
echo "relic commit --mesh of a 1,000,000-vertex rib: peak $(awk -F: '/Maximum resident/ {print $2}' "$work/commit.err" | tr -d ' ') KiB"
