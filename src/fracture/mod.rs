//! The fracture effect: quasi-static load stepping with bond breaking.
//! `crack` holds the state and rules (no PETSc); `run` drives the solves.

pub mod crack;
pub mod part;
pub mod run;
pub mod spec;
pub mod toughness;

pub use crack::{Change, Checkpoint, Crack, Event, EventKind};
