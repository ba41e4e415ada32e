//! A resolved scene: species, particle arrays, material and protocol, checked for physical sense.
//! Everything a user can get wrong in a scene file is caught here with the JSON path named.

use crate::config::{ConfigError, OutputConfig, ProtocolStep, SceneConfig};
use crate::physics::{self, Material, RollingModel};
use glam::DVec3;
use std::path::Path;

mod generators;
pub mod memory;
pub mod particles;
mod slots;
mod sphere_grid;
mod stepping;
use generators::build_particles;
pub use generators::random_placement;
pub use particles::{species_index, Particles, Species};
mod gravity_method;
mod tree_accuracy;
use gravity_method::resolve_gravity_method;
pub use gravity_method::{GravityMethod, DEFAULT_THETA, TREE_CROSSOVER};
pub use stepping::max_gravity_interval;
use stepping::{check_cohesion, check_dt, check_gravity_interval, resolve_gravity_budget};
use tree_accuracy::fit_tree_to_tolerance;
pub use tree_accuracy::{TreeAccuracy, SAMPLE_MARGIN, TREE_SHARE};

/// Fewer steps than this for the shortest contact is refused (unless `allow_coarse_dt`).
pub const MIN_STEPS_PER_CONTACT: f64 = 8.0;
/// Fewer steps than this for the shortest contact gets a warning.
pub const WARN_STEPS_PER_CONTACT: f64 = 12.0;

/// `gravity.tolerance` and `gravity.max_interval` of a scene that sets a tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityBudget {
    /// Accepted error of each particle's gravitational acceleration over the scene's rms.
    pub tolerance: f64,
    /// Most steps between two full evaluations.
    pub max_interval: u64,
    /// What is applied between two evaluations.
    pub hold: GravityHold,
    /// `gravity.near`: pairs closer than this many times r_i + r_j at an evaluation are summed
    /// afresh every step (0: none).
    pub near: f64,
}

/// `gravity.hold`: the acceleration applied between two full evaluations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GravityHold {
    /// The last evaluation's.
    Constant,
    /// Extrapolated in time from the last two evaluations, once two have followed the last
    /// change of the motion from outside (a shake or a quench).
    Linear,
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
    /// The direct sum, or a tree with its settings (`gravity.method`).
    pub gravity_method: GravityMethod,
    /// A tree scene with a tolerance: the tree's error measured at load.
    pub tree_accuracy: Option<TreeAccuracy>,
    pub external_acceleration: DVec3,
    /// None when contacts are off (particles pass through each other).
    pub material: Option<Material>,
    pub species: Vec<Species>,
    pub particles: Particles,
    pub protocol: Vec<ProtocolStep>,
    pub output: OutputConfig,
    /// The most contact-history slots a particle of the scene has (the largest of its species'
    /// `Species::slots`).
    pub max_slots: u32,
    /// Verlet skin of the contact candidate lists (m); 0 = grid search every step.
    pub skin: f64,
    /// Things worth telling the user that do not stop the run.
    pub warnings: Vec<String>,
}

impl Scene {
    /// Contact-history slots of all the scene's particles together.
    pub fn total_slots(&self) -> u64 {
        (self.particles.species.iter())
            .map(|&k| self.species[k as usize].slots as u64)
            .sum()
    }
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
        species_index(&self.species, name)
    }
    /// Whether the scene's tree keeps its cells from one gravity evaluation to the next and
    /// takes only their moments again (a tree with a tolerance and a constant hold;
    /// docs/MODEL.md sec. 6.4): the change an evaluation measures is then the field's, not a
    /// new tree's different error.
    pub fn keeps_tree_cells(&self) -> bool {
        self.gravity.is_some()
            && matches!(self.gravity_method, GravityMethod::Tree(_))
            && self
                .gravity_budget
                .is_some_and(|b| b.hold == GravityHold::Constant)
    }
    /// The part of `gravity.tolerance` that held gravity may use: all of it with the direct
    /// sum; with a tree what the tree leaves, its measured error at load with the sample's
    /// margin (at most `TREE_SHARE` of the tolerance; `TREE_SHARE` itself where nothing was
    /// measured).
    pub fn held_tolerance(&self) -> Option<f64> {
        let b = self.gravity_budget?;
        Some(match (self.gravity_method, self.tree_accuracy) {
            (GravityMethod::Direct, _) => b.tolerance,
            (GravityMethod::Tree(_), Some(a)) => {
                b.tolerance - (SAMPLE_MARGIN * a.max_error).min(TREE_SHARE * b.tolerance)
            }
            (GravityMethod::Tree(_), None) => b.tolerance * (1.0 - TREE_SHARE),
        })
    }
    /// The part of `gravity.tolerance` the tree's own error takes (None without a tree or a
    /// tolerance).
    pub fn tree_tolerance(&self) -> Option<f64> {
        match self.gravity_method {
            GravityMethod::Tree(_) => Some(self.gravity_budget?.tolerance - self.held_tolerance()?),
            GravityMethod::Direct => None,
        }
    }
    /// Total number of steps the protocol asks for.
    pub fn protocol_steps(&self) -> u64 {
        self.protocol
            .iter()
            .map(|p| match p {
                ProtocolStep::Settle(s) => s.steps,
                ProtocolStep::Relax(s) => s.steps,
                ProtocolStep::Shake(s) => s.cycles * s.settle_steps,
                ProtocolStep::SpinUp(s) => s.periods.len() as u64 * s.hold_steps,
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
    if !(1..=slots::MAX_SLOTS).contains(&cfg.max_contacts_per_particle) {
        return Err(ck.err(
            "max_contacts_per_particle",
            format!(
                "must be between 1 and {}, got {}; 24 suits a 1:2 size ratio",
                slots::MAX_SLOTS,
                cfg.max_contacts_per_particle
            ),
        ));
    }
    let mut species = resolve_species(&ck, cfg)?;
    if material.is_none() {
        // Nothing touches in a scene without contacts: it keeps no contact histories.
        for s in &mut species {
            s.slots = 0;
        }
    }
    check_protocol(&ck, &cfg.protocol)?;
    if cfg.output.sample_every == 0 {
        return Err(ck.err("output.sample_every", "must be at least 1 step"));
    }

    let max_slots = species.iter().map(|s| s.slots).max().unwrap_or(1);
    let mut scene = Scene {
        name: cfg.name.clone(),
        dt: cfg.dt,
        gravity,
        gravity_interval: cfg.gravity.interval,
        gravity_split: cfg.gravity.split,
        gravity_budget: resolve_gravity_budget(&ck, cfg)?,
        gravity_method: GravityMethod::Direct,
        tree_accuracy: None,
        external_acceleration,
        material,
        species,
        particles: Particles::default(),
        protocol: cfg.protocol.clone(),
        output: cfg.output.clone(),
        max_slots,
        skin: 0.0,
        warnings: Vec::new(),
    };
    scene.skin = resolve_skin(&ck, cfg, &scene)?;
    scene.particles = build_particles(&ck, cfg, &scene, dir)?;
    scene.gravity_method = resolve_gravity_method(&ck, cfg, scene.particles.len())?;
    fit_tree_to_tolerance(&ck, cfg, &mut scene)?;
    if let Some(m) = scene.material {
        check_dt(&ck, cfg, &m, &mut scene)?;
        check_cohesion(&ck, &m, &scene)?;
    }
    scene.warnings.extend(slots::slot_warnings(&scene));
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
    ck.non_negative(
        "contact.cohesion",
        c.cohesion,
        "the tensile strength between touching grains (Pa)",
    )?;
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
        cohesion: c.cohesion,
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
        let slots = s.max_contacts.unwrap_or(cfg.max_contacts_per_particle);
        if !(1..=slots::MAX_SLOTS).contains(&slots) {
            return Err(ck.err(
                path("max_contacts"),
                format!(
                    "must be between 1 and {}, got {slots}; `rubblepile params` advises a count per species from the size range",
                    slots::MAX_SLOTS
                ),
            ));
        }
        let mass = physics::sphere_mass(s.radius, s.density);
        out.push(Species {
            name: s.name.clone(),
            radius: s.radius,
            density: s.density,
            mass,
            inertia: 0.4 * mass * s.radius * s.radius,
            slots,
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
            ProtocolStep::Relax(s) => {
                if s.steps == 0 {
                    return Err(ck.err(format!("protocol[{i}].relax.steps"), "must be at least 1"));
                }
                let every = s.check_every();
                if every == 0 || every > s.steps {
                    return Err(ck.err(
                        format!("protocol[{i}].relax.check_every"),
                        format!(
                            "must be between 1 and relax.steps ({}): the steps between two looks at \
                             the kinetic energy (absent: 10, a look within each contact's collision \
                             at a dt that resolves it with 12 steps)",
                            s.steps
                        ),
                    ));
                }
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
            ProtocolStep::SpinUp(s) => {
                let at = |f: &str| format!("protocol[{i}].spin_up.{f}");
                match &s.axis {
                    crate::config::SpinAxis::Fixed(v) => {
                        if ck.finite3(&at("axis"), *v)?.length() == 0.0 {
                            return Err(ck.err(
                                at("axis"),
                                "must not be the zero vector; [0, 0, 1] spins about z",
                            ));
                        }
                    }
                    crate::config::SpinAxis::Named(n) if n == "largest_inertia" => {}
                    crate::config::SpinAxis::Named(n) => {
                        return Err(ck.err(
                            at("axis"),
                            format!("\"{n}\" is not an axis; give a vector such as [0, 0, 1] or \"largest_inertia\""),
                        ));
                    }
                }
                if s.periods.is_empty() {
                    return Err(ck.err(
                        at("periods"),
                        "lists no target period; give at least one, in s",
                    ));
                }
                for (k, p) in s.periods.iter().enumerate() {
                    ck.positive(&format!("{}[{k}]", at("periods")), *p, "a spin period")?;
                }
                if s.hold_steps == 0 {
                    return Err(ck.err(at("hold_steps"), "must be at least 1"));
                }
                ck.positive(&at("shed_radius"), s.shed_radius, "the shedding radius")?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// Load and resolve a scene file in one call.
pub fn load(path: &Path) -> Result<Scene, ConfigError> {
    let (cfg, dir) = crate::config::load_scene_file(path)?;
    resolve(&cfg, &dir, &path.display().to_string())
}
