//! docs/MODEL.md sec. 10 on the GPU engine's scene-loop design (one workgroup per scene, many steps
//! per dispatch), with the CPU's tolerances.
mod common;
validation_tests!(rubblepile::engine::EngineChoice::GpuSceneLoop;
    head_on, oblique, wall_angular_momentum, slide_to_roll, rolling_friction, incline,
    objectivity, kepler, cold_collapse, energy_audit, cohesive_spin, impulse_kepler,
    impulse_energy_audit);
