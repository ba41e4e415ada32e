//! The protocol as the driver walks it: segments of steps, each maybe opened by a shake, and the
//! shake velocities themselves.

use crate::config::ProtocolStep;
use crate::engine::{Engine, Ensemble};
use crate::scene::{Particles, Scene};
use anyhow::{bail, Result};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A shake at the start of a segment: new random velocities for every free particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shake {
    pub cycle: u64,
    pub v_max: f64,
    pub seed: u64,
}

/// A spin-up target at the start of a segment: the pile's spin rate about `axis` (unit; None:
/// its principal axis of largest inertia at that moment) through its centre of mass becomes
/// `omega` (analysis::spin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spin {
    pub axis: Option<DVec3>,
    pub omega: f64,
}

/// A stretch of steps the protocol runs without interruption, maybe preceded by a shake or a
/// spin-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub start: u64,
    pub steps: u64,
    pub shake: Option<Shake>,
    pub spin: Option<Spin>,
    /// A relax: the steps between two looks at each scene's kinetic energy.
    pub relax_every: Option<u64>,
}

pub fn schedule(scene: &Scene) -> Vec<Segment> {
    let mut out = Vec::new();
    let mut t = 0;
    for p in &scene.protocol {
        match p {
            ProtocolStep::Settle(s) => {
                out.push(Segment {
                    start: t,
                    steps: s.steps,
                    shake: None,
                    spin: None,
                    relax_every: None,
                });
                t += s.steps;
            }
            ProtocolStep::Relax(s) => {
                out.push(Segment {
                    start: t,
                    steps: s.steps,
                    shake: None,
                    spin: None,
                    relax_every: Some(s.check_every()),
                });
                t += s.steps;
            }
            ProtocolStep::Shake(s) => {
                for cycle in 0..s.cycles {
                    out.push(Segment {
                        start: t,
                        steps: s.settle_steps,
                        shake: Some(Shake {
                            cycle,
                            v_max: s.v_max,
                            seed: s.seed,
                        }),
                        spin: None,
                        relax_every: None,
                    });
                    t += s.settle_steps;
                }
            }
            ProtocolStep::SpinUp(s) => {
                let axis = crate::analysis::spin::fixed_axis(&s.axis);
                for period in &s.periods {
                    out.push(Segment {
                        start: t,
                        steps: s.hold_steps,
                        shake: None,
                        spin: Some(Spin {
                            axis,
                            omega: 2.0 * std::f64::consts::PI / period,
                        }),
                        relax_every: None,
                    });
                    t += s.hold_steps;
                }
            }
        }
    }
    out
}

/// Shake velocities for scene k: isotropic direction, speed uniform on [0, v_max]. The stream is
/// keyed by (seed, cycle), so a resumed run draws exactly what the uninterrupted one drew.
/// Directions come from rejection sampling in the unit ball (no transcendentals: portable bits).
pub fn shake_velocities(particles: &Particles, shake: &Shake) -> Vec<DVec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(shake.seed);
    rng.set_stream(shake.cycle);
    (0..particles.len())
        .map(|i| {
            if particles.fixed[i] {
                return DVec3::ZERO;
            }
            let dir = loop {
                let v = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let r2 = v.length_squared();
                if r2 > 1e-12 && r2 <= 1.0 {
                    break v / r2.sqrt();
                }
            };
            dir * (shake.v_max * rng.random::<f64>())
        })
        .collect()
}

/// Scenes batched into one ensemble must step in lock-step: same segments, same cadence.
pub(super) fn common_schedule(scenes: &[Scene]) -> Result<Vec<Segment>> {
    let first = schedule(&scenes[0]);
    for s in &scenes[1..] {
        let other = schedule(s);
        let same = other.len() == first.len()
            && other.iter().zip(&first).all(|(a, b)| {
                a.start == b.start
                    && a.steps == b.steps
                    && a.shake.is_some() == b.shake.is_some()
                    && a.spin.is_some() == b.spin.is_some()
                    && a.relax_every.is_some() == b.relax_every.is_some()
            });
        if !same {
            bail!("scene \"{}\" has a different protocol shape from \"{}\"; scenes run together need the same step counts", s.name, scenes[0].name);
        }
        // The same shape, but a relax that looks at another cadence: say which.
        if let Some((a, b)) = other
            .iter()
            .zip(&first)
            .find(|(a, b)| a.relax_every != b.relax_every)
        {
            bail!(
                "scene \"{}\" looks every {} steps in the relax from step {}, \"{}\" every {}; scenes run together share relax.check_every (set it alike in both)",
                s.name,
                a.relax_every.unwrap_or(0),
                a.start,
                scenes[0].name,
                b.relax_every.unwrap_or(0)
            );
        }
        if s.output != scenes[0].output {
            bail!("scene \"{}\" has a different \"output\" cadence from \"{}\"; scenes run together share it", s.name, scenes[0].name);
        }
    }
    Ok(first)
}

/// The shakes of the segment starting at `step`: every scene uses its own v_max and seed.
pub(super) fn apply_shakes(eng: &mut dyn Engine, e: &Ensemble, step: u64) -> Result<()> {
    let mut vel = Vec::with_capacity(e.len());
    for s in &e.scenes {
        let shake = schedule(s)
            .into_iter()
            .find(|g| g.start == step)
            .and_then(|g| g.shake)
            .expect("schedules were checked to match");
        vel.extend(shake_velocities(&s.particles, &shake));
    }
    eng.set_velocities(&vel)?;
    Ok(())
}

/// The spin-ups of the segment starting at `step`: every scene is set to its own target.
pub(super) fn apply_spins(eng: &mut dyn Engine, e: &Ensemble, step: u64) -> Result<()> {
    let st = eng.state()?;
    let (mut vel, mut spin) = (st.vel.clone(), st.spin.clone());
    for (k, s) in e.scenes.iter().enumerate() {
        let target = schedule(s)
            .into_iter()
            .find(|g| g.start == step)
            .and_then(|g| g.spin)
            .expect("schedules were checked to match");
        let r = e.scene_range(k);
        let (pos, v0, w0) = (&st.pos[r.clone()], &st.vel[r.clone()], &st.spin[r.clone()]);
        let axis = target
            .axis
            .unwrap_or_else(|| crate::analysis::spin::largest_inertia_axis(s, pos, v0, w0));
        let (v, w) = crate::analysis::spin::set_spin_rate(s, pos, v0, w0, axis, target.omega);
        vel[r.clone()].copy_from_slice(&v);
        spin[r].copy_from_slice(&w);
    }
    eng.set_velocities(&vel)?;
    eng.set_spins(&spin)?;
    Ok(())
}

/// Sum of `f(i, m_i, I_i)` over scene k's free particles, in particle order.
fn free_sum(e: &Ensemble, k: usize, f: impl Fn(usize, f64, f64) -> f64) -> f64 {
    e.scene_range(k)
        .filter(|&i| e.inv_mass[i] > 0.0)
        .map(|i| f(i, e.mass[i], 1.0 / e.inv_inertia[i]))
        .sum()
}

/// The power of all forces and torques on scene k's particles: d(kinetic energy)/dt at this
/// step boundary (the accelerations are those at the current positions).
pub fn power(e: &Ensemble, st: &crate::engine::Motion, k: usize) -> f64 {
    free_sum(e, k, |i, m, inertia| {
        m * st.acc[i].dot(st.vel[i]) + inertia * st.spin_acc[i].dot(st.spin[i])
    })
}

/// Kinetic energy of scene k's particles, translational and rotational.
fn kinetic(e: &Ensemble, st: &crate::engine::Motion, k: usize) -> f64 {
    free_sum(e, k, |i, m, inertia| {
        0.5 * (m * st.vel[i].length_squared() + inertia * st.spin[i].length_squared())
    })
}

/// A relax's look: the scenes whose kinetic energy is falling are stopped. Returns each stopped
/// scene with the kinetic energy it had.
pub(super) fn apply_quenches(eng: &mut dyn Engine, e: &Ensemble) -> Result<Vec<(usize, f64)>> {
    let st = eng.motion()?;
    let falling: Vec<usize> = (0..e.scenes.len())
        .filter(|&k| power(e, &st, k) < 0.0)
        .collect();
    if !falling.is_empty() {
        eng.stop_scenes(&falling)?;
    }
    Ok(falling
        .into_iter()
        .map(|k| (k, kinetic(e, &st, k)))
        .collect())
}
