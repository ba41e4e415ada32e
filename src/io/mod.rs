//! Files a run reads and writes: snapshot CSV, checkpoints, the run directory.

pub mod checkpoint;
pub mod run_dir;
pub mod snapshot;
pub mod vtk;
