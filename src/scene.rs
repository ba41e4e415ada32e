//! A resolved scene: species, particle arrays, material and protocol, checked for physical sense.
//! Everything a user can get wrong in a scene file is caught here with the JSON path named.

use crate::config::{ConfigError, ListEntry, OutputConfig, ProtocolStep, SceneConfig};
use crate::io::snapshot;
use crate::physics::{self, Material, RollingModel};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Fewer steps than this for the shortest contact is refused (unless `allow_coarse_dt`).
pub const MIN_STEPS_PER_CONTACT: f64 = 8.0;
/// Fewer steps than this for the shortest contact gets a warning.
pub const WARN_STEPS_PER_CONTACT: f64 = 12.0;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Species {
    pub name: String,
    pub radius: f64,
    pub density: f64,
    pub mass: f64,
    pub inertia: f64,
}

/// Particle arrays of one scene, in id order. Radius and mass come from the species.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    pub species: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub spin: Vec<DVec3>,
    pub fixed: Vec<bool>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.species.len()
    }
    pub fn is_empty(&self) -> bool {
        self.species.is_empty()
    }
    pub fn push(&mut self, species: u32, pos: DVec3, vel: DVec3, spin: DVec3, fixed: bool) {
        self.species.push(species);
        self.pos.push(pos);
        self.vel.push(vel);
        self.spin.push(spin);
        self.fixed.push(fixed);
    }
}

/// `gravity.tolerance` and `gravity.max_interval` of a scene that sets a tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityBudget {
    /// Accepted error of each particle's gravitational acceleration over the scene's rms.
    pub tolerance: f64,
    /// Most steps between two full evaluations.
    pub max_interval: u64,
}

/// Largest accepted `gravity.tolerance`: beyond it the "error" is no longer small.
pub const MAX_GRAVITY_TOLERANCE: f64 = 0.1;

#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub dt: f64,
    /// Newton's G, or None when self-gravity is off.
    pub gravity: Option<f64>,
    /// Gravity is evaluated every this many steps and applied as r-RESPA impulses (1 = every step).
    pub gravity_interval: u64,
    /// Chunks each body's gravity sum is split into (1 = one sequential sum).
    pub gravity_split: u32,
    /// Held gravity re-evaluated within an error budget (None: the exact sum every step).
    pub gravity_budget: Option<GravityBudget>,
    pub external_acceleration: DVec3,
    /// None when contacts are off (particles pass through each other).
    pub material: Option<Material>,
    pub species: Vec<Species>,
    pub particles: Particles,
    pub protocol: Vec<ProtocolStep>,
    pub output: OutputConfig,
    pub max_slots: u32,
    /// Verlet skin of the contact candidate lists (m); 0 = grid search every step.
    pub skin: f64,
    /// Things worth telling the user that do not stop the run.
    pub warnings: Vec<String>,
}

impl Scene {
    pub fn radius(&self, i: usize) -> f64 {
        self.species[self.particles.species[i] as usize].radius
    }
    pub fn mass(&self, i: usize) -> f64 {
        self.species[self.particles.species[i] as usize].mass
    }
    pub fn total_mass(&self) -> f64 {
        (0..self.particles.len()).map(|i| self.mass(i)).sum()
    }
    pub fn max_radius(&self) -> f64 {
        self.species.iter().map(|s| s.radius).fold(0.0, f64::max)
    }
    pub fn min_radius(&self) -> f64 {
        self.species
            .iter()
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min)
    }
    pub fn species_index(&self, name: &str) -> Option<u32> {
        self.species
            .iter()
            .position(|s| s.name == name)
            .map(|i| i as u32)
    }
    /// Total number of steps the protocol asks for.
    pub fn protocol_steps(&self) -> u64 {
        self.protocol
            .iter()
            .map(|p| match p {
                ProtocolStep::Settle(s) => s.steps,
                ProtocolStep::Shake(s) => s.cycles * s.settle_steps,
            })
            .sum()
    }
}

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn err(&self, path: impl Into<String>, message: impl Into<String>) -> ConfigError {
        ConfigError {
            file: self.file.to_string(),
            path: path.into(),
            message: message.into(),
        }
    }
    fn positive(&self, path: &str, v: f64, what: &str) -> Result<(), ConfigError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.err(
                path,
                format!("{what} must be a finite number > 0, got {v}; give a positive value"),
            ))
        }
    }
    fn non_negative(&self, path: &str, v: f64, what: &str) -> Result<(), ConfigError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(
                path,
                format!("{what} must be a finite number >= 0, got {v}; use 0 to switch it off"),
            ))
        }
    }
    fn restitution(&self, path: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() && v > 0.0 && v <= 1.0 {
            Ok(())
        } else {
            Err(self.err(
                path,
                format!("a coefficient of restitution must lie in (0, 1], got {v}"),
            ))
        }
    }
    fn finite3(&self, path: &str, v: [f64; 3]) -> Result<DVec3, ConfigError> {
        if v.iter().all(|c| c.is_finite()) {
            Ok(DVec3::from_array(v))
        } else {
            Err(self.err(
                path,
                format!("all three components must be finite numbers, got {v:?}"),
            ))
        }
    }
}

/// Check a parsed scene and build its particles. `dir` is where relative particle files live.
pub fn resolve(cfg: &SceneConfig, dir: &Path, file: &str) -> Result<Scene, ConfigError> {
    let ck = Checker { file };
    if cfg.name.trim().is_empty() {
        return Err(ck.err("name", "the scene needs a non-empty name"));
    }
    ck.positive("dt", cfg.dt, "the time step")?;
    if !(1..=MAX_GRAVITY_SPLIT).contains(&cfg.gravity.split) {
        return Err(ck.err(
            "gravity.split",
            format!(
                "must be between 1 and {MAX_GRAVITY_SPLIT}, got {}; 1 sums each body's gravity in one pass",
                cfg.gravity.split
            ),
        ));
    }
    let gravity = if cfg.gravity.enabled {
        ck.positive("gravity.G", cfg.gravity.g, "the gravitational constant")?;
        Some(cfg.gravity.g)
    } else {
        None
    };
    let external_acceleration = match cfg.external_acceleration {
        Some(a) => ck.finite3("external_acceleration", a)?,
        None => DVec3::ZERO,
    };
    let material = resolve_material(&ck, cfg)?;
    let species = resolve_species(&ck, cfg)?;
    if !(1..=64).contains(&cfg.max_contacts_per_particle) {
        return Err(ck.err(
            "max_contacts_per_particle",
            format!(
                "must be between 1 and 64, got {}; 24 suits a 1:2 size ratio",
                cfg.max_contacts_per_particle
            ),
        ));
    }
    check_protocol(&ck, &cfg.protocol)?;
    if cfg.output.sample_every == 0 {
        return Err(ck.err("output.sample_every", "must be at least 1 step"));
    }

    let mut scene = Scene {
        name: cfg.name.clone(),
        dt: cfg.dt,
        gravity,
        gravity_interval: cfg.gravity.interval,
        gravity_split: cfg.gravity.split,
        gravity_budget: resolve_gravity_budget(&ck, cfg)?,
        external_acceleration,
        material,
        species,
        particles: Particles::default(),
        protocol: cfg.protocol.clone(),
        output: cfg.output.clone(),
        max_slots: cfg.max_contacts_per_particle,
        skin: 0.0,
        warnings: Vec::new(),
    };
    scene.skin = resolve_skin(&ck, cfg, &scene)?;
    scene.particles = build_particles(&ck, cfg, &scene, dir)?;
    if let Some(m) = scene.material {
        check_dt(&ck, cfg, &m, &mut scene)?;
    }
    check_gravity_interval(&ck, cfg, &scene)?;
    Ok(scene)
}

fn resolve_material(ck: &Checker, cfg: &SceneConfig) -> Result<Option<Material>, ConfigError> {
    let c = &cfg.contact;
    if !c.enabled {
        return Ok(None);
    }
    ck.positive("contact.k_n", c.k_n, "the normal spring constant")?;
    ck.non_negative(
        "contact.k_t_over_k_n",
        c.k_t_over_k_n,
        "the tangential-to-normal stiffness ratio",
    )?;
    ck.restitution("contact.eps_n", c.eps_n)?;
    ck.restitution("contact.eps_t", c.eps_t)?;
    ck.non_negative("contact.mu_s", c.mu_s, "the static friction coefficient")?;
    ck.non_negative("contact.mu_r", c.mu_r, "the rolling friction coefficient")?;
    ck.non_negative("contact.mu_t", c.mu_t, "the twisting friction coefficient")?;
    ck.positive("contact.beta", c.beta, "the rolling shape parameter")?;
    let rolling = match c.rolling_model.as_str() {
        "constant_torque" => RollingModel::ConstantTorque,
        "spring" => RollingModel::Spring,
        other => {
            return Err(ck.err(
                "contact.rolling_model",
                format!("unknown rolling model \"{other}\"; use \"constant_torque\" or \"spring\""),
            ))
        }
    };
    if c.mu_s > 0.0 && c.k_t_over_k_n == 0.0 {
        return Err(ck.err(
            "contact.k_t_over_k_n",
            "is 0 while contact.mu_s > 0; friction needs a tangential spring (2/7 is usual)",
        ));
    }
    Ok(Some(Material {
        k_n: c.k_n,
        k_t: c.k_t_over_k_n * c.k_n,
        eps_n: c.eps_n,
        eps_t: c.eps_t,
        mu_s: c.mu_s,
        mu_r: c.mu_r,
        mu_t: c.mu_t,
        rolling,
        beta: c.beta,
    }))
}

/// Most chunks a body's gravity sum may be split into.
pub const MAX_GRAVITY_SPLIT: u32 = 64;

/// Fraction of the smallest radius used as the skin when the config gives none.
pub const DEFAULT_SKIN_FRACTION: f64 = 0.1;

fn resolve_skin(ck: &Checker, cfg: &SceneConfig, scene: &Scene) -> Result<f64, ConfigError> {
    let smallest = scene.min_radius();
    let Some(skin) = cfg.contact.skin else {
        return Ok(DEFAULT_SKIN_FRACTION * smallest);
    };
    if !(skin.is_finite() && (0.0..=smallest).contains(&skin)) {
        return Err(ck.err(
            "contact.skin",
            format!(
                "must be between 0 and the smallest radius ({smallest} m), got {skin}; \
                 a tenth of the smallest radius is the default, 0 searches the grid every step"
            ),
        ));
    }
    Ok(skin)
}

fn resolve_species(ck: &Checker, cfg: &SceneConfig) -> Result<Vec<Species>, ConfigError> {
    if cfg.species.is_empty() {
        return Err(ck.err(
            "species",
            "no species given; list at least one with a name, radius and density",
        ));
    }
    let mut out: Vec<Species> = Vec::new();
    for (i, s) in cfg.species.iter().enumerate() {
        let path = |f: &str| format!("species[{i}].{f}");
        if s.name.trim().is_empty() {
            return Err(ck.err(path("name"), "a species needs a non-empty name"));
        }
        if out.iter().any(|o| o.name == s.name) {
            return Err(ck.err(
                path("name"),
                format!(
                    "the species name \"{}\" is used twice; names must be unique",
                    s.name
                ),
            ));
        }
        ck.positive(&path("radius"), s.radius, "a radius")?;
        ck.positive(&path("density"), s.density, "a density")?;
        let mass = physics::sphere_mass(s.radius, s.density);
        out.push(Species {
            name: s.name.clone(),
            radius: s.radius,
            density: s.density,
            mass,
            inertia: 0.4 * mass * s.radius * s.radius,
        });
    }
    Ok(out)
}

fn check_protocol(ck: &Checker, protocol: &[ProtocolStep]) -> Result<(), ConfigError> {
    for (i, p) in protocol.iter().enumerate() {
        match p {
            ProtocolStep::Settle(s) if s.steps == 0 => {
                return Err(ck.err(format!("protocol[{i}].settle.steps"), "must be at least 1"));
            }
            ProtocolStep::Shake(s) => {
                ck.non_negative(
                    &format!("protocol[{i}].shake.v_max"),
                    s.v_max,
                    "the shake speed",
                )?;
                if s.cycles == 0 {
                    return Err(ck.err(format!("protocol[{i}].shake.cycles"), "must be at least 1"));
                }
                if s.settle_steps == 0 {
                    return Err(ck.err(
                        format!("protocol[{i}].shake.settle_steps"),
                        "must be at least 1",
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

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

/// A tolerance asks for held gravity; it excludes impulses and needs gravity on.
fn resolve_gravity_budget(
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
    if g.tolerance == 0.0 {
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
fn check_gravity_interval(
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
            ProtocolStep::Shake(s) => {
                cadences.push((format!("protocol[{i}].shake.settle_steps"), s.settle_steps))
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
fn check_dt(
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

fn build_particles(
    ck: &Checker,
    cfg: &SceneConfig,
    scene: &Scene,
    dir: &Path,
) -> Result<Particles, ConfigError> {
    let p = &cfg.particles;
    let sources = [p.generator.is_some(), p.file.is_some(), p.list.is_some()]
        .iter()
        .filter(|b| **b)
        .count();
    if sources != 1 {
        return Err(ck.err(
            "particles",
            "give exactly one of \"generator\", \"file\" or \"list\"",
        ));
    }
    if let Some(gen) = &p.generator {
        let seed = p
            .seed
            .ok_or_else(|| ck.err("particles.seed", "a generator needs an integer seed"))?;
        for (i, s) in cfg.species.iter().enumerate() {
            if s.count == 0 {
                return Err(ck.err(
                    format!("species[{i}].count"),
                    "is 0; a generator needs a count of at least 1 for every species",
                ));
            }
        }
        let counts: Vec<u32> = cfg.species.iter().map(|s| s.count).collect();
        let region = match gen.as_str() {
            "random_cube" => {
                let side = p.side.ok_or_else(|| {
                    ck.err(
                        "particles.side",
                        "random_cube needs the cube's side length in m",
                    )
                })?;
                ck.positive("particles.side", side, "the cube side")?;
                Region::Cube { side }
            }
            "random_ball" => {
                let radius = p.radius.ok_or_else(|| {
                    ck.err(
                        "particles.radius",
                        "random_ball needs the ball's radius in m",
                    )
                })?;
                ck.positive("particles.radius", radius, "the ball radius")?;
                Region::Ball { radius }
            }
            other => {
                return Err(ck.err(
                    "particles.generator",
                    format!(
                        "unknown generator \"{other}\"; use \"random_cube\" or \"random_ball\""
                    ),
                ));
            }
        };
        let field = if matches!(region, Region::Cube { .. }) {
            "particles.side"
        } else {
            "particles.radius"
        };
        return random_placement(&scene.species, &counts, region, seed)
            .map_err(|m| ck.err(field, m));
    }
    if p.side.is_some() || p.seed.is_some() || p.radius.is_some() {
        return Err(ck.err("particles", "\"side\", \"radius\" and \"seed\" belong to a generator; remove them or use \"generator\""));
    }
    let parts = if let Some(list) = &p.list {
        from_list(ck, scene, list)?
    } else {
        let file = p.file.as_ref().expect("one source is set");
        let path = dir.join(file);
        snapshot::read_particles(&path, scene)
            .map_err(|m| ck.err("particles.file", format!("{}: {m}", path.display())))?
    };
    if parts.is_empty() {
        return Err(ck.err("particles", "the scene has no particles"));
    }
    check_no_overlap(ck, scene, &parts, p.list.is_some())?;
    Ok(parts)
}

fn from_list(ck: &Checker, scene: &Scene, list: &[ListEntry]) -> Result<Particles, ConfigError> {
    let mut out = Particles::default();
    for (i, e) in list.iter().enumerate() {
        let sp = scene.species_index(&e.species).ok_or_else(|| {
            let names: Vec<&str> = scene.species.iter().map(|s| s.name.as_str()).collect();
            ck.err(
                format!("particles.list[{i}].species"),
                format!(
                    "no species named \"{}\"; the species are {names:?}",
                    e.species
                ),
            )
        })?;
        let pos = ck.finite3(&format!("particles.list[{i}].pos"), e.pos)?;
        let vel = ck.finite3(&format!("particles.list[{i}].vel"), e.vel)?;
        let spin = ck.finite3(&format!("particles.list[{i}].spin"), e.spin)?;
        if e.fixed && (vel != DVec3::ZERO || spin != DVec3::ZERO) {
            return Err(ck.err(
                format!("particles.list[{i}].vel"),
                "a fixed particle cannot move; give it zero vel and spin",
            ));
        }
        out.push(sp, pos, vel, spin, e.fixed);
    }
    Ok(out)
}

/// Overlapping initial particles would start with enormous spring energy; refuse them.
fn check_no_overlap(
    ck: &Checker,
    scene: &Scene,
    parts: &Particles,
    is_list: bool,
) -> Result<(), ConfigError> {
    // A list is hand-made: touching within rounding (1e-6 of the smaller radius) is allowed.
    const LIST_OVERLAP_LIMIT: f64 = 1e-6;
    // A file may come from a settled pile, where contacts overlap by about 1%.
    const FILE_OVERLAP_LIMIT: f64 = 0.1;
    for i in 0..parts.len() {
        for j in i + 1..parts.len() {
            let (ri, rj) = (
                scene.species[parts.species[i] as usize].radius,
                scene.species[parts.species[j] as usize].radius,
            );
            let s = ri + rj;
            let d = parts.pos[i].distance(parts.pos[j]);
            let where_ = if is_list {
                format!("particles.list[{j}].pos")
            } else {
                "particles.file".to_string()
            };
            if d == 0.0 {
                return Err(ck.err(
                    where_,
                    format!("particles {i} and {j} are at the same position; move one of them"),
                ));
            }
            let allowed = if is_list {
                LIST_OVERLAP_LIMIT
            } else {
                FILE_OVERLAP_LIMIT
            } * ri.min(rj);
            if s - d > allowed {
                return Err(ck.err(
                    where_,
                    format!("particles {i} and {j} overlap by {:.4} m (centres {d:.4} m apart, radii sum {s:.4} m); move them apart", s - d),
                ));
            }
        }
    }
    Ok(())
}

/// Where a generator places particles, centred on the origin.
#[derive(Debug, Clone, Copy)]
pub enum Region {
    Cube { side: f64 },
    Ball { radius: f64 },
}

impl Region {
    fn volume(&self) -> f64 {
        match *self {
            Region::Cube { side } => side.powi(3),
            Region::Ball { radius } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        }
    }
    /// Half-width of the bounding cube that keeps a sphere of radius `r` inside.
    fn half(&self, r: f64) -> f64 {
        match *self {
            Region::Cube { side } => side / 2.0 - r,
            Region::Ball { radius } => radius - r,
        }
    }
    fn contains(&self, c: DVec3, r: f64) -> bool {
        match *self {
            Region::Cube { .. } => true,
            Region::Ball { radius } => c.length() <= radius - r,
        }
    }
}

/// Uniform random positions in the region, no overlaps, from a portable seeded RNG (ChaCha8):
/// the same seed gives the same particles on every machine. Species are placed in listed order.
pub fn random_placement(
    species: &[Species],
    counts: &[u32],
    region: Region,
    seed: u64,
) -> Result<Particles, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Particles::default();
    let mut radii: Vec<f64> = Vec::new();
    const ATTEMPTS: u32 = 100_000;
    for (sp, (s, &count)) in species.iter().zip(counts).enumerate() {
        let half = region.half(s.radius);
        if half <= 0.0 {
            return Err(format!(
                "the region cannot hold a sphere of radius {} m; make it larger",
                s.radius
            ));
        }
        for _ in 0..count {
            let mut placed = false;
            for _ in 0..ATTEMPTS {
                let c = DVec3::new(
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                );
                if region.contains(c, s.radius)
                    && out
                        .pos
                        .iter()
                        .zip(&radii)
                        .all(|(q, r)| q.distance(c) >= r + s.radius)
                {
                    out.push(sp as u32, c, DVec3::ZERO, DVec3::ZERO, false);
                    radii.push(s.radius);
                    placed = true;
                    break;
                }
            }
            if !placed {
                let volume: f64 = radii
                    .iter()
                    .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
                    .sum();
                return Err(format!(
                    "could not place particle {} without overlap after {ATTEMPTS} tries (packing fraction so far {:.2}); make the region larger",
                    out.len(),
                    volume / region.volume()
                ));
            }
        }
    }
    Ok(out)
}

/// Load and resolve a scene file in one call.
pub fn load(path: &Path) -> Result<Scene, ConfigError> {
    let (cfg, dir) = crate::config::load_scene_file(path)?;
    resolve(&cfg, &dir, &path.display().to_string())
}
