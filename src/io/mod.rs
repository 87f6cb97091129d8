//! Output: every file is written under a temporary name and renamed into
//! place only when the whole run has succeeded, so a failed run leaves no
//! half-written result.

pub mod plot;
pub mod raster;
pub mod vtk;

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `line_NAME.csv` (`x,y,ux,uy`) for the points `nodes` of a
/// boundary part, ordered along its longer extent.
pub fn write_line(
    staged: &mut Staged,
    name: &str,
    nodes: &[u32],
    points: &[[f64; 2]],
    u: &[[f64; 2]],
) -> Result<()> {
    let mut nodes = nodes.to_vec();
    let span = |axis: usize| {
        let v = nodes.iter().map(|&k| points[k as usize][axis]);
        v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
    };
    let axis = if span(0) >= span(1) { 0 } else { 1 };
    nodes.sort_by(|&a, &b| points[a as usize][axis].total_cmp(&points[b as usize][axis]));
    staged.write(&format!("line_{name}.csv"), |w| {
        writeln!(w, "x,y,ux,uy")?;
        for &k in &nodes {
            let (p, d) = (points[k as usize], u[k as usize]);
            writeln!(w, "{},{},{},{}", p[0], p[1], d[0], d[1])?;
        }
        Ok(())
    })
}

/// A set of output files staged in a directory.
#[derive(Debug)]
pub struct Staged {
    dir: PathBuf,
    files: Vec<(PathBuf, PathBuf)>,
    committed: bool,
}

impl Staged {
    /// Creates `dir` if needed and checks that it can be written.
    pub fn new(dir: &Path) -> Result<Staged> {
        std::fs::create_dir_all(dir).map_err(|e| {
            Error::Input(format!(
                "-out {}: cannot create the output directory: {e}",
                dir.display()
            ))
        })?;
        let probe = dir.join(".dlsm-petsc-write-test");
        File::create(&probe)
            .and_then(|_| std::fs::remove_file(&probe))
            .map_err(|e| {
                Error::Input(format!(
                    "-out {}: the output directory is not writable: {e}",
                    dir.display()
                ))
            })?;
        Ok(Staged {
            dir: dir.to_path_buf(),
            files: Vec::new(),
            committed: false,
        })
    }

    /// Writes `name` (temporarily as `.name.tmp`) with `f`.
    pub fn write(&mut self, name: &str, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
        let (tmp, fin) = self.paths(name);
        let err = |e: std::io::Error| Error::Output(format!("{}: {e}", fin.display()));
        let file = File::create(&tmp).map_err(err)?;
        let mut w = BufWriter::new(file);
        f(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
        w.into_inner()
            .map_err(|e| err(e.into_error()))?
            .sync_all()
            .map_err(err)?;
        self.files.push((tmp, fin));
        Ok(())
    }

    /// Writes `name` as pretty-printed JSON.
    pub fn write_json(&mut self, name: &str, value: &serde_json::Value) -> Result<()> {
        self.write(name, |w| {
            serde_json::to_writer_pretty(&mut *w, value)?;
            writeln!(w)
        })
    }

    /// The staged (temporary) path and final path of `name`, as
    /// [`Staged::write`] names them.
    pub fn paths(&self, name: &str) -> (PathBuf, PathBuf) {
        (self.dir.join(format!(".{name}.tmp")), self.dir.join(name))
    }

    /// Hands the staged files over to another `Staged` (rank 0's, which
    /// renames them with its own): they are no longer removed on drop.
    pub fn release(mut self) {
        self.committed = true;
    }

    /// Takes over a file staged by another process as `name` (see
    /// [`Staged::release`]): renamed on commit, removed on drop.
    pub fn adopt(&mut self, name: &str) {
        let p = self.paths(name);
        self.files.push(p);
    }

    /// Renames every staged file into place.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let mut out = Vec::new();
        for (tmp, fin) in &self.files {
            std::fs::rename(tmp, fin).map_err(|e| Error::Output(format!("{}: {e}", fin.display())))?;
            out.push(fin.clone());
        }
        self.committed = true;
        Ok(out)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            for (tmp, _) in &self.files {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}
