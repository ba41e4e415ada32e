//! Verlet candidate lists, the CPU twin of the list half of `shaders/contacts.wgsl`. Each
//! particle lists the partners within contact distance + skin, found in the grid. The lists stay
//! valid until a particle of the scene has moved half a skin since they were built: until then no
//! pair can have closed by more than a whole skin, so every contact is among the candidates. The
//! contact test and the sort by partner id are unchanged, so the lists change no bit of a result;
//! they only spare the grid rebuild and the 27-cell search on most steps.

use super::grid::{neighbour_cells, Grid};
use crate::engine::ensemble::{MAX_LISTED, REBUILD_FRACTION};
use crate::engine::{EngineError, Ensemble};
use glam::DVec3;

#[derive(Debug, Clone)]
pub struct NeighbourLists {
    /// `MAX_LISTED` entries per particle, the first `len[i]` in use.
    ids: Vec<u32>,
    len: Vec<u32>,
    /// Positions the lists were built at.
    built_at: Vec<DVec3>,
    /// Per scene: lists exist and are valid for the positions they were last checked at.
    built: Vec<bool>,
    /// Per scene: must be rebuilt before the next search (set by `mark_stale`).
    stale: Vec<bool>,
    /// Scene-list rebuilds so far (for the bench).
    pub rebuilds: u64,
}

impl NeighbourLists {
    pub fn new(e: &Ensemble) -> Self {
        NeighbourLists {
            ids: vec![0; e.len() * MAX_LISTED],
            len: vec![0; e.len()],
            built_at: vec![DVec3::ZERO; e.len()],
            built: vec![false; e.scenes.len()],
            stale: vec![false; e.scenes.len()],
            rebuilds: 0,
        }
    }

    /// Whether particle i's contacts are searched in its list rather than the grid.
    pub fn covers(&self, e: &Ensemble, i: usize) -> bool {
        e.keeps_lists(e.scene_of[i] as usize)
    }

    pub fn of(&self, i: usize) -> &[u32] {
        &self.ids[i * MAX_LISTED..i * MAX_LISTED + self.len[i] as usize]
    }

    /// Mark the scenes whose lists must be rebuilt before contacts are searched at `pos`.
    pub fn mark_stale(&mut self, e: &Ensemble, pos: &[DVec3]) {
        for k in 0..e.scenes.len() {
            let limit = REBUILD_FRACTION * e.skin[k];
            self.stale[k] = e.keeps_lists(k)
                && (!self.built[k]
                    || e.scene_range(k)
                        .any(|i| (pos[i] - self.built_at[i]).length_squared() > limit * limit));
        }
    }

    /// Whether scene k searches valid lists at the positions last marked (no grid needed).
    pub fn searches_lists(&self, e: &Ensemble, k: usize) -> bool {
        e.keeps_lists(k) && !self.stale[k]
    }

    /// Rebuild the lists of the scenes `mark_stale` marked, from a grid binned at `pos`.
    pub fn rebuild(
        &mut self,
        e: &Ensemble,
        step: u64,
        pos: &[DVec3],
        grid: &Grid,
    ) -> Result<(), EngineError> {
        for k in 0..e.scenes.len() {
            if !self.stale[k] {
                continue;
            }
            for i in e.scene_range(k) {
                let n = list_of(
                    e,
                    pos,
                    grid,
                    i,
                    &mut self.ids[i * MAX_LISTED..][..MAX_LISTED],
                );
                if n > MAX_LISTED {
                    self.built[k] = false;
                    let (_, local) = e.locate(i);
                    return Err(EngineError::ListOverflow {
                        scene: e.scenes[k].name.clone(),
                        step,
                        particle: local,
                        candidates: n,
                        listed: MAX_LISTED,
                        skin: e.skin[k],
                    });
                }
                self.len[i] = n as u32;
                self.built_at[i] = pos[i];
            }
            self.built[k] = true;
            self.stale[k] = false;
            self.rebuilds += 1;
        }
        Ok(())
    }
}

/// Particle i's candidates into `out`; returns how many there are (more than fit means overflow).
fn list_of(e: &Ensemble, pos: &[DVec3], grid: &Grid, i: usize, out: &mut [u32]) -> usize {
    let k = e.scene_of[i] as usize;
    let mut n = 0;
    for cell in neighbour_cells(e, k, pos[i]) {
        for &j in grid.cell(cell) {
            let j = j as usize;
            if !e.may_touch(i, j) {
                continue;
            }
            let reach = e.radius[i] + e.radius[j] + e.skin[k];
            if (pos[j] - pos[i]).length_squared() < reach * reach {
                if n < out.len() {
                    out[n] = j as u32;
                }
                n += 1;
            }
        }
    }
    n
}
