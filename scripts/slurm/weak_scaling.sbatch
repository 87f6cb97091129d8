#!/usr/bin/env bash
#SBATCH --job-name=dlsm-weak
#SBATCH --ntasks=64
#SBATCH --time=01:00:00
#SBATCH --output=dlsm-weak-%j.out
# Weak scaling: N_PER_RANK particles per rank of square_hole on 1, 2, 4, ...
# up to MAX_RANKS ranks. Output: $OUT/weak.csv.
# Here without Slurm: MAX_RANKS=2 N_PER_RANK=5e4 scripts/slurm/weak_scaling.sbatch
source "$(dirname "$0")/common.sh"
N_PER_RANK=${N_PER_RANK:-1e6}
MAX_RANKS=${MAX_RANKS:-${SLURM_NTASKS:-2}}
OUT=${OUT:-$ROOT/out/weak}
mkdir -p "$OUT"
echo "ranks,particles,lattice,partition,assembly,solve,output,total,iterations,peak_rss_bytes_total" > "$OUT/weak.csv"
r=1
while [ "$r" -le "$MAX_RANKS" ]; do
  H=$(h_for "$(python3 -c "print($N_PER_RANK * $r)")" 8400)
  launch "$r" -case square_hole -h "$H" -options_file "$OPTS" -log_view ":$OUT/np$r.log_view.txt" -out "$OUT/np$r" > "$OUT/np$r.log" 2>&1
  python3 - "$OUT/np$r/summary.json" "$r" >> "$OUT/weak.csv" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); w = s["wall_seconds"]
print(",".join(str(v) for v in [sys.argv[2], s["n_particles"], w["lattice"], w["partition"], w["assembly"], w["solve"], w["output"], w["total"], s["iterations"], s["peak_rss_bytes_total"]]))
PY
  r=$((r * 2))
done
cat "$OUT/weak.csv"
