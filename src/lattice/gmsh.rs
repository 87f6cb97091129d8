//! Gmsh .msh 4.1 (ASCII) input: particles from the nodes of the 3-node
//! triangles, boundary parts from the physical groups of lines (segments)
//! and points. Physical groups are named through `$PhysicalNames`; a group
//! without a name is known as `physical_TAG`.

use super::{BoundaryPart, Lattice};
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
}

impl<'a> Tokens<'a> {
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
    };
    let mut names: HashMap<(i32, i32), String> = HashMap::new();
    // (dim, entity tag) -> physical tags
    let mut entity_phys: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    let mut nodes: HashMap<i64, [f64; 2]> = HashMap::new();
    let mut tris: Vec<[i64; 3]> = Vec::new();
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
                for _ in 0..blocks {
                    let f = t.fields("node block", 4)?;
                    let parametric: i32 = t.num(f[2], "parametric flag")?;
                    let n: usize = t.num(f[3], "nodes in block")?;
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
                        nodes.insert(tag, [x, y]);
                    }
                }
                t.expect_end("Nodes")?;
            }
            "$Elements" => {
                let f = t.fields("$Elements header", 4)?;
                let blocks: usize = t.num(f[0], "block count")?;
                for _ in 0..blocks {
                    let f = t.fields("element block", 4)?;
                    let dim: i32 = t.num(f[0], "entity dimension")?;
                    let ent: i32 = t.num(f[1], "entity tag")?;
                    let ty: i32 = t.num(f[2], "element type")?;
                    let n: usize = t.num(f[3], "elements in block")?;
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
                        let v: Vec<i64> = f[1..1 + nn]
                            .iter()
                            .map(|s| t.num(s, "node tag"))
                            .collect::<std::result::Result<_, _>>()?;
                        match ty {
                            2 => tris.push([v[0], v[1], v[2]]),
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
        pts.push(*p);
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
    Lattice::from_triangles(pts, triangles, parts).map_err(|e| e.to_string())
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
