//! Verlet candidate lists, the CPU twin of the list half of `shaders/contacts.wgsl`. Each
//! particle lists the partners within contact distance + skin, found in the grid. The lists stay
//! valid until a particle of the scene has moved half a skin since they were built: until then no
//! pair can have closed by more than a whole skin, so every contact is among the candidates. The
//! contact test is unchanged, so the lists change no bit of a result; they only spare the grid
//! rebuild and the 27-cell search on most steps. A scene without a skin lists its contacts the
//! same way every step (reach = contact distance). Lists are sorted by id, the order in which the
//! contact passes sum a particle's contacts.

use super::grid::Grid;
use super::workers::Workers;
use crate::engine::ensemble::REBUILD_FRACTION;
use crate::engine::{EngineError, Ensemble};
use glam::DVec3;

/// Scenes of at least this many particles build their lists on all threads.
const PARALLEL_LIST_MIN: usize = 256;

/// A candidate pair p < n with its contact distance squared, (s_p + s_n)^2 as the contact test
/// computes it.
#[derive(Debug, Clone, Copy)]
pub struct CandidatePair {
    pub p: u32,
    pub n: u32,
    pub reach2: f64,
}

#[derive(Debug, Clone)]
pub struct NeighbourLists {
    /// `Ensemble::list_capacity` entries per particle at `Ensemble::list_start`, the first
    /// `len[i]` in use.
    ids: Vec<u32>,
    /// Where each particle's entries start (n + 1, `Ensemble::list_start`).
    list_start: Vec<usize>,
    len: Vec<u32>,
    /// Every candidate pair once, sorted: the contact pass's one flat loop. Particle p's pairs
    /// are `pairs[pair_start[p]..pair_start[p + 1]]`.
    pairs: Vec<CandidatePair>,
    pair_start: Vec<u32>,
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
            ids: vec![0; e.list_start(e.len())],
            list_start: (0..=e.len()).map(|i| e.list_start(i)).collect(),
            len: vec![0; e.len()],
            pairs: Vec::new(),
            pair_start: vec![0; e.len() + 1],
            built_at: vec![DVec3::ZERO; e.len()],
            built: vec![false; e.scenes.len()],
            stale: vec![false; e.scenes.len()],
            rebuilds: 0,
        }
    }

    /// Where particle p's candidate pairs start in the flat list (p = particles: the end).
    pub fn pair_start(&self, p: usize) -> usize {
        self.pair_start[p] as usize
    }

    /// The candidate pairs (p, n > p) of particles `first..first + count`, sorted.
    pub fn pairs_of(&self, first: usize, count: usize) -> &[CandidatePair] {
        &self.pairs[self.pair_start[first] as usize..self.pair_start[first + count] as usize]
    }

    /// Lay the lists out as the flat pair array (after any rebuild).
    fn flatten(&mut self, radius: &[f64]) {
        self.pairs.clear();
        for i in 0..self.len.len() {
            self.pair_start[i] = self.pairs.len() as u32;
            let start = self.list_start[i];
            let list = &self.ids[start..start + self.len[i] as usize];
            let higher = list.partition_point(|&j| (j as usize) < i);
            self.pairs.extend(list[higher..].iter().map(|&j| {
                let s = radius[i] + radius[j as usize];
                CandidatePair {
                    p: i as u32,
                    n: j,
                    reach2: s * s,
                }
            }));
        }
        self.pair_start[self.len.len()] = self.pairs.len() as u32;
    }

    /// Candidate pairs listed (how much work the contact pass has).
    pub fn candidates(&self) -> usize {
        self.pairs.len()
    }

    /// Mark the scenes whose lists must be rebuilt before contacts are searched at `pos`.
    pub fn mark_stale(&mut self, e: &Ensemble, pos: &[DVec3]) {
        for k in 0..e.scenes.len() {
            let limit = REBUILD_FRACTION * e.skin[k];
            let r = e.scene_range(k);
            // Every particle tested, with no exit to predict per particle.
            let moved = |(x, b): (&DVec3, &DVec3)| (*x - *b).length_squared() > limit * limit;
            self.stale[k] = e.keeps_lists(k)
                && (!self.built[k]
                    || (pos[r.clone()].iter().zip(&self.built_at[r]))
                        .fold(false, |any, d| any | moved(d)));
        }
    }

    /// Whether scene k needs the grid before its contacts are searched: its lists are stale, or
    /// it has no skin and lists its contacts afresh every step.
    pub fn needs_grid(&self, e: &Ensemble, k: usize) -> bool {
        e.pair[k].is_some() && (self.stale[k] || !e.keeps_lists(k))
    }

    /// Rebuild, from a grid binned at `pos`, the lists of the scenes `mark_stale` marked, and the
    /// contact lists of the scenes without a skin (these are not counted as rebuilds).
    pub fn rebuild(
        &mut self,
        e: &Ensemble,
        step: u64,
        pos: &[DVec3],
        grid: &Grid,
        workers: &Workers,
    ) -> Result<(), EngineError> {
        let built = self.rebuild_scenes(e, step, pos, grid, workers);
        self.flatten(&e.radius);
        built
    }

    fn rebuild_scenes(
        &mut self,
        e: &Ensemble,
        step: u64,
        pos: &[DVec3],
        grid: &Grid,
        workers: &Workers,
    ) -> Result<(), EngineError> {
        for k in 0..e.scenes.len() {
            if !self.needs_grid(e, k) {
                continue;
            }
            let r = e.scene_range(k);
            let listed = e.keeps_lists(k);
            let starts = &self.list_start;
            let built = workers.for_each_ragged(
                r.len() >= PARALLEL_LIST_MIN,
                &mut self.ids,
                |l| starts[r.start + l],
                &mut self.len[r.clone()],
                |l, out, len| {
                    let i = r.start + l;
                    let n = list_of(e, pos, grid, i, out);
                    if n > out.len() {
                        let (_, local) = e.locate(i);
                        return Err(if listed {
                            EngineError::ListOverflow {
                                scene: e.scenes[k].name.clone(),
                                step,
                                particle: local,
                                species: e.species_name(i),
                                candidates: n,
                                listed: out.len(),
                                skin: e.skin[k],
                            }
                        } else {
                            EngineError::SlotOverflow {
                                scene: e.scenes[k].name.clone(),
                                step,
                                particle: local,
                                species: e.species_name(i),
                                contacts: n,
                                slots: e.slot_count(i),
                            }
                        });
                    }
                    *len = n as u32;
                    Ok(())
                },
            );
            if let Err(err) = built {
                self.built[k] = false;
                return Err(err);
            }
            if listed {
                self.built_at[r.clone()].copy_from_slice(&pos[r]);
                self.built[k] = true;
                self.stale[k] = false;
                self.rebuilds += 1;
            }
        }
        Ok(())
    }
}

/// Particle i's candidates into `out`; returns how many there are (more than fit means overflow).
fn list_of(e: &Ensemble, pos: &[DVec3], grid: &Grid, i: usize, out: &mut [u32]) -> usize {
    let k = e.scene_of[i] as usize;
    // The cells on the stack where they fit (one level's 27, or 27 of each of two); a large
    // particle's block of fine cells on the heap.
    let (mut near, mut far, mut count) = ([0u32; 54], Vec::new(), 0);
    grid.search_cells(e, i, pos[i], |c| {
        if count < near.len() {
            near[count] = c;
        } else {
            if count == near.len() {
                far.extend_from_slice(&near);
            }
            far.push(c);
        }
        count += 1;
    });
    let cells = if count <= near.len() {
        &near[..count]
    } else {
        &far[..]
    };
    let mut n = 0;
    for &cell in cells {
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
    // In id order: the contact passes take lower and higher partners apart by it.
    let kept = n.min(out.len());
    out[..kept].sort_unstable();
    n
}
