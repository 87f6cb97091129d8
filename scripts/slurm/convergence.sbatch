#!/usr/bin/env bash
#SBATCH --job-name=dlsm-convergence
#SBATCH --ntasks=16
#SBATCH --time=04:00:00
#SBATCH --output=dlsm-convergence-%j.out
# The full accuracy study (make study-full) on the job's ranks. Output:
# docs/results/ and docs/ACCURACY.md of the checkout it runs in.
# Here without Slurm: NP=2 MODE=quick scripts/slurm/convergence.sbatch
source "$(dirname "$0")/common.sh"
NP=${NP:-${SLURM_NTASKS:-2}}
MODE=${MODE:-full}
cd "$ROOT"
python3 scripts/study.py "$MODE" --np "$NP" --bin "$BIN"
