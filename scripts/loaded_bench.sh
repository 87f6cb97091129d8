#!/usr/bin/env bash
# How a small run fares on a loaded, oversubscribed machine (the condition
# under which `make test` runs a 3-rank test beside another test):
#   scripts/loaded_bench.sh [-r REPS] BIN [BIN...]
# For each load (two busy shell loops; a 2-rank dlsm-petsc job run over and
# over with the first BIN), started in this script's session as a
# concurrent test's would be (a load in a session of its own gets half the
# machine under the kernel's autogroup scheduling, and hides the effect) it runs square_hole at h = 1 in the
# distributed layout on 3 and 2 ranks with every BIN in turn, REPS times
# (default 3), and prints one line per run: load, binary, ranks, exit code,
# wall seconds and the calibration stage's seconds (summary.json). Give a
# build from before a change and one after it to compare them in one run.
set -euo pipefail
cd "$(dirname "$0")/.."
reps=3
if [ "${1:-}" = -r ]; then reps=$2; shift 2; fi
if [ $# -lt 1 ]; then echo "usage: scripts/loaded_bench.sh [-r REPS] BIN [BIN...]" >&2; exit 2; fi
for b in "$@"; do [ -x "$b" ] || { echo "scripts/loaded_bench.sh: $b is not an executable" >&2; exit 2; }; done
tmp=$(mktemp -d)
load_pids=()
stop_load() {
  for p in "${load_pids[@]}"; do
    pkill -P "$p" 2>/dev/null || true
    kill "$p" 2>/dev/null || true
  done
  load_pids=()
  wait 2>/dev/null || true
}
trap 'stop_load; rm -rf "$tmp"' EXIT
printf '%-6s %-40s %5s %4s %8s %8s\n' load binary ranks rc wall_s calib_s
for load in spin mpi; do
  if [ $load = spin ]; then
    for _ in 1 2; do bash -c 'while :; do :; done' & load_pids+=($!); done
  else
    bash -c "while :; do scripts/launch 2 '$1' -case square_hole -h 0.1 -out '$tmp/load' >/dev/null 2>&1; done" &
    load_pids+=($!)
  fi
  sleep 3
  for _ in $(seq "$reps"); do
    for np in 3 2; do
      for b in "$@"; do
        rm -rf "$tmp/run"
        t0=$(date +%s.%N)
        rc=0
        timeout 300 scripts/launch $np "$b" -case square_hole -h 1 -lattice_layout distributed -out "$tmp/run" >/dev/null 2>&1 || rc=$?
        t=$(echo "$(date +%s.%N) - $t0" | bc)
        c=$(python3 -c "import json,sys;print(round(json.load(open(sys.argv[1]))['wall_seconds']['calibration'],2))" "$tmp/run/summary.json" 2>/dev/null || echo -)
        printf '%-6s %-40s %5s %4s %8.2f %8s\n' $load "$b" $np $rc "$t" "$c"
      done
    done
  done
  stop_load
done
