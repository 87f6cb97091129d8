//! ParaView output: particles as points with their displacement, bonds as
//! line cells with their type and spring forces, in binary VTK XML
//! UnstructuredGrid pieces: a whole lattice as one piece (fracture frames),
//! or a partitioned result as one piece per rank tied together by a `.pvtu`.

use std::io::{Result, Write};

/// What a `.vtu` file shows.
#[derive(Clone, Copy)]
pub struct VtuData<'a> {
    /// Particle coordinates.
    pub points: &'a [[f64; 2]],
    /// Particle displacements.
    pub displacement: &'a [[f64; 2]],
    /// Bonds as particle pairs.
    pub bonds: &'a [[u32; 2]],
    /// Bond type: 1 (one triangle) or 2 (two triangles).
    pub bond_type: &'a [u8],
    /// Normal spring force k_n u_n (positive in tension).
    pub normal_force: &'a [f64],
    /// Shear spring force k_s u_s.
    pub shear_force: &'a [f64],
    /// Bond damage (0 intact, 1 broken), for fracture runs.
    pub damage: Option<&'a [f64]>,
}

/// Writes `d` as one whole (unpartitioned) binary VTK XML UnstructuredGrid:
/// a single piece with every point owned (fracture frames and results).
pub fn write_vtu(w: &mut dyn Write, d: &VtuData) -> Result<()> {
    let ids: Vec<u32> = (0..d.points.len() as u32).collect();
    let ghost = vec![0u8; d.points.len()];
    write_piece(
        w,
        &Piece {
            data: *d,
            point_ids: &ids,
            ghost: &ghost,
        },
    )
}

/// Writes a ParaView collection (.pvd) of `(time, file)` frames.
pub fn write_pvd(w: &mut dyn Write, frames: &[(f64, String)]) -> Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "<Collection>")?;
    for (t, f) in frames {
        writeln!(
            w,
            "<DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{f}\"/>"
        )?;
    }
    writeln!(w, "</Collection>")?;
    writeln!(w, "</VTKFile>")
}

/// One rank's piece of a partitioned result: the particles it owns, then
/// the ghost particles its bonds reach (owned by other ranks).
pub struct Piece<'a> {
    /// Points, displacements and bonds (in piece-local point numbering).
    pub data: VtuData<'a>,
    /// The lattice id of each point of the piece.
    pub point_ids: &'a [u32],
    /// VTK ghost flag per point: 0 owned, 1 (`DUPLICATEPOINT`) ghost.
    pub ghost: &'a [u8],
}

/// Appended raw binary data: each array is a little-endian `UInt64` byte
/// count followed by its bytes.
#[derive(Default)]
struct Appended {
    bytes: Vec<u8>,
}

impl Appended {
    /// Adds an array; returns its offset for the `DataArray` header.
    fn add(&mut self, data: impl IntoIterator<Item = impl AsLe>, n: usize, size: usize) -> usize {
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(&((n * size) as u64).to_le_bytes());
        for v in data {
            v.put(&mut self.bytes);
        }
        debug_assert_eq!(self.bytes.len(), offset + 8 + n * size);
        offset
    }
}

/// A value written little-endian into appended data.
trait AsLe {
    fn put(&self, out: &mut Vec<u8>);
}
impl AsLe for f64 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl AsLe for i64 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl AsLe for u32 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl AsLe for u8 {
    fn put(&self, out: &mut Vec<u8>) {
        out.push(*self);
    }
}

/// Writes one piece as a binary VTK XML UnstructuredGrid (appended raw
/// data, UInt64 headers): point data `displacement`, `particle_id`,
/// `vtkGhostType`; cell (bond) data `bond_type`, `normal_force`,
/// `shear_force` and `damage` if given.
pub fn write_piece(w: &mut dyn Write, p: &Piece) -> Result<()> {
    let d = &p.data;
    let (np, nb) = (d.points.len(), d.bonds.len());
    let mut a = Appended::default();
    let disp = a.add(d.displacement.iter().flat_map(|u| [u[0], u[1], 0.0]), 3 * np, 8);
    let ids = a.add(p.point_ids.iter().copied(), np, 4);
    let ghost = a.add(p.ghost.iter().copied(), np, 1);
    let btype = a.add(d.bond_type.iter().copied(), nb, 1);
    let mut fields = vec![("normal_force", d.normal_force), ("shear_force", d.shear_force)];
    if let Some(dm) = d.damage {
        fields.push(("damage", dm));
    }
    let field_offsets: Vec<usize> = fields
        .iter()
        .map(|(_, v)| a.add(v.iter().copied(), nb, 8))
        .collect();
    let pts = a.add(d.points.iter().flat_map(|q| [q[0], q[1], 0.0]), 3 * np, 8);
    let conn = a.add(d.bonds.iter().flat_map(|b| [b[0] as i64, b[1] as i64]), 2 * nb, 8);
    let offs = a.add((1..=nb).map(|k| 2 * k as i64), nb, 8);
    let types = a.add(std::iter::repeat_n(3u8, nb), nb, 1);
    let arr = |ty: &str, name: &str, comps: usize, off: usize| {
        let name = if name.is_empty() {
            String::new()
        } else {
            format!(" Name=\"{name}\"")
        };
        format!("<DataArray type=\"{ty}\"{name} NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{off}\"/>")
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "<UnstructuredGrid>")?;
    writeln!(w, "<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nb}\">")?;
    writeln!(w, "<PointData Vectors=\"displacement\">")?;
    writeln!(w, "{}", arr("Float64", "displacement", 3, disp))?;
    writeln!(w, "{}", arr("UInt32", "particle_id", 1, ids))?;
    writeln!(w, "{}", arr("UInt8", "vtkGhostType", 1, ghost))?;
    writeln!(w, "</PointData>")?;
    writeln!(w, "<CellData Scalars=\"bond_type\">")?;
    writeln!(w, "{}", arr("UInt8", "bond_type", 1, btype))?;
    for ((name, _), off) in fields.iter().zip(&field_offsets) {
        writeln!(w, "{}", arr("Float64", name, 1, *off))?;
    }
    writeln!(w, "</CellData>")?;
    writeln!(w, "<Points>\n{}\n</Points>", arr("Float64", "", 3, pts))?;
    writeln!(w, "<Cells>")?;
    writeln!(w, "{}", arr("Int64", "connectivity", 1, conn))?;
    writeln!(w, "{}", arr("Int64", "offsets", 1, offs))?;
    writeln!(w, "{}", arr("UInt8", "types", 1, types))?;
    writeln!(w, "</Cells>")?;
    writeln!(w, "</Piece>")?;
    writeln!(w, "</UnstructuredGrid>")?;
    write!(w, "<AppendedData encoding=\"raw\">\n_")?;
    w.write_all(&a.bytes)?;
    writeln!(w, "\n</AppendedData>")?;
    writeln!(w, "</VTKFile>")
}

/// Writes the `.pvtu` that ties the pieces `sources` (file names relative
/// to it) together.
pub fn write_pvtu(w: &mut dyn Write, sources: &[String], damage: bool) -> Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "<PUnstructuredGrid GhostLevel=\"0\">")?;
    writeln!(w, "<PPointData Vectors=\"displacement\">")?;
    writeln!(
        w,
        "<PDataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\"/>"
    )?;
    writeln!(
        w,
        "<PDataArray type=\"UInt32\" Name=\"particle_id\" NumberOfComponents=\"1\"/>"
    )?;
    writeln!(
        w,
        "<PDataArray type=\"UInt8\" Name=\"vtkGhostType\" NumberOfComponents=\"1\"/>"
    )?;
    writeln!(w, "</PPointData>")?;
    writeln!(w, "<PCellData Scalars=\"bond_type\">")?;
    writeln!(
        w,
        "<PDataArray type=\"UInt8\" Name=\"bond_type\" NumberOfComponents=\"1\"/>"
    )?;
    let mut fields = vec!["normal_force", "shear_force"];
    if damage {
        fields.push("damage");
    }
    for f in fields {
        writeln!(
            w,
            "<PDataArray type=\"Float64\" Name=\"{f}\" NumberOfComponents=\"1\"/>"
        )?;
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
