#!/usr/bin/env python3
"""Memory and time of the two lattice layouts at a fixed size on several rank counts (issue 16).

    scripts/layout_scaling.py [--case square_hole] [--h 0.1434] [--ranks 1,2,4,8]
                              [--layouts replicated,distributed] [--bin target/release/dlsm-petsc]
                              [--extra "-csv_max_particles 0 -hdf5"]

Runs the case once per (ranks, layout), one run at a time (ranks above 2 oversubscribed on this
2-core machine), every run with -partitioner hilbert so that both layouts solve the same
partition, and prints one row per run from its summary.json: the counted bytes of the project's
own data on the largest rank at the end of the set-up, after assembly and at the output (project_bytes;
PETSc's matrix and preconditioner are not in them; the output's includes particles.csv's rows and,
in the distributed layout, rank 0's gathered particles and displacements), the largest rank's peak resident memory (at the end of the lattice stage, the generation's
peak, and over the whole run), the lattice
stages (lattice + partition + triangulation) and the whole run's wall time. Then, per layout,
the largest rank's set-up bytes against the first rank count's. --h 0.1434 is about 4e5
particles on square_hole, 0.04535 about 4e6.
"""
import argparse
import json
import os
import shutil
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("--case", default="square_hole")
ap.add_argument("--h", default="0.1434")
ap.add_argument("--ranks", default="1,2,4,8")
ap.add_argument("--layouts", default="replicated,distributed")
ap.add_argument("--bin", default=os.path.join(ROOT, "target/release/dlsm-petsc"))
ap.add_argument("--extra", default="", help="more options for every run, e.g. '-csv_max_particles 0 -hdf5'")
a = ap.parse_args()
env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
work = tempfile.mkdtemp(prefix="layout_scaling_")
rows = []
print("| layout | ranks | particles | set-up bytes, largest rank (B/particle) | after assembly (B/particle) "
      "| output (B/particle) | peak RSS after generation, largest rank (MB) | peak RSS, largest rank (MB) "
      "| lattice stages (s) | total (s) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for layout in a.layouts.split(","):
    for ranks in [int(r) for r in a.ranks.split(",")]:
        out = os.path.join(work, f"{layout}_{ranks}")
        cmd = [os.path.join(ROOT, "scripts/launch"), str(ranks), a.bin, "-case", a.case, "-h", a.h,
               "-partitioner", "hilbert", "-lattice_layout", layout, "-out", out] + a.extra.split()
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if r.returncode == 0:
            s = json.load(open(os.path.join(out, "summary.json")))
            shutil.rmtree(out)  # a 4e6-particle result is about 1 GB
        if r.returncode != 0:
            raise SystemExit(f"layout_scaling.py: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
        n = s["n_particles"]
        pb = s["project_bytes"]
        w = s["wall_seconds"]
        stages = sum(w.get(k, 0.0) for k in ("lattice", "partition", "triangulation"))
        row = dict(layout=layout, ranks=ranks, n=n, setup=pb["set_up"]["max_rank"],
                   kept=pb["after_assembly"]["max_rank"], out=pb["output"]["max_rank"], rss=s["peak_rss_bytes_max_rank"],
                   gen=s["peak_rss_bytes_after_stage"]["lattice"]["max_rank"],
                   stages=stages, total=w["total"], fp=s["lattice_fingerprint"])
        rows.append(row)
        print(f"| {layout} | {ranks} | {n} | {row['setup']} ({row['setup'] / n:.0f}) | {row['kept']} ({row['kept'] / n:.0f}) "
              f"| {row['out'] / n:.0f} | {row['gen'] / 1e6:.0f} | {row['rss'] / 1e6:.0f} | {stages:.2f} | {row['total']:.2f} |", flush=True)
print()
for layout in a.layouts.split(","):
    rs = [r for r in rows if r["layout"] == layout]
    base = rs[0]
    print(f"{layout}: set-up bytes of the largest rank against {base['ranks']} rank(s): "
          + ", ".join(f"{r['ranks']} ranks {r['setup'] / base['setup']:.2f}x" for r in rs[1:]))
fps = {r["fp"] for r in rows}
print(f"lattice fingerprints: {'all equal' if len(fps) == 1 else 'DIFFER: ' + ', '.join(sorted(fps))}")
