//! rubblepile: soft-sphere DEM for self-gravitating rubble piles on the GPU (wgpu + WGSL), with an
//! f64 CPU reference engine that the tests hold the GPU to. See README.md and docs/.

pub mod analysis;
pub mod bench;
pub mod campaign;
pub mod config;
pub mod driver;
pub mod engine;
pub mod io;
pub mod params;
pub mod physics;
pub mod progress;
pub mod report;
pub mod scene;
pub mod validation;
