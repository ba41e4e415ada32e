//! docs/MODEL.md sec. 10 on the f64 CPU engine: every check of every case must pass.
mod common;

validation_tests!(rubblepile::engine::EngineChoice::Cpu;
    head_on, oblique, wall_angular_momentum, slide_to_roll, rolling_friction, incline,
    objectivity, kepler, cold_collapse, energy_audit, cohesive_spin, impulse_kepler,
    impulse_energy_audit);
