//! The f64 CPU reference engine: plain, readable, deterministic. One module per GPU kernel with
//! the same name and loop shape. Threads split particles into fixed contiguous blocks and every
//! per-particle sum runs in a fixed order, so results are bit-identical for any thread count.

pub mod contacts;
pub mod gravity;
pub mod grid;
pub mod integrate;
pub mod neighbours;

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
    grav_blocks: Vec<[DVec3; gravity::LANES]>,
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
            grav_blocks: vec![[DVec3::ZERO; gravity::LANES]; blocks.len()],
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

    /// Gravitational accelerations at the current positions into `grav`.
    fn compute_gravity(&mut self) {
        let e = &self.e;
        self.columns.fill(e, &self.st.pos);
        let cols = &self.columns;
        let starts = &self.blocks;
        par_items(self.threads, &mut self.grav_blocks, 1, |b, out| {
            out[0] = gravity::acceleration_block(e, cols, starts[b])
        });
        for (b, &i0) in self.blocks.iter().enumerate() {
            let end = e.scene_range(e.scene_of[i0] as usize).end;
            for l in 0..gravity::LANES.min(end - i0) {
                self.grav[i0 + l] = self.grav_blocks[b][l];
            }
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

/// With gravity impulses a state can only be taken up between two of them.
pub(crate) fn check_block_boundary(e: &Ensemble, step: u64) -> Result<(), EngineError> {
    if e.is_gravity_step(step) {
        Ok(())
    } else {
        Err(EngineError::StateMismatch(format!(
            "the state is at step {step}, inside a block of gravity.interval = {} steps",
            e.gravity_interval
        )))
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
        check_block_boundary(&self.e, state.step)?;
        let mut fresh = Self::with_state(self.e.clone(), state.clone());
        if fresh.e.gravity_impulses() {
            // Gravity at a block boundary is a function of the positions alone.
            fresh.compute_gravity();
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
