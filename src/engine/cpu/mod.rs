//! The f64 CPU reference engine: readable, deterministic and fast per core. One module per GPU
//! kernel with the same name; every per-particle sum runs in the GPU's fixed order, so results are
//! the GPU's f64 bits for any thread count (src/engine/cpu/workers.rs splits the work).

pub mod contacts;
pub mod gravity;
pub mod grid;
pub mod integrate;
pub mod near_gravity;
pub mod neighbours;
pub mod scene_major;
pub mod workers;

use super::gravity_budget::{BudgetConstants, Measured};
use super::{Engine, EngineError, EngineState, Ensemble, Slot};
use crate::scene::GravityMethod;
use contacts::{gather_pass, link_lower, pair_pass, slots_in_use, ContactInputs};
use contacts::{Evaluated, HalfContact, HalfCount, HalfFriction, LowerLinks, ParticleContacts};
use glam::DVec3;
use grid::Grid;
use integrate::Predicted;
use near_gravity::{NearList, NearScratch};
use neighbours::NeighbourLists;
use workers::Workers;

/// Below this many particles threads cost more than they save.
const PARALLEL_MIN: usize = 256;
/// The contact passes use all threads from this much work, counted in candidate tests, where a
/// contact costs as much as `CONTACT_COST` tests (the pair law). Measured with the per-core bench:
/// the full P16 step (about 100,000 units) split saved 85 us of wall time for 160 us more CPU
/// time (the second thread's hand-over and idle spinning), and the contact floor's first steps
/// (as much work, run outside the pool) were slower split. Ensembles of three piles and more
/// split: a 9-pile ensemble shaken at 0.92-46 % took 10.6-13.2 s for 3000 steps split against
/// 13.6-15.2 s on one thread (same CPU time).
const PARALLEL_WORK: usize = 1 << 18;
const CONTACT_COST: usize = 32;

pub struct CpuEngine {
    e: Ensemble,
    st: EngineState,
    grid: Grid,
    lists: NeighbourLists,
    pred: Predicted,
    /// Each particle's gravity from its scene's last evaluation (less the near sum there, for
    /// scenes with `gravity.near`); for scenes that extrapolate (`gravity.hold` "linear"), the
    /// evaluation before it; and, where some scene applies other gravity than it evaluated
    /// (`held_apart`), what a step applies.
    grav: Vec<DVec3>,
    grav_prev: Vec<DVec3>,
    grav_applied: Vec<DVec3>,
    held_apart: bool,
    /// Per scene with `gravity.near`, the near pairs its last evaluation listed, and their sum
    /// at the current positions.
    near: Vec<Option<NearList>>,
    near_now: Vec<DVec3>,
    near_scratch: NearScratch,
    /// Gravity works on blocks of LANES particles within one scene; `blocks` holds their starts.
    columns: gravity::Columns,
    blocks: Vec<usize>,
    grav_blocks: Vec<([DVec3; gravity::LANES], [f64; gravity::LANES])>,
    /// Per scene, its gravity tree (empty for the direct sum), built at each evaluation (refitted
    /// between builds where the scene keeps its cells, `Scene::keeps_tree_cells`), and
    /// the field it gives (by scene-local id); per leaf, the walk's output.
    trees: Vec<crate::engine::tree::Tree>,
    tree_field: Vec<Vec<(DVec3, f64)>>,
    leaf_out: Vec<Vec<(u32, DVec3, f64)>>,
    /// Per scene, what its evaluation in progress measures for the budget.
    measured: Vec<Measured>,
    /// Per scene: the budget's constants (None: the exact sum on the fixed schedule) and
    /// whether gravity is evaluated at the coming force evaluation.
    budget: Vec<Option<BudgetConstants>>,
    refresh: Vec<bool>,
    /// The other slot buffer (the contacts of two steps ago, overwritten each step), and the
    /// slots in use per particle in it and in `st.slots`.
    new_slots: Vec<Slot>,
    new_len: Vec<u32>,
    slot_len: Vec<u32>,
    /// Pairs evaluated by their lower id (room for each candidate pair) and their counts.
    half: Vec<HalfContact>,
    /// The partner of each of `half`'s pairs, apart for `link_lower`.
    half_partner: Vec<u32>,
    /// The friction parts of `half` (empty when every scene is frictionless).
    half_friction: Vec<HalfFriction>,
    half_counts: Vec<HalfCount>,
    links: LowerLinks,
    sums: Vec<ParticleContacts>,
    /// Where the fused end of a step puts the next step's drifted positions.
    next_pos: Vec<DVec3>,
    workers: Workers,
    /// Steps whose contact passes were split over the threads (for the thread-count test).
    split_steps: u64,
    /// Whether steps were taken since the state was set: then frictionless scenes' slots in
    /// `st.slots` are not current (the steps do not keep them) and `state` writes them.
    stepped: bool,
}

impl CpuEngine {
    /// Build the engine on the threads the process may use (its CPU affinity, as a batch
    /// scheduler sets it) and evaluate the initial forces (a dry run: histories are not kept).
    pub fn new(e: Ensemble) -> Result<Self, EngineError> {
        let threads = Self::threads_for(&e);
        Self::with_threads(e, threads)
    }

    /// The threads this process may use (its CPU affinity counts), at most 16.
    pub fn machine_threads() -> usize {
        std::thread::available_parallelism()
            .map(|t| t.get())
            .unwrap_or(1)
            .min(16)
    }

    /// The threads an ensemble gets: the machine's, one for a small ensemble.
    pub fn threads_for(e: &Ensemble) -> usize {
        if e.len() >= PARALLEL_MIN {
            Self::machine_threads()
        } else {
            1
        }
    }

    /// Like `new`, on `threads` threads (the bench compares one with all; the bits are the same).
    pub fn with_threads(e: Ensemble, threads: usize) -> Result<Self, EngineError> {
        Self::with_workers(e, Workers::new(threads.max(1)))
    }

    /// On the threads of `workers` (shared with other engines: scene_major.rs).
    fn with_workers(e: Ensemble, workers: Workers) -> Result<Self, EngineError> {
        let st = e.initial_state();
        let mut eng = Self::with_state(e, st, workers);
        eng.pred.at_rest_of(&eng.st);
        let workers = eng.workers.clone();
        workers.install(|| eng.evaluate())?;
        let impulses = eng.e.gravity_impulses();
        for i in 0..eng.e.len() {
            let grav = applied(eng.held_apart, &eng.grav, &eng.grav_applied);
            integrate::take_forces(&eng.e, &mut eng.st, &eng.sums[i], grav, impulses, i);
        }
        if let Some(i) = eng.sums.iter().position(|c| c.overflow > 0) {
            return Err(eng.overflow_error(i));
        }
        eng.st.slots.fill(Slot::EMPTY);
        eng.slot_len.fill(0);
        Ok(eng)
    }

    fn with_state(e: Ensemble, st: EngineState, workers: Workers) -> Self {
        let n = e.len();
        let slot_len = slots_in_use(&e, &st.slots);
        let blocks: Vec<usize> = (0..e.scenes.len())
            .flat_map(|k| e.scene_range(k).step_by(gravity::LANES))
            .collect();
        CpuEngine {
            columns: gravity::Columns::default(),
            grav_blocks: vec![([DVec3::ZERO; gravity::LANES], [0.0; gravity::LANES]); blocks.len()],
            measured: vec![Measured::default(); e.scenes.len()],
            trees: vec![Default::default(); e.scenes.len()],
            tree_field: vec![Vec::new(); e.scenes.len()],
            leaf_out: Vec::new(),
            budget: (0..e.scenes.len())
                .map(|k| BudgetConstants::of(&e, k))
                .collect(),
            refresh: vec![true; e.scenes.len()],
            blocks,
            grid: Grid::new(&e),
            lists: NeighbourLists::new(&e),
            pred: Predicted::new(n),
            grav: vec![DVec3::ZERO; n],
            grav_prev: vec![DVec3::ZERO; if e.uses_linear_hold() { n } else { 0 }],
            grav_applied: vec![DVec3::ZERO; if e.applies_held_apart() { n } else { 0 }],
            held_apart: e.applies_held_apart(),
            near: vec![None; e.scenes.len()],
            near_now: vec![DVec3::ZERO; if e.uses_near_field() { n } else { 0 }],
            near_scratch: NearScratch::default(),
            new_slots: st.slots.clone(),
            new_len: slot_len.clone(),
            slot_len,
            half: Vec::new(),
            half_partner: Vec::new(),
            half_friction: Vec::new(),
            half_counts: vec![HalfCount::default(); n],
            links: LowerLinks::new(&e),
            sums: vec![ParticleContacts::default(); n],
            next_pos: vec![DVec3::ZERO; n],
            workers,
            split_steps: 0,
            stepped: false,
            e,
            st,
        }
    }

    /// Steps whose contact passes ran split over the threads.
    pub fn split_contact_steps(&self) -> u64 {
        self.split_steps
    }

    /// The grid as last binned (for the GPU-versus-CPU integer tests).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Forces at the current positions with the predicted velocities: gravity, contacts,
    /// then accelerations. Histories, dissipation and peaks are updated.
    fn evaluate(&mut self) -> Result<(), EngineError> {
        let step = self.st.step;
        let impulses = self.e.gravity_impulses();
        if !impulses || self.e.is_gravity_step(step) {
            // Scenes with a budget keep the flags the drift set; the others evaluate.
            for k in 0..self.e.scenes.len() {
                if self.budget[k].is_none() {
                    self.refresh[k] = true;
                }
            }
            self.compute_gravity();
        }
        self.applied_gravity();
        let e = &self.e;
        let pos = &self.st.pos;
        self.lists.mark_stale(e, pos);
        if (0..e.scenes.len()).any(|k| self.lists.needs_grid(e, k)) {
            grid::bin(e, pos, &mut self.grid);
            self.lists
                .rebuild(e, step, pos, &self.grid, &self.workers)?;
        }

        let inputs = ContactInputs {
            e,
            step,
            pos,
            vel_pred: &self.pred.vel_pred,
            spin_pred: &self.pred.spin_pred,
            spin_half: &self.pred.spin_half,
            lists: &self.lists,
            old_slots: &self.st.slots,
            old_len: &self.slot_len,
        };
        // Last step's contacts (each counted from both sides) stand for this step's.
        let contacts = self.slot_len.iter().map(|&n| n as usize).sum::<usize>() / 2;
        let parallel = self.lists.candidates() + CONTACT_COST * contacts >= PARALLEL_WORK;
        self.split_steps += u64::from(parallel && self.workers.threads() > 1);
        let candidates = self.lists.candidates();
        self.half.resize(candidates, HalfContact::default());
        if (0..e.scenes.len()).any(|k| e.pair[k].is_some() && !e.frictionless(k)) {
            self.half_friction
                .resize(candidates, HalfFriction::default());
        }
        self.half_partner.resize(candidates, 0);
        let pairs = self.workers.for_ragged_split(
            parallel,
            (
                (&mut self.half[..], &mut self.half_partner[..]),
                &mut self.half_friction[..],
            ),
            |p| self.lists.pair_start(p),
            &mut self.half_counts,
            |first, half, counts| pair_pass(&inputs, first, half, counts),
        );
        let (counts, links) = (&self.half_counts, &mut self.links);
        link_lower(
            &inputs,
            &self.half_partner,
            counts,
            links,
            &self.workers,
            parallel,
        );
        let pairs_done = Evaluated {
            half: &self.half,
            friction: &self.half_friction,
            counts: &self.half_counts,
            links: &self.links,
        };
        let stale_len = &self.new_len;
        let gathered = self.workers.for_ragged_blocks(
            parallel,
            &mut self.new_slots,
            |i| e.slot_start[i],
            &mut self.sums,
            |first, slots, out| gather_pass(&inputs, &pairs_done, stale_len, first, slots, out),
        );
        for (len, c) in self.new_len.iter_mut().zip(&self.sums) {
            *len = c.slots_used;
        }
        std::mem::swap(&mut self.st.slots, &mut self.new_slots);
        std::mem::swap(&mut self.slot_len, &mut self.new_len);
        // The lowest particle's error, the first pass's where both passes failed at one.
        match (pairs, gathered) {
            (Some(a), Some(b)) => Err(if b.0 < a.0 { b.1 } else { a.1 }),
            (a, b) => a.or(b).map_or(Ok(()), |(_, err)| Err(err)),
        }
    }

    /// The error for particle i's contacts beyond the slot count.
    fn overflow_error(&self, i: usize) -> EngineError {
        let (k, local) = self.e.locate(i);
        EngineError::SlotOverflow {
            scene: self.e.scenes[k].name.clone(),
            step: self.st.step,
            particle: local,
            species: self.e.species_name(i),
            contacts: self.e.slot_count(i) + self.sums[i].overflow,
            slots: self.e.slot_count(i),
        }
    }

    /// Gravitational accelerations at the current positions into `grav`, for the scenes whose
    /// `refresh` flag is set (clearing it); scenes with a budget also take their tidal
    /// coefficients, where the evaluation saw each particle, and their next displacement limit.
    fn compute_gravity(&mut self) {
        let scenes = &self.e.scenes;
        if !(0..scenes.len()).any(|k| self.refresh[k] && scenes[k].gravity.is_some()) {
            return;
        }
        let e = &self.e;
        self.columns.fill(e, &self.st.pos);
        let pos = &self.st.pos;
        let bodies = |k: usize| crate::engine::tree::Bodies::of_scene(e, pos, k);
        let mut built = Vec::new();
        for (k, scene) in scenes.iter().enumerate() {
            let on = self.refresh[k] && scene.gravity.is_some();
            if let (true, GravityMethod::Tree(t)) = (on, scene.gravity_method) {
                let tree = &mut self.trees[k];
                // A scene that keeps its cells builds them only at every REBUILD_EVERY-th
                // evaluation (counted before this one), and otherwise refits them.
                let keeps = scene.keeps_tree_cells();
                let evaluations = self.st.gravity_budget.get(k).map_or(0, |b| b.evaluations);
                if keeps && tree.is_built() && !crate::engine::tree::rebuilds_at(evaluations) {
                    tree.refit(&bodies(k));
                } else {
                    tree.build(&bodies(k));
                    if keeps {
                        built.push(k);
                    }
                }
                // One walk per pack of leaves, the packs over the threads; then each particle's
                // result to its place.
                let packs = tree.packs();
                self.leaf_out
                    .resize_with(packs.max(self.leaf_out.len()), Vec::new);
                let mut none = vec![(); packs];
                let tree = &self.trees[k];
                let walked = self.workers.for_each(
                    true,
                    &mut self.leaf_out[..packs],
                    1,
                    &mut none,
                    |pack, out, _| {
                        tree.pack_field(&bodies(k), pack, &t, &mut out[0]);
                        Ok(())
                    },
                );
                debug_assert!(walked.is_ok(), "tree walks cannot fail");
                let field = &mut self.tree_field[k];
                field.resize(e.scene_range(k).len(), (DVec3::ZERO, 0.0));
                for out in &self.leaf_out[..packs] {
                    for &(i, a, tidal) in out {
                        field[i as usize] = (a, tidal);
                    }
                }
            }
        }
        for k in built {
            let r = e.scene_range(k);
            self.st.tree_origin[r.clone()].copy_from_slice(&self.st.pos[r]);
        }
        // Per scene with a near field, its old list's sum here (part of what was applied).
        for k in 0..scenes.len() {
            if self.refresh[k] {
                self.sum_near(k);
            }
        }
        let scenes = &self.e.scenes;
        let e = &self.e;
        // Per scene that extrapolates, the slope's weight now (the applied gravity the fresh
        // one is measured against).
        let weights: Vec<Option<f64>> = (0..scenes.len())
            .map(|k| {
                let c = self.budget[k].as_ref()?;
                self.st.gravity_budget[k].slope_weight(c, self.st.step)
            })
            .collect();
        let cols = &self.columns;
        let starts = &self.blocks;
        let (refresh, budget, tree_field) = (&self.refresh, &self.budget, &self.tree_field);
        let mut none = vec![(); self.grav_blocks.len()];
        let summed =
            self.workers
                .for_each(true, &mut self.grav_blocks, 1, &mut none, |b, out, _| {
                    let k = e.scene_of[starts[b]] as usize;
                    if !refresh[k] {
                        return Ok(());
                    }
                    out[0] = match (scenes[k].gravity_method, scenes[k].gravity) {
                        (GravityMethod::Tree(_), Some(g)) => {
                            let start = e.scene_range(k).start;
                            gravity::tree_block(&tree_field[k], g, start, starts[b])
                        }
                        _ => gravity::acceleration_block(e, cols, starts[b], budget[k].is_some()),
                    };
                    Ok(())
                });
        debug_assert!(summed.is_ok(), "gravity blocks cannot fail");
        for (b, &i0) in self.blocks.iter().enumerate() {
            let k = e.scene_of[i0] as usize;
            if !self.refresh[k] {
                continue;
            }
            let end = e.scene_range(k).end;
            for l in 0..gravity::LANES.min(end - i0) {
                let i = i0 + l;
                let (new, tidal) = (self.grav_blocks[b].0[l], self.grav_blocks[b].1[l]);
                if let Some(c) = &self.budget[k] {
                    // How far the applied acceleration had drifted, and the particle with it
                    // (maxima: the order of particles does not matter).
                    let held = match weights[k] {
                        Some(w) => extrapolated(self.grav[i], self.grav_prev[i], w),
                        None => self.grav[i],
                    };
                    let applied = match self.near[k] {
                        Some(_) => held + self.near_now[i],
                        None => held,
                    };
                    let (da, dx) = (new - applied, self.st.pos[i] - self.st.gravity_origin[i]);
                    let m = &mut self.measured[k];
                    m.c_max = m.c_max.max(tidal);
                    m.e2_max = m.e2_max.max(da.x * da.x + da.y * da.y + da.z * da.z);
                    m.d2_max = m.d2_max.max(dx.x * dx.x + dx.y * dx.y + dx.z * dx.z);
                    if c.linear {
                        self.grav_prev[i] = self.grav[i];
                    }
                }
                self.grav[i] = new;
            }
        }
        for k in 0..e.scenes.len() {
            if let (true, Some(c)) = (self.refresh[k], self.budget[k]) {
                let near = self.e.near_reach(k);
                if let Some(reach) = near {
                    self.relist_near(k, reach);
                }
                self.gravity_budget(k, &c);
                if near.is_some() {
                    // Hold the far field alone.
                    for i in self.e.scene_range(k) {
                        self.grav[i] -= self.near_now[i];
                    }
                }
            }
            self.refresh[k] = false;
        }
    }

    /// Scene k's near sum at the current positions over its list (zero before the first
    /// list), into `near_now`.
    fn sum_near(&mut self, k: usize) {
        let Some(g) = self.e.scenes[k].gravity else {
            return;
        };
        match &self.near[k] {
            Some(list) => list.accelerations(
                &self.st.pos,
                g,
                &mut self.near_now,
                &mut self.near_scratch,
                &self.workers,
            ),
            None if self.e.near_reach(k).is_some() => {
                self.near_now[self.e.scene_range(k)].fill(DVec3::ZERO)
            }
            None => {}
        }
    }

    /// At scene k's evaluation: list its near pairs here and sum them here.
    fn relist_near(&mut self, k: usize, reach: f64) {
        let g = self.e.scenes[k].gravity.unwrap_or(0.0);
        let list = NearList::build(&self.e, &self.st.pos, k, reach, &self.workers);
        let (pos, scratch) = (&self.st.pos, &mut self.near_scratch);
        list.accelerations(pos, g, &mut self.near_now, scratch, &self.workers);
        self.near[k] = Some(list);
    }

    /// After scene k's evaluation: remember where it saw each particle and set how far they may
    /// move before the next (the twin of `budget` in shaders/gravity.wgsl).
    fn gravity_budget(&mut self, k: usize, c: &BudgetConstants) {
        let r = self.e.scene_range(k);
        let mut m = std::mem::take(&mut self.measured[k]);
        for i in r.clone() {
            let g = self.grav[i];
            m.a2 += g.x * g.x + g.y * g.y + g.z * g.z;
            if c.linear {
                self.st.gravity_origin_prev[i] = self.st.gravity_origin[i];
            }
            self.st.gravity_origin[i] = self.st.pos[i];
        }
        let b = &mut self.st.gravity_budget[k];
        *b = c.after_evaluation(b, &m, r.len(), self.st.step);
    }

    /// The kept tree cells of `state` built again where they were built (their evaluation
    /// counted as the first, so the build runs): the scenes that keep them evaluate at
    /// `tree_origin`; the held gravity taken next refits those cells. The GPU's twin is
    /// GpuEngine::rebuild_kept_cells.
    fn rebuild_kept_cells(&mut self, state: &crate::engine::EngineState) {
        (self.st.pos, self.st.gravity_budget) = state.kept_cells_pass(&self.e);
        self.refresh = self.e.scenes.iter().map(|s| s.keeps_tree_cells()).collect();
        self.compute_gravity();
    }

    /// Where some scene applies other gravity than it evaluated: the gravity each particle
    /// gets at this step, extrapolated (the twin of `held_gravity` in
    /// shaders/held_gravity.wgsl) or the held far field with the near sum here.
    fn applied_gravity(&mut self) {
        if !self.held_apart {
            return;
        }
        for k in 0..self.e.scenes.len() {
            if self.near[k].is_some() {
                self.sum_near(k);
            }
            let r = self.e.scene_range(k);
            let w = self.budget[k]
                .as_ref()
                .and_then(|c| self.st.gravity_budget[k].slope_weight(c, self.st.step));
            let (out, a1) = (&mut self.grav_applied[r.clone()], &self.grav[r.clone()]);
            let near = self.near[k].as_ref().map(|_| &self.near_now[r.clone()]);
            // A near field holds its far part constant (the scene refuses a linear hold).
            match (w, near) {
                (Some(w), _) => {
                    for ((o, &a1), &a0) in out.iter_mut().zip(a1).zip(&self.grav_prev[r]) {
                        *o = extrapolated(a1, a0, w);
                    }
                }
                (None, Some(near)) => {
                    for ((o, &a1), &an) in out.iter_mut().zip(a1).zip(near) {
                        *o = a1 + an;
                    }
                }
                (None, None) => out.copy_from_slice(a1),
            }
        }
    }

    /// After a drift to the positions of `step`: flag each scene with a budget that some
    /// particle has left, or whose longest interval is up (the twin of kick_drift's check).
    fn flag_gravity_refresh(&mut self) {
        let step = self.st.step;
        for k in 0..self.e.scenes.len() {
            let Some(c) = &self.budget[k] else { continue };
            let b = &self.st.gravity_budget[k];
            self.refresh[k] = self.e.scene_range(k).any(|i| {
                let d = self.st.pos[i] - self.st.gravity_origin[i];
                b.due(c, step, d.x * d.x + d.y * d.y + d.z * d.z)
            });
        }
    }

    /// The slots of the frictionless scenes, which the steps do not keep: their contacts at
    /// the current positions (where the last step found them) in partner order, each with the
    /// history the pair law gives a frictionless contact (its normal alone), as the GPU engine
    /// stores them.
    fn write_frictionless_slots(&mut self) {
        let e = &self.e;
        let frictionless: Vec<bool> = (0..e.scenes.len()).map(|k| e.frictionless(k)).collect();
        let mut written = vec![0usize; e.len()];
        for k in (0..e.scenes.len()).filter(|&k| frictionless[k]) {
            let r = e.scene_range(k);
            self.st.slots[e.slot_start[r.start]..e.slot_start[r.end]].fill(Slot::EMPTY);
        }
        let pos = &self.st.pos;
        // Pairs in (p, n) order: each particle meets its lower partners first, in order.
        for pair in self.lists.pairs_of(0, e.len()) {
            let (p, n) = (pair.p as usize, pair.n as usize);
            if !frictionless[e.scene_of[p] as usize] {
                continue;
            }
            let rho = pos[n] - pos[p];
            let d2 = rho.length_squared();
            if d2 >= pair.reach2 || d2 == 0.0 {
                continue;
            }
            let history = crate::physics::pair::History {
                n_old: rho / rho.length(),
                ..Default::default()
            };
            for (i, j) in [(p, n), (n, p)] {
                if written[i] < e.slot_count(i) {
                    self.st.slots[e.slot_start[i] + written[i]] = Slot {
                        partner: j as u32,
                        history,
                    };
                }
                written[i] += 1;
            }
        }
    }

    /// `steps` steps.
    fn advance_steps(&mut self, steps: u64) -> Result<(), EngineError> {
        self.stepped |= steps > 0;
        let impulses = self.e.gravity_impulses();
        // Whether the coming step's kick_drift was done by the last step's end.
        let mut drifted = false;
        for s in 0..steps {
            if !drifted {
                // r-RESPA: a gravity half-impulse opens and closes each block of
                // gravity_interval steps, so velocities are synchronous at block ends (where the
                // driver stops).
                if impulses && self.e.is_gravity_step(self.st.step) {
                    integrate::gravity_impulse(&self.e, &mut self.st, &self.grav);
                }
                integrate::kick_drift(&self.e, &mut self.st, &mut self.pred);
            }
            self.st.step += 1;
            self.flag_gravity_refresh();
            let forces = self.evaluate();
            let closing = impulses && self.e.is_gravity_step(self.st.step);
            // The next step's kick_drift joins this step's end unless this is the call's last
            // step (the state must stop between steps), the forces failed, or an opening
            // impulse comes between them.
            drifted = s + 1 < steps && forces.is_ok() && !closing;
            let (overflow, non_finite) = integrate::finish_step(
                &self.e,
                &mut self.st,
                &mut self.pred,
                &self.sums,
                applied(self.held_apart, &self.grav, &self.grav_applied),
                closing,
                drifted.then_some(&mut self.next_pos[..]),
                &self.workers,
            );
            forces?;
            if let Some(i) = overflow {
                return Err(self.overflow_error(i));
            }
            if let Some(i) = non_finite {
                return Err(self.non_finite_error(i));
            }
            if drifted {
                std::mem::swap(&mut self.st.pos, &mut self.next_pos);
            }
        }
        Ok(())
    }

    fn non_finite_error(&self, i: usize) -> EngineError {
        let (k, local) = self.e.locate(i);
        EngineError::NonFinite {
            scene: self.e.scenes[k].name.clone(),
            step: self.st.step,
            particle: local,
        }
    }
}

impl Engine for CpuEngine {
    fn label(&self) -> String {
        format!("cpu (f64 reference, {} threads)", self.workers.threads())
    }
    fn ensemble(&self) -> &Ensemble {
        &self.e
    }
    fn step_count(&self) -> u64 {
        self.st.step
    }
    fn advance(&mut self, steps: u64) -> Result<(), EngineError> {
        // With gravity every step has a long parallel region: run the whole loop on a worker,
        // so that regions are joins inside the pool. Without, most steps are one thread's work
        // (the measured contact floor is faster so), and the rare parallel region is handed
        // over from this thread.
        if self.e.scenes.iter().any(|s| s.gravity.is_some()) {
            let workers = self.workers.clone();
            workers.install(|| self.advance_steps(steps))
        } else {
            self.advance_steps(steps)
        }
    }
    fn state(&mut self) -> Result<EngineState, EngineError> {
        if self.stepped && (0..self.e.scenes.len()).any(|k| self.e.frictionless(k)) {
            self.write_frictionless_slots();
            self.stepped = false;
        }
        Ok(self.st.clone())
    }
    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError> {
        state.check_shape(&self.e)?;
        self.e.check_block_boundary(state.step)?;
        let mut fresh = Self::with_state(self.e.clone(), state.clone(), self.workers.clone());
        let workers = self.workers.clone();
        workers.install(|| {
            if fresh.e.gravity_impulses() {
                // Gravity at a block boundary is a function of the positions alone.
                fresh.compute_gravity();
            }
            if fresh.e.uses_gravity_budget() {
                if fresh.e.uses_kept_tree_cells() {
                    fresh.rebuild_kept_cells(state);
                }
                // Held gravity is a function of where the last evaluation saw the particles:
                // take it there again, then restore the state's own positions and budget.
                fresh.refresh = fresh.budget.iter().map(Option::is_some).collect();
                if fresh.e.uses_linear_hold() {
                    // The evaluation before, which the slope starts from (the next one moves
                    // it to grav_prev).
                    fresh.st.pos.clone_from(&state.gravity_origin_prev);
                    fresh.compute_gravity();
                    fresh.refresh = fresh.budget.iter().map(Option::is_some).collect();
                }
                fresh.st.pos.clone_from(&state.gravity_origin);
                fresh.compute_gravity();
                fresh.st = state.clone();
            }
        });
        *self = fresh;
        Ok(())
    }
    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError> {
        copy_free(&mut self.st.vel, vel, &self.e.inv_mass);
        // The measured error rate belongs to the motion before: back to the rigorous floor.
        for b in &mut self.st.gravity_budget {
            b.limit2 = b.floor2;
            b.void_slope();
        }
        Ok(())
    }
    fn set_spins(&mut self, spin: &[DVec3]) -> Result<(), EngineError> {
        copy_free(&mut self.st.spin, spin, &self.e.inv_mass);
        Ok(())
    }
    fn motion(&mut self) -> Result<super::Motion, EngineError> {
        Ok(super::Motion {
            vel: self.st.vel.clone(),
            spin: self.st.spin.clone(),
            acc: self.st.acc.clone(),
            spin_acc: self.st.spin_acc.clone(),
        })
    }
    fn stop_scenes(&mut self, scenes: &[usize]) -> Result<(), EngineError> {
        for &k in scenes {
            let r = self.e.scene_range(k);
            self.st.vel[r.clone()].fill(DVec3::ZERO);
            self.st.spin[r].fill(DVec3::ZERO);
            // The slope belongs to the motion before the quench.
            if let Some(b) = self.st.gravity_budget.get_mut(k) {
                b.void_slope();
            }
        }
        Ok(())
    }
    fn reset_peaks(&mut self) -> Result<(), EngineError> {
        self.st.peak_overlap.fill(0.0);
        Ok(())
    }
    fn list_rebuilds(&self) -> Option<u64> {
        Some(self.lists.rebuilds)
    }
}

/// The gravity a step applies: `grav_applied` where some scene applies other gravity than it
/// evaluated (`held_apart`), else the evaluations themselves.
fn applied<'a>(held_apart: bool, grav: &'a [DVec3], grav_applied: &'a [DVec3]) -> &'a [DVec3] {
    if held_apart {
        grav_applied
    } else {
        grav
    }
}

/// The extrapolated gravity a1 + (a1 - a0) w (the same operations as the GPU's).
fn extrapolated(a1: DVec3, a0: DVec3, w: f64) -> DVec3 {
    a1 + (a1 - a0) * w
}

/// Copy per-particle vectors (velocities, spins) into `to`, leaving fixed particles as they are.
fn copy_free(to: &mut [DVec3], from: &[DVec3], inv_mass: &[f64]) {
    for ((t, f), &inv) in to.iter_mut().zip(from).zip(inv_mass) {
        if inv > 0.0 {
            *t = *f;
        }
    }
}
