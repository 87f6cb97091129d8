# Shared by the batch scripts: how to launch N ranks here or under Slurm.
# Under Slurm (SLURM_JOB_ID set and srun present) it uses srun; otherwise
# mpirun (with --oversubscribe, so more ranks than cores still run, slowly).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BIN=${BIN:-$ROOT/target/release/dlsm-petsc}
OPTS=${OPTS:-$ROOT/scripts/slurm/solver.opts}
# The lattice layout of the scaling runs: replicated (default) or distributed
# (each rank builds only its part of the lattice; README, -lattice_layout).
LAYOUT=${LAYOUT:-replicated}
launch() { # ranks args...  (scripts/launch: srun under Slurm, mpirun otherwise)
  local n=$1; shift
  "$ROOT/scripts/launch" "$n" "$BIN" "$@"
}
# h that gives about N particles on AREA (structure c: 0.98 h^2 per particle, measured).
h_for() { python3 -c "print('%.6g' % ((0.98 * $2 / $1) ** 0.5))"; }
# A run that failed stops the job with its log named (set -e alone would
# stop it silently); a CSV without result rows is a failure too.
run_logged() { # log ranks args...
  local log=$1; shift
  launch "$@" > "$log" 2>&1 || { echo "$0: the run on $1 rank(s) failed (exit $?): see $log" >&2; tail -5 "$log" >&2; exit 1; }
}
require_rows() { # csv
  [ "$(wc -l < "$1")" -gt 1 ] || { echo "$0: $1 has no result rows" >&2; exit 1; }
}
# The scaling CSVs' header and one row from a run's summary.json (the
# stage times, CG iterations, resident memory summed and of the largest
# rank, and the counted bytes of the project's own data on the largest rank
# at the end of the set-up and after assembly, and the partition's edge
# cut; docs/PERFORMANCE.md).
SCALING_HEADER="ranks,particles,lattice,triangulation,partition,assembly,solver_setup,solve,output,total,iterations,peak_rss_bytes_total,peak_rss_bytes_max_rank,project_bytes_set_up_max_rank,project_bytes_after_assembly_max_rank,edge_cut"
scaling_row() { # summary.json ranks
  python3 - "$1" "$2" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); w = s["wall_seconds"]; b = s["project_bytes"]
print(",".join(str(v) for v in [sys.argv[2], s["n_particles"]]
      + [w[k] for k in ("lattice", "triangulation", "partition", "assembly", "solver_setup", "solve", "output", "total")]
      + [s["iterations"], s["peak_rss_bytes_total"], s["peak_rss_bytes_max_rank"],
         b["set_up"]["max_rank"], b["after_assembly"]["max_rank"], s["partition"]["edge_cut"]]))
PY
}
