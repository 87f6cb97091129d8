//! MSH 2.2 sections after `$MeshFormat`, ASCII or binary: `$Nodes` (a
//! count, then tag and coordinates), `$Elements` (each element with its
//! tags: the physical group first, the elementary entity second; binary
//! files group elements of one type under a header of three ints). Gmsh
//! writes an element once per physical group it is in, under a new
//! element number: a triangle repeated with the same nodes in the same
//! entity is taken once.

use super::cursor::{Cursor, Res};
use super::v4::nodes_of;
use super::{kind, physical_names, Kind, Raw};
use std::collections::HashSet;

pub(super) fn read(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    // (corners, elementary entity) of the triangles read.
    let mut seen: HashSet<([i64; 3], i32)> = HashSet::new();
    while let Some(header) = c.try_line()? {
        match header {
            "$PhysicalNames" => physical_names(c, raw)?,
            "$Nodes" => {
                nodes(c, raw)?;
                c.expect_end("Nodes")?;
            }
            "$Elements" => {
                raw.has_elements = true;
                elements(c, raw, &mut seen)?;
                c.expect_end("Elements")?;
            }
            other => c.other_header(other)?,
        }
    }
    Ok(())
}

fn nodes(c: &mut Cursor, raw: &mut Raw) -> Res<()> {
    // The count is a text line in both encodings.
    let binary = c.binary;
    let f = c.fields("$Nodes count", 1)?;
    let n: usize = c.num(f[0], "node count")?;
    if binary {
        c.fits_bytes(n, 4 + 24, "node count")?;
        for _ in 0..n {
            let tag = c.int("node tag")?;
            let at = c.at();
            let x = c.double("x")?;
            let y = c.double("y")?;
            let z = c.double("z")?;
            raw.node(tag as i64, x, y, z, at)?;
        }
    } else {
        c.fits_lines(n, 1, "node count")?;
        for _ in 0..n {
            let f = c.fields("node", 4)?;
            let tag: i64 = c.num(f[0], "node tag")?;
            let x: f64 = c.num(f[1], "x")?;
            let y: f64 = c.num(f[2], "y")?;
            let z: f64 = c.num(f[3], "z")?;
            raw.node(tag, x, y, z, c.at())?;
        }
    }
    Ok(())
}

/// Records one element given its type, tags (physical, elementary, ...)
/// and nodes.
fn element(
    raw: &mut Raw,
    seen: &mut HashSet<([i64; 3], i32)>,
    (k, ty, tag): (Kind, i32, i64),
    tags: &[i32],
    v: &[i64],
) {
    let phys = tags.first().copied().unwrap_or(0);
    let entity = tags.get(1).copied().unwrap_or(0);
    if let Kind::Triangle(_) = k {
        if !seen.insert(([v[0], v[1], v[2]], entity)) {
            return;
        }
    }
    // Physical tag 0: in no physical group (a file saved with SaveAll).
    let groups: &[i32] = if phys == 0 { &[] } else { &[phys.wrapping_abs()] };
    raw.element(k, ty, tag, v, groups);
}

fn elements(c: &mut Cursor, raw: &mut Raw, seen: &mut HashSet<([i64; 3], i32)>) -> Res<()> {
    let binary = c.binary;
    let f = c.fields("$Elements count", 1)?;
    let total: usize = c.num(f[0], "element count")?;
    let mut tags = Vec::new();
    let mut v = Vec::new();
    if !binary {
        c.fits_lines(total, 1, "element count")?;
        for _ in 0..total {
            let f = c.fields("element", 3)?;
            let tag: i64 = c.num(f[0], "element number")?;
            let ty: i32 = c.num(f[1], "element type")?;
            let ntags: usize = c.num(f[2], "tag count")?;
            let k = kind(ty).map_err(|m| format!("{}: element {tag}: {m}", c.at()))?;
            let nn = nodes_of(k);
            let want = ntags.saturating_add(nn).saturating_add(3);
            if f.len() < want {
                return Err(format!(
                    "{}: element {tag}: expected {want} fields (number, type, {ntags} tags, {nn} nodes), found {}",
                    c.at(),
                    f.len()
                ));
            }
            tags.clear();
            for s in &f[3..3 + ntags] {
                tags.push(c.num(s, "element tag")?);
            }
            v.clear();
            for s in &f[3 + ntags..3 + ntags + nn] {
                v.push(c.num(s, "node number")?);
            }
            element(raw, seen, (k, ty, tag), &tags, &v);
        }
        return Ok(());
    }
    c.fits_bytes(total, 4 * 3, "element count")?;
    let mut read = 0usize;
    while read < total {
        let ty = c.int("element type")?;
        let at = c.at();
        let follow = c.count32("elements following the header")?;
        let ntags = c.count32("tag count")?;
        let k = kind(ty).map_err(|m| format!("{at}: {m}"))?;
        let nn = nodes_of(k);
        if follow > total - read {
            return Err(format!(
                "{at}: {follow} elements follow this header, but only {} of the {total} declared are left",
                total - read
            ));
        }
        c.fits_bytes(follow, 4 * (1 + ntags + nn), "elements following the header")?;
        for _ in 0..follow {
            let tag = c.int("element number")? as i64;
            tags.clear();
            for _ in 0..ntags {
                tags.push(c.int("element tag")?);
            }
            v.clear();
            for _ in 0..nn {
                v.push(c.int("node number")? as i64);
            }
            element(raw, seen, (k, ty, tag), &tags, &v);
        }
        if follow == 0 {
            return Err(format!("{at}: an element header with no element after it"));
        }
        read += follow;
    }
    Ok(())
}
