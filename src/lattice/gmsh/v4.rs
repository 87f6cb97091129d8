//! MSH 4.1 sections after `$MeshFormat`, ASCII or binary: `$Entities`
//! (which physical groups each entity is in), `$Nodes` and `$Elements` in
//! entity blocks; `$PhysicalNames` is text in both encodings. Sections not
//! used are skipped; a partitioned mesh is refused.

use super::cursor::{Cursor, Res};
use super::{kind, physical_names, Raw};
use std::collections::HashMap;

/// (dimension, entity tag) -> physical tags.
type EntityGroups = HashMap<(i32, i32), Vec<i32>>;

pub(super) fn read(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    let mut groups = EntityGroups::new();
    while let Some(header) = c.try_line()? {
        match header {
            "$PhysicalNames" => physical_names(c, raw)?,
            "$Entities" => {
                if c.binary {
                    entities_binary(c, &mut groups)?
                } else {
                    entities_ascii(c, &mut groups)?
                }
                c.expect_end("Entities")?;
            }
            "$PartitionedEntities" => {
                return Err(format!(
                    "{}: the mesh is partitioned ($PartitionedEntities): save it unpartitioned (in Gmsh, do not run Mesh > Partition, or set `Mesh.NbPartitions = 1;` before saving)",
                    c.at()
                ))
            }
            "$Nodes" => {
                if c.binary {
                    nodes_binary(c, raw)?
                } else {
                    nodes_ascii(c, raw)?
                }
                c.expect_end("Nodes")?;
            }
            "$Elements" => {
                raw.has_elements = true;
                if c.binary {
                    elements_binary(c, raw, &groups)?
                } else {
                    elements_ascii(c, raw, &groups)?
                }
                c.expect_end("Elements")?;
            }
            other => c.other_header(other)?,
        }
    }
    Ok(())
}

fn entities_ascii(c: &mut Cursor, groups: &mut EntityGroups) -> Res<()> {
    let f = c.fields("$Entities counts", 4)?;
    let counts: Vec<usize> = f[..4]
        .iter()
        .map(|s| c.num(s, "entity count"))
        .collect::<Res<_>>()?;
    for (dim, &count) in counts.iter().enumerate() {
        c.fits_lines(count, 1, "entities")?;
        for _ in 0..count {
            let f = c.fields("entity", 2)?;
            let tag: i32 = c.num(f[0], "entity tag")?;
            // points: tag x y z nphys phys...; others: tag 6 bbox values nphys phys...
            let at = if dim == 0 { 4 } else { 7 };
            let nphys: usize = c.num(
                f.get(at).ok_or_else(|| format!("{}: entity too short", c.at()))?,
                "physical count",
            )?;
            let phys = f
                .get(at + 1..at.saturating_add(1).saturating_add(nphys))
                .ok_or_else(|| format!("{}: entity lists fewer physical tags than {nphys}", c.at()))?
                .iter()
                .map(|s| c.num::<i32>(s, "physical tag").map(i32::wrapping_abs))
                .collect::<Res<Vec<_>>>()?;
            groups.insert((dim as i32, tag), phys);
        }
    }
    Ok(())
}

fn entities_binary(c: &mut Cursor, groups: &mut EntityGroups) -> Res<()> {
    let mut counts = [0usize; 4];
    for n in counts.iter_mut() {
        *n = c.count("$Entities count")?;
    }
    for (dim, &count) in counts.iter().enumerate() {
        // tag, 3 or 6 doubles, the physical count (and the bounding count).
        let each = if dim == 0 { 4 + 24 + 8 } else { 4 + 48 + 16 };
        c.fits_bytes(count, each, "entities")?;
        for _ in 0..count {
            let tag = c.int("entity tag")?;
            for _ in 0..if dim == 0 { 3 } else { 6 } {
                c.double("entity coordinates")?;
            }
            let nphys = c.count("physical count")?;
            c.fits_bytes(nphys, 4, "physical tags of an entity")?;
            let mut phys = Vec::with_capacity(nphys);
            for _ in 0..nphys {
                phys.push(c.int("physical tag")?.wrapping_abs());
            }
            if dim > 0 {
                let nb = c.count("bounding entity count")?;
                c.fits_bytes(nb, 4, "bounding entities")?;
                for _ in 0..nb {
                    c.int("bounding entity tag")?;
                }
            }
            groups.insert((dim as i32, tag), phys);
        }
    }
    Ok(())
}

fn nodes_ascii(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    let f = c.fields("$Nodes header", 4)?;
    let blocks: usize = c.num(f[0], "block count")?;
    c.fits_lines(blocks, 1, "node blocks")?;
    let declared: usize = c.num(f[1], "node count")?;
    c.fits_lines(declared, 2, "node count")?;
    for _ in 0..blocks {
        let f = c.fields("node block", 4)?;
        let _parametric: i32 = c.num(f[2], "parametric flag")?;
        let n: usize = c.num(f[3], "nodes in block")?;
        c.fits_lines(n, 2, "nodes in block")?;
        let mut tags = Vec::with_capacity(n);
        for _ in 0..n {
            let f = c.fields("node tag", 1)?;
            tags.push(c.num::<i64>(f[0], "node tag")?);
        }
        for tag in tags {
            let f = c.fields("node coordinates", 3)?;
            let x: f64 = c.num(f[0], "x")?;
            let y: f64 = c.num(f[1], "y")?;
            let z: f64 = c.num(f[2], "z")?;
            raw.node(tag, x, y, z, c.at())?;
        }
    }
    Ok(())
}

fn nodes_binary(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    let blocks = c.count("$Nodes block count")?;
    c.fits_bytes(blocks, 20, "node blocks")?;
    let declared = c.count("$Nodes node count")?;
    c.fits_bytes(declared, 32, "node count")?;
    c.size("$Nodes smallest tag")?;
    c.size("$Nodes largest tag")?;
    for _ in 0..blocks {
        let dim = c.int("node block entity dimension")?;
        c.int("node block entity tag")?;
        let parametric = c.int("node block parametric flag")?;
        let n = c.count("nodes in block")?;
        // Parametric coordinates follow x, y, z: u on curves, u v on
        // surfaces, u v w in volumes.
        let extra = if parametric != 0 {
            dim.clamp(0, 3) as usize
        } else {
            0
        };
        c.fits_bytes(n, 8 + 8 * (3 + extra), "nodes in block")?;
        let mut tags = Vec::with_capacity(n);
        for _ in 0..n {
            tags.push(c.tag("node tag")?);
        }
        for tag in tags {
            let x = c.double("x")?;
            let at = c.at();
            let y = c.double("y")?;
            let z = c.double("z")?;
            for _ in 0..extra {
                c.double("parametric coordinate")?;
            }
            raw.node(tag, x, y, z, at)?;
        }
    }
    Ok(())
}

fn elements_ascii(c: &mut Cursor, raw: &mut Raw, groups: &EntityGroups) -> Res<()> {
    let f = c.fields("$Elements header", 4)?;
    let blocks: usize = c.num(f[0], "block count")?;
    c.fits_lines(blocks, 1, "element blocks")?;
    let declared: usize = c.num(f[1], "element count")?;
    c.fits_lines(declared, 1, "element count")?;
    let mut v = Vec::new();
    for _ in 0..blocks {
        let f = c.fields("element block", 4)?;
        let dim: i32 = c.num(f[0], "entity dimension")?;
        let ent: i32 = c.num(f[1], "entity tag")?;
        let ty: i32 = c.num(f[2], "element type")?;
        let n: usize = c.num(f[3], "elements in block")?;
        c.fits_lines(n, 1, "elements in block")?;
        let k = kind(ty).map_err(|m| format!("{}: entity ({dim}, {ent}): {m}", c.at()))?;
        let nn = nodes_of(k);
        let phys = groups.get(&(dim, ent)).map(|v| v.as_slice()).unwrap_or(&[]);
        for _ in 0..n {
            let f = c.fields("element", 1 + nn)?;
            let tag: i64 = c.num(f[0], "element tag")?;
            v.clear();
            for s in &f[1..1 + nn] {
                v.push(c.num(s, "node tag")?);
            }
            raw.element(k, ty, tag, &v, phys);
        }
    }
    Ok(())
}

fn elements_binary(c: &mut Cursor, raw: &mut Raw, groups: &EntityGroups) -> Res<()> {
    let blocks = c.count("$Elements block count")?;
    c.fits_bytes(blocks, 20, "element blocks")?;
    let declared = c.count("$Elements element count")?;
    c.fits_bytes(declared, 16, "element count")?;
    c.size("$Elements smallest tag")?;
    c.size("$Elements largest tag")?;
    let mut v = Vec::new();
    for _ in 0..blocks {
        let dim = c.int("element block entity dimension")?;
        let at = c.at();
        let ent = c.int("element block entity tag")?;
        let ty = c.int("element type")?;
        let n = c.count("elements in block")?;
        let k = kind(ty).map_err(|m| format!("{at}: entity ({dim}, {ent}): {m}"))?;
        let nn = nodes_of(k);
        c.fits_bytes(n, 8 * (1 + nn), "elements in block")?;
        let phys = groups.get(&(dim, ent)).map(|v| v.as_slice()).unwrap_or(&[]);
        for _ in 0..n {
            let tag = c.tag("element tag")?;
            v.clear();
            for _ in 0..nn {
                v.push(c.tag("node tag")?);
            }
            raw.element(k, ty, tag, &v, phys);
        }
    }
    Ok(())
}

pub(super) fn nodes_of(k: super::Kind) -> usize {
    match k {
        super::Kind::Point => 1,
        super::Kind::Line(n) | super::Kind::Triangle(n) => n,
    }
}
