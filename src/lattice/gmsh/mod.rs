//! Gmsh .msh input, as Gmsh saves it: MSH 4.1 and 2.2, ASCII or binary.
//! Particles are the vertices of the triangles (3-node, or the corners of
//! higher-order ones: their mid-side and interior nodes are not
//! particles); boundary parts are the physical groups of lines (segments
//! between the end vertices, for higher-order lines too) and points.
//! Physical groups are named through `$PhysicalNames`; a group without a
//! name is known as `physical_TAG`.
//!
//! Every refusal names the file and the line (ASCII) or byte offset
//! (binary), and says what to do in Gmsh. Declared counts are bounded by
//! what is left of the file before anything is allocated.

mod cursor;
mod v2;
mod v4;

use super::{BoundaryPart, Lattice, LatticeError};
use crate::error::{Error, Result};
use cursor::{Cursor, Res};
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::path::Path;

/// The .msh versions read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// MSH 4.1 (Gmsh 4's default).
    V41,
    /// MSH 2.2 (Gmsh 2's, still written on request).
    V22,
}

/// What a mesh file was: its version and encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Format {
    /// The .msh version.
    pub version: Version,
    /// Binary (else ASCII).
    pub binary: bool,
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MSH {} {}",
            match self.version {
                Version::V41 => "4.1",
                Version::V22 => "2.2",
            },
            if self.binary { "binary" } else { "ASCII" }
        )
    }
}

/// What a mesh file held besides the lattice (for summary.json).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshInfo {
    /// The version and encoding.
    pub format: Format,
    /// The Gmsh element types of its triangles (2: 3-node, 9: 6-node, ...).
    pub triangle_types: BTreeSet<i32>,
}

/// How to save a file this reader reads, for refusals.
const SAVE_HINT: &str = "in Gmsh, File > Export as 'Mesh - Gmsh MSH (*.msh)' and choose 'Version 4 ASCII', 'Version 4 binary', 'Version 2 ASCII' or 'Version 2 binary'; or put `Mesh.MshFileVersion = 4.1;` (or 2.2) in the .geo file, or run `gmsh -2 -format msh41 FILE.geo`";

/// Reads a lattice from a Gmsh file.
pub fn read(path: &Path) -> Result<Lattice> {
    read_mesh(path).map(|(l, _)| l)
}

/// Reads a lattice from a Gmsh file, with what the file was.
pub fn read_mesh(path: &Path) -> Result<(Lattice, MeshInfo)> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::Input(format!("{}: cannot read mesh file: {e}", path.display())))?;
    parse_mesh(&bytes).map_err(|m| Error::Input(format!("{}: {m}", path.display())))
}

/// Parses the bytes of a .msh file.
pub fn parse(bytes: &[u8]) -> std::result::Result<Lattice, String> {
    parse_mesh(bytes).map(|(l, _)| l)
}

/// What the element type means here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// A 1-node point.
    Point,
    /// A line of this many nodes (the two ends first).
    Line(usize),
    /// A triangle of this many nodes (the three corners first).
    Triangle(usize),
}

/// The Gmsh element types read (Gmsh's GmshDefines.h numbers), or the
/// refusal for one that is not.
fn kind(ty: i32) -> std::result::Result<Kind, String> {
    Ok(match ty {
        15 => Kind::Point,
        1 => Kind::Line(2),
        8 => Kind::Line(3),
        26 => Kind::Line(4),
        27 => Kind::Line(5),
        28 => Kind::Line(6),
        62..=66 => Kind::Line(ty as usize - 55),
        2 => Kind::Triangle(3),
        9 => Kind::Triangle(6),
        20 => Kind::Triangle(9),
        21 => Kind::Triangle(10),
        22 => Kind::Triangle(12),
        23 | 24 => Kind::Triangle(15),
        25 => Kind::Triangle(21),
        42 => Kind::Triangle(28),
        43 => Kind::Triangle(36),
        44 => Kind::Triangle(45),
        45 => Kind::Triangle(55),
        46 => Kind::Triangle(66),
        52 => Kind::Triangle(18),
        53 => Kind::Triangle(21),
        54 => Kind::Triangle(24),
        55 => Kind::Triangle(27),
        56 => Kind::Triangle(30),
        3 | 10 | 16 | 36..=41 | 47..=51 | 57..=61 => {
            return Err(format!(
                "element type {ty} is a quadrangle: the lattice needs triangles. In Gmsh, mesh without recombination: remove `Recombine Surface` and set `Mesh.RecombineAll = 0;` (Tools > Options > Mesh: untick 'Recombine all triangular meshes'), then mesh again (Mesh > 2D) and save"
            ))
        }
        4..=7 | 11..=14 | 17..=19 | 29..=33 | 92 | 93 => {
            return Err(format!(
                "element type {ty} is a volume element: the lattice is 2D. In Gmsh, mesh the surfaces only (Mesh > 2D, or `gmsh -2`) and put no volume in a physical group"
            ))
        }
        _ => {
            return Err(format!(
                "element type {ty} is not a point, line or triangle that this reader knows: mesh the plane domain with triangles in Gmsh (Mesh > 2D, no recombination) and save"
            ))
        }
    })
}

/// What a file's sections gave, in the file's tags, before the lattice.
#[derive(Default)]
struct Raw {
    /// (dimension, physical tag) -> name.
    names: HashMap<(i32, i32), String>,
    /// Node tag -> (coordinates, where they were read).
    nodes: HashMap<i64, ([f64; 2], String)>,
    /// Triangle corners and element tags.
    tris: Vec<[i64; 3]>,
    tri_tags: Vec<i64>,
    triangle_types: BTreeSet<i32>,
    /// (physical tag, end vertices) of every line in a physical group.
    lines: Vec<(i32, [i64; 2])>,
    /// (physical tag, node) of every point in a physical group.
    points: Vec<(i32, i64)>,
    /// Nodes of higher-order elements that are not their vertices (they
    /// are not particles).
    inner: HashSet<i64>,
    /// Elements of dimension 0 and 1 read (for the message when there is
    /// no triangle).
    n_points: usize,
    n_lines: usize,
    /// An `$Elements` section was read.
    has_elements: bool,
}

impl Raw {
    /// Records node `tag` at (x, y, z) read at `at`.
    fn node(&mut self, tag: i64, x: f64, y: f64, z: f64, at: String) -> Res<()> {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(format!("{at}: node {tag} has non-finite coordinates"));
        }
        if z != 0.0 {
            return Err(format!(
                "{at}: node {tag} has z = {z}; the mesh must lie in the plane z = 0 (draw the geometry in the xy plane in Gmsh)"
            ));
        }
        if let Some((_, first)) = self.nodes.insert(tag, ([x, y], at.clone())) {
            return Err(format!(
                "{at}: node tag {tag} is defined twice (its coordinates are also at {first})"
            ));
        }
        Ok(())
    }

    /// Records an element of kind `k` (type `ty`, tag `tag`) with nodes
    /// `v`, in the physical groups `phys` (of its dimension).
    fn element(&mut self, k: Kind, ty: i32, tag: i64, v: &[i64], phys: &[i32]) {
        match k {
            Kind::Triangle(n) => {
                self.tris.push([v[0], v[1], v[2]]);
                self.tri_tags.push(tag);
                self.triangle_types.insert(ty);
                if n > 3 {
                    self.inner.extend(&v[3..]);
                }
            }
            Kind::Line(n) => {
                self.n_lines += 1;
                for &p in phys {
                    self.lines.push((p, [v[0], v[1]]));
                }
                if n > 2 {
                    self.inner.extend(&v[2..]);
                }
            }
            Kind::Point => {
                self.n_points += 1;
                for &p in phys {
                    self.points.push((p, v[0]));
                }
            }
        }
    }
}

/// Parses the bytes of a .msh file, with what the file was.
pub fn parse_mesh(bytes: &[u8]) -> std::result::Result<(Lattice, MeshInfo), String> {
    let mut c = Cursor::new(bytes);
    let first = c.try_line()?.ok_or("the file is empty: not a Gmsh .msh file")?;
    if first != "$MeshFormat" {
        return Err(format!(
            "{}: unexpected '{}' where a Gmsh .msh file starts with $MeshFormat: not a .msh file",
            c.at(),
            first.chars().take(40).collect::<String>()
        ));
    }
    let f = c.fields("$MeshFormat", 3)?;
    let version = match f[0] {
        "4.1" => Version::V41,
        "2.2" => Version::V22,
        v => {
            return Err(format!(
                "{}: mesh format {v} is not read (MSH 4.1 and 2.2 are, ASCII or binary): {SAVE_HINT}",
                c.at()
            ))
        }
    };
    let binary = match f[1] {
        "0" => false,
        "1" => true,
        t => {
            return Err(format!(
                "{}: $MeshFormat file-type '{t}' is neither 0 (ASCII) nor 1 (binary)",
                c.at()
            ))
        }
    };
    if f[2] != "8" {
        return Err(format!(
            "{}: $MeshFormat data-size '{}': only 8-byte floating point numbers (what Gmsh writes) are read: {SAVE_HINT}",
            c.at(),
            f[2]
        ));
    }
    if binary {
        c.binary = true;
        c.endianness()?;
    }
    c.expect_end("MeshFormat")?;
    let mut raw = Raw::default();
    match version {
        Version::V41 => v4::read(&mut c, &mut raw)?,
        Version::V22 => v2::read(&mut c, &mut raw)?,
    }
    let info = MeshInfo {
        format: Format { version, binary },
        triangle_types: raw.triangle_types.clone(),
    };
    Ok((assemble(raw)?, info))
}

/// Reads `$PhysicalNames` (text in every format).
fn physical_names(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    let n: usize = {
        let f = c.fields("$PhysicalNames count", 1)?;
        c.num(f[0], "count")?
    };
    c.fits_lines(n, 1, "physical names")?;
    for _ in 0..n {
        let f = c.fields("physical name", 3)?;
        let dim: i32 = c.num(f[0], "dimension")?;
        let tag: i32 = c.num(f[1], "physical tag")?;
        let name = f[2..].join(" ").trim_matches('"').to_string();
        raw.names.insert((dim, tag), name);
    }
    c.expect_end("PhysicalNames")
}

/// The lattice of what the file gave.
fn assemble(raw: Raw) -> Res<Lattice> {
    if !raw.has_elements {
        return Err(
            "the file has no $Elements section: truncated, or saved before meshing (in Gmsh, Mesh > 2D or `gmsh -2`, then save)"
                .into(),
        );
    }
    if raw.tris.is_empty() {
        return Err(format!(
            "no triangles in $Elements (the file has {} line and {} point elements). When a model has physical groups, Gmsh saves only the elements of physical groups (Mesh.SaveAll = 0): add a Physical Surface containing the domain's surfaces (Geometry > Physical groups > Add > Surface, or `Physical Surface(\"domain\") = {{1}};`), or set Mesh.SaveAll = 1; and mesh in 2D (Mesh > 2D, `gmsh -2`)",
            raw.n_lines, raw.n_points
        ));
    }
    // Particles: the triangles' vertices, in node-tag order.
    let mut used: Vec<i64> = raw.tris.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let is_particle_or_inner = |t: &i64| used.binary_search(t).is_ok() || raw.inner.contains(t);
    if raw.nodes.len() > used.len() {
        let mut unused: Vec<i64> = raw
            .nodes
            .keys()
            .copied()
            .filter(|t| !is_particle_or_inner(t))
            .collect();
        if !unused.is_empty() {
            unused.sort_unstable();
            let shown: Vec<String> = unused.iter().take(10).map(|t| t.to_string()).collect();
            return Err(format!(
                "{} node(s) belong to no triangle and would be particles without a bond: {}{} (in Gmsh, embed such points in the surface with `Point{{..}} In Surface{{..}};`, or delete them)",
                unused.len(),
                shown.join(", "),
                if unused.len() > 10 { ", ..." } else { "" }
            ));
        }
    }
    let mut index: HashMap<i64, u32> = HashMap::with_capacity(used.len());
    let mut pts = Vec::with_capacity(used.len());
    for (k, tag) in used.iter().enumerate() {
        let p = raw
            .nodes
            .get(tag)
            .ok_or_else(|| format!("a triangle uses node {tag}, which $Nodes does not define"))?;
        index.insert(*tag, k as u32);
        pts.push(p.0);
    }
    let triangles: Vec<[u32; 3]> = raw.tris.iter().map(|tr| tr.map(|n| index[&n])).collect();
    let name_of = |dim: i32, tag: i32| {
        raw.names
            .get(&(dim, tag))
            .cloned()
            .unwrap_or_else(|| format!("physical_{tag}"))
    };
    let mut parts: BTreeMap<String, BoundaryPart> = BTreeMap::new();
    let mut seen: HashSet<(i32, [u32; 2])> = HashSet::new();
    for (ph, seg) in &raw.lines {
        let ids = seg.map(|n| index.get(&n).copied());
        let [Some(a), Some(b)] = ids else {
            return Err(format!(
                "boundary line ({}, {}) in group '{}' uses a node of no triangle",
                seg[0],
                seg[1],
                name_of(1, *ph)
            ));
        };
        // MSH 2.2 repeats an element once per physical group it is in;
        // the same segment twice in one group is one segment.
        if !seen.insert((*ph, [a, b])) {
            continue;
        }
        let p = parts.entry(name_of(1, *ph)).or_default();
        p.segments.push([a, b]);
        p.nodes.extend([a, b]);
    }
    for (ph, node) in &raw.points {
        let Some(&a) = index.get(node) else {
            return Err(format!(
                "point group '{}' uses node {node}, which belongs to no triangle",
                name_of(0, *ph)
            ));
        };
        let nodes = &mut parts.entry(name_of(0, *ph)).or_default().nodes;
        if !nodes.contains(&a) {
            nodes.push(a);
        }
    }
    Lattice::from_triangles(pts, triangles, parts).map_err(|e| in_tags(e, &used, &raw.tri_tags))
}

/// A lattice error in the file's terms: node tags for particles, element
/// tags for triangles (particle `k` is the `k`-th used node tag in
/// increasing order, triangle `t` the `t`-th triangle element).
fn in_tags(e: LatticeError, node: &[i64], tri: &[i64]) -> String {
    let n = |k: u32| node.get(k as usize).copied().unwrap_or(-1);
    let t = |k: u32| tri.get(k as usize).copied().unwrap_or(-1);
    match e {
        LatticeError::Duplicate(a, b, x, y) => {
            format!("nodes {} and {} coincide at ({x}, {y})", n(a), n(b))
        }
        LatticeError::NearCoincident(a, b, d, x, y) => format!(
            "nodes {} and {} near ({x}, {y}) are only {d:e} apart (near-coincident)",
            n(a),
            n(b)
        ),
        LatticeError::Degenerate(k, a, b, c) => format!(
            "triangle element {} (nodes {}, {}, {}) has zero area",
            t(k),
            n(a),
            n(b),
            n(c)
        ),
        LatticeError::DuplicateTriangle(t0, t1, a, b, c) => format!(
            "triangle elements {} and {} have the same nodes {}, {}, {} (a triangle given twice)",
            t(t0),
            t(t1),
            n(a),
            n(b),
            n(c)
        ),
        LatticeError::NonManifold(a, b, k, ts) => format!(
            "the edge between nodes {} and {} belongs to {k} triangle elements ({}); an edge may belong to at most two (non-manifold mesh)",
            n(a),
            n(b),
            ts.iter().map(|&x| t(x).to_string()).collect::<Vec<_>>().join(", ")
        ),
        LatticeError::Folded(t0, t1, a, b) => format!(
            "triangle elements {} and {} lie on the same side of their shared edge (nodes {}, {}): the mesh is folded there (overlapping triangles)",
            t(t0),
            t(t1),
            n(a),
            n(b)
        ),
        LatticeError::Hinge(v, k) => format!(
            "node {} joins {k} pieces of the mesh that share no edge there (a hinge: the pieces could turn about it)",
            n(v)
        ),
        LatticeError::FoldedNode(v, _) => format!(
            "the triangles around node {} overlap: they wind around it more than once, or several fans of them meet only there (the mesh is folded or pinched at that node)",
            n(v)
        ),
        LatticeError::Pieces(k, t0, t1) => format!(
            "the mesh falls into {k} pieces that share no edge (triangle elements {} and {} are in different pieces)",
            t(t0),
            t(t1)
        ),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> std::result::Result<Lattice, String> {
        parse(s.as_bytes())
    }

    /// The unit square as two triangles, left edge in group "left", corner
    /// (0, 0) in group "origin".
    pub(crate) const SQUARE: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$PhysicalNames\n2\n1 1 \"left\"\n0 2 \"origin\"\n$EndPhysicalNames\n\
$Entities\n1 1 1 0\n1 0 0 0 1 2\n1 0 0 0 0 1 0 1 1 2 1 -4\n1 0 0 0 1 1 0 0 0\n$EndEntities\n\
$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n$EndNodes\n\
$Elements\n3 4 1 4\n2 1 2 2\n1 1 2 3\n2 1 3 4\n1 1 1 1\n3 4 1\n0 1 15 1\n4 1\n$EndElements\n";

    #[test]
    fn reads_triangles_and_groups() {
        let l = p(SQUARE).unwrap();
        assert_eq!(l.points.len(), 4);
        assert_eq!(l.triangles.len(), 2);
        assert_eq!(l.bonds.len(), 5);
        assert_eq!(l.parts["left"].segments, vec![[3, 0]]);
        assert_eq!(l.parts["origin"].nodes, vec![0]);
        assert!((l.area - 1.0).abs() < 1e-15);
    }

    /// A .msh text of `nodes` (tag, x, y) and triangle elements (tag, nodes).
    pub(crate) fn msh(nodes: &[(i64, f64, f64)], tris: &[(i64, [i64; 3])]) -> String {
        let mut s = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n");
        s += &format!("1 {0} 1 {0}\n2 1 0 {0}\n", nodes.len());
        for n in nodes {
            s += &format!("{}\n", n.0);
        }
        for n in nodes {
            s += &format!("{} {} 0\n", n.1, n.2);
        }
        s += &format!("$EndNodes\n$Elements\n1 {0} 1 {0}\n2 1 2 {0}\n", tris.len());
        for (tag, v) in tris {
            s += &format!("{tag} {} {} {}\n", v[0], v[1], v[2]);
        }
        s + "$EndElements\n"
    }

    #[test]
    fn topology_errors_name_node_and_element_tags() {
        let hinge = msh(
            &[
                (10, 0.0, 0.0),
                (11, 1.0, 0.0),
                (12, 0.0, 1.0),
                (13, -1.0, 0.0),
                (14, 0.0, -1.0),
            ],
            &[(100, [10, 11, 12]), (101, [10, 13, 14])],
        );
        let e = p(&hinge).unwrap_err();
        assert!(e.contains("node 10 joins 2 pieces"), "{e}");
        let fold = msh(
            &[(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 0.5, 1.0), (4, 0.5, 0.5)],
            &[(7, [1, 2, 3]), (9, [1, 2, 4])],
        );
        let e = p(&fold).unwrap_err();
        assert!(
            e.contains("triangle elements 7 and 9") && e.contains("folded"),
            "{e}"
        );
        let sq = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (4, 0.0, 1.0)];
        let e = p(&msh(&sq, &[(5, [1, 2, 3]), (6, [1, 3, 4]), (8, [3, 1, 2])])).unwrap_err();
        assert!(
            e.contains("triangle elements 5 and 8 have the same nodes 1, 2, 3"),
            "{e}"
        );
    }

    #[test]
    fn duplicate_node_tags_and_absurd_counts_are_refused() {
        let sq = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (1, 0.0, 1.0)];
        let e = p(&msh(&sq, &[(5, [1, 2, 3])])).unwrap_err();
        assert!(e.contains("node tag 1 is defined twice"), "{e}");
        for huge in ["4611686018427387904", "100000000000000"] {
            let e = p(&SQUARE.replace("2 1 0 4\n", &format!("2 1 0 {huge}\n"))).unwrap_err();
            assert!(
                e.contains("line 17") && e.contains(huge) && e.contains("end of file"),
                "{e}"
            );
            let e =
                p(&SQUARE.replace("$Elements\n3 4 1 4", &format!("$Elements\n3 {huge} 1 4"))).unwrap_err();
            assert!(e.contains("element count") && e.contains(huge), "{e}");
            let e = p(&SQUARE.replace("2 1 2 2\n", &format!("2 1 2 {huge}\n"))).unwrap_err();
            assert!(e.contains("elements in block") && e.contains(huge), "{e}");
        }
        let e = p(&SQUARE.replace("$Nodes\n1 4 1 4", "$Nodes\n1 1e14 1 4")).unwrap_err();
        assert!(e.contains("not a valid number"), "{e}");
    }

    #[test]
    fn truncated_and_wrong_files_are_named() {
        let cut = &SQUARE[..SQUARE.find("$EndNodes").unwrap()];
        assert!(p(cut).unwrap_err().contains("end of file"));
        let e = p(&SQUARE.replace("4.1 0 8", "4 0 8")).unwrap_err();
        assert!(
            e.contains("line 2")
                && e.contains("format 4 is not read")
                && e.contains("Mesh.MshFileVersion = 4.1"),
            "{e}"
        );
        assert!(p(&SQUARE.replace("1 1 2 3\n", "1 1 2 9\n"))
            .unwrap_err()
            .contains("node 9"));
        assert!(p("hello").unwrap_err().contains("unexpected"));
    }

    /// A file written by Gmsh (scripts/gmsh_fixtures.py).
    fn fixture(name: &str) -> Vec<u8> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/gmsh")
            .join(name);
        std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    fn same_lattice(a: &Lattice, b: &Lattice, what: &str) {
        assert_eq!(a.points.len(), b.points.len(), "{what}: particles");
        // ASCII files print 16 significant digits; binary ones are exact.
        for (k, (p, q)) in a.points.iter().zip(&b.points).enumerate() {
            assert!(
                (p[0] - q[0]).abs() <= 1e-13 && (p[1] - q[1]).abs() <= 1e-13,
                "{what}: particle {k} at {p:?} vs {q:?}"
            );
        }
        assert_eq!(a.triangles, b.triangles, "{what}: triangles");
        let ends = |l: &Lattice| l.bonds.iter().map(|b| (b.i, b.j)).collect::<Vec<_>>();
        assert_eq!(ends(a), ends(b), "{what}: bonds");
        assert_eq!(a.parts, b.parts, "{what}: boundary parts");
    }

    /// The one Gmsh mesh saved four ways reads as one lattice, with the
    /// plate's physical groups as its parts.
    #[test]
    fn gmsh_41_and_22_ascii_and_binary_agree() {
        let (l41, f) = parse_mesh(&fixture("plate_41.msh")).unwrap();
        assert_eq!(f.format.to_string(), "MSH 4.1 ASCII");
        assert_eq!(f.triangle_types, BTreeSet::from([2]));
        let names: Vec<&str> = l41.parts.keys().map(|s| s.as_str()).collect();
        assert_eq!(names, ["bottom", "left", "origin", "right", "top"]);
        assert_eq!(l41.parts["origin"].nodes.len(), 1);
        assert_eq!(l41.points[l41.parts["origin"].nodes[0] as usize], [0.0, 0.0]);
        assert!((l41.area - 800.0).abs() < 1e-9, "{}", l41.area);
        // Every node of the left side is at x = 0, and the side is whole.
        let left = &l41.parts["left"];
        assert!(left.nodes.iter().all(|&k| l41.points[k as usize][0] == 0.0));
        let len: f64 = left
            .segments
            .iter()
            .map(|s| (l41.points[s[0] as usize][1] - l41.points[s[1] as usize][1]).abs())
            .sum();
        assert!((len - 20.0).abs() < 1e-12, "{len}");
        for (name, want) in [
            ("plate_41b.msh", "MSH 4.1 binary"),
            ("plate_22.msh", "MSH 2.2 ASCII"),
            ("plate_22b.msh", "MSH 2.2 binary"),
        ] {
            let (l, f) = parse_mesh(&fixture(name)).unwrap();
            assert_eq!(f.format.to_string(), want);
            same_lattice(&l41, &l, name);
        }
    }

    /// Second-order meshes (6-node triangles, 3-node lines) give the lattice
    /// of their vertices: the first-order mesh the same script raised.
    #[test]
    fn higher_order_triangles_give_their_vertices() {
        let l1 = parse(&fixture("plate_41.msh")).unwrap();
        for name in ["plate_o2_41.msh", "plate_o2_22b.msh"] {
            let bytes = fixture(name);
            let (l2, f) = parse_mesh(&bytes).unwrap();
            assert_eq!(f.triangle_types, BTreeSet::from([9]), "{name}");
            same_lattice(&l1, &l2, name);
        }
    }

    /// Each refusal of a file Gmsh wrote says what to do in Gmsh.
    #[test]
    fn refusals_of_gmsh_files_say_what_to_do() {
        let cases = [
            (
                "plate_40.msh",
                &[
                    "line 2",
                    "format 4 is not read",
                    "Version 4 ASCII",
                    "-format msh41",
                ][..],
            ),
            (
                "plate_quad.msh",
                &["element type 3 is a quadrangle", "Mesh.RecombineAll = 0", "line "],
            ),
            (
                "plate_nosurf.msh",
                &["no triangles", "Physical Surface", "Mesh.SaveAll = 1"],
            ),
        ];
        for (name, words) in cases {
            let e = parse(&fixture(name)).unwrap_err();
            for w in words {
                assert!(e.contains(w), "{name}: '{w}' not in: {e}");
            }
        }
        // A quad block of a binary file is named by its byte offset.
        let quad = std::str::from_utf8(&fixture("plate_quad.msh"))
            .unwrap()
            .to_string();
        let at = quad.find("2 1 3 ").expect("a quad block");
        let line = quad[..at].lines().count() + 1;
        let e = parse(quad.as_bytes()).unwrap_err();
        assert!(e.contains(&format!("line {line}:")), "{e}");
    }

    /// A 2.2 binary file of the unit square in either byte order: the
    /// endianness check int sets how every number is read.
    fn square_22b(big: bool) -> Vec<u8> {
        let int = |v: i32| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        let dbl = |v: f64| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        let mut b = b"$MeshFormat\n2.2 1 8\n".to_vec();
        b.extend(int(1));
        b.extend(b"\n$EndMeshFormat\n$PhysicalNames\n1\n1 7 \"left\"\n$EndPhysicalNames\n$Nodes\n4\n");
        for (t, x, y) in [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (4, 0.0, 1.0)] {
            b.extend(int(t));
            for v in [x, y, 0.0] {
                b.extend(dbl(v));
            }
        }
        b.extend(b"\n$EndNodes\n$Elements\n3\n");
        // A header (type, count, tags) then the elements.
        for v in [
            1, 1, 2, 10, 7, 4, 4, 1, 2, 2, 2, 11, 1, 1, 1, 2, 3, 12, 1, 1, 1, 3, 4,
        ] {
            b.extend(int(v));
        }
        b.extend(b"\n$EndElements\n");
        b
    }

    #[test]
    fn binary_byte_order_follows_the_check_int() {
        let le = parse(&square_22b(false)).unwrap();
        let be = parse(&square_22b(true)).unwrap();
        same_lattice(&le, &be, "big-endian");
        assert_eq!(le.points.len(), 4);
        assert_eq!(le.parts["left"].segments, vec![[3, 0]]);
        // A damaged check int is refused at its offset.
        let mut bad = square_22b(false);
        bad[20] = 9;
        let e = parse(&bad).unwrap_err();
        assert!(e.contains("byte offset 20") && e.contains("endianness"), "{e}");
    }

    /// Corrupt counts in binary files are refused against the bytes left,
    /// before anything is allocated; a cut anywhere is an error, not a
    /// panic, and names a byte offset or the end of the file.
    #[test]
    fn binary_counts_and_truncation_are_bounded() {
        let b41 = fixture("plate_41b.msh");
        // The $Nodes header's first size_t is the block count.
        let at = b41.windows(7).position(|w| w == b"$Nodes\n").unwrap() + 7;
        for huge in [u64::MAX / 2, 1 << 40] {
            let mut m = b41.clone();
            m[at..at + 8].copy_from_slice(&huge.to_le_bytes());
            let e = parse(&m).unwrap_err();
            assert!(
                e.contains(&format!("byte offset {at}"))
                    && e.contains(&huge.to_string())
                    && e.contains("bytes later"),
                "{e}"
            );
        }
        let b22 = fixture("plate_22b.msh");
        let at = b22.windows(10).position(|w| w == b"$Elements\n").unwrap() + 10;
        let mut m = b22[..at].to_vec();
        m.extend(b"99999999999999\n");
        m.extend(&b22[b22[at..].iter().position(|&c| c == b'\n').unwrap() + at + 1..]);
        let e = parse(&m).unwrap_err();
        assert!(e.contains("element count: 99999999999999 declared"), "{e}");
        for bytes in [&b41, &b22] {
            for cut in (0..bytes.len()).step_by(37) {
                let e = parse(&bytes[..cut]).unwrap_err();
                assert!(
                    e.contains("byte offset")
                        || e.contains("end of file")
                        || e.contains("no $Elements section")
                        || cut < 40,
                    "cut at {cut}: {e}"
                );
            }
        }
    }
}
