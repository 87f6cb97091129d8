//! ParaView output: particles as points with their displacement, bonds as
//! line cells with their type and spring forces (VTK XML UnstructuredGrid,
//! ASCII).

use std::io::{Result, Write};

/// What a `.vtu` file shows.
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

/// Writes `d` as a VTK XML UnstructuredGrid.
pub fn write_vtu(w: &mut dyn Write, d: &VtuData) -> Result<()> {
    let (np, nb) = (d.points.len(), d.bonds.len());
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "<UnstructuredGrid>")?;
    writeln!(w, "<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nb}\">")?;
    writeln!(w, "<PointData Vectors=\"displacement\">")?;
    writeln!(
        w,
        "<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for u in d.displacement {
        writeln!(w, "{:e} {:e} 0", u[0], u[1])?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(w, "</PointData>")?;
    writeln!(w, "<CellData Scalars=\"bond_type\">")?;
    writeln!(
        w,
        "<DataArray type=\"UInt8\" Name=\"bond_type\" format=\"ascii\">"
    )?;
    for t in d.bond_type {
        writeln!(w, "{t}")?;
    }
    writeln!(w, "</DataArray>")?;
    let mut fields = vec![("normal_force", d.normal_force), ("shear_force", d.shear_force)];
    if let Some(dm) = d.damage {
        fields.push(("damage", dm));
    }
    for (name, v) in fields {
        writeln!(w, "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">")?;
        for f in v {
            writeln!(w, "{f:e}")?;
        }
        writeln!(w, "</DataArray>")?;
    }
    writeln!(w, "</CellData>")?;
    writeln!(w, "<Points>")?;
    writeln!(
        w,
        "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for p in d.points {
        writeln!(w, "{:e} {:e} 0", p[0], p[1])?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(w, "</Points>")?;
    writeln!(w, "<Cells>")?;
    writeln!(
        w,
        "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for b in d.bonds {
        writeln!(w, "{} {}", b[0], b[1])?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(w, "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">")?;
    for k in 0..nb {
        writeln!(w, "{}", 2 * (k + 1))?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(w, "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">")?;
    for _ in 0..nb {
        // VTK_LINE
        writeln!(w, "3")?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(w, "</Cells>")?;
    writeln!(w, "</Piece>")?;
    writeln!(w, "</UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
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
