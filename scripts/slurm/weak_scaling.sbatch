#!/usr/bin/env bash
#SBATCH --job-name=dlsm-weak
#SBATCH --ntasks=64
#SBATCH --time=01:00:00
#SBATCH --output=dlsm-weak-%j.out
# Weak scaling: N_PER_RANK particles per rank of square_hole on 1, 2, 4, ...
# up to MAX_RANKS ranks. Output: $OUT/weak.csv.
# Here without Slurm: MAX_RANKS=2 N_PER_RANK=5e4 scripts/slurm/weak_scaling.sbatch
set -euo pipefail
# The project: DLSM_ROOT if set (it must hold it), else this script's tree,
# else the directory sbatch was run from (sbatch runs a copy of the script
# from its spool, where the script's own path says nothing).
[ -z "${DLSM_ROOT:-}" ] || [ -f "$DLSM_ROOT/scripts/slurm/common.sh" ] || { echo "$0: DLSM_ROOT='$DLSM_ROOT' does not hold scripts/slurm/common.sh" >&2; exit 2; }
for ROOT in "${DLSM_ROOT:-}" "$(dirname "$0")/../.." "${SLURM_SUBMIT_DIR:-}"; do [ -n "$ROOT" ] && [ -f "$ROOT/scripts/slurm/common.sh" ] && break; done
[ -f "$ROOT/scripts/slurm/common.sh" ] || { echo "$0: cannot find the dlsm-petsc project (scripts/slurm/common.sh) in DLSM_ROOT='${DLSM_ROOT:-}', SLURM_SUBMIT_DIR='${SLURM_SUBMIT_DIR:-}' or beside the script: set DLSM_ROOT to the repository's directory, or submit from it" >&2; exit 2; }
source "$ROOT/scripts/slurm/common.sh"
N_PER_RANK=${N_PER_RANK:-1e6}
MAX_RANKS=${MAX_RANKS:-${SLURM_NTASKS:-2}}
OUT=${OUT:-$ROOT/out/weak}
mkdir -p "$OUT"
echo "$SCALING_HEADER" > "$OUT/weak.csv"
r=1
while [ "$r" -le "$MAX_RANKS" ]; do
  H=$(h_for "$(python3 -c "print($N_PER_RANK * $r)")" 8400)
  run_logged "$OUT/np$r.log" "$r" -case square_hole -h "$H" -lattice_layout "$LAYOUT" -options_file "$OPTS" -log_view ":$OUT/np$r.log_view.txt" -out "$OUT/np$r"
  scaling_row "$OUT/np$r/summary.json" "$r" >> "$OUT/weak.csv"
  r=$((r * 2))
done
require_rows "$OUT/weak.csv"
cat "$OUT/weak.csv"
