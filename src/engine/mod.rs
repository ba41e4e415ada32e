//! The Engine trait and the state both engines exchange. An engine advances an *ensemble*: several
//! independent scenes in one set of arrays, each scene a contiguous range of particle ids.

pub mod cpu;
pub mod diagnostics;
pub mod ensemble;
pub mod gpu;
pub mod gravity_budget;
pub mod grid_levels;
pub mod tree;

pub use diagnostics::Diagnostics;
pub use ensemble::Ensemble;

use crate::physics::pair::History;
use glam::DVec3;

/// Partner id of an empty contact slot.
pub const NO_PARTNER: u32 = u32::MAX;

/// One contact-history slot of a particle: which partner, and what the contact remembers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Slot {
    pub partner: u32,
    pub history: History,
}

impl Slot {
    pub const EMPTY: Slot = Slot {
        partner: NO_PARTNER,
        history: History {
            s: DVec3::ZERO,
            n_old: DVec3::ZERO,
            theta_r: DVec3::ZERO,
            theta_t: 0.0,
        },
    };
}

/// Everything needed to continue a run bit for bit: what a checkpoint holds.
/// Per-particle arrays are in ensemble order; `slots` holds each particle's slots at
/// `Ensemble::slots_of`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EngineState {
    pub step: u64,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub spin: Vec<DVec3>,
    /// Accelerations from the last force evaluation (the first half-kick of the next step uses them).
    pub acc: Vec<DVec3>,
    pub spin_acc: Vec<DVec3>,
    pub slots: Vec<Slot>,
    /// Energy dissipated so far, half of each contact's share per side.
    pub dissipated: Vec<f64>,
    /// Largest overlap over the smaller radius since the last diagnostics read.
    pub peak_overlap: Vec<f64>,
    /// Steps in which the particle had more contacts than slots.
    pub overflow: Vec<u32>,
    /// Where a scene with a gravity tolerance last evaluated gravity: each particle's position
    /// then (zero in scenes without one) and the scene's budget. Both empty when no scene of
    /// the ensemble has a tolerance.
    pub gravity_origin: Vec<DVec3>,
    pub gravity_budget: Vec<gravity_budget::SceneBudget>,
    /// Where the evaluation before the last saw each particle, for the scenes that extrapolate
    /// (`gravity.hold` "linear"; zero elsewhere). Empty when no scene does.
    pub gravity_origin_prev: Vec<DVec3>,
    /// Where each particle was when its scene's tree cells were last built, for the scenes
    /// whose trees keep their cells between evaluations (zero elsewhere): held gravity is the
    /// walk of those cells at `gravity_origin`. Empty when no scene keeps them.
    #[serde(default)]
    pub tree_origin: Vec<DVec3>,
}

/// The part of the state that says how the particles move: velocities and spins, and the
/// accelerations at the current positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    pub vel: Vec<DVec3>,
    pub spin: Vec<DVec3>,
    pub acc: Vec<DVec3>,
    pub spin_acc: Vec<DVec3>,
}

impl EngineState {
    /// A state read from an earlier version's checkpoint, fitted to what this version keeps:
    /// a tree that now keeps its cells had built them at its last evaluation (so they are
    /// built at `gravity_origin` again, which gives that evaluation's bits), and an ensemble
    /// without contacts, which now keeps no slots, drops its empty ones. Anything else is left
    /// for `check_shape` to refuse.
    pub fn upgraded(mut self, e: &Ensemble) -> EngineState {
        let n = e.len();
        if e.uses_kept_tree_cells() && self.tree_origin.is_empty() && self.gravity_origin.len() == n
        {
            self.tree_origin = self.gravity_origin.clone();
        }
        if e.total_slots() == 0 && self.slots.iter().all(|s| *s == Slot::EMPTY) {
            self.slots.clear();
        }
        self
    }

    /// The pass that builds a restored state's kept tree cells again (each engine's
    /// `rebuild_kept_cells`): the positions of its last evaluation with the particles of every
    /// scene that keeps its cells at `tree_origin` instead, and the budgets with those scenes'
    /// evaluation counts at zero, so that their trees build.
    pub fn kept_cells_pass(&self, e: &Ensemble) -> (Vec<DVec3>, Vec<gravity_budget::SceneBudget>) {
        let (mut pos, mut budgets) = (self.gravity_origin.clone(), self.gravity_budget.clone());
        for k in (0..e.scenes.len()).filter(|&k| e.scenes[k].keeps_tree_cells()) {
            let r = e.scene_range(k);
            pos[r.clone()].copy_from_slice(&self.tree_origin[r]);
            budgets[k].evaluations = 0;
        }
        (pos, budgets)
    }

    /// A state restored from a file must fit the ensemble it is loaded into.
    pub fn check_shape(&self, e: &Ensemble) -> Result<(), EngineError> {
        let n = e.len();
        let ok = [
            self.pos.len(),
            self.vel.len(),
            self.spin.len(),
            self.acc.len(),
            self.spin_acc.len(),
            self.dissipated.len(),
            self.peak_overlap.len(),
            self.overflow.len(),
        ]
        .iter()
        .all(|&l| l == n)
            && self.slots.len() == e.total_slots()
            && self.gravity_origin.len() == if e.uses_gravity_budget() { n } else { 0 }
            && self.gravity_origin_prev.len() == if e.uses_linear_hold() { n } else { 0 }
            && self.tree_origin.len() == if e.uses_kept_tree_cells() { n } else { 0 }
            && self.gravity_budget.len()
                == if e.uses_gravity_budget() {
                    e.scenes.len()
                } else {
                    0
                };
        if ok {
            Ok(())
        } else {
            Err(EngineError::StateMismatch(format!(
                "the state holds {} particles and {} slots, the ensemble needs {n} and {}",
                self.pos.len(),
                self.slots.len(),
                e.total_slots()
            )))
        }
    }
}

/// A fault found while stepping; the state stays at the step where it happened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error("scene \"{scene}\", step {step}: particles {i} and {j} are at the same position, so their contact normal is undefined; move them apart in the initial conditions")]
    Coincident {
        scene: String,
        step: u64,
        i: usize,
        j: usize,
    },
    #[error("scene \"{scene}\", step {step}: particle {particle} (species \"{species}\") has {contacts} contacts but only {slots} history slots; raise its species' \"max_contacts\" (or \"max_contacts_per_particle\" for all)")]
    SlotOverflow {
        scene: String,
        step: u64,
        particle: usize,
        species: String,
        contacts: usize,
        slots: usize,
    },
    #[error("scene \"{scene}\", step {step}: particle {particle} (species \"{species}\") has {candidates} contact candidates within contact distance + skin ({skin} m) but its list holds {listed} (3 per contact slot, and 16); lower \"contact.skin\", or raise its species' \"max_contacts\"")]
    ListOverflow {
        scene: String,
        step: u64,
        particle: usize,
        species: String,
        candidates: usize,
        listed: usize,
        skin: f64,
    },
    #[error("scene \"{scene}\", step {step}: particles {i} and {j} overlap by {:.0}% of the smaller radius (limit 50%); lower dt or the impact speed, or raise k_n", fraction * 100.0)]
    DeepOverlap {
        scene: String,
        step: u64,
        i: usize,
        j: usize,
        fraction: f64,
    },
    #[error("scene \"{scene}\", step {step}: particle {particle} has a non-finite position or velocity; the run is unstable (lower dt)")]
    NonFinite {
        scene: String,
        step: u64,
        particle: usize,
    },
    #[error(
        "the saved state does not fit this scene: {0}; resume with the config the run started with"
    )]
    StateMismatch(String),
    #[error("GPU engine: {0}")]
    Gpu(String),
}

/// Both engines implement this; the driver and the tests only talk to it.
pub trait Engine {
    /// Engine and adapter, for manifests and logs.
    fn label(&self) -> String;
    fn ensemble(&self) -> &Ensemble;
    fn step_count(&self) -> u64;
    /// Advance every scene by `steps` steps.
    fn advance(&mut self, steps: u64) -> Result<(), EngineError>;
    /// Read the complete state (a readback on the GPU).
    fn state(&mut self) -> Result<EngineState, EngineError>;
    /// Replace the complete state (resume from a checkpoint).
    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError>;
    /// Replace the velocities of all particles (shakes); positions, spins and histories stay.
    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError>;
    /// Replace the spins of all particles (spin-up); positions, velocities and histories stay.
    fn set_spins(&mut self, spin: &[DVec3]) -> Result<(), EngineError>;
    /// Stop every particle of the given scenes: velocities and spins become zero (a relax's
    /// quench). Positions, forces, histories and the gravity budget stay: held gravity depends
    /// on positions alone, and the motion after a quench follows the same forces as before it.
    fn stop_scenes(&mut self, scenes: &[usize]) -> Result<(), EngineError>;
    /// Forget peak overlaps (called after each sample so peaks are per sample interval).
    fn reset_peaks(&mut self) -> Result<(), EngineError>;

    /// Verlet-list rebuilds so far, summed over scenes, where the engine counts them (the bench).
    fn list_rebuilds(&self) -> Option<u64> {
        None
    }

    /// Full gravity evaluations per scene so far (None: a scene without gravity).
    fn gravity_evaluations(&mut self) -> Result<Vec<Option<u64>>, EngineError> {
        let st = self.state()?;
        let counted: Vec<u64> = st.gravity_budget.iter().map(|b| b.evaluations).collect();
        Ok(gravity_budget::evaluations(
            self.ensemble(),
            st.step,
            &counted,
        ))
    }

    /// Velocities, spins and their accelerations (what a relax looks at): less than the state.
    fn motion(&mut self) -> Result<Motion, EngineError> {
        let st = self.state()?;
        Ok(Motion {
            vel: st.vel,
            spin: st.spin,
            acc: st.acc,
            spin_acc: st.spin_acc,
        })
    }

    /// Positions only (what the sorting analysis needs at a sample).
    fn positions(&mut self) -> Result<Vec<DVec3>, EngineError> {
        Ok(self.state()?.pos)
    }

    /// Per-scene diagnostics of the current state; resets the overlap peaks.
    fn diagnostics(&mut self) -> Result<Vec<Diagnostics>, EngineError> {
        let st = self.state()?;
        let d = diagnostics::compute(self.ensemble(), &st);
        self.reset_peaks()?;
        Ok(d)
    }
}

/// Which engine the user asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineChoice {
    /// GPU on a hardware adapter, otherwise the CPU engine.
    Auto,
    /// GPU engine on any adapter, software ones included; f64 forces (reference precision).
    Gpu,
    /// GPU engine with f32 forces, torques and histories (positions and velocities stay f64).
    #[value(name = "gpu-f32")]
    #[serde(rename = "gpu-f32")]
    GpuF32,
    /// GPU engine in the scene-loop design (one workgroup per scene, many steps per dispatch;
    /// scenes of at most 1024 particles), f64 forces.
    #[value(name = "gpu-scene-loop")]
    #[serde(rename = "gpu-scene-loop")]
    GpuSceneLoop,
    /// The f64 CPU reference engine.
    Cpu,
}

/// Build the engine the user asked for; `auto` says in one line what it chose and why.
pub fn create(choice: EngineChoice, ensemble: Ensemble) -> Result<Box<dyn Engine>, EngineError> {
    build(choice, ensemble, true)
}

/// As `create`, without the one-line note (validation and tests build many engines).
pub fn create_quiet(
    choice: EngineChoice,
    ensemble: Ensemble,
) -> Result<Box<dyn Engine>, EngineError> {
    build(choice, ensemble, false)
}

/// The CPU engine: an ensemble of several scene groups stepped group by group (scene_major.rs),
/// the same bits as stepped at once and faster where the ensemble outgrows the cache.
fn cpu_engine(e: Ensemble) -> Result<Box<dyn Engine>, EngineError> {
    let threads = cpu::CpuEngine::threads_for(&e);
    cpu::scene_major::SceneMajor::or_plain(e, threads)
}

fn build(
    choice: EngineChoice,
    ensemble: Ensemble,
    verbose: bool,
) -> Result<Box<dyn Engine>, EngineError> {
    match choice {
        EngineChoice::Cpu => cpu_engine(ensemble),
        EngineChoice::Gpu => Ok(Box::new(gpu::GpuEngine::new(
            ensemble,
            gpu::AdapterPolicy::Any,
        )?)),
        EngineChoice::GpuF32 => Ok(Box::new(gpu::GpuEngine::with_precision(
            ensemble,
            gpu::AdapterPolicy::Any,
            gpu::Precision::F32,
        )?)),
        EngineChoice::GpuSceneLoop => Ok(Box::new(gpu::GpuEngine::with_design(
            ensemble,
            gpu::AdapterPolicy::Any,
            gpu::Precision::F64,
            gpu::Design::SceneLoop,
        )?)),
        EngineChoice::Auto => {
            match gpu::GpuEngine::new(ensemble.clone(), gpu::AdapterPolicy::HardwareOnly) {
                Ok(e) => {
                    let (e, why) = gpu::auto_precision::choose(&ensemble, e)?;
                    if verbose {
                        eprintln!("engine: auto chose the GPU engine on {} ({why})", e.label());
                    }
                    Ok(Box::new(e))
                }
                Err(why) => {
                    if verbose {
                        eprintln!("engine: auto chose the CPU engine ({why})");
                    }
                    cpu_engine(ensemble)
                }
            }
        }
    }
}
