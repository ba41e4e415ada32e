//! How an ensemble of scenes is laid out in flat arrays, the uniform grid both engines bin into,
//! and the contact rules both engines share (which pairs may touch, how deep an overlap stops a
//! run, how long Verlet lists may be and when they are rebuilt).

use super::{EngineState, Slot};
use crate::physics::pair::PairConstants;
use crate::scene::Scene;
use glam::DVec3;

/// Cells per axis of each scene's grid (`Ensemble::grid_dim`): a power of two from MIN_GRID_DIM
/// up, so that the largest scene has a cell for each of its particles, to MAX_GRID_DIM. Cell
/// coordinates wrap modulo it, so a grid has a fixed size whatever the scene's extent;
/// far-apart particles that alias into one cell fail the distance test and cost a comparison,
/// and with a cell a particle few of them share one. Contacts are summed in partner order, so
/// the grid's size changes no bit of a result.
pub const MIN_GRID_DIM: u32 = 16;
pub const MAX_GRID_DIM: u32 = 128;
/// Offset that makes cell coordinates positive before truncation, so truncation is floor.
/// A multiple of every grid size, so wrapping is unchanged. Positions must satisfy
/// |x| < 2^20 cells.
pub const CELL_OFFSET: f64 = 1_048_576.0;
/// Cells are this much wider than the largest contact distance: binning then never misses a
/// contact because of rounding.
pub const CELL_MARGIN: f64 = 1.01;

/// Overlaps deeper than this fraction of the smaller radius stop the run.
pub const DEEP_OVERLAP: f64 = 0.5;
/// Candidates a particle may list: this many per contact slot and `LIST_EXTRA` more (88 for
/// the default 24 slots); more is an error that names `contact.skin`. Sized by the slots, a large
/// sphere among small ones, which has more slots, lists more.
pub const LIST_PER_SLOT: usize = 3;
pub const LIST_EXTRA: usize = 16;
/// Rebuild a little before half a skin, so rounding in the distance tests cannot lose a pair.
pub const REBUILD_FRACTION: f64 = 0.499;

/// Several independent scenes advanced together with one dt.
#[derive(Debug, Clone)]
pub struct Ensemble {
    pub dt: f64,
    /// Gravity is evaluated every this many steps (r-RESPA impulses); 1 = every step.
    pub gravity_interval: u64,
    /// Chunks each body's gravity sum is split into (both engines, same order).
    pub gravity_split: u32,
    /// Cells per axis of every scene's grid (see MIN_GRID_DIM).
    pub grid_dim: u32,
    pub scenes: Vec<Scene>,
    /// First particle id of each scene, plus the total at the end.
    pub offsets: Vec<usize>,
    /// Where each particle's contact-history slots start in `EngineState::slots`, plus the
    /// total at the end: each particle has its species' count (`Species::slots`).
    pub slot_start: Vec<usize>,
    /// The most slots any particle has (the GPU sizes its per-particle partner array by it).
    pub max_slots: usize,
    // Per-particle constants in ensemble order.
    pub scene_of: Vec<u32>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    /// Per-scene 1 / cell size.
    pub inv_cell: Vec<f64>,
    /// Per-scene Verlet skin (m); 0 = the grid is searched every step.
    pub skin: Vec<f64>,
    pub pair: Vec<Option<PairConstants>>,
}

/// Why scenes cannot step together as one ensemble.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    #[error("an ensemble needs at least one scene")]
    Empty,
    #[error("scene \"{scene}\" has dt = {dt} but scene \"{first}\" has dt = {first_dt}; an ensemble shares one dt")]
    Dt {
        scene: String,
        dt: f64,
        first: String,
        first_dt: f64,
    },
    #[error("scene \"{scene}\" has gravity.interval = {interval} but another scene has {other}; an ensemble shares one interval")]
    GravityInterval {
        scene: String,
        interval: u64,
        other: u64,
    },
    #[error("scene \"{scene}\" has gravity.split = {split} but another scene has {other}; an ensemble shares one split")]
    GravitySplit {
        scene: String,
        split: u32,
        other: u32,
    },
}

impl Ensemble {
    /// Scenes must share dt and gravity interval.
    pub fn new(scenes: Vec<Scene>) -> Result<Self, EnsembleError> {
        let first = scenes.first().ok_or(EnsembleError::Empty)?;
        let dt = first.dt;
        if let Some(s) = scenes.iter().find(|s| s.dt != dt) {
            return Err(EnsembleError::Dt {
                scene: s.name.clone(),
                dt: s.dt,
                first: first.name.clone(),
                first_dt: dt,
            });
        }
        // Scenes without gravity do not care; the others must agree.
        let with_gravity = || scenes.iter().filter(|s| s.gravity.is_some());
        let gravity_interval = with_gravity()
            .map(|s| s.gravity_interval)
            .max()
            .unwrap_or(1);
        if let Some(s) = with_gravity().find(|s| s.gravity_interval != gravity_interval) {
            return Err(EnsembleError::GravityInterval {
                scene: s.name.clone(),
                interval: s.gravity_interval,
                other: gravity_interval,
            });
        }
        let gravity_split = with_gravity().map(|s| s.gravity_split).max().unwrap_or(1);
        if let Some(s) = with_gravity().find(|s| s.gravity_split != gravity_split) {
            return Err(EnsembleError::GravitySplit {
                scene: s.name.clone(),
                split: s.gravity_split,
                other: gravity_split,
            });
        }
        let largest = scenes.iter().map(|s| s.particles.len()).max().unwrap_or(0);
        let mut grid_dim = MIN_GRID_DIM;
        while (grid_dim as usize).pow(3) < largest && grid_dim < MAX_GRID_DIM {
            grid_dim *= 2;
        }
        let mut e = Ensemble {
            dt,
            grid_dim,
            gravity_interval,
            gravity_split,
            offsets: vec![0],
            slot_start: vec![0],
            max_slots: 1,
            scene_of: vec![],
            radius: vec![],
            mass: vec![],
            inv_mass: vec![],
            inv_inertia: vec![],
            inv_cell: vec![],
            skin: vec![],
            pair: vec![],
            scenes: vec![],
        };
        for (k, s) in scenes.iter().enumerate() {
            for i in 0..s.particles.len() {
                let sp = &s.species[s.particles.species[i] as usize];
                let fixed = s.particles.fixed[i];
                e.scene_of.push(k as u32);
                e.radius.push(sp.radius);
                e.mass.push(sp.mass);
                e.inv_mass.push(if fixed { 0.0 } else { 1.0 / sp.mass });
                e.inv_inertia
                    .push(if fixed { 0.0 } else { 1.0 / sp.inertia });
                let slots = sp.slots as usize;
                e.slot_start
                    .push(e.slot_start[e.slot_start.len() - 1] + slots);
                e.max_slots = e.max_slots.max(slots);
            }
            e.offsets.push(e.scene_of.len());
            // A cell spans the largest candidate distance, so the 27 cells around a particle
            // hold every partner within contact distance + skin.
            e.inv_cell
                .push(1.0 / ((2.0 * s.max_radius() + s.skin) * CELL_MARGIN));
            e.skin.push(s.skin);
            e.pair.push(s.material.map(|m| PairConstants::new(m, dt)));
        }
        e.scenes = scenes;
        Ok(e)
    }

    pub fn len(&self) -> usize {
        self.scene_of.len()
    }
    pub fn is_empty(&self) -> bool {
        self.scene_of.is_empty()
    }
    pub fn scene_range(&self, k: usize) -> std::ops::Range<usize> {
        self.offsets[k]..self.offsets[k + 1]
    }
    /// Particle i's contact-history slots in `EngineState::slots`.
    pub fn slots_of(&self, i: usize) -> std::ops::Range<usize> {
        self.slot_start[i]..self.slot_start[i + 1]
    }
    /// How many contacts particle i can hold.
    pub fn slot_count(&self, i: usize) -> usize {
        self.slot_start[i + 1] - self.slot_start[i]
    }
    /// Slots of all particles together.
    pub fn total_slots(&self) -> usize {
        self.slot_start[self.len()]
    }
    /// The slots as a message says them: "24 contact slots each", or the total where species
    /// differ.
    pub fn slot_words(&self) -> String {
        if self.uniform_slots() {
            format!(
                "{} contact slots each",
                self.total_slots() / self.len().max(1)
            )
        } else {
            format!("{} contact slots in all (by species)", self.total_slots())
        }
    }
    /// Whether every particle has the same number of slots (what the scene-loop design holds;
    /// a scene without contacts has none).
    pub fn uniform_slots(&self) -> bool {
        (0..self.len()).all(|i| self.slot_count(i) == self.slot_count(0))
    }
    /// Where particle i's Verlet list starts (i = particles: the end); see `LIST_PER_SLOT`.
    pub fn list_start(&self, i: usize) -> usize {
        LIST_PER_SLOT * self.slot_start[i] + LIST_EXTRA * i
    }
    /// How many candidates particle i can list.
    pub fn list_capacity(&self, i: usize) -> usize {
        self.list_start(i + 1) - self.list_start(i)
    }
    /// Whether gravity is applied as impulses every `gravity_interval` steps (r-RESPA) rather
    /// than inside every step's kicks.
    pub fn gravity_impulses(&self) -> bool {
        self.gravity_interval > 1
    }
    /// Whether `step` is one where gravity is evaluated and its impulses are applied.
    pub fn is_gravity_step(&self, step: u64) -> bool {
        step.is_multiple_of(self.gravity_interval)
    }
    /// Velocity change per unit acceleration of one impulse: half the interval's time.
    pub fn impulse_time(&self) -> f64 {
        0.5 * (self.gravity_interval as f64 * self.dt)
    }
    /// The chunk of scene k's particles that part c of a split gravity sum covers.
    pub fn gravity_chunk(&self, k: usize, c: usize) -> std::ops::Range<usize> {
        let r = self.scene_range(k);
        let len = r.len().div_ceil(self.gravity_split as usize);
        let lo = (r.start + c * len).min(r.end);
        lo..(lo + len).min(r.end)
    }
    /// Whether some scene holds gravity within a tolerance (`gravity.tolerance` > 0).
    pub fn uses_gravity_budget(&self) -> bool {
        self.scenes
            .iter()
            .any(|s| s.gravity.is_some() && s.gravity_budget.is_some())
    }
    /// Whether some scene with a tolerance extrapolates its held gravity (`gravity.hold`
    /// "linear").
    pub fn uses_linear_hold(&self) -> bool {
        self.scenes.iter().any(|s| {
            s.gravity.is_some()
                && s.gravity_budget
                    .is_some_and(|b| b.hold == crate::scene::GravityHold::Linear)
        })
    }
    /// Whether some scene's tree keeps its cells between evaluations (`Scene::keeps_tree_cells`).
    pub fn uses_kept_tree_cells(&self) -> bool {
        self.scenes.iter().any(|s| s.keeps_tree_cells())
    }
    /// Scene k's `gravity.near` reach, where it sums its near pairs afresh every step.
    pub fn near_reach(&self, k: usize) -> Option<f64> {
        let s = &self.scenes[k];
        s.gravity?;
        s.gravity_budget.map(|b| b.near).filter(|&f| f > 0.0)
    }
    /// Whether some scene sums its near pairs afresh every step (`gravity.near`).
    pub fn uses_near_field(&self) -> bool {
        (0..self.scenes.len()).any(|k| self.near_reach(k).is_some())
    }
    /// Whether some scene applies other gravity than its last evaluation's: it extrapolates
    /// or adds a fresh near sum.
    pub fn applies_held_apart(&self) -> bool {
        self.uses_linear_hold() || self.uses_near_field()
    }
    /// Whether j can touch i at all: not itself, and not both fixed (the GPU twin is `may_touch`
    /// in shaders/contacts.wgsl).
    pub fn may_touch(&self, i: usize, j: usize) -> bool {
        j != i && self.inv_mass[i] + self.inv_mass[j] != 0.0
    }
    /// With gravity impulses a state can only be taken up between two of them.
    pub fn check_block_boundary(&self, step: u64) -> Result<(), super::EngineError> {
        if self.is_gravity_step(step) {
            Ok(())
        } else {
            Err(super::EngineError::StateMismatch(format!(
                "the state is at step {step}, inside a block of gravity.interval = {} steps",
                self.gravity_interval
            )))
        }
    }
    /// Whether scene k keeps Verlet lists (contacts on and a skin).
    pub fn keeps_lists(&self, k: usize) -> bool {
        self.pair[k].is_some() && self.skin[k] > 0.0
    }
    /// Whether scene k's contacts are frictionless (no tangential, rolling or twisting
    /// friction): their torques are zero and their history changes no result, so the CPU
    /// engine keeps neither (the state's slots are written from the contacts when asked for).
    pub fn frictionless(&self, k: usize) -> bool {
        self.pair[k]
            .as_ref()
            .is_some_and(|pc| !pc.m.has_tangential() && !pc.m.has_rolling())
    }
    /// Whether any scene computes its gravity with a tree (`gravity.method`).
    pub fn uses_tree(&self) -> bool {
        self.scenes
            .iter()
            .any(|s| matches!(s.gravity_method, crate::scene::GravityMethod::Tree(_)))
    }
    /// Whether any scene keeps Verlet lists.
    pub fn uses_skin(&self) -> bool {
        (0..self.scenes.len()).any(|k| self.keeps_lists(k))
    }
    pub fn cells_per_scene(&self) -> u32 {
        self.grid_dim * self.grid_dim * self.grid_dim
    }
    /// Cells of every scene's grid, all levels (src/engine/grid_levels.rs).
    pub fn total_cells(&self) -> usize {
        self.scenes.len()
            * self.cells_per_scene() as usize
            * crate::engine::grid_levels::levels_per_scene(self) as usize
    }

    /// Wrapped integer cell coordinates of a position in a grid of cell width 1 / inv_cell
    /// (a scene's `inv_cell`, or a level of the CPU engine's grid). f64 multiply, add and
    /// truncation are exact on every backend, so CPU and GPU agree to the bit; the grid size is
    /// a power of two, so wrapping is a mask.
    pub fn cell_coords(&self, inv_cell: f64, x: DVec3) -> [u32; 3] {
        let f = |c: f64| ((c * inv_cell + CELL_OFFSET) as i64 as u32) & (self.grid_dim - 1);
        [f(x.x), f(x.y), f(x.z)]
    }

    /// The state at step 0: the scenes' initial conditions, no forces evaluated yet.
    pub fn initial_state(&self) -> EngineState {
        let n = self.len();
        let gather = |f: fn(&Scene) -> &Vec<DVec3>| {
            self.scenes
                .iter()
                .flat_map(|s| f(s).iter().copied())
                .collect::<Vec<_>>()
        };
        EngineState {
            step: 0,
            pos: gather(|s| &s.particles.pos),
            vel: gather(|s| &s.particles.vel),
            spin: gather(|s| &s.particles.spin),
            acc: vec![DVec3::ZERO; n],
            spin_acc: vec![DVec3::ZERO; n],
            slots: vec![Slot::EMPTY; self.total_slots()],
            dissipated: vec![0.0; n],
            peak_overlap: vec![0.0; n],
            overflow: vec![0; n],
            gravity_origin: if self.uses_gravity_budget() {
                vec![DVec3::ZERO; n]
            } else {
                Vec::new()
            },
            gravity_budget: if self.uses_gravity_budget() {
                vec![Default::default(); self.scenes.len()]
            } else {
                Vec::new()
            },
            gravity_origin_prev: if self.uses_linear_hold() {
                vec![DVec3::ZERO; n]
            } else {
                Vec::new()
            },
            tree_origin: if self.uses_kept_tree_cells() {
                vec![DVec3::ZERO; n]
            } else {
                Vec::new()
            },
        }
    }

    /// The species name of global particle i (for messages).
    pub fn species_name(&self, i: usize) -> String {
        let (k, local) = self.locate(i);
        let s = &self.scenes[k];
        s.species[s.particles.species[local] as usize].name.clone()
    }

    /// Which scene and local index a global particle id belongs to.
    pub fn locate(&self, i: usize) -> (usize, usize) {
        let k = self.scene_of[i] as usize;
        (k, i - self.offsets[k])
    }
}
