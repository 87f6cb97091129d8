#!/usr/bin/env python3
"""Where a cantilever_exact result is too stiff or too soft (issue 13, docs/SEEDS.md).

    scripts/bending_profile.py OUT_DIR [OUT_DIR ...]

For each finished cantilever_exact run (its particles.csv) prints:
- compliance: sum(u . u_exact) / sum(u_exact . u_exact) - 1 over all particles
  (+ = the lattice is softer than the exact field, - = stiffer);
- the section rotation at x in [2, 4) against the exact one (the root: what the
  clamped end's layer of the lattice does to the whole beam);
- the bending compliance of four segments along the beam: the slope of the
  section rotation theta(x) = d u_x / d y (per 2-unit slice, by least squares on
  y, 1, y^3 and (x - mean x) y) against x, lattice over exact, minus 1.
The scene's own numbers (L = 48, D = 12, E = 3e7, nu = 0.3, P = -1000) are used.
Plain Python, no NumPy.
"""
import csv
import sys

P, L, D, E, NU = -1000.0, 48.0, 12.0, 3e7, 0.3
I = D**3 / 12


def exact(x, y):
    ux = -P * y * ((6 * L - 3 * x) * x + (2 + NU) * (y * y - D * D / 4)) / (6 * E * I)
    uy = P * (3 * NU * y * y * (L - x) + (4 + 5 * NU) * D * D * x / 4 + (3 * L - x) * x * x) / (6 * E * I)
    return ux, uy


def lstsq(rows, rhs):
    """Least squares by the normal equations (small, well-scaled systems)."""
    n = len(rows[0])
    a = [[sum(r[i] * r[j] for r in rows) for j in range(n)] for i in range(n)]
    b = [sum(r[i] * v for r, v in zip(rows, rhs)) for i in range(n)]
    for c in range(n):
        p = max(range(c, n), key=lambda k: abs(a[k][c]))
        a[c], a[p], b[c], b[p] = a[p], a[c], b[p], b[c]
        for k in range(c + 1, n):
            f = a[k][c] / a[c][c]
            for j in range(c, n):
                a[k][j] -= f * a[c][j]
            b[k] -= f * b[c]
    x = [0.0] * n
    for c in reversed(range(n)):
        x[c] = (b[c] - sum(a[c][j] * x[j] for j in range(c + 1, n))) / a[c][c]
    return x


def slope(xs, ys):
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def profile(d):
    pts = [(float(r["x"]), float(r["y"]), float(r["ux"]), float(r["uy"]))
           for r in csv.DictReader(open(f"{d}/particles.csv"))]
    num = den = 0.0
    for x, y, ux, uy in pts:
        ex, ey = exact(x, y)
        num += ux * ex + uy * ey
        den += ex * ex + ey * ey
    mids, lat, ext = [], [], []
    for x0 in range(0, 48, 2):
        s = [p for p in pts if x0 <= p[0] < x0 + 2]
        mx = sum(p[0] for p in s) / len(s)
        rows = [(p[1], 1.0, p[1] ** 3, (p[0] - mx) * p[1]) for p in s]
        mids.append(x0 + 1)
        lat.append(lstsq(rows, [p[2] for p in s])[0])
        ext.append(lstsq(rows, [exact(p[0], p[1])[0] for p in s])[0])
    seg = []
    for lo, hi in ((2, 10), (10, 20), (20, 30), (30, 46)):
        k = [i for i, m in enumerate(mids) if lo <= m < hi]
        seg.append(slope([mids[i] for i in k], [lat[i] for i in k])
                   / slope([mids[i] for i in k], [ext[i] for i in k]) - 1)
    return num / den - 1, lat[1] / ext[1] - 1, seg


print("run | compliance % | root rotation % (x in [2, 4)) | bending compliance % in x [2,10) [10,20) [20,30) [30,46)")
for d in sys.argv[1:]:
    c, root, seg = profile(d)
    print(f"{d} | {100 * c:+.2f} | {100 * root:+.1f} | " + " ".join(f"{100 * v:+.1f}" for v in seg))
