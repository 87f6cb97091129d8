#!/usr/bin/env python3
"""Write the Gmsh test meshes of tests/data/gmsh/ with the real Gmsh (the
`gmsh` package from PyPI: `python3 -m venv V && V/bin/pip install gmsh`).

The plate of meshes/plate_tension (40 x 20, physical lines "bottom",
"right", "top", "left", physical point "origin" at (0, 0) and physical
surface "plate"), meshed once with 3-node triangles and saved as:

    plate_41.msh       MSH 4.1 ASCII
    plate_41b.msh      MSH 4.1 binary
    plate_22.msh       MSH 2.2 ASCII
    plate_22b.msh      MSH 2.2 binary
    plate_40.msh       MSH 4.0 ASCII (refused: the hint says how to save 4.1)

then the same mesh raised to second order (6-node triangles, 3-node lines;
its vertices are the first-order mesh's nodes):

    plate_o2_41.msh    MSH 4.1 ASCII
    plate_o2_22b.msh   MSH 2.2 binary

and two meshes the reader refuses with a hint:

    plate_quad.msh     recombined into quadrangles (Mesh.RecombineAll = 1)
    plate_nosurf.msh   physical lines but no physical surface, so Gmsh
                       saves no triangles (Mesh.SaveAll = 0)

Usage: scripts/gmsh_fixtures.py [OUT_DIR]   (default tests/data/gmsh)
The files are committed, so the tests do not need Gmsh.
"""
import os
import sys

import gmsh

LX, LY = 40.0, 20.0
SIZE = 2.5  # a few hundred nodes


def plate(physical_surface=True):
    """The plate as an OpenCASCADE rectangle with its physical groups."""
    gmsh.model.add("plate")
    s = gmsh.model.occ.addRectangle(0, 0, 0, LX, LY)
    gmsh.model.occ.synchronize()
    eps = 1e-6

    def curve(x0, y0, x1, y1):
        (c,) = gmsh.model.getEntitiesInBoundingBox(x0 - eps, y0 - eps, -eps, x1 + eps, y1 + eps, eps, 1)
        return c[1]

    sides = {
        "bottom": curve(0, 0, LX, 0),
        "right": curve(LX, 0, LX, LY),
        "top": curve(0, LY, LX, LY),
        "left": curve(0, 0, 0, LY),
    }
    for name, c in sides.items():
        gmsh.model.addPhysicalGroup(1, [c], name=name)
    (p,) = gmsh.model.getEntitiesInBoundingBox(-eps, -eps, -eps, eps, eps, eps, 0)
    gmsh.model.addPhysicalGroup(0, [p[1]], name="origin")
    if physical_surface:
        gmsh.model.addPhysicalGroup(2, [s], name="plate")
    gmsh.option.setNumber("Mesh.MeshSizeMin", SIZE)
    gmsh.option.setNumber("Mesh.MeshSizeMax", SIZE)


def save(path, version, binary):
    gmsh.option.setNumber("Mesh.MshFileVersion", version)
    gmsh.option.setNumber("Mesh.Binary", 1 if binary else 0)
    gmsh.option.setNumber("Mesh.SaveAll", 0)
    gmsh.write(path)


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "tests/data/gmsh"
    os.makedirs(out, exist_ok=True)
    at = lambda name: os.path.join(out, name)
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)

    plate()
    gmsh.model.mesh.generate(2)
    save(at("plate_41.msh"), 4.1, False)
    save(at("plate_41b.msh"), 4.1, True)
    save(at("plate_22.msh"), 2.2, False)
    save(at("plate_22b.msh"), 2.2, True)
    save(at("plate_40.msh"), 4.0, False)
    gmsh.model.mesh.setOrder(2)
    save(at("plate_o2_41.msh"), 4.1, False)
    save(at("plate_o2_22b.msh"), 2.2, True)
    gmsh.model.remove()

    plate()
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.model.mesh.generate(2)
    save(at("plate_quad.msh"), 4.1, False)
    gmsh.option.setNumber("Mesh.RecombineAll", 0)
    gmsh.model.remove()

    plate(physical_surface=False)
    gmsh.model.mesh.generate(2)
    save(at("plate_nosurf.msh"), 4.1, False)
    gmsh.model.remove()
    gmsh.finalize()


if __name__ == "__main__":
    main()
