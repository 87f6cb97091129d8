#!/usr/bin/env python3
"""Write a Gmsh .msh 4.1 (ASCII) file of a rectangle cut into nx x ny cells,
each split into two triangles along alternating diagonals, with physical
groups "bottom", "right", "top", "left" (lines) and "origin" (the corner
x0, y0). Usage:

    scripts/structured_msh.py X0 Y0 X1 Y1 NX NY OUT.msh
"""
import sys


def main():
    if len(sys.argv) != 8:
        sys.exit(__doc__)
    x0, y0, x1, y1 = map(float, sys.argv[1:5])
    nx, ny = int(sys.argv[5]), int(sys.argv[6])
    out = sys.argv[7]
    tag = lambda i, j: j * (nx + 1) + i + 1
    nodes = [(tag(i, j), x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny)
             for j in range(ny + 1) for i in range(nx + 1)]
    tris = []
    for j in range(ny):
        for i in range(nx):
            a, b, c, d = tag(i, j), tag(i + 1, j), tag(i + 1, j + 1), tag(i, j + 1)
            if (i + j) % 2 == 0:
                tris += [(a, b, c), (a, c, d)]
            else:
                tris += [(a, b, d), (b, c, d)]
    sides = {
        1: ("bottom", [(tag(i, 0), tag(i + 1, 0)) for i in range(nx)]),
        2: ("right", [(tag(nx, j), tag(nx, j + 1)) for j in range(ny)]),
        3: ("top", [(tag(i + 1, ny), tag(i, ny)) for i in range(nx)]),
        4: ("left", [(tag(0, j + 1), tag(0, j)) for j in range(ny)]),
    }
    w = []
    w += ["$MeshFormat", "4.1 0 8", "$EndMeshFormat"]
    w += ["$PhysicalNames", "5"] + [f'1 {k} "{v[0]}"' for k, v in sides.items()] + ['0 5 "origin"', "$EndPhysicalNames"]
    w += ["$Entities", "1 4 1 0", f"1 {x0} {y0} 0 1 5"]
    for k in sides:
        w.append(f"{k} {x0} {y0} 0 {x1} {y1} 0 1 {k} 0")
    w += [f"1 {x0} {y0} 0 {x1} {y1} 0 0 0", "$EndEntities"]
    n = len(nodes)
    w += ["$Nodes", f"1 {n} 1 {n}", f"2 1 0 {n}"] + [str(t) for t, _, _ in nodes]
    w += [f"{x!r} {y!r} 0" for _, x, y in nodes] + ["$EndNodes"]
    nel = len(tris) + sum(len(v[1]) for v in sides.values()) + 1
    w += ["$Elements", f"{2 + len(sides)} {nel} 1 {nel}"]
    e = 1
    w.append(f"0 1 15 1")
    w.append(f"{e} {tag(0, 0)}")
    e += 1
    for k, (_, segs) in sides.items():
        w.append(f"1 {k} 1 {len(segs)}")
        for a, b in segs:
            w.append(f"{e} {a} {b}")
            e += 1
    w.append(f"2 1 2 {len(tris)}")
    for a, b, c in tris:
        w.append(f"{e} {a} {b} {c}")
        e += 1
    w.append("$EndElements")
    with open(out, "w") as f:
        f.write("\n".join(w) + "\n")


if __name__ == "__main__":
    main()
