#!/usr/bin/env bash
#SBATCH --job-name=dlsm-convergence
#SBATCH --ntasks=16
#SBATCH --time=04:00:00
#SBATCH --output=dlsm-convergence-%j.out
# The full accuracy study (make study-full) on the job's ranks. Output:
# docs/results/ and docs/ACCURACY.md of the checkout it runs in.
# Here without Slurm: NP=2 MODE=quick scripts/slurm/convergence.sbatch
set -euo pipefail
# The project: DLSM_ROOT if set (it must hold it), else this script's tree,
# else the directory sbatch was run from (sbatch runs a copy of the script
# from its spool, where the script's own path says nothing).
[ -z "${DLSM_ROOT:-}" ] || [ -f "$DLSM_ROOT/scripts/slurm/common.sh" ] || { echo "$0: DLSM_ROOT='$DLSM_ROOT' does not hold scripts/slurm/common.sh" >&2; exit 2; }
for ROOT in "${DLSM_ROOT:-}" "$(dirname "$0")/../.." "${SLURM_SUBMIT_DIR:-}"; do [ -n "$ROOT" ] && [ -f "$ROOT/scripts/slurm/common.sh" ] && break; done
[ -f "$ROOT/scripts/slurm/common.sh" ] || { echo "$0: cannot find the dlsm-petsc project (scripts/slurm/common.sh) in DLSM_ROOT='${DLSM_ROOT:-}', SLURM_SUBMIT_DIR='${SLURM_SUBMIT_DIR:-}' or beside the script: set DLSM_ROOT to the repository's directory, or submit from it" >&2; exit 2; }
source "$ROOT/scripts/slurm/common.sh"
NP=${NP:-${SLURM_NTASKS:-2}}
MODE=${MODE:-full}
cd "$ROOT"
python3 scripts/study.py "$MODE" --np "$NP" --bin "$BIN"
