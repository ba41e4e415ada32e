//! The gravity-impulse lever (`gravity.interval`, r-RESPA) validated: without fast forces the
//! impulse method is exactly leapfrog at the long step, and with contacts a violent collapse
//! keeps the reference's energy audit.

use super::cases::{energy_audit_of, kepler_orbit};
use super::{base_config, engine_for, resolve, Check};
use crate::engine::EngineChoice;
use anyhow::Result;

/// Steps per gravity evaluation in both cases: the largest P16's dt allows (src/scene/stepping.rs refuses
/// more than a third of the shortest contact's oscillation period, 7.9 steps there).
const INTERVAL: u64 = 4;

/// Kepler orbit: gravity every 4 steps with nothing else acting equals leapfrog at 4 dt.
pub fn impulse_kepler(choice: EngineChoice) -> Result<Vec<Check>> {
    let (cfg, period) = kepler_orbit();
    let mut impulses = cfg.clone();
    impulses.gravity.interval = INTERVAL;
    impulses.output.sample_every = INTERVAL;
    let mut long_step = cfg.clone();
    long_step.dt = cfg.dt * INTERVAL as f64;
    let blocks = (2.0 * period / long_step.dt) as u64;

    let mut a = engine_for(choice, resolve(&impulses)?)?;
    let mut b = engine_for(choice, resolve(&long_step)?)?;
    a.advance(blocks * INTERVAL)?;
    b.advance(blocks)?;
    let (sa, sb) = (a.state()?, b.state()?);
    let sep = sb.pos[0].distance(sb.pos[1]);
    let dx = (0..2)
        .map(|i| sa.pos[i].distance(sb.pos[i]))
        .fold(0.0, f64::max)
        / sep;
    let speed = sb.vel[0].length();
    let dv = (0..2)
        .map(|i| sa.vel[i].distance(sb.vel[i]))
        .fold(0.0, f64::max)
        / speed;
    Ok(vec![
        // Four drifts of dt v against one of 4 dt v differ by round-off only; a missing or
        // doubled half-impulse shows at the 1e-2 level.
        Check::at_most(
            "impulse_kepler",
            "max position difference to leapfrog at 4 dt / separation",
            dx,
            1e-10,
        ),
        Check::at_most(
            "impulse_kepler",
            "max velocity difference to leapfrog at 4 dt / speed",
            dv,
            1e-10,
        ),
    ])
}

/// The energy-audit collapse (friction, G x 100) with gravity every 4 steps: the audit must close
/// as well as the reference's target.
pub fn impulse_energy_audit(choice: EngineChoice) -> Result<Vec<Check>> {
    let mut cfg = base_config("energy_audit");
    cfg.gravity.interval = INTERVAL;
    energy_audit_of("impulse_energy_audit", cfg, choice)
}
