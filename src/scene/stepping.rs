//! What a scene's contacts allow its stepping: dt against the shortest contact, and how far
//! gravity may be spread in time (`gravity.interval` impulses, `gravity.tolerance`).

use super::{
    Checker, GravityBudget, GravityHold, Scene, MAX_GRAVITY_TOLERANCE, MIN_STEPS_PER_CONTACT,
    WARN_STEPS_PER_CONTACT,
};
use crate::config::{ConfigError, ProtocolStep, SceneConfig};
use crate::physics::{self, Material};

/// The shortest contact: between the two lightest bodies of the scene.
fn shortest_contact(scene: &Scene, m: &Material) -> f64 {
    let lightest = scene
        .species
        .iter()
        .map(|s| s.mass)
        .fold(f64::INFINITY, f64::min);
    physics::contact_duration(m.k_n, lightest / 2.0, m.eps_n)
}

/// The longest time between gravity impulses a scene allows: a third of its shortest contact's
/// oscillation period (twice the contact duration); None without contacts.
fn impulse_time_limit(scene: &Scene) -> Option<f64> {
    scene
        .material
        .as_ref()
        .map(|m| 2.0 * shortest_contact(scene, m) / 3.0)
}

/// Largest `gravity.near`: beyond it the near sum costs as much as the evaluation it saves.
pub const MAX_NEAR_REACH: f64 = 8.0;

/// A tolerance asks for held gravity; it excludes impulses and needs gravity on.
pub(super) fn resolve_gravity_budget(
    ck: &Checker,
    cfg: &SceneConfig,
) -> Result<Option<GravityBudget>, ConfigError> {
    let g = &cfg.gravity;
    if !(g.tolerance.is_finite() && (0.0..=MAX_GRAVITY_TOLERANCE).contains(&g.tolerance)) {
        return Err(ck.err(
            "gravity.tolerance",
            format!(
                "must be a number between 0 and {MAX_GRAVITY_TOLERANCE}, got {}; 0 (the default) sums gravity exactly every step, 1e-3 is a tree code's typical force error",
                g.tolerance
            ),
        ));
    }
    if g.max_interval == 0 {
        return Err(ck.err(
            "gravity.max_interval",
            "must be at least 1 step (it caps the steps between two full gravity evaluations)",
        ));
    }
    let hold = match g.hold.as_str() {
        "constant" => GravityHold::Constant,
        "linear" => GravityHold::Linear,
        other => {
            return Err(ck.err(
                "gravity.hold",
                format!("must be \"constant\" or \"linear\", got \"{other}\""),
            ))
        }
    };
    if g.near != 0.0 && !(g.near.is_finite() && (1.0..=MAX_NEAR_REACH).contains(&g.near)) {
        return Err(ck.err(
            "gravity.near",
            format!(
                "must be 0 (hold the whole field) or a reach between 1 and {MAX_NEAR_REACH} times r_i + r_j, got {}; 1.5 sums some 15 neighbours a particle afresh in a pile",
                g.near
            ),
        ));
    }
    if g.near != 0.0 && hold == GravityHold::Linear {
        return Err(ck.err(
            "gravity.near",
            "is set with gravity.hold \"linear\": the near field holds the far part constant (extrapolated, it broke the tolerance over whole P16 cycles, docs/PERFORMANCE.md); remove \"near\" or \"hold\"",
        ));
    }
    if g.tolerance == 0.0 {
        if g.near != 0.0 {
            return Err(ck.err(
                "gravity.near",
                "is set but gravity.tolerance is 0 (the exact sum every step holds nothing); set a tolerance or remove \"near\"",
            ));
        }
        if hold == GravityHold::Linear {
            return Err(ck.err(
                "gravity.hold",
                "is \"linear\" but gravity.tolerance is 0 (the exact sum every step holds nothing); set a tolerance or remove \"hold\"",
            ));
        }
        return Ok(None);
    }
    if !g.enabled {
        return Err(ck.err(
            "gravity.tolerance",
            "is set but gravity is off; remove \"tolerance\" or enable gravity",
        ));
    }
    if g.interval > 1 {
        return Err(ck.err(
            "gravity.tolerance",
            format!(
                "and gravity.interval = {} are two ways to evaluate gravity less often; use one (the tolerance bounds the error, the interval does not)",
                g.interval
            ),
        ));
    }
    Ok(Some(GravityBudget {
        tolerance: g.tolerance,
        max_interval: g.max_interval,
        hold,
        near: g.near,
    }))
}

/// The largest `gravity.interval` the scene's contacts allow (None: no contacts, no limit).
pub fn max_gravity_interval(scene: &Scene) -> Option<u64> {
    impulse_time_limit(scene).map(|t| ((t / scene.dt).floor() as u64).max(1))
}

/// Gravity impulses every `interval` steps (r-RESPA) need every place where the driver stops
/// the engine (protocol phases, samples, snapshots, checkpoints) on a multiple of the interval,
/// where velocities are synchronous; and the impulse period well below the contact oscillation
/// (docs/MODEL.md sec. 6.1: under a third of its period, 2 x the contact duration).
pub(super) fn check_gravity_interval(
    ck: &Checker,
    cfg: &SceneConfig,
    scene: &Scene,
) -> Result<(), ConfigError> {
    let k = cfg.gravity.interval;
    if k == 0 {
        return Err(ck.err(
            "gravity.interval",
            "must be at least 1 (1 evaluates gravity every step)",
        ));
    }
    if k == 1 {
        return Ok(());
    }
    if !cfg.gravity.enabled {
        return Err(ck.err(
            "gravity.interval",
            format!("is {k} but gravity is off; remove \"interval\" or enable gravity"),
        ));
    }
    if let Some(i) = cfg
        .protocol
        .iter()
        .position(|p| matches!(p, ProtocolStep::Relax(_)))
    {
        return Err(ck.err(
            format!("protocol[{i}].relax"),
            format!(
                "cannot run with gravity.interval = {k}: a relax judges the kinetic energy from \
                 the accelerations, which hold no gravity between impulses; set gravity.interval \
                 to 1 (gravity.tolerance is the cheap gravity a relax can use)"
            ),
        ));
    }
    if let Some(most) = max_gravity_interval(scene) {
        if k > most {
            return Err(ck.err(
                "gravity.interval",
                format!(
                    "{k} steps ({:.4} s) exceed a third of the shortest contact's oscillation period \
                     ({:.4} s), where impulse stepping can resonate; use at most {most}",
                    k as f64 * cfg.dt,
                    impulse_time_limit(scene).unwrap_or(0.0),
                ),
            ));
        }
    }
    let mut cadences: Vec<(String, u64)> = vec![
        ("output.sample_every".into(), cfg.output.sample_every),
        ("output.snapshot_every".into(), cfg.output.snapshot_every),
        (
            "output.checkpoint_every".into(),
            cfg.output.checkpoint_every,
        ),
    ];
    for (i, p) in cfg.protocol.iter().enumerate() {
        match p {
            ProtocolStep::Settle(s) => {
                cadences.push((format!("protocol[{i}].settle.steps"), s.steps))
            }
            // Refused above with any interval > 1.
            ProtocolStep::Relax(_) => {}
            ProtocolStep::Shake(s) => {
                cadences.push((format!("protocol[{i}].shake.settle_steps"), s.settle_steps))
            }
            ProtocolStep::SpinUp(s) => {
                cadences.push((format!("protocol[{i}].spin_up.hold_steps"), s.hold_steps))
            }
        }
    }
    if let Some((path, n)) = cadences.into_iter().find(|(_, n)| n % k != 0) {
        return Err(ck.err(
            path,
            format!(
                "{n} is not a multiple of gravity.interval = {k}; the run can only stop between \
                 gravity impulses, so make it a multiple of {k} (or set gravity.interval to 1)"
            ),
        ));
    }
    Ok(())
}

/// The shortest contact is between the two lightest free bodies; dt must resolve it.
pub(super) fn check_dt(
    ck: &Checker,
    cfg: &SceneConfig,
    m: &Material,
    scene: &mut Scene,
) -> Result<(), ConfigError> {
    let tau = shortest_contact(scene, m);
    let steps = tau / cfg.dt;
    if steps < MIN_STEPS_PER_CONTACT && !cfg.allow_coarse_dt {
        return Err(ck.err(
            "dt",
            format!(
                "dt = {} s resolves the shortest contact ({tau:.4} s) with only {steps:.1} steps (need >= {MIN_STEPS_PER_CONTACT}); \
                 use dt <= {:.4e} s or set \"allow_coarse_dt\": true",
                cfg.dt,
                tau / MIN_STEPS_PER_CONTACT
            ),
        ));
    }
    if steps < WARN_STEPS_PER_CONTACT {
        scene.warnings.push(format!(
            "dt resolves the shortest contact with {steps:.1} steps; S12 advises at least {WARN_STEPS_PER_CONTACT}"
        ));
    }
    Ok(())
}

/// Largest overlap, as a fraction of the smaller radius, at which a bond's pull may balance the
/// normal spring: beyond it the pair law's small-overlap premise fails.
pub const MAX_COHESIVE_OVERLAP: f64 = 0.01;

/// A cohesive pull must be small against the normal spring: F_c / k_n, the overlap at which the
/// spring balances it, stays below MAX_COHESIVE_OVERLAP of the smaller radius for every pair.
pub(super) fn check_cohesion(ck: &Checker, m: &Material, scene: &Scene) -> Result<(), ConfigError> {
    if !m.has_cohesion() {
        return Ok(());
    }
    for (i, a) in scene.species.iter().enumerate() {
        for b in &scene.species[i..] {
            let x = m.cohesive_force(a.radius, b.radius) / m.k_n;
            let s = a.radius.min(b.radius);
            if x > MAX_COHESIVE_OVERLAP * s {
                return Err(ck.err(
                    "contact.cohesion",
                    format!(
                        "{} Pa pulls a {}-{} pair {x:.3e} m into each other (F_c / k_n), more than {} of the smaller radius ({s} m); \
                         use contact.cohesion <= {:.4e} Pa or a stiffer contact.k_n",
                        m.cohesion,
                        a.name,
                        b.name,
                        MAX_COHESIVE_OVERLAP,
                        m.cohesion * MAX_COHESIVE_OVERLAP * s / x
                    ),
                ));
            }
        }
    }
    Ok(())
}
