//! The near field of held gravity (`gravity.near`): at each full evaluation of a scene, every
//! pair closer than `near` x (r_i + r_j) goes on the scene's near list, and every step sums those
//! pairs afresh while the rest of the field (the evaluation less the near sum there) is held.
//! Neighbours jostling in a pile are what makes held gravity drift; the far field moves slowly
//! and smoothly (docs/MODEL.md sec. 6.3).
//!
//! The list comes from a uniform grid of cells at least as wide as the largest reach. It works
//! in the grid's order (by cell, then id), so that near particles sit near each other in memory:
//! a step gathers the positions into that order and each particle sums its partners in order,
//! AVX2 four partners at a time. Each pair's term t = rho / max(d, s)^3 is taken from the pair's
//! lower member to its higher, so both members see the same t (+t and -t); everything is a
//! function of the positions at the evaluation, so the bits depend neither on the threads, nor
//! on the vector unit, nor on a resume.

use super::workers::Workers;
use crate::engine::Ensemble;
use glam::DVec3;

/// Particles per block of work over the threads.
const BLOCK: usize = 1024;
/// The grid has at most this many cells per particle (a sparse scene gets wider cells).
const CELLS_PER_PARTICLE: usize = 8;

/// One scene's near pairs, in the grid's order: `order[l]` is the scene-local id of particle l,
/// `rank` the inverse. Particle l's partners are `partner[start[l]..start[l + 1]]`, in
/// increasing l, the higher ones from `first_higher[l]`; `pairs` holds every pair once as
/// (lower, higher), in that order, particle l's from `pair_start[l]`. `mass` and `radius` are by
/// l.
#[derive(Debug, Clone, Default)]
pub struct NearList {
    scene_start: usize,
    order: Vec<u32>,
    rank: Vec<u32>,
    start: Vec<u32>,
    partner: Vec<u32>,
    first_higher: Vec<u32>,
    pairs: Vec<[u32; 2]>,
    pair_start: Vec<u32>,
    mass: Vec<f64>,
    radius: Vec<f64>,
}

/// What a step's near sum works in: each particle's (x, y, z, radius) in the grid's order, one
/// 32-byte record that a single load brings (four gathers did), and the sums over G as
/// (x, y, z, 0), one 32-byte store each.
#[derive(Debug, Clone, Default)]
pub struct NearScratch {
    xyzr: Vec<[f64; 4]>,
    sums: Vec<[f64; 4]>,
}

/// The scene's cells: side, lower corner, cells per axis.
struct Cells {
    side: f64,
    lo: DVec3,
    dims: [usize; 3],
}

impl Cells {
    fn of(pts: &[DVec3], side: f64) -> Self {
        let lo = pts
            .iter()
            .fold(DVec3::splat(f64::INFINITY), |a, &p| a.min(p));
        let hi = pts
            .iter()
            .fold(DVec3::splat(f64::NEG_INFINITY), |a, &p| a.max(p));
        let most = CELLS_PER_PARTICLE * pts.len() + 64;
        let mut side = side;
        loop {
            let span = ((hi - lo) / side).floor();
            let dims = [
                span.x as usize + 1,
                span.y as usize + 1,
                span.z as usize + 1,
            ];
            let cells = dims.iter().fold(1f64, |a, &d| a * d as f64);
            if cells <= most as f64 {
                return Cells { side, lo, dims };
            }
            // Wider cells for a sparse scene: each still holds every partner within reach.
            side *= (cells / most as f64).cbrt().max(1.01);
        }
    }
    fn cell(&self, p: DVec3) -> [usize; 3] {
        let c = ((p - self.lo) / self.side).floor();
        [
            (c.x as usize).min(self.dims[0] - 1),
            (c.y as usize).min(self.dims[1] - 1),
            (c.z as usize).min(self.dims[2] - 1),
        ]
    }
    fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }
}

impl NearList {
    /// The list of scene k at `pos`: pairs with |x_j - x_i| < reach (r_i + r_j).
    pub fn build(e: &Ensemble, pos: &[DVec3], k: usize, reach: f64, workers: &Workers) -> Self {
        let r = e.scene_range(k);
        let (scene_start, n) = (r.start, r.len());
        if n == 0 {
            return NearList {
                scene_start,
                start: vec![0],
                pair_start: vec![0],
                ..Default::default()
            };
        }
        let pts = &pos[r.clone()];
        let radius = &e.radius[r.clone()];
        let r_max = radius.iter().fold(0.0f64, |a, &b| a.max(b));
        let cells = Cells::of(pts, 2.0 * reach * r_max);
        // The grid's order: by cell, then id.
        let mut keyed: Vec<(u32, u32)> = (0..n)
            .map(|l| (cells.index(cells.cell(pts[l])) as u32, l as u32))
            .collect();
        keyed.sort_unstable();
        let count = cells.dims.iter().product::<usize>();
        let mut cell_start = vec![0u32; count + 1];
        for &(c, _) in &keyed {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..count {
            cell_start[c + 1] += cell_start[c];
        }
        let order: Vec<u32> = keyed.iter().map(|&(_, l)| l).collect();
        let mut rank = vec![0u32; n];
        for (at, &l) in order.iter().enumerate() {
            rank[l as usize] = at as u32;
        }
        let (xs, rs): (Vec<DVec3>, Vec<f64>) = order
            .iter()
            .map(|&l| (pts[l as usize], radius[l as usize]))
            .unzip();
        // Each particle's partners, by blocks over the threads.
        let blocks = n.div_ceil(BLOCK);
        let mut found: Vec<(Vec<u32>, Vec<u32>)> = vec![Default::default(); blocks];
        let mut none = vec![(); blocks];
        let listed = workers.for_each(true, &mut found, 1, &mut none, |b, out, _| {
            let (counts, partners) = &mut out[0];
            let mut mine = Vec::new();
            for l in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let (xi, ri) = (xs[l], rs[l]);
                let c = cells.cell(xi);
                mine.clear();
                let near = |d: usize, c: usize| c.saturating_sub(1)..(c + 2).min(cells.dims[d]);
                for cx in near(0, c[0]) {
                    for cy in near(1, c[1]) {
                        let row = cells.index([cx, cy, 0]);
                        let z = near(2, c[2]);
                        let span = cell_start[row + z.start]..cell_start[row + z.end];
                        for m in span.start as usize..span.end as usize {
                            let s = reach * (ri + rs[m]);
                            if m != l && (xs[m] - xi).length_squared() < s * s {
                                mine.push(m as u32);
                            }
                        }
                    }
                }
                mine.sort_unstable();
                counts.push(mine.len() as u32);
                partners.extend_from_slice(&mine);
            }
            Ok(())
        });
        debug_assert!(listed.is_ok(), "listing cannot fail");
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let mut partner = Vec::new();
        for (counts, partners) in found {
            for c in counts {
                start.push(start.last().unwrap() + c);
            }
            partner.extend_from_slice(&partners);
        }
        // Each pair once, from its lower member.
        let (mut first_higher, mut pair_start) = (Vec::with_capacity(n), Vec::with_capacity(n + 1));
        let mut pairs = Vec::with_capacity(partner.len() / 2);
        for l in 0..n {
            let own = &partner[start[l] as usize..start[l + 1] as usize];
            let lower = own.partition_point(|&m| (m as usize) < l);
            first_higher.push(start[l] + lower as u32);
            pair_start.push(pairs.len() as u32);
            pairs.extend(own[lower..].iter().map(|&m| [l as u32, m]));
        }
        pair_start.push(pairs.len() as u32);
        NearList {
            first_higher,
            pairs,
            pair_start,
            mass: order
                .iter()
                .map(|&l| e.mass[scene_start + l as usize])
                .collect(),
            radius: rs,
            scene_start,
            order,
            rank,
            start,
            partner,
        }
    }

    /// Particle i's partners (ensemble ids), in the list's order.
    pub fn partners(&self, i: usize) -> Vec<usize> {
        let l = self.rank[i - self.scene_start] as usize;
        self.partner[self.start[l] as usize..self.start[l + 1] as usize]
            .iter()
            .map(|&m| self.id(m as usize))
            .collect()
    }

    /// The ensemble id of the list's particle l.
    fn id(&self, l: usize) -> usize {
        self.scene_start + self.order[l] as usize
    }

    /// G sum over i's partners j of m_j (x_j - x_i) / max(d, s_i + s_j)^3 at `pos`: the direct
    /// sum's pair law (src/engine/cpu/gravity.rs) over the near pairs alone, with the bits
    /// `accelerations` gives.
    pub fn acceleration(&self, pos: &[DVec3], g: f64, i: usize) -> DVec3 {
        let l = self.rank[i - self.scene_start] as usize;
        let at = |m: usize, c: usize| pos[self.id(m)][c];
        self.summed(g, l, self.start[l] as usize, [0.0; 4], at)
    }

    /// Particle l's sum from its entry `from` on, added to `a` (x, y, z, 0): for each partner m,
    /// a += t (+-m_m) with t from the lower of l and m to the higher; `at(m, axis)` is m's
    /// position.
    #[inline(always)]
    fn summed(
        &self,
        g: f64,
        l: usize,
        from: usize,
        mut a: [f64; 4],
        at: impl Fn(usize, usize) -> f64,
    ) -> DVec3 {
        for &m in &self.partner[from..self.start[l + 1] as usize] {
            let m = m as usize;
            let (lo, hi) = (l.min(m), l.max(m));
            let rho = [0, 1, 2].map(|c| at(hi, c) - at(lo, c));
            let t = pair_term(rho, self.radius[l] + self.radius[m]);
            let sm = if m > l { self.mass[m] } else { -self.mass[m] };
            for c in 0..4 {
                a[c] += t[c] * sm;
            }
        }
        DVec3::new(a[0], a[1], a[2]) * g
    }

    /// The near sum of every particle on the list at `pos` into `out` (by ensemble id), over
    /// the threads.
    pub fn accelerations(
        &self,
        pos: &[DVec3],
        g: f64,
        out: &mut [DVec3],
        s: &mut NearScratch,
        workers: &Workers,
    ) {
        let n = self.order.len();
        let blocks = |b: usize| (b * BLOCK).min(n);
        let mut none = vec![(); n.div_ceil(BLOCK)];
        // The records in the list's order, the sums, and the sums by id, each over the threads.
        s.xyzr.resize(n, [0.0; 4]);
        workers.for_ragged_blocks(true, &mut s.xyzr[..], blocks, &mut none, |b0, block, _| {
            for (l, r) in (b0 * BLOCK..).zip(block) {
                let p = pos[self.id(l)];
                *r = [p.x, p.y, p.z, self.radius[l]];
            }
            None
        });
        s.sums.resize(n, [0.0; 4]);
        let xyzr = &s.xyzr[..];
        workers.for_ragged_blocks(true, &mut s.sums[..], blocks, &mut none, |b0, block, _| {
            self.sums(xyzr, b0 * BLOCK, block);
            None
        });
        let sums = &s.sums[..];
        let scene = &mut out[self.scene_start..self.scene_start + n];
        workers.for_ragged_blocks(true, scene, blocks, &mut none, |b0, block, _| {
            for (i, a) in (b0 * BLOCK..).zip(block) {
                let sum = sums[self.rank[i] as usize];
                *a = DVec3::new(sum[0], sum[1], sum[2]) * g;
            }
            None
        });
    }

    /// The sums over G of the list's particles `l0..l0 + out.len()` into `out`, their records in
    /// `xyzr`. Each pair's term is taken once and added to both members: every particle's sum
    /// is still its partners' products in increasing partner order (the lower partners' come
    /// from the pairs of earlier particles, then its own pairs follow), so it has the bits of
    /// `summed`, whatever the block. The pairs with their lower member below the block come
    /// first, each added to its higher member alone; pairs whose higher member lies past the
    /// block add to the lower one alone (that block takes them from its side).
    fn sums(&self, xyzr: &[[f64; 4]], l0: usize, out: &mut [[f64; 4]]) {
        let l1 = l0 + out.len();
        out.fill([0.0; 4]);
        let own = &self.pairs[self.pair_start[l0] as usize..self.pair_start[l1] as usize];
        for pairs in [&self.pairs_from_below(l0, l1)[..], own] {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has the feature the function is compiled for.
                unsafe { self.pair_sums_avx2(xyzr, l0, pairs, out) };
                continue;
            }
            self.pair_sums(xyzr, l0, pairs, out);
        }
    }

    /// The pairs (l, m) with l below `l0` and m in `l0..l1`, by m and then l.
    fn pairs_from_below(&self, l0: usize, l1: usize) -> Vec<[u32; 2]> {
        let mut pairs = Vec::new();
        for m in l0..l1 {
            let lower = &self.partner[self.start[m] as usize..self.first_higher[m] as usize];
            // Most particles have none: the first partner ends the scan.
            let below = lower.iter().take_while(|&&l| (l as usize) < l0);
            pairs.extend(below.map(|&l| [l, m as u32]));
        }
        pairs
    }

    /// `pairs` (in order) added to those of their members' sums that lie in the block from `l0`
    /// (`out`), one by one.
    fn pair_sums(&self, xyzr: &[[f64; 4]], l0: usize, pairs: &[[u32; 2]], out: &mut [[f64; 4]]) {
        for &[p, n] in pairs {
            let (p, n) = (p as usize, n as usize);
            let t = pair_term(sub(xyzr[n], xyzr[p]), self.radius[p] + self.radius[n]);
            let (sp, sn) = (self.mass[n], -self.mass[p]);
            if let Some(o) = out.get_mut(p.wrapping_sub(l0)) {
                for c in 0..4 {
                    o[c] += t[c] * sp;
                }
            }
            if let Some(o) = out.get_mut(n.wrapping_sub(l0)) {
                for c in 0..4 {
                    o[c] += t[c] * sn;
                }
            }
        }
    }

    /// `pair_sums` four pairs at a time: the eight records loaded and turned into lanes of x, y,
    /// z and radius, the masses gathered, the term four wide, and the eight products added in
    /// pair order; the last few as `pair_sums` (no FMA: the same operations, the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn pair_sums_avx2(
        &self,
        xyzr: &[[f64; 4]],
        l0: usize,
        pairs: &[[u32; 2]],
        out: &mut [[f64; 4]],
    ) {
        use std::arch::x86_64::*;
        let n = self.order.len();
        // The loads read the records and masses of the pairs' members: `build` makes every pair
        // (l, m) with l < m < n, and `sums` hands over only those (checked here in debug
        // builds; a pass over the pairs at every step cost a tenth of the sums). The sums are
        // read and written only for members in the block.
        assert!(xyzr.len() == n && self.mass.len() == n && n < i32::MAX as usize);
        debug_assert!(pairs.iter().all(|&[p, m]| p < m && (m as usize) < n));
        let quads = pairs.len() / 4;
        // SAFETY: the indices are in bounds as said above.
        unsafe {
            let one = _mm256_set1_pd(1.0);
            let zero = _mm256_setzero_pd();
            // (x, y, z, r) of four particles to x, y, z and r of the four.
            let lanes = |ids: [usize; 4]| {
                let record = |i: usize| _mm256_loadu_pd(xyzr.as_ptr().add(ids[i]) as *const f64);
                let (v0, v1, v2, v3) = (record(0), record(1), record(2), record(3));
                let (t0, t1) = (_mm256_unpacklo_pd(v0, v1), _mm256_unpackhi_pd(v0, v1));
                let (t2, t3) = (_mm256_unpacklo_pd(v2, v3), _mm256_unpackhi_pd(v2, v3));
                [
                    _mm256_permute2f128_pd::<0x20>(t0, t2),
                    _mm256_permute2f128_pd::<0x20>(t1, t3),
                    _mm256_permute2f128_pd::<0x31>(t0, t2),
                    _mm256_permute2f128_pd::<0x31>(t1, t3),
                ]
            };
            // Lanes of x, y, z to the four (x, y, z, 0).
            let records = |x: __m256d, y: __m256d, z: __m256d| {
                let (lo_xy, hi_xy) = (_mm256_unpacklo_pd(x, y), _mm256_unpackhi_pd(x, y));
                let (lo_z, hi_z) = (_mm256_unpacklo_pd(z, zero), _mm256_unpackhi_pd(z, zero));
                [
                    _mm256_permute2f128_pd::<0x20>(lo_xy, lo_z),
                    _mm256_permute2f128_pd::<0x20>(hi_xy, hi_z),
                    _mm256_permute2f128_pd::<0x31>(lo_xy, lo_z),
                    _mm256_permute2f128_pd::<0x31>(hi_xy, hi_z),
                ]
            };
            let base = out.as_mut_ptr() as *mut f64;
            let add = |l: usize, v: __m256d| {
                let at = base.add(4 * l);
                _mm256_storeu_pd(at, _mm256_add_pd(_mm256_loadu_pd(at), v));
            };
            let len = out.len();
            // The lower member's sum stays in a register through its run of pairs: no pair of
            // the run adds to it as the higher member (those pairs came before the run).
            let (mut held, mut sum) = (None, zero);
            for k in 0..quads {
                let q = &pairs[4 * k..4 * k + 4];
                let (p, m) = (
                    std::array::from_fn(|i| q[i][0] as usize),
                    std::array::from_fn(|i| q[i][1] as usize),
                );
                let (xp, xm) = (lanes(p), lanes(m));
                let rho = [0, 1, 2].map(|c| _mm256_sub_pd(xm[c], xp[c]));
                let d2 = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(rho[0], rho[0]), _mm256_mul_pd(rho[1], rho[1])),
                    _mm256_mul_pd(rho[2], rho[2]),
                );
                // max(d, s) as f64::max gives it: d is no NaN unless the positions are.
                let d = _mm256_max_pd(_mm256_sqrt_pd(d2), _mm256_add_pd(xp[3], xm[3]));
                let w = _mm256_div_pd(one, _mm256_mul_pd(_mm256_mul_pd(d, d), d));
                let t = rho.map(|r| _mm256_mul_pd(r, w));
                let index = |i: [usize; 4]| {
                    _mm_setr_epi32(i[0] as i32, i[1] as i32, i[2] as i32, i[3] as i32)
                };
                let mass_p = _mm256_i32gather_pd::<8>(self.mass.as_ptr(), index(p));
                let mass_m = _mm256_i32gather_pd::<8>(self.mass.as_ptr(), index(m));
                let sm = _mm256_sub_pd(zero, mass_p);
                let to_p = records(
                    _mm256_mul_pd(t[0], mass_m),
                    _mm256_mul_pd(t[1], mass_m),
                    _mm256_mul_pd(t[2], mass_m),
                );
                let to_m = records(
                    _mm256_mul_pd(t[0], sm),
                    _mm256_mul_pd(t[1], sm),
                    _mm256_mul_pd(t[2], sm),
                );
                for i in 0..4 {
                    let (lp, lm) = (p[i].wrapping_sub(l0), m[i].wrapping_sub(l0));
                    if lp < len {
                        if held != Some(lp) {
                            if let Some(l) = held {
                                _mm256_storeu_pd(base.add(4 * l), sum);
                            }
                            held = Some(lp);
                            sum = _mm256_loadu_pd(base.add(4 * lp));
                        }
                        sum = _mm256_add_pd(sum, to_p[i]);
                    }
                    if lm < len {
                        add(lm, to_m[i]);
                    }
                }
            }
            if let Some(l) = held {
                _mm256_storeu_pd(base.add(4 * l), sum);
            }
        }
        self.pair_sums(xyzr, l0, &pairs[4 * quads..], out);
    }
}

/// b - a for two records' positions.
#[inline(always)]
fn sub(b: [f64; 4], a: [f64; 4]) -> [f64; 3] {
    [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
}

/// t = rho / max(|rho|, s)^3 (x, y, z, 0), in the operations of glam's length.
#[inline(always)]
fn pair_term(rho: [f64; 3], soft: f64) -> [f64; 4] {
    let d = (rho[0] * rho[0] + rho[1] * rho[1] + rho[2] * rho[2])
        .sqrt()
        .max(soft);
    let w = 1.0 / (d * d * d);
    [rho[0] * w, rho[1] * w, rho[2] * w, 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_every_near_pair_and_sums_each_once_from_both_sides() {
        let json = r#"{ "name": "c", "dt": 1.0, "contact": { "enabled": false },
            "species": [ { "name": "a", "count": 300, "radius": 40.0, "density": 3000.0 },
                         { "name": "b", "count": 200, "radius": 80.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 3000.0, "seed": 4 } }"#;
        let s = crate::bench::scene_from(json).unwrap();
        let e = Ensemble::new(vec![s.clone(), s]).unwrap();
        let pos = e.initial_state().pos;
        let g = e.scenes[1].gravity.unwrap();
        let mut sums = Vec::new();
        for threads in [1, 2] {
            let workers = Workers::new(threads);
            let list = NearList::build(&e, &pos, 1, 2.0, &workers);
            let mut pairs = 0;
            for i in e.scene_range(1) {
                let mut want: Vec<usize> = e
                    .scene_range(1)
                    .filter(|&j| {
                        let s = 2.0 * (e.radius[i] + e.radius[j]);
                        j != i && (pos[j] - pos[i]).length_squared() < s * s
                    })
                    .collect();
                let mut got = list.partners(i);
                got.sort_unstable();
                want.sort_unstable();
                assert_eq!(got, want, "particle {i}");
                pairs += want.len();
                // The near law summed plainly agrees to rounding.
                let mut a = DVec3::ZERO;
                for &j in &want {
                    let rho = pos[j] - pos[i];
                    let d = rho.length().max(e.radius[i] + e.radius[j]);
                    a += rho * (e.mass[j] / (d * d * d));
                }
                let near = list.acceleration(&pos, g, i);
                assert!(
                    (near - a * g).length() <= 1e-12 * (a * g).length(),
                    "particle {i}"
                );
            }
            assert!(pairs > 100, "the cloud has near pairs ({pairs})");
            let mut out = vec![DVec3::ZERO; e.len()];
            let mut scratch = NearScratch::default();
            list.accelerations(&pos, g, &mut out, &mut scratch, &workers);
            for i in e.scene_range(1) {
                assert_eq!(out[i], list.acceleration(&pos, g, i), "particle {i}");
            }
            assert!(out[..e.scene_range(1).start]
                .iter()
                .all(|a| *a == DVec3::ZERO));
            sums.push(out);
        }
        assert_eq!(sums[0], sums[1], "one thread and two give the same bits");
    }

    /// Blocks cut anywhere, vector unit or not, give every particle its sum's bits: the pairs
    /// taken once and added to both members keep each particle's partner order.
    #[test]
    fn pair_sums_in_any_blocks_are_the_per_particle_sums_bits() {
        let json = r#"{ "name": "c", "dt": 1.0, "contact": { "enabled": false },
            "species": [ { "name": "a", "count": 1200, "radius": 40.0, "density": 3000.0 },
                         { "name": "b", "count": 300, "radius": 80.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 3000.0, "seed": 7 } }"#;
        let s = crate::bench::scene_from(json).unwrap();
        let e = Ensemble::new(vec![s]).unwrap();
        let pos = e.initial_state().pos;
        let g = e.scenes[0].gravity.unwrap();
        let list = NearList::build(&e, &pos, 0, 2.5, &Workers::new(1));
        assert!(
            list.pairs.len() > 2000,
            "the cloud has near pairs ({})",
            list.pairs.len()
        );
        let n = e.len();
        let xyzr: Vec<[f64; 4]> = (0..n)
            .map(|l| {
                let p = pos[list.id(l)];
                [p.x, p.y, p.z, list.radius[l]]
            })
            .collect();
        for cuts in [
            vec![0, n],
            vec![0, 1, 700, 1301, n],
            vec![0, 333, 334, 1024, n],
        ] {
            for vector in [true, false] {
                let mut out = vec![[f64::NAN; 4]; n];
                for w in cuts.windows(2) {
                    let (l0, l1) = (w[0], w[1]);
                    if vector {
                        list.sums(&xyzr, l0, &mut out[l0..l1]);
                    } else {
                        // The scalar path alone: partners below the block, then the pairs.
                        let own =
                            &list.pairs[list.pair_start[l0] as usize..list.pair_start[l1] as usize];
                        let block = &mut out[l0..l1];
                        block.fill([0.0; 4]);
                        list.pair_sums(&xyzr, l0, &list.pairs_from_below(l0, l1), block);
                        list.pair_sums(&xyzr, l0, own, block);
                    }
                }
                for (l, sum) in out.iter().enumerate() {
                    let i = list.id(l);
                    let a = DVec3::new(sum[0], sum[1], sum[2]) * g;
                    assert_eq!(
                        a,
                        list.acceleration(&pos, g, i),
                        "cuts {cuts:?}, vector {vector}, particle {i}"
                    );
                }
            }
        }
    }

    /// A scene spread far wider than its reach gets wider cells, and still every near pair.
    #[test]
    fn a_sparse_scene_keeps_its_pairs() {
        let json = r#"{ "name": "c", "dt": 1.0, "contact": { "enabled": false },
            "species": [ { "name": "a", "count": 40, "radius": 40.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 2000.0, "seed": 2 } }"#;
        let s = crate::bench::scene_from(json).unwrap();
        let e = Ensemble::new(vec![s]).unwrap();
        let mut pos = e.initial_state().pos;
        // Two particles close together, one a thousand kilometres off.
        pos[1] = pos[0] + DVec3::new(100.0, 0.0, 0.0);
        pos[2] = DVec3::new(1e6, -1e6, 1e6);
        let list = NearList::build(&e, &pos, 0, 2.0, &Workers::new(1));
        assert!(list.partners(0).contains(&1) && list.partners(1).contains(&0));
        assert!(list.partners(2).is_empty());
    }
}
