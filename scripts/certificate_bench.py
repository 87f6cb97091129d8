#!/usr/bin/env python3
"""Benchmarks of issue "Negative shear springs at scale" (docs/PERFORMANCE.md,
section "k_s < 0 at scale"): square_hole nu = 0.2 and 0.4 (plane stress) and
beam_bending plane strain nu = 0.3 at about 1e5, 1e6 and 4e6 particles on 2
ranks, with the default springs (k_s >= 0 and the bulk term: no check
needed) and the paper's springs (k_s < 0: the LOBPCG + GAMG certificate,
then CG + GAMG, or a refusal). Prints one markdown table row per run: wall
seconds of the whole run, the solve and the certificate, the largest
rank's peak resident memory, and what the check decided.

    scripts/certificate_bench.py [--sizes 1e5,1e6,4e6] [--springs default,paper] [--bin target/release/dlsm-petsc]

One run at a time; nothing else should run while it does (2-core machine).
"""
import json, os, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = sys.argv[sys.argv.index("--bin") + 1] if "--bin" in sys.argv else os.path.join(ROOT, "target/release/dlsm-petsc")
SIZES = sys.argv[sys.argv.index("--sizes") + 1].split(",") if "--sizes" in sys.argv else ["1e5", "1e6", "4e6"]
LAUNCH = os.path.join(ROOT, "scripts", "launch")
OUT = os.path.join(ROOT, "out", "certificate_bench")
# h for the sizes (particles scale as 1/h^2): square_hole 1.0e6 at h =
# 0.0907, beam_bending 1.0e6 at h = 0.125.
H = {"square_hole": 0.0907, "beam_bending": 0.125}
PAPER = ["-springs", "paper", "-calibrate", "0", "-bulk", "0", "-stability_check", "certificate"]
SPRINGS = sys.argv[sys.argv.index("--springs") + 1].split(",") if "--springs" in sys.argv else ["default", "paper"]
CASES = [
    ("square_hole", "stress", 0.2),
    ("square_hole", "stress", 0.4),
    ("beam_bending", "strain", 0.3),
]


def run(tag, args):
    out = os.path.join(OUT, tag)
    t = time.time()
    p = subprocess.run([LAUNCH, "2", BIN] + args + ["-out", out], capture_output=True, text=True, cwd=ROOT)
    wall = time.time() - t
    if p.returncode != 0:
        line = [l for l in p.stderr.splitlines() if "error" in l]
        return {"_wall": wall, "_error": (line[0] if line else p.stderr[-300:])[:160]}
    s = json.load(open(os.path.join(out, "summary.json")))
    s["_wall"] = wall
    return s


print("| case | plane, nu | springs | particles | check | solver | wall s | solve s | certificate s (its) | lambda_min >= | peak RSS max rank (GB) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for size in SIZES:
    f = (1e6 / float(size)) ** 0.5
    for case, plane, nu in CASES:
        h = H[case] * f
        for springs in SPRINGS:
            args = ["-case", case, "-h", f"{h:.5g}", "-plane", plane, "-nu", str(nu)]
            if springs == "paper":
                args += PAPER
            tag = f"{case}_{plane}_{nu}_{springs}_{size}"
            s = run(tag, args)
            if "_error" in s:
                print(f"| {case} | {plane} {nu} | {springs} | ~{size} | refused | - | {s['_wall']:.1f} | - | - | - | - |  <!-- {s['_error']} -->")
                continue
            c = s.get("stability_check", {})
            cert = c.get("seconds")
            its = c.get("iterations")
            ws = s.get("wall_seconds", {})
            rss = s.get("peak_rss_bytes_max_rank", 0) / 1e9
            print(f"| {case} | {plane} {nu} | {springs} | {s['n_particles']} | {c.get('verdict', c.get('method', '-')[:30])} | "
                  f"{s['ksp_type']} + {s['pc_type']} | {s['_wall']:.1f} | {ws.get('solve', 0):.1f} | "
                  f"{'-' if cert is None else f'{cert:.1f} ({its})'} | "
                  f"{'-' if c.get('lower_bound') is None else '%.3e' % c['lower_bound']} | {rss:.2f} |", flush=True)
