//! Placeholder.
use crate::driver::Setup;
use crate::error::Result;
use crate::io::Staged;
/// Runs the fracture effect.
pub(crate) fn run(_w: &mpi::topology::SimpleCommunicator, _s: Setup, _st: Option<Staged>) -> Result<()> {
    Ok(())
}
