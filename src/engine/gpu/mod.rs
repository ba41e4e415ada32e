//! The GPU engine (wgpu + WGSL). Adapter discovery lives in `context`.

pub mod context;

use super::{Engine, EngineError, EngineState, Ensemble};
use glam::DVec3;

pub use context::AdapterPolicy;

/// Placeholder until the WGSL step lands (issue 3): construction fails with a clear message, so
/// `--engine auto` falls back to the CPU engine and `--engine gpu` says what is missing.
pub struct GpuEngine {
    e: Ensemble,
}

impl GpuEngine {
    pub fn new(e: Ensemble, policy: AdapterPolicy) -> Result<Self, EngineError> {
        let adapter = context::choose_adapter(policy).map_err(EngineError::Gpu)?;
        let _ = (&e, adapter);
        Err(EngineError::Gpu("the GPU step is not implemented in this build yet; use --engine cpu".into()))
    }
}

impl Engine for GpuEngine {
    fn label(&self) -> String {
        "gpu".into()
    }
    fn ensemble(&self) -> &Ensemble {
        &self.e
    }
    fn step_count(&self) -> u64 {
        0
    }
    fn advance(&mut self, _steps: u64) -> Result<(), EngineError> {
        unreachable!("GpuEngine cannot be constructed yet")
    }
    fn state(&mut self) -> Result<EngineState, EngineError> {
        unreachable!("GpuEngine cannot be constructed yet")
    }
    fn set_state(&mut self, _state: &EngineState) -> Result<(), EngineError> {
        unreachable!("GpuEngine cannot be constructed yet")
    }
    fn set_velocities(&mut self, _vel: &[DVec3]) -> Result<(), EngineError> {
        unreachable!("GpuEngine cannot be constructed yet")
    }
    fn reset_peaks(&mut self) -> Result<(), EngineError> {
        unreachable!("GpuEngine cannot be constructed yet")
    }
}
