#!/usr/bin/env python3
"""GAMG tuning for the DLSM stiffness matrix (issue "Scale and speed").

One option changed at a time from PETSc's GAMG defaults (block size 2 and
the rigid-body near-null space always on), then the best of each kind
combined; every variant on square_hole, structure c, 2 ranks, at N ~ 1e5
(median of REPEAT runs) and the leaders at N ~ 1e6. Reports set-up and
solve seconds, CG iterations at rtol 1e-8 and peak memory per particle.
The defaults are passed explicitly as `-pc_gamg_*` options so that the
table does not depend on what the program sets by default.

    scripts/gamg_tuning.py [--repeat R] [--big]   -> docs/GAMG.md, docs/results/gamg.csv
"""
import json, os, statistics, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.chdir(ROOT)
BIN, OUT = "target/release/dlsm-petsc", "out/gamg"
ENV = dict(os.environ)
# The one launcher (mpirun or srun; root allowed): scripts/launch.
LAUNCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "launch")
REPEAT = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
BIG = "--big" in sys.argv
AREA = 8400.0
# PETSc 3.18 GAMG defaults, spelled out.
PETSC_DEFAULT = ["-pc_gamg_threshold", "-1", "-pc_gamg_square_graph", "1", "-pc_gamg_agg_nsmooths", "1",
                 "-pc_gamg_coarse_eq_limit", "50", "-mg_levels_ksp_type", "chebyshev", "-mg_levels_pc_type", "jacobi",
                 "-mg_levels_ksp_max_it", "2"]
VARIANTS = [
    ("PETSc default", []),
    ("threshold 0", ["-pc_gamg_threshold", "0"]),
    ("threshold 0.01", ["-pc_gamg_threshold", "0.01"]),
    ("threshold 0.02", ["-pc_gamg_threshold", "0.02"]),
    ("threshold 0.05", ["-pc_gamg_threshold", "0.05"]),
    ("threshold 0.1", ["-pc_gamg_threshold", "0.1"]),
    ("square graph 0", ["-pc_gamg_square_graph", "0"]),
    ("square graph 2", ["-pc_gamg_square_graph", "2"]),
    ("unsmoothed aggregation", ["-pc_gamg_agg_nsmooths", "0"]),
    ("smoother sor", ["-mg_levels_pc_type", "sor"]),
    ("smoother steps 1", ["-mg_levels_ksp_max_it", "1"]),
    ("smoother steps 3", ["-mg_levels_ksp_max_it", "3"]),
    ("coarse eq limit 1000", ["-pc_gamg_coarse_eq_limit", "1000"]),
    ("coarse eq limit 5000", ["-pc_gamg_coarse_eq_limit", "5000"]),
]


def args_of(changes):
    a = list(PETSC_DEFAULT)
    for k in range(0, len(changes), 2):
        i = a.index(changes[k])
        a[i + 1] = changes[k + 1]
    return a


def run(tag, h, opts):
    out = os.path.join(OUT, tag)
    cmd = [LAUNCH, "2", BIN, "-case", "square_hole", "-h", "%.6g" % h, "-out", out] + opts
    p = subprocess.run(cmd, env=ENV, capture_output=True, text=True)
    if p.returncode != 0:
        print("FAILED", tag, p.stderr.strip().splitlines()[-1:])
        return None
    return json.load(open(os.path.join(out, "summary.json")))


def measure(name, changes, n, repeat):
    h = (0.98 * AREA / n) ** 0.5
    rs = [run(f"{abs(hash(name)) % 10**8}_{int(n)}_{k}", h, args_of(changes)) for k in range(repeat)]
    rs = [r for r in rs if r]
    if not rs:
        return None
    w = lambda r: r["wall_seconds"]["solver_setup"] + r["wall_seconds"]["solve"]
    r = sorted(rs, key=w)[len(rs) // 2]
    row = dict(variant=name, options=" ".join(changes), n=r["n_particles"], setup=r["wall_seconds"]["solver_setup"],
               solve=r["wall_seconds"]["solve"], both=w(r), it=r["iterations"],
               rss=r["peak_rss_bytes_total"] / r["n_particles"], failed=bool(r.get("fallback")))
    print(f"{name:34s} N={row['n']:8d} setup {row['setup']:6.2f} solve {row['solve']:6.2f} its {row['it']:3d} "
          f"{row['rss']:6.0f} B/particle{' GAMG FAILED' if row['failed'] else ''}", flush=True)
    return row


os.makedirs(OUT, exist_ok=True)
rows = [measure(n, c, 1e5, REPEAT) for n, c in VARIANTS]
rows = [r for r in rows if r]
base = rows[0]
# Combine the best change of each kind that beat the default on set-up + solve.
kinds = {}
for (name, changes), r in zip(VARIANTS[1:], rows[1:]):
    key = changes[0]
    if not r["failed"] and r["both"] < base["both"] and (key not in kinds or r["both"] < kinds[key][1]["both"]):
        kinds[key] = (changes, r)
combo = [x for k in kinds.values() for x in k[0]]
combos = []
if len(kinds) > 1:
    combos.append(("combined: " + ", ".join(k[1]["variant"] for k in kinds.values()), combo))
    # and each combination leaving one change out
    for drop in kinds:
        rest = [x for k, v in kinds.items() if k != drop for x in v[0]]
        combos.append((f"combined without {kinds[drop][1]['variant']}", rest))
for name, c in combos:
    r = measure(name, c, 1e5, REPEAT)
    if r:
        rows.append(r)
ok = [r for r in rows if not r["failed"]]
best = min(ok, key=lambda r: r["both"])
big = []
if BIG:
    leaders = [rows[0], best] + [r for r in sorted(ok, key=lambda r: r["both"]) if r is not best and r is not rows[0]][:2]
    for r in leaders:
        b = measure(r["variant"], r["options"].split(), 1e6, 1)
        if b:
            big.append(b)
os.makedirs("docs/results", exist_ok=True)
with open("docs/results/gamg.csv", "w") as f:
    keys = list(rows[0].keys())
    f.write(",".join(keys) + "\n")
    for r in rows + big:
        f.write(",".join(str(r[k]) for k in keys) + "\n")
md = ["# GAMG tuning", "",
      f"Regenerated by `scripts/gamg_tuning.py` ({'with' if BIG else 'without'} `--big`): square_hole, structure c,",
      f"2 ranks, CG at rtol 1e-8 (unpreconditioned norm), block size 2 and rigid-body near-null space always;",
      f"median of {REPEAT} runs at N ~ 1e5, one run at N ~ 1e6. One option changed at a time from PETSc 3.18's",
      "defaults, then the winners of each kind combined. Set-up is KSPSetUp (graph, aggregation, prolongators,",
      "Galerkin products, Chebyshev eigenvalue estimates); memory is the peak over the run, summed over ranks.", "",
      "| variant | options | N | set-up s | solve s | set-up + solve s | CG its | peak bytes / particle |",
      "| --- | --- | --- | --- | --- | --- | --- | --- |"]
for r in rows + big:
    if r["failed"]:
        md.append(f"| {r['variant']} | `{r['options']}` | {r['n']} | - | - | - | GAMG set-up failed (MUMPS fallback ran) | {r['rss']:.0f} |")
        continue
    md.append(f"| {r['variant']} | `{r['options'] or '(none)'}` | {r['n']} | {r['setup']:.2f} | {r['solve']:.2f} | {r['both']:.2f} | "
              f"{r['it']} | {r['rss']:.0f} |")
md += ["", f"Fastest at N ~ 1e5: **{best['variant']}** (`{best['options']}`), {base['both'] / best['both']:.2f}x the PETSc default's",
       "set-up + solve."]
open("docs/GAMG.md", "w").write("\n".join(md) + "\n")
print("\n".join(md))
