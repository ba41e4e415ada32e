//! The f64 CPU reference engine: plain, readable, deterministic. One module per GPU kernel with
//! the same name and loop shape. Threads split particles into fixed contiguous blocks and every
//! per-particle sum runs in a fixed order, so results are bit-identical for any thread count.

pub mod contacts;
pub mod gravity;
pub mod grid;
pub mod integrate;
pub mod neighbours;

use super::gravity_budget::{BudgetConstants, Measured};
use super::{Engine, EngineError, EngineState, Ensemble, Slot};
use contacts::{particle_contacts, ContactInputs, ParticleContacts};
use glam::DVec3;
use grid::Grid;
use integrate::Predicted;
use neighbours::NeighbourLists;

/// Below this many particles threads cost more than they save.
const PARALLEL_MIN: usize = 256;

pub struct CpuEngine {
    e: Ensemble,
    st: EngineState,
    grid: Grid,
    lists: NeighbourLists,
    pred: Predicted,
    grav: Vec<DVec3>,
    /// Gravity works on blocks of LANES particles within one scene; `blocks` holds their starts.
    columns: gravity::Columns,
    blocks: Vec<usize>,
    grav_blocks: Vec<([DVec3; gravity::LANES], [f64; gravity::LANES])>,
    /// Per scene, what its evaluation in progress measures for the budget.
    measured: Vec<Measured>,
    /// Per scene: the budget's constants (None: the exact sum on the fixed schedule) and
    /// whether gravity is evaluated at the coming force evaluation.
    budget: Vec<Option<BudgetConstants>>,
    refresh: Vec<bool>,
    new_slots: Vec<Slot>,
    sums: Vec<Result<ParticleContacts, EngineError>>,
    threads: usize,
}

impl CpuEngine {
    /// Build the engine and evaluate the initial forces (a dry run: histories are not kept).
    pub fn new(e: Ensemble) -> Result<Self, EngineError> {
        let st = e.initial_state();
        let mut eng = Self::with_state(e, st);
        eng.pred.at_rest_of(&eng.st);
        eng.evaluate()?;
        eng.st.slots.fill(Slot::EMPTY);
        Ok(eng)
    }

    fn with_state(e: Ensemble, st: EngineState) -> Self {
        let n = e.len();
        let threads = std::thread::available_parallelism()
            .map(|t| t.get())
            .unwrap_or(1)
            .min(16);
        let blocks: Vec<usize> = (0..e.scenes.len())
            .flat_map(|k| e.scene_range(k).step_by(gravity::LANES))
            .collect();
        CpuEngine {
            columns: gravity::Columns::default(),
            grav_blocks: vec![([DVec3::ZERO; gravity::LANES], [0.0; gravity::LANES]); blocks.len()],
            measured: vec![Measured::default(); e.scenes.len()],
            budget: (0..e.scenes.len())
                .map(|k| BudgetConstants::of(&e, k))
                .collect(),
            refresh: vec![true; e.scenes.len()],
            blocks,
            grid: Grid::new(&e),
            lists: NeighbourLists::new(&e),
            pred: Predicted::new(n),
            grav: vec![DVec3::ZERO; n],
            new_slots: st.slots.clone(),
            sums: Vec::new(),
            threads: if n >= PARALLEL_MIN { threads } else { 1 },
            e,
            st,
        }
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
        let e = &self.e;
        let pos = &self.st.pos;
        self.lists.mark_stale(e, pos);
        // The grid is binned every step unless every scene with contacts searches valid lists.
        let all_listed =
            (0..e.scenes.len()).all(|k| self.lists.searches_lists(e, k) || e.pair[k].is_none());
        if !all_listed {
            grid::bin(e, pos, &mut self.grid);
            self.lists.rebuild(e, step, pos, &self.grid)?;
        }

        let inputs = ContactInputs {
            e,
            step,
            pos,
            vel_pred: &self.pred.vel_pred,
            spin_pred: &self.pred.spin_pred,
            spin_half: &self.pred.spin_half,
            grid: &self.grid,
            lists: &self.lists,
            old_slots: &self.st.slots,
        };
        let ms = e.max_slots;
        let mut sums: Vec<Result<ParticleContacts, EngineError>> = std::mem::take(&mut self.sums);
        sums.clear();
        sums.resize_with(e.len(), || Ok(ParticleContacts::default()));
        par_pairs(
            self.threads,
            &mut self.new_slots,
            ms,
            &mut sums,
            |i, slots, out| {
                *out = particle_contacts(&inputs, i, slots);
            },
        );

        let mut first_error = None;
        for (i, r) in sums.iter().enumerate() {
            match r {
                Ok(c) => {
                    let free = e.inv_mass[i] > 0.0;
                    let ext = e.scenes[e.scene_of[i] as usize].external_acceleration;
                    // With gravity impulses, acc holds the fast forces only; gravity is kicked
                    // separately every gravity_interval steps.
                    self.st.acc[i] = if free && impulses {
                        c.force * e.inv_mass[i] + ext
                    } else if free {
                        c.force * e.inv_mass[i] + self.grav[i] + ext
                    } else {
                        DVec3::ZERO
                    };
                    self.st.spin_acc[i] = c.torque * e.inv_inertia[i];
                    self.st.peak_overlap[i] = self.st.peak_overlap[i].max(c.peak_overlap);
                    if c.overflow > 0 {
                        self.st.overflow[i] += 1;
                        if first_error.is_none() {
                            let (k, local) = e.locate(i);
                            first_error = Some(EngineError::SlotOverflow {
                                scene: e.scenes[k].name.clone(),
                                step,
                                particle: local,
                                contacts: ms + c.overflow,
                                slots: ms,
                            });
                        }
                    }
                }
                Err(err) => {
                    first_error.get_or_insert_with(|| err.clone());
                }
            }
        }
        self.sums = sums;
        std::mem::swap(&mut self.st.slots, &mut self.new_slots);
        first_error.map_or(Ok(()), Err)
    }

    /// Gravitational accelerations at the current positions into `grav`, for the scenes whose
    /// `refresh` flag is set (clearing it); scenes with a budget also take their tidal
    /// coefficients, where the evaluation saw each particle, and their next displacement limit.
    fn compute_gravity(&mut self) {
        if !self.refresh.iter().any(|&r| r) {
            return;
        }
        let e = &self.e;
        self.columns.fill(e, &self.st.pos);
        let cols = &self.columns;
        let starts = &self.blocks;
        let (refresh, budget) = (&self.refresh, &self.budget);
        par_items(self.threads, &mut self.grav_blocks, 1, |b, out| {
            let k = e.scene_of[starts[b]] as usize;
            if refresh[k] {
                out[0] = if budget[k].is_some() {
                    gravity::acceleration_block::<true>(e, cols, starts[b])
                } else {
                    gravity::acceleration_block::<false>(e, cols, starts[b])
                };
            }
        });
        for (b, &i0) in self.blocks.iter().enumerate() {
            let k = e.scene_of[i0] as usize;
            if !self.refresh[k] {
                continue;
            }
            let end = e.scene_range(k).end;
            for l in 0..gravity::LANES.min(end - i0) {
                let i = i0 + l;
                let (new, tidal) = (self.grav_blocks[b].0[l], self.grav_blocks[b].1[l]);
                if self.budget[k].is_some() {
                    // How far the held acceleration had drifted, and the particle with it
                    // (maxima: the order of particles does not matter).
                    let (da, dx) = (
                        new - self.grav[i],
                        self.st.pos[i] - self.st.gravity_origin[i],
                    );
                    let m = &mut self.measured[k];
                    m.c_max = m.c_max.max(tidal);
                    m.e2_max = m.e2_max.max(da.x * da.x + da.y * da.y + da.z * da.z);
                    m.d2_max = m.d2_max.max(dx.x * dx.x + dx.y * dx.y + dx.z * dx.z);
                }
                self.grav[i] = new;
            }
        }
        for k in 0..e.scenes.len() {
            if let (true, Some(c)) = (self.refresh[k], self.budget[k]) {
                self.gravity_budget(k, &c);
            }
            self.refresh[k] = false;
        }
    }

    /// After scene k's evaluation: remember where it saw each particle and set how far they may
    /// move before the next (the twin of `budget` in shaders/gravity.wgsl).
    fn gravity_budget(&mut self, k: usize, c: &BudgetConstants) {
        let r = self.e.scene_range(k);
        let mut m = std::mem::take(&mut self.measured[k]);
        for i in r.clone() {
            let g = self.grav[i];
            m.a2 += g.x * g.x + g.y * g.y + g.z * g.z;
            self.st.gravity_origin[i] = self.st.pos[i];
        }
        let b = &mut self.st.gravity_budget[k];
        *b = c.after_evaluation(b, &m, r.len(), self.st.step);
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

    fn check_finite(&self) -> Result<(), EngineError> {
        let bad = (0..self.e.len()).find(|&i| {
            !(self.st.pos[i].is_finite()
                && self.st.vel[i].is_finite()
                && self.st.spin[i].is_finite())
        });
        match bad {
            None => Ok(()),
            Some(i) => {
                let (k, local) = self.e.locate(i);
                Err(EngineError::NonFinite {
                    scene: self.e.scenes[k].name.clone(),
                    step: self.st.step,
                    particle: local,
                })
            }
        }
    }
}

/// Run `f(i, a_i)` over items split into contiguous per-thread blocks; `a` holds `per` entries
/// per item.
fn par_items<A: Send>(threads: usize, a: &mut [A], per: usize, f: impl Fn(usize, &mut [A]) + Sync) {
    let mut none: Vec<()> = vec![(); a.len() / per];
    par_pairs(threads, a, per, &mut none, |i, ai, _| f(i, ai));
}

/// Like `par_items`, with one result slot per item as well.
fn par_pairs<A: Send, R: Send>(
    threads: usize,
    a: &mut [A],
    per: usize,
    r: &mut [R],
    f: impl Fn(usize, &mut [A], &mut R) + Sync,
) {
    let n = r.len();
    if threads <= 1 || n < 2 {
        for (i, (ai, ri)) in a.chunks_mut(per).zip(r.iter_mut()).enumerate() {
            f(i, ai, ri);
        }
        return;
    }
    let block = n.div_ceil(threads);
    std::thread::scope(|s| {
        for (b, (ab, rb)) in a
            .chunks_mut(block * per)
            .zip(r.chunks_mut(block))
            .enumerate()
        {
            let f = &f;
            s.spawn(move || {
                for (k, (ai, ri)) in ab.chunks_mut(per).zip(rb.iter_mut()).enumerate() {
                    f(b * block + k, ai, ri);
                }
            });
        }
    });
}

impl Engine for CpuEngine {
    fn label(&self) -> String {
        format!("cpu (f64 reference, {} threads)", self.threads)
    }
    fn ensemble(&self) -> &Ensemble {
        &self.e
    }
    fn step_count(&self) -> u64 {
        self.st.step
    }
    fn advance(&mut self, steps: u64) -> Result<(), EngineError> {
        let impulses = self.e.gravity_impulses();
        for _ in 0..steps {
            // r-RESPA: a gravity half-impulse opens and closes each block of gravity_interval
            // steps, so velocities are synchronous at block ends (where the driver stops).
            if impulses && self.e.is_gravity_step(self.st.step) {
                integrate::gravity_impulse(&self.e, &mut self.st, &self.grav);
            }
            integrate::kick_drift(&self.e, &mut self.st, &mut self.pred);
            self.st.step += 1;
            self.flag_gravity_refresh();
            let forces = self.evaluate();
            integrate::kick(&self.e, &mut self.st, &self.pred);
            integrate::charge_dissipation(&self.e, &mut self.st, &self.sums);
            if impulses && self.e.is_gravity_step(self.st.step) {
                integrate::gravity_impulse(&self.e, &mut self.st, &self.grav);
            }
            forces?;
            self.check_finite()?;
        }
        Ok(())
    }
    fn state(&mut self) -> Result<EngineState, EngineError> {
        Ok(self.st.clone())
    }
    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError> {
        state.check_shape(&self.e)?;
        self.e.check_block_boundary(state.step)?;
        let mut fresh = Self::with_state(self.e.clone(), state.clone());
        if fresh.e.gravity_impulses() {
            // Gravity at a block boundary is a function of the positions alone.
            fresh.compute_gravity();
        }
        if fresh.e.uses_gravity_budget() {
            // Held gravity is a function of where the last evaluation saw the particles: take
            // it there again, then restore the state's own positions and budget.
            fresh.refresh = fresh.budget.iter().map(Option::is_some).collect();
            fresh.st.pos.clone_from(&state.gravity_origin);
            fresh.compute_gravity();
            fresh.st = state.clone();
        }
        *self = fresh;
        Ok(())
    }
    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError> {
        for (i, v) in vel.iter().enumerate() {
            if self.e.inv_mass[i] > 0.0 {
                self.st.vel[i] = *v;
            }
        }
        // The measured error rate belongs to the motion before: back to the rigorous floor.
        for b in &mut self.st.gravity_budget {
            b.limit2 = b.floor2;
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
