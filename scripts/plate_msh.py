#!/usr/bin/env python3
"""Write meshes/plate_tension.msh with the real Gmsh (the `gmsh` package
from PyPI: `python3 -m venv V && V/bin/pip install gmsh`): the 40 x 20 plate
of scripts/gmsh_fixtures.py (physical lines "bottom", "right", "top",
"left", point "origin", surface "plate"), an unstructured (Frontal-Delaunay)
mesh of element size 1, saved as MSH 4.1 ASCII, as a user saves one.

Usage: scripts/plate_msh.py [OUT.msh]   (default meshes/plate_tension.msh)
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gmsh  # noqa: E402
import gmsh_fixtures as fx  # noqa: E402


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "meshes/plate_tension.msh"
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    fx.SIZE = 1.0
    fx.plate()
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.model.mesh.generate(2)
    fx.save(out, 4.1, False)
    gmsh.finalize()


if __name__ == "__main__":
    main()
