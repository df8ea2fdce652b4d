#!/usr/bin/env bash
# How relic's workflow grows with the specimen: the demo rib at 125,000 to 1,000,000 vertices
# (and 10,000,000 with --big), each command timed under /usr/bin/time -v: the demo (init, the
# pose steps, infill, sculpt commit, smoothing, all recorded), `hash` of the delineated STL,
# `init` of it into a fresh repository, `verify --all`, `diff` of the delineation and the final
# restoration, `export`, push to a bare git repository and clone back (as benches/remote.sh).
# Prints one table: per command, nanoseconds per vertex at each size and its ratio to the
# 1,000,000-vertex row (linear growth keeps it near 1), and peak memory as a multiple of the
# mesh (12 B per vertex + 12 B per triangle, the delineation's). With --runs R every size's
# workflow runs R times, each in a fresh directory, and the table gives the median time and the
# range (min–max) of the R runs, and the highest peak: on a shared machine one run's time
# can be 20% off, and a ratio of two single runs twice that. Sizes of 10,000,000 vertices or
# more run once whatever R (a run takes about six minutes).
# Installs nothing: it says what is missing and stops.
# Run from the repository root: bash benches/scale.sh [--big] [--runs R] [N ...]
# (RELIC=path/to/relic measures that binary instead of a fresh release build).
set -euo pipefail
sizes=(125000 250000 500000 1000000)
big=0
runs=1
custom=()
while [ $# -gt 0 ]; do
  case "$1" in
    --big) big=1 ;;
    --runs)
      case "${2:-}" in
        '' | *[!0-9]* | 0) echo "scale.sh: --runs needs a number of runs (1 or more), not '${2:-}'" >&2; exit 2 ;;
      esac
      runs=$2
      shift ;;
    -h | --help) sed -n '2,16p' "$0"; exit 0 ;;
    *[!0-9]* | '') echo "scale.sh: '$1' is neither --big, --runs R nor a number of vertices" >&2; exit 2 ;;
    *) custom+=("$1") ;;
  esac
  shift
done
[ ${#custom[@]} -gt 0 ] && sizes=("${custom[@]}")
[ "$big" = 1 ] && sizes+=(10000000)

missing=()
[ -x /usr/bin/time ] || missing+=("/usr/bin/time (Debian package time)")
for tool in git awk; do command -v "$tool" >/dev/null || missing+=("$tool"); done
if [ ${#missing[@]} -gt 0 ]; then
  echo "scale.sh needs, and will not install: ${missing[*]}" >&2
  exit 2
fi
if [ -z "${RELIC:-}" ]; then
  cargo build --release -q
  relic=$PWD/target/release/relic
else
  relic=$(realpath "$RELIC")
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
results=$work/results.tsv
echo "machine: $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2 / 1048576}' /proc/meminfo) RAM; load at start: $(cut -d' ' -f1-3 /proc/loadavg)"

# measure N LABEL CMD...: runs CMD under /usr/bin/time -v, appends N, label, wall seconds and
# peak KiB to the results.
measure() {
  local n=$1 label=$2
  shift 2
  if ! /usr/bin/time -v "$@" >"$work/out" 2>"$work/time"; then
    echo "failed at $n vertices: $label" >&2
    grep -v '^	' "$work/time" | head -5 >&2
    exit 1
  fi
  awk -v n="$n" -v l="$label" -F': ' '
    /Elapsed \(wall clock\)/ { k = split($2, p, ":"); s = 0; for (i = 1; i <= k; i++) s = s * 60 + p[i] }
    /User time/ || /System time/ { cpu += $2 }
    /Maximum resident set size/ { rss = $2 }
    END { printf "%s\t%s\t%.3f\t%d\t%.3f\n", n, l, s, rss, cpu }' "$work/time" >>"$results"
  printf '  %-28s %8.2f s wall %8.2f s cpu\n' "$label" "$(tail -1 "$results" | cut -f3)" "$(tail -1 "$results" | cut -f5)"
}

for n in "${sizes[@]}"; do
 r=$runs
 [ "$n" -ge 10000000 ] && r=1
 for run in $(seq "$r"); do
  d=$work/n$n
  mkdir -p "$d"
  cd "$d"
  echo "$n vertices (run $run of $r):"
  measure "$n" "demo (whole history)" "$relic" demo rib --vertices "$n"
  line=$(grep -m1 '^Built a synthetic rib' "$work/time")
  v=$(echo "$line" | awk '{print $6}')
  t=$(echo "$line" | awk '{print $9}')
  printf '%s\tmesh\t%s\t%s\n' "$n" "$v" "$t" >>"$results"
  measure "$n" "hash rib.stl" "$relic" hash rib/rib.stl
  mkdir fresh
  measure "$n" "init rib.stl" "$relic" -q -C fresh init "$d/rib/rib.stl"
  measure "$n" "verify --all" "$relic" -q -C rib verify --all
  first=$("$relic" -C rib log --oneline | tail -1 | awk '{print $1}')
  measure "$n" "diff delineation HEAD" "$relic" -q -C rib diff "$first" HEAD
  measure "$n" "export HEAD (.stl)" "$relic" -q -C rib export HEAD -o "$d/x.stl"
  git init -q --bare rib.git
  "$relic" -q -C rib remote add origin "$d/rib.git"
  measure "$n" "push (bare git repository)" "$relic" -q -C rib push
  measure "$n" "clone (verified)" "$relic" -q clone "$d/rib.git" copy
  cd "$work"
  rm -rf "$d"
 done
done

echo
echo "wall s = the median of the runs, range = their fastest and slowest; ns/vertex = wall (or user"
echo "+ system cpu) time / delineated vertices; vs 1M = ns/vertex over the"
echo "1,000,000-vertex row's (1.00: linear; the issue's rule for 10M is at most 1.30); cpu time is the"
echo "steadier on a loaded machine; peak = maximum resident set size, × mesh = over 12 B per vertex"
echo "+ 12 B per triangle of the delineation."
awk -F'\t' '
  # the median of the values a[1..n] (sorted in place)
  function median(a, n,    i, j, x) {
    for (i = 2; i <= n; i++) { x = a[i]; for (j = i - 1; j >= 1 && a[j] > x; j--) a[j + 1] = a[j]; a[j + 1] = x }
    return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2
  }
  $2 == "mesh" { v[$1] = $3; t[$1] = $4; next }
  { key = $1 SUBSEP $2; r = ++runs[key]; wall[key, r] = $3; cpu[key, r] = $5
    if ($4 > rss[key]) rss[key] = $4
    if (!($2 in seen)) { seen[$2] = 1; order[++nl] = $2 }
    if (!($1 in seenn)) { seenn[$1] = 1; sizes[++ns] = $1 } }
  END {
    for (k in runs) {
      delete w; delete c
      for (r = 1; r <= runs[k]; r++) { w[r] = wall[k, r]; c[r] = cpu[k, r] }
      mw[k] = median(w, runs[k]); mc[k] = median(c, runs[k])
      range[k] = runs[k] == 1 ? "-" : sprintf("%.2f-%.2f", w[1], w[runs[k]])
    }
    printf "%-28s %9s %4s %8s %11s %9s %6s %8s %9s %6s %8s %7s\n", "command", "vertices", "runs", "wall s", "range", "ns/vertex", "vs 1M", "cpu s", "ns/vertex", "vs 1M", "peak MiB", "× mesh"
    for (i = 1; i <= nl; i++) {
      l = order[i]
      ref = ""; cref = ""
      if (("1000000" SUBSEP l) in runs) {
        ref = mw["1000000" SUBSEP l] * 1e9 / v["1000000"]; cref = mc["1000000" SUBSEP l] * 1e9 / v["1000000"]
      }
      for (j = 1; j <= ns; j++) {
        n = sizes[j]; k = n SUBSEP l
        if (!(k in runs)) continue
        npv = mw[k] * 1e9 / v[n]; cpv = mc[k] * 1e9 / v[n]
        rel = (ref == "" || ref == 0) ? "-" : sprintf("%.2f", npv / ref)
        crel = (cref == "" || cref == 0) ? "-" : sprintf("%.2f", cpv / cref)
        mesh = 12 * v[n] + 12 * t[n]
        printf "%-28s %9d %4d %8.2f %11s %9.0f %6s %8.2f %9.0f %6s %8.0f %7.1f\n", l, v[n], runs[k], mw[k], range[k], npv, rel, mc[k], cpv, crel, rss[k] / 1024, rss[k] * 1024 / mesh
      }
    }
  }' "$results"
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
