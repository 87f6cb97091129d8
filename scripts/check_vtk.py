#!/usr/bin/env python3
"""Reads dlsm-petsc's ParaView files with VTK's own readers (the `vtk`
package from PyPI: pip install vtk) and prints what they hold, so that a
change to src/io/vtk.rs can be checked against the reader ParaView uses.

Usage: check_vtk.py FILE.vtu|FILE.pvtu|FILE.pvd ...
Exits 1 if a file cannot be read, an array has the wrong tuple count, or a
value is not finite.
"""
import math
import sys

import vtk  # noqa: F401  (the real reader)
from vtk.util.numpy_support import vtk_to_numpy


def check(path):
    if path.endswith(".pvd"):
        import xml.etree.ElementTree as ET
        import os
        root = ET.parse(path).getroot()
        times = [float(d.get("timestep")) for d in root.iter("DataSet")]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise SystemExit(f"{path}: times do not increase: {times}")
        print(f"{path}: {len(times)} frames, times {times[0]:g} .. {times[-1]:g}")
        for d in root.iter("DataSet"):
            check(os.path.join(os.path.dirname(path), d.get("file")))
        return
    r = vtk.vtkXMLPUnstructuredGridReader() if path.endswith(".pvtu") else vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    if g is None or g.GetNumberOfPoints() == 0:
        raise SystemExit(f"{path}: VTK read no points")
    out = [f"{path}: {g.GetNumberOfPoints()} points, {g.GetNumberOfCells()} cells"]
    for what, data, n in (("point", g.GetPointData(), g.GetNumberOfPoints()), ("cell", g.GetCellData(), g.GetNumberOfCells())):
        for k in range(data.GetNumberOfArrays()):
            a = data.GetArray(k)
            v = vtk_to_numpy(a)
            if a.GetNumberOfTuples() != n:
                raise SystemExit(f"{path}: {what} array {a.GetName()}: {a.GetNumberOfTuples()} tuples for {n}")
            if v.dtype.kind == "f" and not all(math.isfinite(x) for x in v.ravel()):
                raise SystemExit(f"{path}: {what} array {a.GetName()} has non-finite values")
            out.append(f"  {what} {a.GetName()} ({a.GetNumberOfComponents()}): {v.min():.4g} .. {v.max():.4g}")
    fd = g.GetFieldData()
    for k in range(fd.GetNumberOfArrays()):
        a = fd.GetArray(k)
        out.append(f"  field {a.GetName()} = {a.GetValue(0):g}")
    types = {g.GetCellType(i) for i in range(g.GetNumberOfCells())}
    out.append(f"  cell types {sorted(types)}")
    print("\n".join(out))


for p in sys.argv[1:]:
    check(p)
