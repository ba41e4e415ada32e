//! Tree gravity (`gravity.method = "tree"`, docs/MODEL.md sec. 6.4): a Barnes-Hut octree over one
//! scene's particles with quadrupole cells, deterministic in every step so that the same input
//! gives the same bits.
//!
//! Build: the particles' Morton keys in the scene's bounding cube, sorted by (key, id); each cell
//! is a contiguous run of that order, split by the next three key bits, down to LEAF_SIZE
//! particles (or the keys' last level, where coincident keys stay in one leaf). Cells are stored
//! depth first, each with the index of the cell after its subtree (`next`), so a walk needs no
//! stack: open a cell by stepping to the next index, skip it by jumping to `next`.
//! Moments are summed from the children in octant order (a leaf's from its members in key
//! order), so each cell's arithmetic is bounded and the GPU's level-by-level build
//! (shaders/tree_build.wgsl) performs the same operations.
//!
//! Walk, once per leaf for all its members: a cell is taken whole when it is far from every
//! member, D > b_max / theta with b_max the largest distance from its centre of mass to a member's
//! surface and D the nearest a member of the leaf can be to that centre, and no member can touch
//! any of the leaf's (D - b_max > s_max + the leaf's s_max); a leaf's members are summed one by
//! one with the direct sum's softened law. Cells are visited in the fixed depth-first order, so
//! each particle's sum is the same sequence of additions on every thread count.

pub mod accuracy;
pub mod morton;
pub mod multipole;

use crate::physics::lanes::{each, F, LANES, M, V};
use glam::DVec3;
use multipole::Quadrupole;

/// Most particles in a leaf (more only where keys coincide at the last level).
pub const LEAF_SIZE: usize = 16;

/// A scene whose tree keeps its cells (`Scene::keeps_tree_cells`) builds them at every
/// REBUILD_EVERY-th evaluation and refits them at the others. A build's cells differ from the
/// last build's wherever a particle crossed an octant boundary, and so does the tree's error
/// there: on a settling 10^5 pile at theta 0.35 that change alone reached 1e-4 of the rms
/// acceleration, some five times what the field itself had changed (docs/PERFORMANCE.md).
pub const REBUILD_EVERY: u64 = 16;

/// Leaves that walk together: consecutive leaves in storage order, at most this many members in
/// all (or one leaf, however many it holds). A leaf holds some 6 members on average, so alone it
/// fills one group of LANES and a little of a second; a pack fills its groups, and each leaf
/// keeps its own walk (the sizes measured: docs/PERFORMANCE.md).
pub const PACK_MEMBERS: usize = 32;
// A pack's leaves are the bits of a u32.
const _: () = assert!(PACK_MEMBERS <= 32);

/// Whether a kept tree builds its cells at the evaluation after `evaluations` others.
pub fn rebuilds_at(evaluations: u64) -> bool {
    evaluations.is_multiple_of(REBUILD_EVERY)
}

/// The tree's settings: the opening angle and whether cells carry a quadrupole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeSettings {
    pub theta: f64,
    pub quadrupole: bool,
}

#[derive(Debug, Clone, Default)]
struct Cell {
    /// Its particles: order[first..first + count].
    first: u32,
    count: u32,
    /// The cell after this one's subtree (the number of cells after the last subtree).
    next: u32,
    leaf: bool,
    mass: f64,
    /// Sum of m r over the members (the centre is weighted / mass).
    weighted: DVec3,
    centre: DVec3,
    quad: Quadrupole,
    /// Largest |r_j - centre| + s_j over the members, and the largest radius.
    b_max: f64,
    s_max: f64,
}

/// One scene's tree, built from positions; `order` holds scene-local particle indices.
#[derive(Debug, Clone, Default)]
pub struct Tree {
    cells: Vec<Cell>,
    /// What the walk's test reads of each cell, packed apart from the moments (which only a
    /// cell taken whole needs), so the walk streams through less memory.
    opening: Vec<Opening>,
    order: Vec<u32>,
    keys: Vec<u64>,
    /// Indices of the leaf cells, in storage order.
    leaves: Vec<u32>,
    /// Where each pack of leaves starts in `leaves` (and, last, the number of leaves).
    packs: Vec<u32>,
}

/// A cell as the walk's opening test sees it (a copy of `Cell`'s fields).
#[derive(Debug, Clone, Copy, Default)]
struct Opening {
    centre: DVec3,
    b_max: f64,
    s_max: f64,
    next: u32,
    leaf: bool,
}

/// The particles a tree is built on and walked for: one scene's positions, masses and radii.
pub struct Bodies<'a> {
    pub pos: &'a [DVec3],
    pub mass: &'a [f64],
    pub radius: &'a [f64],
}

impl<'a> Bodies<'a> {
    /// Scene k of ensemble `e` at the positions `pos` (the whole ensemble's).
    pub fn of_scene(e: &'a crate::engine::Ensemble, pos: &'a [DVec3], k: usize) -> Self {
        let r = e.scene_range(k);
        Bodies {
            pos: &pos[r.clone()],
            mass: &e.mass[r.clone()],
            radius: &e.radius[r],
        }
    }
}

/// `diagnostics::pair_potential(1, 1, m, d, s)` for LANES pairs (each lane its bits): the
/// direct sum's pair potential over G, linear inside contact.
#[inline(always)]
fn pair_potential_lanes(m: f64, d: F, s: F) -> F {
    // -G m_1 m_2 with G = m_1 = 1: exactly -m.
    let neg_m = F::splat(-m);
    let apart = neg_m / d;
    let inside = neg_m * (F::splat(3.0) * s * s - d * d) / (F::splat(2.0) * s * s * s);
    s.le(d).select(apart, inside)
}

/// The walk's opening test for one leaf's members: a cell is taken whole when the nearest any
/// member can be to its centre, reach = |g - c| - b_g, exceeds c's extent over theta
/// (reach^2 > b_c^2 / theta^2), is positive, and leaves no member touching any of the cell's
/// (reach - b_c > s_g + s_c). The GPU's walk evaluates exactly that, square root first.
struct OpeningTest {
    centre: DVec3,
    b_max: f64,
    s_max: f64,
    inv_theta: f64,
    inv_theta2: f64,
}

impl OpeningTest {
    fn new(group: &Cell, t: &TreeSettings) -> Self {
        let inv_theta2 = 1.0 / (t.theta * t.theta);
        OpeningTest {
            centre: group.centre,
            b_max: group.b_max,
            s_max: group.s_max,
            inv_theta: inv_theta2.sqrt(),
            inv_theta2,
        }
    }

    /// The exact test, as the GPU computes it.
    #[inline(always)]
    fn exact(&self, c: &Opening) -> bool {
        let reach = (self.centre - c.centre).length() - self.b_max;
        reach > 0.0
            && reach * reach > c.b_max * c.b_max * self.inv_theta2
            && reach - c.b_max > self.s_max + c.s_max
    }

    /// The exact test's answer, decided without its square root wherever the squared distance
    /// is more than a relative 1e-9 from the edge it is compared with, |g - c| = b_g +
    /// max(b_c / theta, b_c + s_g + s_c) (the three conditions in one, as b_c > 0): rounding in
    /// either form is some 1e-16 relative, so the two agree there, and the exact test decides
    /// the rest. The square root and the branches that hang on it were a third of the walk.
    #[inline(always)]
    fn takes_whole(&self, c: &Opening) -> bool {
        let gap = self.centre - c.centre;
        let d2 = gap.dot(gap);
        let edge = self.b_max + (c.b_max * self.inv_theta).max(c.b_max + self.s_max + c.s_max);
        let edge2 = edge * edge;
        if d2 > edge2 * (1.0 + 1e-9) {
            true
        } else if d2 < edge2 * (1.0 - 1e-9) {
            false
        } else {
            self.exact(c)
        }
    }
}

/// Up to LANES members of a pack's leaves and their sums so far.
struct MemberLanes {
    len: usize,
    /// Each lane's leaf within the pack, as a bit (bit k: the pack's k-th leaf).
    leaf: [u32; LANES],
    /// The members' places in the tree's order: `first..first + len`.
    first: u32,
    id: [u32; LANES],
    pos: V,
    radius: F,
    acc: V,
    tidal: F,
}

impl MemberLanes {
    /// The lanes an act on the leaves `on` (a bit per leaf of the pack) concerns; None when
    /// it concerns none.
    #[inline(always)]
    fn taking(&self, on: u32) -> Option<M> {
        let lanes = M::from_fn(|l| self.leaf[l] & on != 0);
        (0..LANES).any(|l| lanes.get(l)).then_some(lanes)
    }

    /// Whether some lane is one of the members at `first..first + count` in the tree's order.
    #[inline(always)]
    fn holds_any(&self, first: u32, count: usize) -> bool {
        first < self.first + self.len as u32 && self.first < first + count as u32
    }
}

/// What acts on a leaf's members, in walk order: a cell taken whole, or another leaf's members
/// (the group's own leaf included) summed one by one.
#[derive(Clone, Copy)]
enum Act<'t> {
    Far(&'t Cell),
    /// A leaf's members, and the place of the first in the tree's order.
    Near(u32, &'t [u32]),
}

impl Tree {
    /// Build the tree of `b` (every particle of one scene), reusing this one's storage.
    pub fn build(&mut self, b: &Bodies) {
        let n = b.pos.len();
        let (lo, hi) = b.pos.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        // A cube a little larger than the box, so the top particles get keys inside it.
        let side = match (hi - lo).max_element() {
            s if s > 0.0 => s * (1.0 + 1e-9),
            _ => 1.0,
        };
        let mut pairs: Vec<(u64, u32)> = (0..n)
            .map(|i| (morton::key(b.pos[i], lo, side), i as u32))
            .collect();
        pairs.sort_unstable();
        self.order.clear();
        self.order.extend(pairs.iter().map(|p| p.1));
        self.keys.clear();
        self.keys.extend(pairs.iter().map(|p| p.0));
        self.cells.clear();
        if n > 0 {
            self.build_cell(b, 0, n, 0);
        }
        self.leaves.clear();
        let leaves = self.cells.iter().enumerate().filter(|(_, c)| c.leaf);
        self.leaves.extend(leaves.map(|(k, _)| k as u32));
        self.packs.clear();
        let mut members = 0;
        for (k, &leaf) in self.leaves.iter().enumerate() {
            let count = self.cells[leaf as usize].count as usize;
            if k == 0 || members + count > PACK_MEMBERS {
                self.packs.push(k as u32);
                members = 0;
            }
            members += count;
        }
        self.packs.push(self.leaves.len() as u32);
        self.pack_opening();
    }

    /// Keep the cells (which particles each holds) and take their moments again at the bodies'
    /// positions now, deepest first: the build's arithmetic, so a refit where the tree was built
    /// gives the build's bits. Between two builds a particle may have left its cell's octant;
    /// the walk's test reads the refitted extents, so the error stays bounded as for a build.
    pub fn refit(&mut self, b: &Bodies) {
        let mut children = Vec::with_capacity(8);
        for at in (0..self.cells.len()).rev() {
            children.clear();
            if !self.cells[at].leaf {
                // The children follow their parent, each after the subtree of the one before.
                let mut k = at + 1;
                while k < self.cells[at].next as usize {
                    children.push(k);
                    k = self.cells[k].next as usize;
                }
            }
            self.moments(b, at, &children);
        }
        self.pack_opening();
    }

    /// The walk's copy of what its test reads of each cell.
    fn pack_opening(&mut self) {
        self.opening.clear();
        self.opening.extend(self.cells.iter().map(|c| Opening {
            centre: c.centre,
            b_max: c.b_max,
            s_max: c.s_max,
            next: c.next,
            leaf: c.leaf,
        }));
    }

    /// Whether the tree has cells (a refit needs a build before it).
    pub fn is_built(&self) -> bool {
        !self.cells.is_empty()
    }

    /// Append the cell of order[lo..hi] at `level` and its subtree; returns its index.
    fn build_cell(&mut self, b: &Bodies, lo: usize, hi: usize, level: u32) -> usize {
        let at = self.cells.len();
        let leaf = hi - lo <= LEAF_SIZE || level == morton::BITS;
        self.cells.push(Cell {
            first: lo as u32,
            count: (hi - lo) as u32,
            leaf,
            ..Cell::default()
        });
        let mut children = Vec::new();
        if !leaf {
            let mut start = lo;
            for o in 0..8 {
                let end = start
                    + self.keys[start..hi]
                        .iter()
                        .take_while(|&&k| morton::octant(k, level + 1) == o)
                        .count();
                if end > start {
                    children.push(self.build_cell(b, start, end, level + 1));
                }
                start = end;
            }
        }
        self.cells[at].next = self.cells.len() as u32;
        self.moments(b, at, &children);
        at
    }

    /// Mass, centre, largest radius, quadrupole and extent of cell `at`: from its members for
    /// a leaf, from its children (in octant order) otherwise.
    fn moments(&mut self, b: &Bodies, at: usize, children: &[usize]) {
        let c = &self.cells[at];
        let members = &self.order[c.first as usize..(c.first + c.count) as usize];
        let (mut mass, mut weighted, mut s_max) = (0.0, DVec3::ZERO, 0.0f64);
        if children.is_empty() {
            for &j in members {
                let j = j as usize;
                mass += b.mass[j];
                weighted += b.mass[j] * b.pos[j];
                s_max = s_max.max(b.radius[j]);
            }
        } else {
            for &k in children {
                let ch = &self.cells[k];
                mass += ch.mass;
                weighted += ch.weighted;
                s_max = s_max.max(ch.s_max);
            }
        }
        let centre = weighted / mass;
        let (mut quad, mut b_max) = ([0.0; 6], 0.0f64);
        if children.is_empty() {
            for &j in members {
                let j = j as usize;
                let x = b.pos[j] - centre;
                multipole::add(&mut quad, &multipole::point_quadrupole(b.mass[j], x));
                b_max = b_max.max(x.length() + b.radius[j]);
            }
        } else {
            for &k in children {
                let ch = &self.cells[k];
                let d = ch.centre - centre;
                multipole::add(&mut quad, &ch.quad);
                multipole::add(&mut quad, &multipole::point_quadrupole(ch.mass, d));
                b_max = b_max.max(d.length() + ch.b_max);
            }
        }
        let c = &mut self.cells[at];
        (c.mass, c.weighted, c.centre, c.quad, c.b_max, c.s_max) =
            (mass, weighted, centre, quad, b_max, s_max);
    }

    /// The leaves in storage order.
    pub fn leaves(&self) -> usize {
        self.leaves.len()
    }

    /// The packs of leaves that walk together.
    pub fn packs(&self) -> usize {
        self.packs.len().saturating_sub(1)
    }

    /// The leaves of pack `pack`.
    fn pack(&self, pack: usize) -> &[u32] {
        &self.leaves[self.packs[pack] as usize..self.packs[pack + 1] as usize]
    }

    /// What acts on the members of `leaves` (consecutive in storage order, at most
    /// PACK_MEMBERS), in storage order, each act with the leaves it acts on (bit k: `leaves[k]`),
    /// as a list for the lane loops to run through (a closure would not be compiled for their
    /// caller's vector instructions). Each leaf gets
    /// the acts of its own walk, in that walk's order: a cell is taken whole only if it is far
    /// from, and cannot touch, every member of the leaf (its sphere of radius b_max about its
    /// centre holds them all); a leaf that takes a cell whole, or sums its members, skips the
    /// cell's subtree, which the leaves that open it go through.
    fn walk(&self, leaves: &[u32], t: &TreeSettings) -> Vec<(Act<'_>, u32)> {
        debug_assert!(!leaves.is_empty() && leaves.len() <= PACK_MEMBERS);
        let tests: Vec<OpeningTest> = leaves
            .iter()
            .map(|&leaf| OpeningTest::new(&self.cells[leaf as usize], t))
            .collect();
        // The next cell each leaf visits.
        let mut resume = [0usize; PACK_MEMBERS];
        let resume = &mut resume[..leaves.len()];
        let mut acts = Vec::with_capacity(1024);
        let mut at = 0;
        while at < self.opening.len() {
            let c = &self.opening[at];
            let (mut far, mut near, mut opened) = (0u32, 0u32, false);
            for (k, test) in tests.iter().enumerate() {
                if resume[k] > at {
                    continue;
                }
                if test.takes_whole(c) {
                    far |= 1 << k;
                    resume[k] = c.next as usize;
                } else if c.leaf {
                    near |= 1 << k;
                    resume[k] = c.next as usize;
                } else {
                    opened = true;
                }
            }
            if far != 0 {
                acts.push((Act::Far(&self.cells[at]), far));
            }
            if near != 0 {
                let cell = &self.cells[at];
                let members = &self.order[cell.first as usize..(cell.first + cell.count) as usize];
                acts.push((Act::Near(cell.first, members), near));
            }
            at = if opened {
                at + 1
            } else {
                resume.iter().copied().min().unwrap_or(usize::MAX)
            };
        }
        acts
    }

    /// The members of pack `pack`'s leaves.
    pub fn pack_members(&self, pack: usize) -> &[u32] {
        self.members_of(self.pack(pack))
    }

    /// The members of `leaves` (consecutive in storage order), which follow one another in the
    /// tree's order.
    fn members_of(&self, leaves: &[u32]) -> &[u32] {
        let cell = |k: usize| &self.cells[leaves[k] as usize];
        let last = cell(leaves.len() - 1);
        debug_assert!(
            (1..leaves.len()).all(|k| cell(k).first == cell(k - 1).first + cell(k - 1).count)
        );
        &self.order[cell(0).first as usize..(last.first + last.count) as usize]
    }

    /// Accelerations over G and tidal coefficients (sum of m / d^3, the gravity budget's) of the
    /// members of pack `pack`'s leaves, as (scene-local id, acceleration, tidal) into `out`.
    ///
    /// The members go LANES at a time through every interaction (`physics::lanes`: each lane the
    /// scalar formula's bits), the lanes of a leaf that an act does not concern left as they
    /// were, compiled for AVX2 where the processor has it.
    pub fn pack_field(
        &self,
        b: &Bodies,
        pack: usize,
        t: &TreeSettings,
        out: &mut Vec<(u32, DVec3, f64)>,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the feature the function is compiled for.
            return unsafe { self.pack_field_avx2(b, pack, t, out) };
        }
        self.pack_field_lanes(b, pack, t, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn pack_field_avx2(
        &self,
        b: &Bodies,
        pack: usize,
        t: &TreeSettings,
        out: &mut Vec<(u32, DVec3, f64)>,
    ) {
        self.pack_field_lanes(b, pack, t, out)
    }

    #[inline(always)]
    fn pack_field_lanes(
        &self,
        b: &Bodies,
        pack: usize,
        t: &TreeSettings,
        out: &mut Vec<(u32, DVec3, f64)>,
    ) {
        let leaves = self.pack(pack);
        let mut groups = self.member_lanes(b, leaves);
        for &(act, on) in &self.walk(leaves, t) {
            match act {
                Act::Far(c) => {
                    let quad = t.quadrupole.then_some(&c.quad);
                    for g in &mut groups {
                        let Some(lanes) = g.taking(on) else { continue };
                        let r = g.pos - V::splat(c.centre);
                        let (da, dt) = multipole::field_lanes(c.mass, quad, r);
                        if lanes.all() {
                            g.acc = g.acc + da;
                            g.tidal = g.tidal + dt;
                        } else {
                            g.acc = lanes.select_v(g.acc + da, g.acc);
                            g.tidal = lanes.select(g.tidal + dt, g.tidal);
                        }
                    }
                }
                Act::Near(first, others) => {
                    // The sums stay in registers through the partners (kept in the group, the
                    // choice below was compiled to a masked store and reload per partner).
                    for g in &mut groups {
                        let Some(lanes) = g.taking(on) else { continue };
                        // Whether some lane is a member of `others`: its own term is left out
                        // (not added as zero: the sum keeps the bits of the scalar loop that
                        // skips it).
                        let own = g.holds_any(first, others.len());
                        let (mut acc, mut tidal) = (g.acc, g.tidal);
                        for &j in others {
                            let j_ = j as usize;
                            let rho = V::splat(b.pos[j_]) - g.pos;
                            let d = rho.dot(rho).sqrt().max(g.radius + F::splat(b.radius[j_]));
                            let w = F::splat(b.mass[j_]) / (d * d * d);
                            if own || !lanes.all() {
                                let other = lanes.and(M::from_fn(|l| g.id[l] != j));
                                acc = other.select_v(acc + rho * w, acc);
                                tidal = other.select(tidal + w, tidal);
                            } else {
                                acc = acc + rho * w;
                                tidal = tidal + w;
                            }
                        }
                        (g.acc, g.tidal) = (acc, tidal);
                    }
                }
            }
        }
        out.clear();
        for g in &groups {
            out.extend((0..g.len).map(|l| (g.id[l], g.acc.lane(l), g.tidal.0[l])));
        }
    }

    /// The members of `leaves` (consecutive in storage order) in groups of up to LANES, each
    /// lane with its leaf; a short group repeats its last member in the empty lanes, whose
    /// results are dropped.
    #[inline(always)]
    fn member_lanes(&self, b: &Bodies, leaves: &[u32]) -> Vec<MemberLanes> {
        let members = self.members_of(leaves);
        let first = self.cells[leaves[0] as usize].first;
        // Each member's leaf bit: the leaves' members follow one another in the tree's order.
        let mut bits = Vec::with_capacity(members.len());
        for (k, &leaf) in leaves.iter().enumerate() {
            bits.extend(std::iter::repeat_n(
                1u32 << k,
                self.cells[leaf as usize].count as usize,
            ));
        }
        (members.chunks(LANES).zip(bits.chunks(LANES)))
            .enumerate()
            .map(|(q, (g, bit))| {
                let id = each!(l => g[l.min(g.len() - 1)]);
                MemberLanes {
                    len: g.len(),
                    leaf: each!(l => bit[l.min(g.len() - 1)]),
                    first: first + (q * LANES) as u32,
                    id,
                    pos: V::from_fn(|l| b.pos[id[l] as usize]),
                    radius: F::from_fn(|l| b.radius[id[l] as usize]),
                    acc: V::ZERO,
                    tidal: F::splat(0.0),
                }
            })
            .collect()
    }

    /// The scene's gravitational potential energy over G, sum over pairs of U_ij / G (the
    /// direct sum's pair potential, linear inside contact, for leaves summed member by member;
    /// the cells' multipoles, -M / |R| - (R . Q R) / (2 |R|^5), for cells taken whole), as half
    /// the sum of m_i phi_i.
    pub fn potential(&self, b: &Bodies, t: &TreeSettings) -> f64 {
        use rayon::prelude::*;
        // Packs in parallel, each leaf's sum added in leaf order: the same bits on any threads.
        let per_pack: Vec<Vec<f64>> = (0..self.packs())
            .into_par_iter()
            .map(|pack| self.pack_potential(b, pack, t))
            .collect();
        per_pack.iter().flatten().sum()
    }

    /// Half of sum m_i phi_i / G over the members of each leaf of pack `pack`, in leaf order,
    /// the members LANES at a time as in `pack_field` (each lane the scalar sum's bits).
    fn pack_potential(&self, b: &Bodies, pack: usize, t: &TreeSettings) -> Vec<f64> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the feature the function is compiled for.
            return unsafe { self.pack_potential_avx2(b, pack, t) };
        }
        self.pack_potential_lanes(b, pack, t)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn pack_potential_avx2(&self, b: &Bodies, pack: usize, t: &TreeSettings) -> Vec<f64> {
        self.pack_potential_lanes(b, pack, t)
    }

    #[inline(always)]
    fn pack_potential_lanes(&self, b: &Bodies, pack: usize, t: &TreeSettings) -> Vec<f64> {
        let leaves = self.pack(pack);
        let groups = self.member_lanes(b, leaves);
        let mut phi: Vec<F> = vec![F::splat(0.0); groups.len()];
        for &(act, on) in &self.walk(leaves, t) {
            match act {
                Act::Far(c) => {
                    let quad = t.quadrupole.then_some(&c.quad);
                    for (g, phi) in groups.iter().zip(&mut phi) {
                        let Some(lanes) = g.taking(on) else { continue };
                        let r = g.pos - V::splat(c.centre);
                        let term = multipole::potential_lanes(c.mass, quad, r);
                        *phi = lanes.select(*phi + term, *phi);
                    }
                }
                Act::Near(first, others) => {
                    // As in pack_field: the sum in a register, the lanes of other leaves and
                    // each member's own term left out.
                    for (g, phi) in groups.iter().zip(&mut phi) {
                        let Some(lanes) = g.taking(on) else { continue };
                        let own = g.holds_any(first, others.len());
                        let mut sum = *phi;
                        for &j in others {
                            let j_ = j as usize;
                            let d = (g.pos - V::splat(b.pos[j_])).length();
                            let s = g.radius + F::splat(b.radius[j_]);
                            let term = pair_potential_lanes(b.mass[j_], d, s);
                            sum = if own || !lanes.all() {
                                lanes
                                    .and(M::from_fn(|l| g.id[l] != j))
                                    .select(sum + term, sum)
                            } else {
                                sum + term
                            };
                        }
                        *phi = sum;
                    }
                }
            }
        }
        // Each leaf's members follow one another: their sums one leaf at a time.
        let per_member: Vec<(u32, f64)> = (groups.iter().zip(&phi))
            .flat_map(|(g, phi)| {
                (0..g.len).map(move |l| (g.leaf[l], 0.5 * b.mass[g.id[l] as usize] * phi.0[l]))
            })
            .collect();
        per_member
            .chunk_by(|x, y| x.0 == y.0)
            .map(|leaf| leaf.iter().map(|x| x.1).sum())
            .collect()
    }

    /// Every particle's (acceleration over G, tidal coefficient), by scene-local id: the packs
    /// in parallel (each pack's numbers are the same on any thread, as in the engines).
    pub fn field(&self, b: &Bodies, t: &TreeSettings) -> Vec<(DVec3, f64)> {
        use rayon::prelude::*;
        let per_pack: Vec<Vec<(u32, DVec3, f64)>> = (0..self.packs())
            .into_par_iter()
            .map(|pack| {
                let mut out = Vec::new();
                self.pack_field(b, pack, t, &mut out);
                out
            })
            .collect();
        let mut all = vec![(DVec3::ZERO, 0.0); b.pos.len()];
        for (i, a, tidal) in per_pack.into_iter().flatten() {
            all[i as usize] = (a, tidal);
        }
        all
    }
}

#[cfg(test)]
mod tests;
