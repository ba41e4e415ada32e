//! Files a run reads and writes: snapshot CSV, checkpoints, the run directory.

pub mod checkpoint;
pub mod npy;
pub mod run_dir;
pub mod snapshot;
pub mod vtk;
