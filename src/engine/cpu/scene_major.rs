//! An ensemble of several scenes on the CPU engine, stepped scene group by scene group: each group
//! (one P16 pile, or several small scenes) is its own `CpuEngine` and takes all the steps of an
//! `advance` before the next group takes them, the groups spread over the threads.
//!
//! Scenes never interact, so every scene gets the bits the whole ensemble stepped at once gives
//! it. What changes is the memory: stepped at once, every step of every scene streams the whole
//! ensemble's contact data through the cache (for ten P16 piles, 2.5 times as long per pile as
//! one pile alone); stepped apart, a group's data stays in cache for all its steps.

use super::workers::Workers;
use super::CpuEngine;
use crate::engine::gravity_budget::SceneBudget;
use crate::engine::{Engine, EngineError, EngineState, Ensemble, Motion, Slot, NO_PARTNER};
use glam::DVec3;
use std::ops::Range;

/// A group closes once it holds this many particles (a P16 pile is one group).
const GROUP_PARTICLES: usize = 1000;

pub struct SceneMajor {
    e: Ensemble,
    groups: Vec<Group>,
    workers: Workers,
}

struct Group {
    scenes: Range<usize>,
    particles: Range<usize>,
    slots: Range<usize>,
    engine: CpuEngine,
}

impl SceneMajor {
    /// Whether the ensemble falls into more than one group (otherwise a plain `CpuEngine` is
    /// the same engine).
    pub fn splits(e: &Ensemble) -> bool {
        group_scenes(e).len() > 1
    }

    pub fn new(e: Ensemble, threads: usize) -> Result<Self, EngineError> {
        let groups = group_scenes(&e);
        Self::with_groups(e, groups, threads)
    }

    /// For an ensemble of more than one group the scene-major engine, otherwise a plain
    /// `CpuEngine` (the same engine for one group); the scenes are grouped once.
    pub fn or_plain(e: Ensemble, threads: usize) -> Result<Box<dyn Engine>, EngineError> {
        let groups = group_scenes(&e);
        // The test `splits` makes.
        Ok(if groups.len() > 1 {
            Box::new(Self::with_groups(e, groups, threads)?)
        } else {
            Box::new(CpuEngine::with_threads(e, threads)?)
        })
    }

    fn with_groups(
        e: Ensemble,
        scene_groups: Vec<Range<usize>>,
        threads: usize,
    ) -> Result<Self, EngineError> {
        let workers = Workers::new(threads.max(1));
        let mut groups = Vec::new();
        for scenes in scene_groups {
            let sub = sub_ensemble(&e, scenes.clone());
            let engine = CpuEngine::with_workers(sub, workers.clone())?;
            groups.push(Group {
                particles: e.offsets[scenes.start]..e.offsets[scenes.end],
                slots: e.slot_start[e.offsets[scenes.start]]..e.slot_start[e.offsets[scenes.end]],
                scenes,
                engine,
            });
        }
        Ok(SceneMajor { e, groups, workers })
    }

    /// Each group's part of a whole-ensemble state, in its engine's own shape.
    fn split(&self, st: &EngineState) -> Vec<EngineState> {
        let budgets = !st.gravity_budget.is_empty();
        let linear = !st.gravity_origin_prev.is_empty();
        let kept = !st.tree_origin.is_empty();
        self.groups
            .iter()
            .map(|g| {
                let p = g.particles.clone();
                let own = budgets && g.engine.ensemble().uses_gravity_budget();
                let own_linear = linear && g.engine.ensemble().uses_linear_hold();
                let own_kept = kept && g.engine.ensemble().uses_kept_tree_cells();
                EngineState {
                    step: st.step,
                    pos: st.pos[p.clone()].to_vec(),
                    vel: st.vel[p.clone()].to_vec(),
                    spin: st.spin[p.clone()].to_vec(),
                    acc: st.acc[p.clone()].to_vec(),
                    spin_acc: st.spin_acc[p.clone()].to_vec(),
                    slots: renumbered(&st.slots[g.slots.clone()], |j| j - g.particles.start),
                    dissipated: st.dissipated[p.clone()].to_vec(),
                    peak_overlap: st.peak_overlap[p.clone()].to_vec(),
                    overflow: st.overflow[p.clone()].to_vec(),
                    gravity_origin: if own {
                        st.gravity_origin[p.clone()].to_vec()
                    } else {
                        Vec::new()
                    },
                    gravity_budget: if own {
                        st.gravity_budget[g.scenes.clone()].to_vec()
                    } else {
                        Vec::new()
                    },
                    gravity_origin_prev: if own_linear {
                        st.gravity_origin_prev[p.clone()].to_vec()
                    } else {
                        Vec::new()
                    },
                    tree_origin: if own_kept {
                        st.tree_origin[p].to_vec()
                    } else {
                        Vec::new()
                    },
                }
            })
            .collect()
    }
}

/// Slots with their partners' ids mapped by `id` (a group's engine numbers its particles from
/// 0, the whole ensemble from the group's first).
fn renumbered(slots: &[Slot], id: impl Fn(usize) -> usize) -> Vec<Slot> {
    slots
        .iter()
        .map(|s| match s.partner {
            NO_PARTNER => *s,
            j => Slot {
                partner: id(j as usize) as u32,
                ..*s
            },
        })
        .collect()
}

/// Consecutive scenes, closed into a group once it holds `GROUP_PARTICLES` particles.
fn group_scenes(e: &Ensemble) -> Vec<Range<usize>> {
    let mut groups = Vec::new();
    let mut start = 0;
    for k in 0..e.scenes.len() {
        if e.offsets[k + 1] - e.offsets[start] >= GROUP_PARTICLES {
            groups.push(start..k + 1);
            start = k + 1;
        }
    }
    if start < e.scenes.len() {
        groups.push(start..e.scenes.len());
    }
    groups
}

/// The ensemble of scenes `scenes`, with the whole ensemble's shared settings (the grid's size
/// follows the largest scene of the whole; gravity's interval and split are common already).
fn sub_ensemble(e: &Ensemble, scenes: Range<usize>) -> Ensemble {
    let mut sub = Ensemble::new(e.scenes[scenes].to_vec())
        .expect("scenes that step together as a whole also step together as a part");
    sub.grid_dim = e.grid_dim;
    sub.gravity_interval = e.gravity_interval;
    sub.gravity_split = e.gravity_split;
    sub
}

impl Engine for SceneMajor {
    fn label(&self) -> String {
        self.groups[0].engine.label()
    }
    fn ensemble(&self) -> &Ensemble {
        &self.e
    }
    fn step_count(&self) -> u64 {
        self.groups[0].engine.step_count()
    }
    /// Every group takes all the steps, the groups over the threads. Where groups fail, the
    /// error is the one at the earliest step (the lower group's at one step), as stepping the
    /// whole ensemble at once would stop at it.
    fn advance(&mut self, steps: u64) -> Result<(), EngineError> {
        let failed = self.workers.map_apart(&mut self.groups, |g| {
            g.engine
                .advance(steps)
                .err()
                .map(|err| (g.engine.step_count(), err))
        });
        let first = failed.into_iter().flatten().min_by_key(|(step, _)| *step);
        first.map_or(Ok(()), |(_, err)| Err(err))
    }
    fn state(&mut self) -> Result<EngineState, EngineError> {
        let budgets = self.e.uses_gravity_budget();
        let linear = self.e.uses_linear_hold();
        let kept = self.e.uses_kept_tree_cells();
        let mut st = EngineState {
            step: self.step_count(),
            pos: Vec::new(),
            vel: Vec::new(),
            spin: Vec::new(),
            acc: Vec::new(),
            spin_acc: Vec::new(),
            slots: Vec::new(),
            dissipated: Vec::new(),
            peak_overlap: Vec::new(),
            overflow: Vec::new(),
            gravity_origin: Vec::new(),
            gravity_budget: Vec::new(),
            gravity_origin_prev: Vec::new(),
            tree_origin: Vec::new(),
        };
        for g in &mut self.groups {
            let s = g.engine.state()?;
            st.pos.extend(s.pos);
            st.vel.extend(s.vel);
            st.spin.extend(s.spin);
            st.acc.extend(s.acc);
            st.spin_acc.extend(s.spin_acc);
            st.slots
                .extend(renumbered(&s.slots, |j| j + g.particles.start));
            st.dissipated.extend(s.dissipated);
            st.peak_overlap.extend(s.peak_overlap);
            st.overflow.extend(s.overflow);
            if budgets && s.gravity_budget.is_empty() {
                // No tolerance in this group: what the whole ensemble keeps for such scenes.
                st.gravity_origin
                    .extend(std::iter::repeat_n(DVec3::ZERO, g.particles.len()));
                st.gravity_budget
                    .extend(std::iter::repeat_n(SceneBudget::default(), g.scenes.len()));
            } else {
                st.gravity_origin.extend(s.gravity_origin);
                st.gravity_budget.extend(s.gravity_budget);
            }
            if linear && s.gravity_origin_prev.is_empty() {
                st.gravity_origin_prev
                    .extend(std::iter::repeat_n(DVec3::ZERO, g.particles.len()));
            } else {
                st.gravity_origin_prev.extend(s.gravity_origin_prev);
            }
            if kept && s.tree_origin.is_empty() {
                st.tree_origin
                    .extend(std::iter::repeat_n(DVec3::ZERO, g.particles.len()));
            } else {
                st.tree_origin.extend(s.tree_origin);
            }
        }
        Ok(st)
    }
    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError> {
        state.check_shape(&self.e)?;
        let parts = self.split(state);
        for (g, part) in self.groups.iter_mut().zip(parts) {
            g.engine.set_state(&part)?;
        }
        Ok(())
    }
    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError> {
        for g in &mut self.groups {
            g.engine.set_velocities(&vel[g.particles.clone()])?;
        }
        Ok(())
    }
    fn set_spins(&mut self, spin: &[DVec3]) -> Result<(), EngineError> {
        for g in &mut self.groups {
            g.engine.set_spins(&spin[g.particles.clone()])?;
        }
        Ok(())
    }
    fn stop_scenes(&mut self, scenes: &[usize]) -> Result<(), EngineError> {
        for g in &mut self.groups {
            let own: Vec<usize> = scenes
                .iter()
                .filter(|k| g.scenes.contains(k))
                .map(|k| k - g.scenes.start)
                .collect();
            g.engine.stop_scenes(&own)?;
        }
        Ok(())
    }
    fn reset_peaks(&mut self) -> Result<(), EngineError> {
        for g in &mut self.groups {
            g.engine.reset_peaks()?;
        }
        Ok(())
    }
    fn list_rebuilds(&self) -> Option<u64> {
        self.groups.iter().map(|g| g.engine.list_rebuilds()).sum()
    }
    fn motion(&mut self) -> Result<Motion, EngineError> {
        let mut m = Motion {
            vel: Vec::new(),
            spin: Vec::new(),
            acc: Vec::new(),
            spin_acc: Vec::new(),
        };
        for g in &mut self.groups {
            let part = g.engine.motion()?;
            m.vel.extend(part.vel);
            m.spin.extend(part.spin);
            m.acc.extend(part.acc);
            m.spin_acc.extend(part.spin_acc);
        }
        Ok(m)
    }
    fn positions(&mut self) -> Result<Vec<DVec3>, EngineError> {
        let mut out = Vec::with_capacity(self.e.len());
        for g in &mut self.groups {
            out.extend(g.engine.positions()?);
        }
        Ok(out)
    }
}
