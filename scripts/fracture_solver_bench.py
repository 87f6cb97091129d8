#!/usr/bin/env python3
"""Direct against iterative re-solves in a fracture run (-fracture_solver
direct|iterative; docs/FRACTURE_ENERGY.md, "Direct against iterative
re-solves"): notched_tension on structure c with the fracture energy
criterion, event by event, on 2 ranks, at each h. The two solvers run
alternately, REPS times each, and the table gives the median seconds per
solve of each, their ratio, CG's iterations per solve, and whether the two
broke the same bonds in the same order (the script exits 1 if they did not).

    scripts/fracture_solver_bench.py [--hs 0.02,0.01,0.005] [--reps 3] [--bin target/release/dlsm-petsc]

Runs at h <= 0.005 are done once whatever --reps says (minutes each). One
run at a time; nothing else should run while it does (2-core machine).
"""
import json, os, statistics, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
arg = lambda k, d: sys.argv[sys.argv.index(k) + 1] if k in sys.argv else d
BIN = arg("--bin", os.path.join(ROOT, "target/release/dlsm-petsc"))
HS = [float(h) for h in arg("--hs", "0.02,0.01,0.005").split(",")]
REPS = int(arg("--reps", "3"))
LAUNCH = os.path.join(ROOT, "scripts", "launch")
OUT = os.path.join(ROOT, "out", "fracture_solver_bench")
BASE = ["-case", "notched_tension", "-structure", "c", "-fracture_energy", "0.002"]


def run(h, solver, rep):
    out = os.path.join(OUT, f"{solver}_{h}_{rep}")
    p = subprocess.run([LAUNCH, "2", BIN] + BASE + ["-h", repr(h), "-fracture_solver", solver, "-out", out],
                       capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        sys.exit(f"h = {h}, {solver}: exit {p.returncode}: {p.stderr.strip()[-400:]}")
    s = json.load(open(os.path.join(out, "summary.json")))
    if s["fracture"]["solver_used"] != solver:
        sys.exit(f"h = {h}: asked for {solver}, ran {s['fracture']['solver_used']}")
    return s


print("| particles (h) | breaks | direct (s per solve) | iterative (s per solve) | iterative / direct | CG iterations per solve | same breaks | peaks differ by |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
ok = True
for h in HS:
    reps = REPS if h > 0.005 else 1
    runs = {"direct": [], "iterative": []}
    for rep in range(reps):
        for solver in ("direct", "iterative"):
            runs[solver].append(run(h, solver, rep))
    per = {k: statistics.median(s["fracture"]["seconds_per_solve"] for s in v) for k, v in runs.items()}
    d, i = runs["direct"][0], runs["iterative"][0]
    fd, fi = d["fracture"], i["fracture"]
    same = fd["broken_order"] == fi["broken_order"]
    ok &= same
    print(f"| {d['n_particles']:,} ({h}) | {fd['broken_bonds']} | {per['direct']:.4g} | {per['iterative']:.4g} | "
          f"{per['iterative'] / per['direct']:.2f} | {fi['iterations_total'] / fi['solves']:.0f} | "
          f"{'yes' if same else 'NO'} | {abs(fd['peak_reaction'] / fi['peak_reaction'] - 1):.1e} |", flush=True)
print(f"\n(median of {REPS} alternated runs at h > 0.005, one run each below; 2 ranks)")
sys.exit(0 if ok else 1)
