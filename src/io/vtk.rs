//! ParaView output in VTK's XML UnstructuredGrid format: a whole grid as
//! one `.vtu` (fracture frames and results, FEM results), or a partitioned
//! result as one piece per rank tied together by a `.pvtu`; a `.pvd`
//! collection lists a run's frames with their times.
//!
//! Arrays go in the appended section, each compressed with zlib in blocks
//! of [`BLOCK`] bytes as VTK's own writer does (`compressor=
//! "vtkZLibDataCompressor"`, UInt64 headers: block count, block size, size
//! of the last partial block or 0, then each block's compressed size), or
//! raw (a UInt64 byte count, then the bytes) with [`Compression::None`].

use flate2::write::ZlibEncoder;
use std::io::{Result, Write};

/// Uncompressed bytes per zlib block (VTK's default).
pub const BLOCK: usize = 32768;

/// VTK cell type of a line (a bond).
pub const VTK_LINE: u8 = 3;
/// VTK cell type of a linear triangle.
pub const VTK_TRIANGLE: u8 = 5;
/// VTK cell type of a 6-node triangle (vertices, then the midpoints of
/// edges 01, 12, 20).
pub const VTK_QUADRATIC_TRIANGLE: u8 = 22;

/// How array data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Raw bytes.
    None,
    /// zlib at this level (1 fastest .. 9 smallest).
    Zlib(u32),
}

/// The run's choice (`-vtk_compression`), set once by the driver.
static CHOSEN: std::sync::OnceLock<Compression> = std::sync::OnceLock::new();

impl Compression {
    /// Sets the compression of every ParaView file this process writes
    /// (the first call wins).
    pub fn choose(c: Compression) {
        let _ = CHOSEN.set(c);
    }
}

impl Default for Compression {
    /// The run's choice, or zlib level 1: at 2e5 particles on 2 ranks it
    /// writes 32.7 MB in 0.64 s where level 6 writes 32.3 MB in 2.1 s and
    /// raw data 68.6 MB in 0.8 s (medians of 3, `-vtk_compression`).
    fn default() -> Compression {
        CHOSEN.get().copied().unwrap_or(Compression::Zlib(1))
    }
}

/// Values of one array.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    /// `Float64`.
    F64(&'a [f64]),
    /// `UInt32`.
    U32(&'a [u32]),
    /// `UInt8`.
    U8(&'a [u8]),
}

impl Values<'_> {
    fn type_name(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::U32(_) => "UInt32",
            Values::U8(_) => "UInt8",
        }
    }
    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::U8(v) => v.len(),
        }
    }
    fn bytes(&self) -> Vec<u8> {
        match self {
            Values::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U8(v) => v.to_vec(),
        }
    }
}

/// A named point or cell array of `components` values per point or cell.
#[derive(Debug, Clone, Copy)]
pub struct Array<'a> {
    /// Name shown in ParaView.
    pub name: &'a str,
    /// Values per tuple: 1 scalar, 3 vector, 9 tensor (row-major 3 x 3).
    pub components: usize,
    /// The tuples, one after the other.
    pub values: Values<'a>,
}

/// One grid (a whole result or one rank's piece) with cells of one type.
#[derive(Debug, Clone)]
pub struct Grid<'a> {
    /// Point coordinates (z = 0).
    pub points: &'a [[f64; 2]],
    /// VTK cell type of every cell ([`VTK_LINE`], ...).
    pub cell_type: u8,
    /// Points per cell.
    pub nodes_per_cell: usize,
    /// Cell connectivity, `nodes_per_cell` point indices per cell.
    pub connectivity: &'a [u32],
    /// Point arrays; the first 3-component one is the grid's active vector.
    pub point_data: Vec<Array<'a>>,
    /// Cell arrays; the first scalar one is the active scalar.
    pub cell_data: Vec<Array<'a>>,
    /// One-value field data of the whole grid (e.g. the applied
    /// displacement of a fracture frame).
    pub field_data: Vec<(&'a str, f64)>,
}

impl Grid<'_> {
    fn n_cells(&self) -> usize {
        self.connectivity.len() / self.nodes_per_cell.max(1)
    }
    /// Checks that every array has one tuple per point or cell.
    fn check(&self) -> Result<()> {
        let bad = |what: String| Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, what));
        if self.nodes_per_cell == 0 || !self.connectivity.len().is_multiple_of(self.nodes_per_cell) {
            return bad(format!(
                "VTK grid: {} connectivity entries are not cells of {} points",
                self.connectivity.len(),
                self.nodes_per_cell
            ));
        }
        for (arrays, n, of) in [
            (&self.point_data, self.points.len(), "points"),
            (&self.cell_data, self.n_cells(), "cells"),
        ] {
            for a in arrays {
                if a.values.len() != n * a.components {
                    return bad(format!(
                        "VTK array {}: {} values for {n} {of} of {} components",
                        a.name,
                        a.values.len(),
                        a.components
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The appended section being built.
struct Appended {
    bytes: Vec<u8>,
    compression: Compression,
}

impl Appended {
    /// Adds an array's bytes; returns its offset for the `DataArray` header.
    fn add(&mut self, data: &[u8]) -> Result<usize> {
        let offset = self.bytes.len();
        match self.compression {
            Compression::None => {
                self.bytes.extend_from_slice(&(data.len() as u64).to_le_bytes());
                self.bytes.extend_from_slice(data);
            }
            Compression::Zlib(level) => {
                let blocks: Vec<&[u8]> = data.chunks(BLOCK).collect();
                let last = data.len() % BLOCK;
                let mut compressed = Vec::with_capacity(blocks.len());
                for b in &blocks {
                    let mut z = ZlibEncoder::new(Vec::new(), flate2::Compression::new(level));
                    z.write_all(b)?;
                    compressed.push(z.finish()?);
                }
                for v in [blocks.len(), BLOCK, last] {
                    self.bytes.extend_from_slice(&(v as u64).to_le_bytes());
                }
                for c in &compressed {
                    self.bytes.extend_from_slice(&(c.len() as u64).to_le_bytes());
                }
                for c in &compressed {
                    self.bytes.extend_from_slice(c);
                }
            }
        }
        Ok(offset)
    }
}

fn data_array(ty: &str, name: &str, comps: usize, off: usize) -> String {
    let name = if name.is_empty() {
        String::new()
    } else {
        format!(" Name=\"{name}\"")
    };
    format!("<DataArray type=\"{ty}\"{name} NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{off}\"/>")
}

fn header(w: &mut dyn Write, kind: &str, compression: Compression) -> Result<()> {
    let z = match compression {
        Compression::None => "",
        Compression::Zlib(_) => " compressor=\"vtkZLibDataCompressor\"",
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{z}>"
    )
}

/// The `Vectors=`/`Scalars=` attributes naming the active arrays.
fn active(arrays: &[Array]) -> String {
    let mut s = String::new();
    if let Some(v) = arrays.iter().find(|a| a.components == 3) {
        s += &format!(" Vectors=\"{}\"", v.name);
    }
    if let Some(v) = arrays.iter().find(|a| a.components == 1) {
        s += &format!(" Scalars=\"{}\"", v.name);
    }
    s
}

/// Writes `g` as one `.vtu` file.
pub fn write_grid(w: &mut dyn Write, g: &Grid, compression: Compression) -> Result<()> {
    g.check()?;
    let (np, nc) = (g.points.len(), g.n_cells());
    let mut a = Appended {
        bytes: Vec::new(),
        compression,
    };
    let mut point_offsets = Vec::with_capacity(g.point_data.len());
    for arr in &g.point_data {
        point_offsets.push(a.add(&arr.values.bytes())?);
    }
    let mut cell_offsets = Vec::with_capacity(g.cell_data.len());
    for arr in &g.cell_data {
        cell_offsets.push(a.add(&arr.values.bytes())?);
    }
    let pts: Vec<u8> = g
        .points
        .iter()
        .flat_map(|q| [q[0], q[1], 0.0])
        .flat_map(f64::to_le_bytes)
        .collect();
    let pts = a.add(&pts)?;
    let conn: Vec<u8> = g
        .connectivity
        .iter()
        .flat_map(|&c| (c as i64).to_le_bytes())
        .collect();
    let conn = a.add(&conn)?;
    let offs: Vec<u8> = (1..=nc)
        .flat_map(|k| ((k * g.nodes_per_cell) as i64).to_le_bytes())
        .collect();
    let offs = a.add(&offs)?;
    let types = a.add(&vec![g.cell_type; nc])?;

    header(w, "UnstructuredGrid", compression)?;
    writeln!(w, "<UnstructuredGrid>")?;
    if !g.field_data.is_empty() {
        writeln!(w, "<FieldData>")?;
        if let Some((name, v)) = g.field_data.iter().find(|(_, v)| !v.is_finite()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("VTK field data {name} = {v}: not a finite number (a numerical failure upstream)"),
            ));
        }
        for (name, v) in &g.field_data {
            writeln!(
                w,
                "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfTuples=\"1\" format=\"ascii\">{v:e}</DataArray>"
            )?;
        }
        writeln!(w, "</FieldData>")?;
    }
    writeln!(w, "<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">")?;
    writeln!(w, "<PointData{}>", active(&g.point_data))?;
    for (arr, off) in g.point_data.iter().zip(&point_offsets) {
        writeln!(
            w,
            "{}",
            data_array(arr.values.type_name(), arr.name, arr.components, *off)
        )?;
    }
    writeln!(w, "</PointData>")?;
    writeln!(w, "<CellData{}>", active(&g.cell_data))?;
    for (arr, off) in g.cell_data.iter().zip(&cell_offsets) {
        writeln!(
            w,
            "{}",
            data_array(arr.values.type_name(), arr.name, arr.components, *off)
        )?;
    }
    writeln!(w, "</CellData>")?;
    writeln!(w, "<Points>\n{}\n</Points>", data_array("Float64", "", 3, pts))?;
    writeln!(w, "<Cells>")?;
    writeln!(w, "{}", data_array("Int64", "connectivity", 1, conn))?;
    writeln!(w, "{}", data_array("Int64", "offsets", 1, offs))?;
    writeln!(w, "{}", data_array("UInt8", "types", 1, types))?;
    writeln!(w, "</Cells>")?;
    writeln!(w, "</Piece>")?;
    writeln!(w, "</UnstructuredGrid>")?;
    write!(w, "<AppendedData encoding=\"raw\">\n_")?;
    w.write_all(&a.bytes)?;
    writeln!(w, "\n</AppendedData>")?;
    writeln!(w, "</VTKFile>")
}

/// Writes the `.pvtu` that ties the pieces `sources` (file names relative
/// to it) together; `like` is any one piece (the arrays' names, types and
/// components are the same in every piece).
pub fn write_pvtu(
    w: &mut dyn Write,
    sources: &[String],
    like: &Grid,
    compression: Compression,
) -> Result<()> {
    let p = |w: &mut dyn Write, a: &Array| {
        writeln!(
            w,
            "<PDataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\"/>",
            a.values.type_name(),
            a.name,
            a.components
        )
    };
    header(w, "PUnstructuredGrid", compression)?;
    writeln!(w, "<PUnstructuredGrid GhostLevel=\"0\">")?;
    writeln!(w, "<PPointData{}>", active(&like.point_data))?;
    for a in &like.point_data {
        p(w, a)?;
    }
    writeln!(w, "</PPointData>")?;
    writeln!(w, "<PCellData{}>", active(&like.cell_data))?;
    for a in &like.cell_data {
        p(w, a)?;
    }
    writeln!(w, "</PCellData>")?;
    writeln!(
        w,
        "<PPoints>\n<PDataArray type=\"Float64\" NumberOfComponents=\"3\"/>\n</PPoints>"
    )?;
    for s in sources {
        writeln!(w, "<Piece Source=\"{s}\"/>")?;
    }
    writeln!(w, "</PUnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
}

/// Writes a ParaView collection (.pvd) of `(time, file)` frames (times to
/// 12 significant digits, so that a displacement summed from a solution
/// reads 1e-3 rather than 9.999999999987835e-4).
pub fn write_pvd(w: &mut dyn Write, frames: &[(f64, String)]) -> Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "<Collection>")?;
    for (t, f) in frames {
        let t: f64 = format!("{t:.11e}").parse().unwrap_or(*t);
        writeln!(
            w,
            "<DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{f}\"/>"
        )?;
    }
    writeln!(w, "</Collection>")?;
    writeln!(w, "</VTKFile>")
}

/// A symmetric 2D tensor `(xx, yy, xy)` with its `zz` component as VTK's
/// row-major 3 x 3 tensor.
pub fn tensor9(t: [f64; 3], zz: f64) -> [f64; 9] {
    [t[0], t[2], 0.0, t[2], t[1], 0.0, 0.0, 0.0, zz]
}

#[cfg(test)]
mod tests {
    use super::*;
    use flate2::read::ZlibDecoder;
    use std::io::Read;

    fn grid<'a>(pts: &'a [[f64; 2]], conn: &'a [u32], s: &'a [f64]) -> Grid<'a> {
        Grid {
            points: pts,
            cell_type: VTK_LINE,
            nodes_per_cell: 2,
            connectivity: conn,
            point_data: vec![],
            cell_data: vec![Array {
                name: "s",
                components: 1,
                values: Values::F64(s),
            }],
            field_data: vec![("applied_displacement", 1.5e-3)],
        }
    }

    /// Decodes the array at `offset` of the appended section following the
    /// layout VTK documents for zlib-compressed appended data (read here
    /// block by block, independently of the writer's loop).
    fn inflate(app: &[u8], offset: usize) -> Vec<u8> {
        let u = |k: usize| {
            u64::from_le_bytes(app[offset + 8 * k..offset + 8 * k + 8].try_into().unwrap()) as usize
        };
        let (nb, bs, last) = (u(0), u(1), u(2));
        let mut at = offset + 8 * (3 + nb);
        let mut out = Vec::new();
        for k in 0..nb {
            let mut block = Vec::new();
            ZlibDecoder::new(&app[at..at + u(3 + k)])
                .read_to_end(&mut block)
                .unwrap();
            let want = if k + 1 == nb && last != 0 { last } else { bs };
            assert_eq!(block.len(), want);
            at += u(3 + k);
            out.extend(block);
        }
        out
    }

    /// A cell array longer than one block (5000 values = 40000 bytes: one
    /// full block and a partial one) survives the zlib round trip, and the
    /// header declares the compressor and the field data.
    #[test]
    fn zlib_blocks_round_trip() {
        let n = 5000;
        let pts: Vec<[f64; 2]> = (0..=n).map(|k| [k as f64, 0.0]).collect();
        let conn: Vec<u32> = (0..n as u32).flat_map(|k| [k, k + 1]).collect();
        let s: Vec<f64> = (0..n).map(|k| (k as f64).sin()).collect();
        let mut out = Vec::new();
        write_grid(&mut out, &grid(&pts, &conn, &s), Compression::default()).unwrap();
        let start = out.windows(2).position(|w| w == b"\n_").unwrap() + 2;
        let head = String::from_utf8_lossy(&out[..start]);
        assert!(head.contains("compressor=\"vtkZLibDataCompressor\""));
        assert!(head.contains("Name=\"applied_displacement\" NumberOfTuples=\"1\" format=\"ascii\">1.5e-3<"));
        let off: usize = {
            let k = head.find("Name=\"s\"").unwrap();
            let t = &head[k..];
            let o = t.find("offset=\"").unwrap() + 8;
            t[o..o + t[o..].find('"').unwrap()].parse().unwrap()
        };
        let raw = inflate(&out[start..], off);
        let back: Vec<f64> = raw
            .chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(back, s);
        // Compressed, the points (x = 0..5000, y = z = 0) take far less.
        let mut plain = Vec::new();
        write_grid(&mut plain, &grid(&pts, &conn, &s), Compression::None).unwrap();
        assert!(out.len() < plain.len() / 2, "{} vs {}", out.len(), plain.len());
    }

    /// An array of the wrong length is refused, naming it.
    #[test]
    fn wrong_array_length_is_refused() {
        let pts = [[0.0, 0.0], [1.0, 0.0]];
        let e = write_grid(
            &mut Vec::new(),
            &grid(&pts, &[0, 1], &[1.0, 2.0]),
            Compression::None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("VTK array s: 2 values for 1 cells"), "{e}");
    }
}
