//! Gmsh .msh 4.1 (ASCII) input: particles from the nodes, triangles from the
//! 3-node triangles, boundary parts from the physical groups of lines and
//! points.

use super::{BoundaryPart, Lattice};
use crate::error::{Error, Result};
use std::path::Path;

/// Reads a lattice from a Gmsh file.
pub fn read(path: &Path) -> Result<Lattice> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("{}: cannot read mesh file: {e}", path.display())))?;
    parse(&text).map_err(|m| Error::Input(format!("{}: {m}", path.display())))
}

/// Parses .msh 4.1 text.
pub fn parse(_text: &str) -> std::result::Result<Lattice, String> {
    let _ = BoundaryPart::default();
    Err("Gmsh input is not available yet".into())
}
