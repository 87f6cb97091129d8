#!/usr/bin/env python3
"""Fracture with a bond limit from the fracture energy (issue "Fracture that
converges with h"): notched_tension with -fracture_energy against -gamma_t
as h falls, on structures b and c, the Weibull strengths, and the linear
elastic fracture mechanics estimate of the peak load from an independent P2
FEM energy release rate. Writes docs/FRACTURE_ENERGY.md and
docs/results/fracture_energy.csv. A batch system can call it as is.

    scripts/fracture_energy.py [--np N] [--bin target/release/dlsm-petsc] [--fine] [--reuse]

--fine adds h = 0.0025 (1.6e5-1.8e5 particles): structure b, and structure c with the scene's
notch, the narrow one and the Weibull strengths.

Also writes the crack paths of the energy-criterion runs, every h over each other
(docs/results/fracture_paths.csv and fracture_paths_b.png, _c.png, _c_weibull.png).
"""
import json, math, os, re, struct, subprocess, sys, time, zlib

NP = int(sys.argv[sys.argv.index("--np") + 1]) if "--np" in sys.argv else 2
BIN = sys.argv[sys.argv.index("--bin") + 1] if "--bin" in sys.argv else "target/release/dlsm-petsc"
FINE = "--fine" in sys.argv
REUSE = "--reuse" in sys.argv
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.chdir(ROOT)
OUT, RES = "out/fracture_energy", "docs/results"
os.makedirs(OUT, exist_ok=True)
os.makedirs(RES, exist_ok=True)
ENV = dict(os.environ)
# The one launcher (mpirun or srun; root allowed): scripts/launch.
LAUNCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "launch")
GF = 0.002          # MPa m
E, NU = 1.0e3, 0.2  # the scene's material (plane stress)
A, W, B = 0.2, 1.0, 1.0  # notch length, plate width, thickness (m)
HS = [0.02, 0.01, 0.005]


def run(tag, args):
    """Runs dlsm-petsc; returns its summary.json with the wall time (with
    --reuse, a run whose summary.json is already in out/ is not repeated:
    delete the runs a change affects)."""
    out = os.path.join(OUT, tag)
    if REUSE and os.path.isfile(os.path.join(out, "summary.json")):
        s = json.load(open(os.path.join(out, "summary.json")))
        # Only a run of the same load control: the default changed once.
        want = "steps" if ("-fracture_control" in args and args[args.index("-fracture_control") + 1] == "steps") \
            or "-fracture_energy" not in args else "events"
        if "fracture" not in s or s["fracture"].get("control", "steps") == want:
            s["_wall"] = s.get("_wall", s["wall_seconds"]["total"])
            return s
    cmd = [LAUNCH, str(NP), BIN] + args + ["-out", out]
    t = time.time()
    p = subprocess.run(cmd, env=ENV, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{tag} failed: {p.stderr.strip()[-400:]}")
    s = json.load(open(os.path.join(out, "summary.json")))
    s["_wall"] = time.time() - t
    return s


# ---------------------------------------------- LEFM: G from P2 FEM compliance
# The energy release rate of the scene's own geometry (clamped grips: the top
# and bottom held at uniform u_y, a notch 0.02 wide) at the top displacement
# u0: G = -dU/da / B at fixed displacement, by central differences of the P2
# strain energy for notches a -/+ da. U and G grow with u0^2 and the reaction
# F = 2 U / u0, so the load at which G reaches G_f is F0 sqrt(G_f / G).
scene = open("meshes/notched_tension.toml").read()
elastic = re.sub(r'(?m)^effects = \["fracture"\]\n', "", scene)
elastic = re.sub(r"(?ms)^\[fracture\].*?(?=^\[material\])", "", elastic)


def notch(text, a, w):
    """The scene text with its notch [0, a] x [0.5 - w/2, 0.5 + w/2]."""
    rect = "rect = [0.0, 0.49, 0.2, 0.51]"
    assert rect in text
    if w == 0.02:
        return text.replace(rect, f"rect = [0.0, 0.49, {a!r}, 0.51]")
    return text.replace(rect, f"rect = [0.0, {0.5 - w / 2!r}, {a!r}, {0.5 + w / 2!r}]")


def fem_energy(a, fem_h, w=0.02):
    text = notch(elastic, a, w)
    assert text != elastic or a == 0.2
    suffix = "" if w == 0.02 else f"_w{w}"
    path = os.path.join(OUT, f"notch_{a:.4f}{suffix}.toml")
    open(path, "w").write(text)
    # -h: the lattice's h is checked against the narrowest feature even for FEM.
    s = run(f"fem_{a:.4f}_{fem_h}{suffix}", ["-case", path, "-model", "fem2", "-fem_h", repr(fem_h),
                                             "-h", repr(min(w, 0.02)), "-ksp_rtol", "1e-11"])
    return s["strain_energy"]


def critical_load(fem_h, w=0.02):
    u_m, u_c, u_p = (fem_energy(a, fem_h, w) for a in (A - da, A, A + da))
    g = -(u_p - u_m) / (2 * da * B)
    f0 = 2 * u_c / u0
    return {"G": g, "F0": f0, "Fc": f0 * math.sqrt(GF / g)}


u0, da = 0.01, 0.01
lefm = {}
for fem_h in [0.01, 0.005, 0.0025]:
    lefm[fem_h] = critical_load(fem_h)
    print(f"LEFM fem_h {fem_h}: G {lefm[fem_h]['G']:.5g} at u0, F_c {lefm[fem_h]['Fc']:.4f} MN")
fem_best = lefm[0.0025]["Fc"]
# The same for notches narrower than the scene's (the narrow-notch runs below
# cut a notch one lattice spacing wide), at the finest fem_h (--fine: the
# notch 0.0025 wide is one element of fem_h across).
lefm_width = {0.02: fem_best}
for w in [0.01, 0.005] + ([0.0025] if FINE else []):
    lefm_width[w] = critical_load(0.0025, w)["Fc"]
    print(f"LEFM notch width {w}: F_c {lefm_width[w]:.4f} MN")
al = A / W
tada = 1.12 - 0.231 * al + 10.55 * al ** 2 - 21.72 * al ** 3 + 30.39 * al ** 4
f_tada = math.sqrt(GF * E) * B * W / (math.sqrt(math.pi * A) * tada)

# ----------------------------------------------------------------- the runs
rows = []
# The energy criterion runs event by event (its default control); "load
# steps" is the same criterion in the scene's 100 equal steps.
configs = [("b", "energy", ["-structure", "b", "-fracture_energy", repr(GF)]),
           ("c", "energy", ["-structure", "c", "-fracture_energy", repr(GF)]),
           ("c", "energy, load steps", ["-structure", "c", "-fracture_energy", repr(GF), "-fracture_control", "steps"]),
           ("c", "energy, Weibull m = 6", ["-structure", "c", "-fracture_energy", repr(GF), "-weibull_modulus", "6", "-weibull_seed", "3"]),
           ("c", "energy, notch one spacing wide", ["-structure", "c", "-fracture_energy", repr(GF)]),
           ("c", "gamma_t = 3e-4 (paper)", ["-structure", "c", "-springs", "paper", "-calibrate", "0"])]
NARROW = "energy, notch one spacing wide"


def narrow_scene(h):
    """notched_tension with its notch h wide instead of 0.02 (the same at h = 0.02)."""
    path = os.path.join(OUT, f"notched_tension_narrow_{h}.toml")
    open(path, "w").write(notch(scene, A, h))
    return path


for st, what, extra in configs:
    for h in HS + ([0.0025] if FINE and "energy" in what and "steps" not in what else []):
        tag = f"{st}_{re.sub('[^a-z0-9]+', '_', what)}_{h}"
        case = narrow_scene(h) if what == NARROW else "notched_tension"
        s = run(tag, ["-case", case, "-h", repr(h)] + extra)
        f = s["fracture"]
        rows.append({"structure": st, "criterion": what, "control": f["control"], "h": h, "particles": s["n_particles"],
                     "peak": f["peak_reaction"], "u_peak": f["displacement_at_peak"], "final": f["final_reaction"],
                     "broken": f["broken_bonds"], "detached": f["detached_bonds"], "dissipated": f["dissipated_energy"],
                     "bond_energy": f["broken_bond_energy"], "solves": f["solves"], "resolves": f["resolves"],
                     "seconds": s["wall_seconds"]["total"], "out": os.path.join(OUT, tag)})
        print(f"{tag}: peak {f['peak_reaction']:.4f} broken {f['broken_bonds']} {s['wall_seconds']['total']:.1f} s")

with open(f"{RES}/fracture_energy.csv", "w") as fh:
    keys = [k for k in rows[0] if k != "out"]
    fh.write(",".join(keys) + "\n")
    for r in rows:
        fh.write(",".join(str(r[k]) for k in keys) + "\n")

# ----------------------------------------------------------------- crack paths
def vtu_arrays(path):
    """The appended arrays of a .vtu as this project writes it (zlib blocks
    with UInt64 headers, or raw with a UInt64 byte count): {name: bytes};
    the points' array is named "Points"."""
    data = open(path, "rb").read()
    head_end = data.index(b'<AppendedData encoding="raw">')
    head = data[:head_end].decode()
    base = data.index(b"_", head_end) + 1
    zipped = 'compressor="vtkZLibDataCompressor"' in head
    out, in_points = {}, False
    for m in re.finditer(r'<Points>|</Points>|<DataArray ([^>]*)format="appended" offset="(\d+)"', head):
        if m.group(0) in ("<Points>", "</Points>"):
            in_points = m.group(0) == "<Points>"
            continue
        name = re.search(r'Name="([^"]+)"', m.group(1))
        name = "Points" if in_points else (name.group(1) if name else "?")
        at = base + int(m.group(2))
        if zipped:
            n = struct.unpack_from("<Q", data, at)[0]
            sizes = struct.unpack_from(f"<{3 + n}Q", data, at)[3:]
            at += 8 * (3 + n)
            raw = b""
            for z in sizes:
                raw += zlib.decompress(data[at:at + z])
                at += z
        else:
            n = struct.unpack_from("<Q", data, at)[0]
            raw = data[at + 8:at + 8 + n]
        # Point data comes before cell data: keep the first array of a name.
        out.setdefault(name, raw)
    return out


def crack_path(run_dir, bin_w=0.02):
    """The crack's path in a fracture run's result.vtu: in bins of x of
    width bin_w along the ligament, the mean y of the particles that lost
    a quarter of their bonds or more (the crack's faces: a particle beside a
    straight crack on b loses 2 of its 6)."""
    a = vtu_arrays(os.path.join(run_dir, "result.vtu"))
    pts = struct.unpack(f"<{len(a['Points']) // 8}d", a["Points"])
    dmg = struct.unpack(f"<{len(a['damage']) // 8}d", a["damage"])
    bins = {}
    for k, d in enumerate(dmg):
        x, y = pts[3 * k], pts[3 * k + 1]
        if d >= 0.25 and x > A:
            bins.setdefault(min(int((x - A) / bin_w), round((W - A) / bin_w) - 1), []).append(y)
    return [(A + (b + 0.5) * bin_w, sum(v) / len(v)) for b, v in sorted(bins.items())]


PATHS = [("b", "energy", "b"), ("c", "energy", "c"), ("c", "energy, Weibull m = 6", "c_weibull")]
with open(f"{RES}/fracture_paths.csv", "w") as fh:
    fh.write("series,x,y\n")
    for st, what, name in PATHS:
        for r in rows:
            if r["structure"] == st and r["criterion"] == what:
                for x, y in crack_path(r["out"]):
                    fh.write(f"{name} h={r['h']},{x:.4f},{y:.5f}\n")
PLOT = os.path.join(os.path.dirname(BIN), "dlsm-plot")
for st, what, name in PATHS:
    lines = [l for l in open(f"{RES}/fracture_paths.csv").read().splitlines()[1:] if l.startswith(name + " h=")]
    csv = os.path.join(OUT, f"paths_{name}.csv")
    open(csv, "w").write("series,x,y\n" + "\n".join(lines) + "\n")
    subprocess.run([PLOT, "--title", f"notched_tension {st}, {what}: crack path (mean y of particles with damage >= 0.25)",
                    "--xlabel", "x (m)", "--ylabel", "y (m)", csv, f"{RES}/fracture_paths_{name}.png"], check=True)

# ----------------------------------------------------------------- document
L = W - A  # the crack's length when it has crossed the ligament
md = ["# Fracture that converges with h: the fracture energy criterion", "",
      f"Regenerated by `scripts/fracture_energy.py` ({NP} ranks; times are wall seconds of one run each on the",
      "project's 2-core machine). Scene: notched_tension (1 x 1 m plate, E = 1e3 MPa, nu = 0.2, plane stress,",
      "notch [0, 0.2] x [0.49, 0.51], top pulled to at most 0.01 m), only -h, the criterion and the load control",
      "changed; the energy criterion runs event by event (its default: the load is scaled so that one bond at a",
      "time reaches its limit), 'load steps' and gamma_t in the scene's 100 equal steps;",
      f"G_f = {GF} MPa m. Default springs (calibrated) for the energy criterion; the paper's springs for gamma_t,",
      "as in docs/FRACTURE.md.", "",
      "## The criterion", "",
      "With `-fracture_energy G_f` (scene key `fracture.fracture_energy`) a bond b of length l_b, area share",
      "A_b (a third of each of its triangles) and normal spring k_n,b breaks at the normal deformation",
      "", "    delta_b = sqrt(2 e_b / k_n,b),   e_b = pi G_f t A_b / (2 l_b),", "",
      "so that breaking it releases e_b. Why e_b: a straight line crosses a bond whose direction makes the",
      "angle phi with the line's normal when the bond's midpoint lies within l_b |cos phi| / 2 of the line.",
      "Per unit length the line therefore crosses the bonds of a unit area with weight l_b |cos phi_b|, and",
      "with e_b = c A_b / l_b the crossed bonds hold c sum_b A_b |cos phi_b| / A. For bonds spread evenly",
      "over directions the area-weighted mean of |cos phi| is 2 / pi (its mean over a half turn), so",
      "c = pi G_f t / 2 makes a unit of straight crack cost G_f t whatever h. On the regular lattice b the",
      "three bond directions give (pi / 2)(sqrt 3 / 3) = 0.907 G_f for a crack along a row of bonds and",
      "(pi / 2)(2 / 3) = 1.047 G_f across them: a regular lattice's fracture energy depends on direction.",
      "`tests/fracture_energy.rs` cuts straight lines through every structure and checks these sums.",
      "By default (`-fracture_calibrate`, scene key `fracture.calibrate`) every delta_b is then divided by the",
      "lattice's toughness factor: the K that breaks the bonds at the tip of a straight crack in a 40 h patch of",
      "the run's lattice, loaded by the mode-I tip field, over K_Ic = sqrt(G_f E') (src/fracture/toughness.rs).",
      "gamma_t (`-gamma_t`) stays the paper's criterion: one limit deformation for every bond, whose strain",
      "limit gamma_t / h grows as h falls.", "",
      "## Linear elastic fracture mechanics estimate", "",
      "K_Ic = sqrt(G_f E) (plane stress). Tada, Paris and Irwin's single-edge-notch tension factor",
      f"F(a/W) = 1.12 - 0.231 a/W + 10.55 (a/W)^2 - 21.72 (a/W)^3 + 30.39 (a/W)^4 = {tada:.4f} at a/W = {al}",
      f"gives F = K_Ic B W / (sqrt(pi a) F(a/W)) = {f_tada:.4f} MN, but it is for ends free to rotate under a",
      "uniform stress. The scene holds its top and bottom at a uniform displacement (clamped grips, H/W = 1),",
      "which keeps the ligament from rotating and lowers the energy release rate. So the estimate used here is",
      "the scene's own geometry: G = -dU/da / B at fixed displacement from independent P2 FEM solutions",
      f"(`-model fem2`) for notches a = {A - da:g}, {A}, {A + da:g} (central difference), and the load at which G",
      "reaches G_f. The notch is 0.02 wide with a square end; extending it changes the compliance as a crack",
      "of the same length would, to the degree that its width is small against a and the ligament.", "",
      "| fem_h | G at u = 0.01 m (MPa m) | reaction at u = 0.01 m (MN) | LEFM peak load F_c (MN) |",
      "| --- | --- | --- | --- |"]
for fem_h, v in lefm.items():
    md.append(f"| {fem_h} | {v['G']:.5g} | {v['F0']:.4f} | {v['Fc']:.4f} |")
md += ["", f"F_c of the clamped plate: {fem_best:.4f} MN, against {f_tada:.4f} MN from the free-end handbook factor.",
       "Narrower notches of the same length, at fem_h = 0.0025 (used for the rows 'notch one spacing wide'): "
       + ", ".join(f"{lefm_width[w]:.4f} MN {w} wide" for w in lefm_width if w != 0.02)
       + ": the notch's width barely moves the LEFM load.", "",
       "## Convergence", "",
       "Dissipated: the work of the top load less the energy still stored at the end (between two steps or",
       "events the lattice is linear with the earlier damage, so the reaction follows its secant; event by",
       "event this is the area of the saw tooth, what the breaks released at criticality), against G_f t L",
       f"with L = {L:g} m, the ligament. Broken-bond energy: sum of e_b over the broken bonds, against G_f t L.", "",
       "| structure | criterion | h | particles | peak reaction (MN) | peak / LEFM | top u at peak (m) | final / peak | broken (detached) | dissipated (MN m) | dissipated / (G_f t L) | broken-bond energy / (G_f t L) | solves (re-solves) | wall s |",
       "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
for r in rows:
    f_c = lefm_width[r["h"]] if r["criterion"] == NARROW else fem_best
    lef = f"{r['peak'] / f_c:.3f}" if "energy" in r["criterion"] else "-"
    md.append(f"| {r['structure']} | {r['criterion']} | {r['h']} | {r['particles']} | {r['peak']:.4f} | {lef} | {r['u_peak']:.4f} | "
              f"{r['final'] / r['peak']:.2e} | {r['broken']} ({r['detached']}) | {r['dissipated']:.4g} | {r['dissipated'] / (GF * B * L):.3f} | {r['bond_energy'] / (GF * B * L):.3f} | "
              f"{r['solves']} ({r['resolves']}) | {r['seconds']:.1f} |")


def peaks(st, what):
    return {r["h"]: r["peak"] for r in rows if r["structure"] == st and r["criterion"] == what}


md += ["", "## What the table shows", ""]
for st, what, _ in configs:
    p = peaks(st, what)
    if 0.01 in p and 0.005 in p:
        md.append(f"- {st}, {what}: peak {', '.join(f'{v:.3f}' for v in p.values())} MN at h = {', '.join(f'{h:g}' for h in p)}; "
                  f"h = 0.01 against 0.005: {100 * abs(p[0.005] / p[0.01] - 1):.1f} %.")
open("docs/FRACTURE_ENERGY.md", "w").write("\n".join(md) + "\n" + open("scripts/fracture_energy_notes.md").read())
print("wrote docs/FRACTURE_ENERGY.md")
