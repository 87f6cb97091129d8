//! Gmsh .msh 4.1 (ASCII) input: particles from the nodes of the 3-node
//! triangles, boundary parts from the physical groups of lines (segments)
//! and points. Physical groups are named through `$PhysicalNames`; a group
//! without a name is known as `physical_TAG`.

use super::{BoundaryPart, Lattice, LatticeError};
use crate::error::{Error, Result};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Reads a lattice from a Gmsh file.
pub fn read(path: &Path) -> Result<Lattice> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("{}: cannot read mesh file: {e}", path.display())))?;
    parse(&text).map_err(|m| Error::Input(format!("{}: {m}", path.display())))
}

struct Tokens<'a> {
    lines: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
    line_no: usize,
    /// Lines in the whole text, to bound the counts a file declares.
    total: usize,
}

impl<'a> Tokens<'a> {
    /// Refuses a declared count of items, `lines_each` lines apiece, that
    /// the rest of the file cannot hold (before anything is allocated).
    fn fits(&self, n: usize, lines_each: usize, what: &str) -> std::result::Result<(), String> {
        let left = self.total.saturating_sub(self.line_no);
        if n > left / lines_each {
            return Err(format!(
                "line {}: {what}: {n} declared, but the end of file comes {left} lines later (truncated, or a corrupt count?)",
                self.line_no
            ));
        }
        Ok(())
    }
    fn next_line(&mut self) -> std::result::Result<&'a str, String> {
        for (k, l) in self.lines.by_ref() {
            self.line_no = k + 1;
            let t = l.trim();
            if !t.is_empty() {
                return Ok(t);
            }
        }
        Err(format!(
            "unexpected end of file after line {} (truncated?)",
            self.line_no
        ))
    }
    fn fields(&mut self, what: &str, min: usize) -> std::result::Result<Vec<&'a str>, String> {
        let l = self.next_line()?;
        let v: Vec<&str> = l.split_whitespace().collect();
        if v.len() < min {
            return Err(format!(
                "line {}: {what}: expected at least {min} fields, found {}",
                self.line_no,
                v.len()
            ));
        }
        Ok(v)
    }
    fn num<T: std::str::FromStr>(&self, s: &str, what: &str) -> std::result::Result<T, String> {
        s.parse::<T>()
            .map_err(|_| format!("line {}: {what}: '{s}' is not a valid number", self.line_no))
    }
    fn expect_end(&mut self, section: &str) -> std::result::Result<(), String> {
        let l = self.next_line()?;
        if l != format!("$End{section}") {
            return Err(format!(
                "line {}: expected $End{section}, found '{l}'",
                self.line_no
            ));
        }
        Ok(())
    }
}

/// Parses .msh 4.1 ASCII text.
pub fn parse(text: &str) -> std::result::Result<Lattice, String> {
    let mut t = Tokens {
        lines: text.lines().enumerate().peekable(),
        line_no: 0,
        total: text.lines().count(),
    };
    let mut names: HashMap<(i32, i32), String> = HashMap::new();
    // (dim, entity tag) -> physical tags
    let mut entity_phys: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    // node tag -> (coordinates, line)
    let mut nodes: HashMap<i64, ([f64; 2], usize)> = HashMap::new();
    let mut tris: Vec<[i64; 3]> = Vec::new();
    let mut tri_tags: Vec<i64> = Vec::new();
    let mut lines: Vec<(i32, [i64; 2])> = Vec::new(); // (entity tag, nodes)
    let mut points: Vec<(i32, i64)> = Vec::new();
    let mut seen_format = false;
    while let Ok(header) = t.next_line() {
        match header {
            "$MeshFormat" => {
                let f = t.fields("$MeshFormat", 3)?;
                if f[0] != "4.1" {
                    return Err(format!(
                        "line {}: mesh format {} is not supported (need 4.1)",
                        t.line_no, f[0]
                    ));
                }
                if f[1] != "0" {
                    return Err(format!(
                        "line {}: binary .msh files are not supported (save as ASCII)",
                        t.line_no
                    ));
                }
                seen_format = true;
                t.expect_end("MeshFormat")?;
            }
            "$PhysicalNames" => {
                let n: usize = {
                    let f = t.fields("$PhysicalNames count", 1)?;
                    t.num(f[0], "count")?
                };
                for _ in 0..n {
                    let f = t.fields("physical name", 3)?;
                    let dim: i32 = t.num(f[0], "dimension")?;
                    let tag: i32 = t.num(f[1], "physical tag")?;
                    let name = f[2..].join(" ").trim_matches('"').to_string();
                    names.insert((dim, tag), name);
                }
                t.expect_end("PhysicalNames")?;
            }
            "$Entities" => {
                let f = t.fields("$Entities counts", 4)?;
                let counts: Vec<usize> = f[..4]
                    .iter()
                    .map(|s| t.num(s, "entity count"))
                    .collect::<std::result::Result<_, _>>()?;
                for (dim, &count) in counts.iter().enumerate() {
                    for _ in 0..count {
                        let f = t.fields("entity", 2)?;
                        let tag: i32 = t.num(f[0], "entity tag")?;
                        // points: tag x y z nphys phys...; others: tag 6 bbox values nphys phys...
                        let at = if dim == 0 { 4 } else { 7 };
                        let nphys: usize = t.num(
                            f.get(at)
                                .ok_or_else(|| format!("line {}: entity too short", t.line_no))?,
                            "physical count",
                        )?;
                        let phys = f
                            .get(at + 1..at + 1 + nphys)
                            .ok_or_else(|| {
                                format!(
                                    "line {}: entity lists fewer physical tags than {nphys}",
                                    t.line_no
                                )
                            })?
                            .iter()
                            .map(|s| t.num::<i32>(s, "physical tag").map(i32::abs))
                            .collect::<std::result::Result<Vec<_>, _>>()?;
                        entity_phys.insert((dim as i32, tag), phys);
                    }
                }
                t.expect_end("Entities")?;
            }
            "$Nodes" => {
                let f = t.fields("$Nodes header", 4)?;
                let blocks: usize = t.num(f[0], "block count")?;
                t.fits(blocks, 1, "node blocks")?;
                let declared: usize = t.num(f[1], "node count")?;
                t.fits(declared, 2, "node count")?;
                for _ in 0..blocks {
                    let f = t.fields("node block", 4)?;
                    let parametric: i32 = t.num(f[2], "parametric flag")?;
                    let n: usize = t.num(f[3], "nodes in block")?;
                    t.fits(n, 2, "nodes in block")?;
                    let mut tags = Vec::with_capacity(n);
                    for _ in 0..n {
                        let f = t.fields("node tag", 1)?;
                        tags.push(t.num::<i64>(f[0], "node tag")?);
                    }
                    for tag in tags {
                        let f = t.fields("node coordinates", 3)?;
                        let x: f64 = t.num(f[0], "x")?;
                        let y: f64 = t.num(f[1], "y")?;
                        let z: f64 = t.num(f[2], "z")?;
                        if !(x.is_finite() && y.is_finite()) {
                            return Err(format!(
                                "line {}: node {tag} has non-finite coordinates",
                                t.line_no
                            ));
                        }
                        if z != 0.0 {
                            return Err(format!(
                                "line {}: node {tag} has z = {z}; the mesh must lie in the plane z = 0",
                                t.line_no
                            ));
                        }
                        let _ = parametric;
                        if let Some((_, first)) = nodes.insert(tag, ([x, y], t.line_no)) {
                            return Err(format!(
                                "line {}: node tag {tag} is defined twice (its coordinates are also on line {first})",
                                t.line_no
                            ));
                        }
                    }
                }
                t.expect_end("Nodes")?;
            }
            "$Elements" => {
                let f = t.fields("$Elements header", 4)?;
                let blocks: usize = t.num(f[0], "block count")?;
                t.fits(blocks, 1, "element blocks")?;
                let declared: usize = t.num(f[1], "element count")?;
                t.fits(declared, 1, "element count")?;
                for _ in 0..blocks {
                    let f = t.fields("element block", 4)?;
                    let dim: i32 = t.num(f[0], "entity dimension")?;
                    let ent: i32 = t.num(f[1], "entity tag")?;
                    let ty: i32 = t.num(f[2], "element type")?;
                    let n: usize = t.num(f[3], "elements in block")?;
                    t.fits(n, 1, "elements in block")?;
                    let nn = match ty {
                        15 => 1,
                        1 => 2,
                        2 => 3,
                        other => {
                            return Err(format!(
                                "line {}: element type {other} in entity ({dim}, {ent}) is not supported (only points, 2-node lines and 3-node triangles)",
                                t.line_no
                            ))
                        }
                    };
                    for _ in 0..n {
                        let f = t.fields("element", 1 + nn)?;
                        let tag: i64 = t.num(f[0], "element tag")?;
                        let v: Vec<i64> = f[1..1 + nn]
                            .iter()
                            .map(|s| t.num(s, "node tag"))
                            .collect::<std::result::Result<_, _>>()?;
                        match ty {
                            2 => {
                                tris.push([v[0], v[1], v[2]]);
                                tri_tags.push(tag);
                            }
                            1 => lines.push((ent, [v[0], v[1]])),
                            _ => points.push((ent, v[0])),
                        }
                    }
                }
                t.expect_end("Elements")?;
            }
            other if other.starts_with('$') => {
                // Skip sections we do not use ($Periodic, $NodeData, ...).
                let end = format!("$End{}", &other[1..]);
                loop {
                    if t.next_line()? == end {
                        break;
                    }
                }
            }
            other => {
                return Err(format!(
                    "line {}: unexpected '{other}' outside a section",
                    t.line_no
                ))
            }
        }
    }
    if !seen_format {
        return Err("no $MeshFormat section: not a Gmsh .msh file".into());
    }
    if tris.is_empty() {
        return Err("no 3-node triangles in $Elements".into());
    }
    // Particles: the nodes used by triangles, in node-tag order.
    let mut used: Vec<i64> = tris.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    if nodes.len() > used.len() {
        let mut unused: Vec<i64> = nodes
            .keys()
            .copied()
            .filter(|t| used.binary_search(t).is_err())
            .collect();
        unused.sort_unstable();
        let shown: Vec<String> = unused.iter().take(10).map(|t| t.to_string()).collect();
        return Err(format!(
            "{} node(s) belong to no triangle and would be particles without a bond: {}{}",
            unused.len(),
            shown.join(", "),
            if unused.len() > 10 { ", ..." } else { "" }
        ));
    }
    let mut index: HashMap<i64, u32> = HashMap::with_capacity(used.len());
    let mut pts = Vec::with_capacity(used.len());
    for (k, tag) in used.iter().enumerate() {
        let p = nodes
            .get(tag)
            .ok_or_else(|| format!("a triangle uses node {tag}, which $Nodes does not define"))?;
        index.insert(*tag, k as u32);
        pts.push(p.0);
    }
    let triangles: Vec<[u32; 3]> = tris.iter().map(|tr| tr.map(|n| index[&n])).collect();
    let name_of = |dim: i32, tag: i32| {
        names
            .get(&(dim, tag))
            .cloned()
            .unwrap_or_else(|| format!("physical_{tag}"))
    };
    let mut parts: BTreeMap<String, BoundaryPart> = BTreeMap::new();
    for (ent, seg) in &lines {
        for &ph in entity_phys.get(&(1, *ent)).map(|v| v.as_slice()).unwrap_or(&[]) {
            let ids = seg.map(|n| index.get(&n).copied());
            let [Some(a), Some(b)] = ids else {
                return Err(format!(
                    "boundary line ({}, {}) in group '{}' uses a node of no triangle",
                    seg[0],
                    seg[1],
                    name_of(1, ph)
                ));
            };
            let p = parts.entry(name_of(1, ph)).or_default();
            p.segments.push([a, b]);
            p.nodes.extend([a, b]);
        }
    }
    for (ent, node) in &points {
        for &ph in entity_phys.get(&(0, *ent)).map(|v| v.as_slice()).unwrap_or(&[]) {
            let Some(&a) = index.get(node) else {
                return Err(format!(
                    "point group '{}' uses node {node}, which belongs to no triangle",
                    name_of(0, ph)
                ));
            };
            parts.entry(name_of(0, ph)).or_default().nodes.push(a);
        }
    }
    Lattice::from_triangles(pts, triangles, parts).map_err(|e| in_tags(e, &used, &tri_tags))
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

    /// The unit square as two triangles, left edge in group "left", corner
    /// (0, 0) in group "origin".
    pub(crate) const SQUARE: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$PhysicalNames\n2\n1 1 \"left\"\n0 2 \"origin\"\n$EndPhysicalNames\n\
$Entities\n1 1 1 0\n1 0 0 0 1 2\n1 0 0 0 0 1 0 1 1 2 1 -4\n1 0 0 0 1 1 0 0 0\n$EndEntities\n\
$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n$EndNodes\n\
$Elements\n3 4 1 4\n2 1 2 2\n1 1 2 3\n2 1 3 4\n1 1 1 1\n3 4 1\n0 1 15 1\n4 1\n$EndElements\n";

    #[test]
    fn reads_triangles_and_groups() {
        let l = parse(SQUARE).unwrap();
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
        let e = parse(&hinge).unwrap_err();
        assert!(e.contains("node 10 joins 2 pieces"), "{e}");
        let fold = msh(
            &[(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 0.5, 1.0), (4, 0.5, 0.5)],
            &[(7, [1, 2, 3]), (9, [1, 2, 4])],
        );
        let e = parse(&fold).unwrap_err();
        assert!(
            e.contains("triangle elements 7 and 9") && e.contains("folded"),
            "{e}"
        );
        let sq = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (4, 0.0, 1.0)];
        let e = parse(&msh(&sq, &[(5, [1, 2, 3]), (6, [1, 3, 4]), (8, [3, 1, 2])])).unwrap_err();
        assert!(
            e.contains("triangle elements 5 and 8 have the same nodes 1, 2, 3"),
            "{e}"
        );
    }

    #[test]
    fn duplicate_node_tags_and_absurd_counts_are_refused() {
        let sq = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (1, 0.0, 1.0)];
        let e = parse(&msh(&sq, &[(5, [1, 2, 3])])).unwrap_err();
        assert!(e.contains("node tag 1 is defined twice"), "{e}");
        for huge in ["4611686018427387904", "100000000000000"] {
            let e = parse(&SQUARE.replace("2 1 0 4\n", &format!("2 1 0 {huge}\n"))).unwrap_err();
            assert!(
                e.contains("line 17") && e.contains(huge) && e.contains("end of file"),
                "{e}"
            );
            let e = parse(&SQUARE.replace("$Elements\n3 4 1 4", &format!("$Elements\n3 {huge} 1 4")))
                .unwrap_err();
            assert!(e.contains("element count") && e.contains(huge), "{e}");
            let e = parse(&SQUARE.replace("2 1 2 2\n", &format!("2 1 2 {huge}\n"))).unwrap_err();
            assert!(e.contains("elements in block") && e.contains(huge), "{e}");
        }
        let e = parse(&SQUARE.replace("$Nodes\n1 4 1 4", "$Nodes\n1 1e14 1 4")).unwrap_err();
        assert!(e.contains("not a valid number"), "{e}");
    }

    #[test]
    fn truncated_and_wrong_files_are_named() {
        let cut = &SQUARE[..SQUARE.find("$EndNodes").unwrap()];
        assert!(parse(cut).unwrap_err().contains("end of file"));
        assert!(parse(&SQUARE.replace("4.1 0 8", "2.2 0 8"))
            .unwrap_err()
            .contains("4.1"));
        assert!(parse(&SQUARE.replace("1 1 2 3\n", "1 1 2 9\n"))
            .unwrap_err()
            .contains("node 9"));
        assert!(parse("hello").unwrap_err().contains("unexpected"));
    }
}
