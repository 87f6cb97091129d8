#!/usr/bin/env python3
"""Weak and strong scaling of the distributed layout on this machine (`make scaling`).

    scripts/scaling.py [--ranks 8] [--n-per-rank 5e4] [--n 4e5] [--layout distributed]
                       [--out out/scaling] [--csv docs/results]

Runs the batch scripts the way a user would outside Slurm (scripts/slurm/weak_scaling.sbatch
and strong_scaling.sbatch, square_hole, structure c, the batch solver options): weak scaling at
N_PER_RANK particles per rank and strong scaling at N particles, on 1, 2, 4, ... up to --ranks
ranks, one run at a time (above 2 ranks oversubscribed on a 2-core machine, so only the memory
columns mean much there). It copies their CSVs to --csv (weak_scaling.csv, strong_scaling.csv)
and prints a Markdown table of both (times, CG iterations, the largest rank's resident peak and
counted bytes of the project's own data at the end of the set-up and after assembly), then the
memory ratios issue 16 asks for: at fixed N, the largest rank's set-up bytes against 2 ranks'
(target 0.3x at 8 ranks, measured on 4e6 particles in docs/PERFORMANCE.md) and against N/p; in
weak scaling, the largest rank's bytes per own particle against one rank's. The assertions on
those ratios live in tests/distributed.rs (make test); this script reports.
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("--ranks", type=int, default=8)
ap.add_argument("--n-per-rank", default="5e4")
ap.add_argument("--n", default="4e5")
ap.add_argument("--layout", default="distributed", choices=["distributed", "replicated"])
ap.add_argument("--out", default=os.path.join(ROOT, "out", "scaling"))
ap.add_argument("--csv", default=os.path.join(ROOT, "docs", "results"))
a = ap.parse_args()

runs = {
    "weak": ("weak_scaling.sbatch", {"N_PER_RANK": a.n_per_rank}),
    "strong": ("strong_scaling.sbatch", {"N": a.n}),
}
tables = {}
for kind, (script, extra) in runs.items():
    out = os.path.join(a.out, kind)
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, MAX_RANKS=str(a.ranks), LAYOUT=a.layout, OUT=out, **extra)
    print(f"scaling.py: {kind} scaling ({script}, {extra}, up to {a.ranks} ranks) ...", file=sys.stderr)
    r = subprocess.run(["bash", os.path.join(ROOT, "scripts", "slurm", script)], env=env,
                       stdout=subprocess.DEVNULL)
    if r.returncode != 0:
        sys.exit(f"scaling.py: {script} failed (exit {r.returncode}); its logs are in {out}")
    path = os.path.join(out, f"{kind}.csv")
    with open(path) as f:
        tables[kind] = list(csv.DictReader(f))
    os.makedirs(a.csv, exist_ok=True)
    shutil.copy(path, os.path.join(a.csv, f"{kind}_scaling.csv"))

MB = 1e6
print(f"| run | ranks | particles | lattice stages (s) | assembly (s) | solver set-up (s) | solve (s) "
      f"| total (s) | CG its | resident peak, largest rank (MB) | project data, end of set-up (MB) "
      f"| after assembly (MB) | edge cut |")
print("| --- " * 13 + "|")
for kind, rows in tables.items():
    for row in rows:
        f = {k: float(v) for k, v in row.items()}
        lattice = f["lattice"] + f["triangulation"] + f["partition"]
        print(f"| {kind} | {int(f['ranks'])} | {int(f['particles']):,} | {lattice:.1f} | {f['assembly']:.1f} "
              f"| {f['solver_setup']:.1f} | {f['solve']:.1f} | {f['total']:.1f} | {int(f['iterations'])} "
              f"| {f['peak_rss_bytes_max_rank'] / MB:.0f} | {f['project_bytes_set_up_max_rank'] / MB:.1f} "
              f"| {f['project_bytes_after_assembly_max_rank'] / MB:.1f} | {int(f['edge_cut'])} |")

print()
strong = {int(r["ranks"]): r for r in tables["strong"]}
one = float(strong[1]["project_bytes_set_up_max_rank"])
for p in sorted(strong):
    b = float(strong[p]["project_bytes_set_up_max_rank"])
    vs2 = f", {b / float(strong[2]['project_bytes_set_up_max_rank']):.2f}x of 2 ranks'" if 2 in strong and p > 2 else ""
    print(f"strong, {p} rank(s): set-up bytes of the largest rank x p / one rank's = {b * p / one:.2f}{vs2}")
weak = {int(r["ranks"]): r for r in tables["weak"]}
per = {p: float(r["project_bytes_set_up_max_rank"]) / (float(r["particles"]) / p) for p, r in weak.items()}
for p in sorted(per):
    print(f"weak, {p} rank(s): {per[p]:.0f} set-up bytes per own particle on the largest rank, "
          f"{per[p] / per[min(per)]:.2f}x one rank's")
