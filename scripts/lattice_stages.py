#!/usr/bin/env python3
"""Times the lattice stages (lattice, triangulation, partition) on 1 and 2 ranks (issue 16).

    scripts/lattice_stages.py [--case square_hole] [--h 0.04535] [--rounds 3]
                              [--bin target/release/dlsm-petsc] [--distributed]

Runs 1 rank, 2 ranks with METIS and 2 ranks with the Hilbert parts (with --distributed also
2 ranks in the distributed layout, -lattice_layout distributed), alternated (the order
reversed every other round), and stops each run once its three lattice stages have ended: the stage
times come from the progress lines on stderr, so the solve is never paid for. Before the next
run starts it waits until the last one's processes have exited (a 4e6-particle run frees about
10 GB, and a run that overlaps that is slowed). Prints each run and the medians, and the
1-rank / 2-rank ratios of the lattice stages' sum (docs/PERFORMANCE.md).
"""
import argparse
import os
import re
import signal
import statistics
import subprocess
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("--case", default="square_hole")
ap.add_argument("--h", default="0.04535")
ap.add_argument("--rounds", type=int, default=3)
ap.add_argument("--bin", default=os.path.join(ROOT, "target/release/dlsm-petsc"))
ap.add_argument("--distributed", action="store_true")
a = ap.parse_args()
env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
STAGES = ("lattice", "triangulation", "partition")
work = tempfile.mkdtemp(prefix="lattice_stages_")


def run(ranks, partitioner, k):
    layout = ["-lattice_layout", "distributed"] if partitioner == "distributed" else []
    cmd = [os.path.join(ROOT, "scripts/launch"), str(ranks), a.bin, "-case", a.case, "-h", a.h,
           "-partitioner", "hilbert" if layout else partitioner, "-out", os.path.join(work, f"run{k}")] + layout
    p = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                         start_new_session=True)
    t = {}
    for line in p.stderr:
        m = re.search(r"\] (\w+) done in ([0-9.]+) s", line)
        if m:
            t[m.group(1)] = float(m.group(2))
        if all(s in t for s in STAGES):
            break
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    while subprocess.run(["pgrep", "-f", f"{a.bin} -case"], capture_output=True).stdout:
        time.sleep(1)
    time.sleep(5)
    if not all(s in t for s in STAGES):
        raise SystemExit(f"lattice_stages.py: {' '.join(cmd)} ended before its lattice stages")
    return t


configs = [(1, "metis"), (2, "metis"), (2, "hilbert")] + ([(2, "distributed")] if a.distributed else [])
res = {c: [] for c in configs}
k = 0
for r in range(a.rounds):
    for c in (configs if r % 2 == 0 else configs[::-1]):
        t = run(*c, k)
        k += 1
        res[c].append(t)
        print(f"round {r}: {c[0]} rank(s), {c[1]}: " + ", ".join(f"{s} {t[s]:.2f}" for s in STAGES)
              + f"; sum {sum(t[s] for s in STAGES):.2f} s", flush=True)
med = {c: statistics.median(sum(t[s] for s in STAGES) for t in v) for c, v in res.items()}
for c, v in res.items():
    print(f"{c[0]} rank(s), {c[1]}: median " + ", ".join(f"{s} {statistics.median(t[s] for t in v):.2f}" for s in STAGES)
          + f"; sum {med[c]:.2f} s" + ("" if c[0] == 1 else f"; 1 rank / this: {med[(1, 'metis')] / med[c]:.2f}x"))
