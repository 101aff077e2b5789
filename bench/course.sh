#!/bin/bash
# course.sh — whole-process times of mpsim on every problem file in tests/cases (the course's
# examples and the event cases), as a user runs them: `mpsim run FILE -o DIR --quiet`, the
# console table to /dev/null. hyperfine measures the wall time (mean, sigma, min over --runs
# runs after 3 warm-up runs); /bin/true, measured the same way, is the cost of starting any
# process on this machine. Prints a Markdown table; nothing is installed, .ci/run does not run it.
#
# usage: bench/course.sh [--mpsim PATH] [--runs N] [FILE.dyn ...]
set -eu
cd "$(dirname "$0")/.."
mpsim=build/mpsim
runs=30
files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --mpsim) shift; mpsim=$1 ;;
    --runs) shift; runs=$1 ;;
    -h | --help) sed -n '2,8s/^# \{0,1\}//p' "$0"; exit 0 ;;
    *) files+=("$1") ;;
  esac
  shift
done
[ ${#files[@]} -gt 0 ] || files=(tests/cases/*.dyn)
for f in "${files[@]}"; do
  [ -f "$f" ] || { echo "course.sh: no such file: $f" >&2; exit 3; }
done
command -v hyperfine > /dev/null || { echo "course.sh: needs hyperfine (Debian package hyperfine)" >&2; exit 3; }
mpsim=$(cd "$(dirname "$mpsim")" && pwd)/$(basename "$mpsim")
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# one hyperfine run; prints "mean_ms sigma_ms min_ms"
measure() {
  hyperfine -N -w 3 -r "$runs" --export-json "$out/h.json" "$@" > /dev/null 2>&1
  /usr/bin/python3 -c 'import json,sys; r=json.load(open(sys.argv[1]))["results"][0]; print("%.2f %.2f %.2f" % (1e3*r["mean"], 1e3*r["stddev"], 1e3*r["min"]))' "$out/h.json"
}

echo "- date: $(date -u +%Y-%m-%dT%H:%M:%SZ); machine: $(nproc) CPUs, load $(cut -d' ' -f1 /proc/loadavg)"
echo "- mpsim: $mpsim ($("$mpsim" --version)); $runs runs each after 3 warm-up runs"
read -r tm ts tn <<< "$(measure /bin/true)"
echo "- process start (/bin/true): mean $tm ms, min $tn ms"
echo
echo "| file | steps | events | analysis [ms] | wall mean [ms] | sigma | min [ms] |"
echo "|---|---:|---:|---:|---:|---:|---:|"
worst=0
for f in "${files[@]}"; do
  stem=$(basename "$f" .dyn)
  d=$(dirname "$f")
  rm -rf "$out/o"
  (cd "$d" && "$mpsim" run "$stem.dyn" -o "$out/o" --quiet > /dev/null 2>&1) || true
  stats=$(/usr/bin/python3 -c '
import json, sys
try:
    d = json.load(open(sys.argv[1]))
except Exception:
    print("- - -"); sys.exit()
st = [a.get("statistics", {}) for a in d.get("analyses", [])]
steps = sum(s.get("steps", 0) for s in st); ev = sum(s.get("events", 0) for s in st)
wall = sum(s.get("wall_time_s", 0) for s in st)
print(steps, ev, "%.2f" % (1e3 * wall))' "$out/o/$stem.json")
  read -r mean sigma min <<< "$(cd "$d" && measure "$mpsim run $stem.dyn -o $out/o --quiet")"
  echo "| $stem | ${stats// / | } | $mean | $sigma | $min |"
  worst=$(/usr/bin/python3 -c "print(max($worst, $mean))")
done
echo
echo "slowest mean: $worst ms"
