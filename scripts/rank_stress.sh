#!/usr/bin/env bash
# Runs square_hole RUNS times on each of the rank counts given (default 3 4),
# each under a timeout, and counts exits: 0 (ok), 124 (a hang: timeout),
# anything else (a failure). A batch job that hangs burns its allocation, so
# the target is no 124 at all.
#   RUNS=50 scripts/rank_stress.sh 3 4
set -uo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/dlsm-petsc}
RUNS=${RUNS:-50}
TIMEOUT=${TIMEOUT:-60}
OUT=${OUT:-out/rank_stress}
mkdir -p "$OUT"
status=0
for np in "${@:-3 4}"; do
  for np1 in $np; do
    ok=0; hang=0; fail=0
    for i in $(seq 1 "$RUNS"); do
      timeout "$TIMEOUT" scripts/launch "$np1" "$BIN" -case square_hole -out "$OUT/np$np1" > "$OUT/np$np1.log" 2>&1
      case $? in
        0) ok=$((ok + 1)) ;;
        124) hang=$((hang + 1)); cp "$OUT/np$np1.log" "$OUT/np$np1.hang$i.log" ;;
        *) fail=$((fail + 1)); cp "$OUT/np$np1.log" "$OUT/np$np1.fail$i.log" ;;
      esac
    done
    echo "np $np1: $RUNS runs: $ok ok, $hang hangs (timeout ${TIMEOUT}s), $fail failures"
    [ $((hang + fail)) -eq 0 ] || status=1
  done
done
exit $status
