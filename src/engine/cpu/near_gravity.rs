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
/// increasing l; `mass` and `radius` are by l.
#[derive(Debug, Clone, Default)]
pub struct NearList {
    scene_start: usize,
    order: Vec<u32>,
    rank: Vec<u32>,
    start: Vec<u32>,
    partner: Vec<u32>,
    mass: Vec<f64>,
    radius: Vec<f64>,
}

/// What a step's near sum works in: each particle's (x, y, z, radius) in the grid's order, one
/// 32-byte record that a single load brings (four gathers did), and the sums.
#[derive(Debug, Clone, Default)]
pub struct NearScratch {
    xyzr: Vec<[f64; 4]>,
    sums: Vec<DVec3>,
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
        NearList {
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
        s.sums.resize(n, DVec3::ZERO);
        let xyzr = &s.xyzr[..];
        workers.for_ragged_blocks(true, &mut s.sums[..], blocks, &mut none, |b0, block, _| {
            self.sums(g, xyzr, b0 * BLOCK, block);
            None
        });
        let sums = &s.sums[..];
        let scene = &mut out[self.scene_start..self.scene_start + n];
        workers.for_ragged_blocks(true, scene, blocks, &mut none, |b0, block, _| {
            for (i, a) in (b0 * BLOCK..).zip(block) {
                *a = sums[self.rank[i] as usize];
            }
            None
        });
    }

    /// The sums of the list's particles from `l0` into `out`, their records in `xyzr`; four
    /// partners at a time on AVX2 (no FMA: the same operations, the same bits).
    fn sums(&self, g: f64, xyzr: &[[f64; 4]], l0: usize, out: &mut [DVec3]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the feature the function is compiled for.
            return unsafe { self.sums_avx2(g, xyzr, l0, out) };
        }
        for (q, o) in out.iter_mut().enumerate() {
            let l = l0 + q;
            *o = self.summed(g, l, self.start[l] as usize, [0.0; 4], |m, c| xyzr[m][c]);
        }
    }

    /// Four partners at a time: their records loaded and turned into four lanes of x, y, z and
    /// radius (one load a record, where x, y, z and the radius were four gathers), their masses
    /// gathered, the term's operations four wide, and the four products added to the sum in
    /// partner order; the last few as `summed`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn sums_avx2(&self, g: f64, xyzr: &[[f64; 4]], l0: usize, out: &mut [DVec3]) {
        use std::arch::x86_64::*;
        let n = self.order.len();
        // The loads read the records and masses of the partners given: each must be a particle
        // of the list.
        assert!(xyzr.len() == n && self.mass.len() == n && n < i32::MAX as usize);
        for (q, o) in out.iter_mut().enumerate() {
            let l = l0 + q;
            let (from, to) = (self.start[l] as usize, self.start[l + 1] as usize);
            let partners = &self.partner[from..to];
            assert!(partners.iter().all(|&m| (m as usize) < n));
            let quads = (to - from) / 4;
            let mut a = [0.0f64; 4];
            // SAFETY: every partner index was checked above; the loads are within their slices.
            unsafe {
                let li = _mm_set1_epi32(l as i32);
                let own = [0, 1, 2].map(|c| _mm256_set1_pd(xyzr[l][c]));
                let r_own = _mm256_set1_pd(self.radius[l]);
                let one = _mm256_set1_pd(1.0);
                let zero = _mm256_setzero_pd();
                let mut sum = _mm256_setzero_pd();
                for k in 0..quads {
                    let at = partners.as_ptr().add(4 * k);
                    let mi = _mm_loadu_si128(at as *const __m128i);
                    let record = |i: usize| {
                        _mm256_loadu_pd(xyzr.as_ptr().add(*at.add(i) as usize) as *const f64)
                    };
                    let (v0, v1, v2, v3) = (record(0), record(1), record(2), record(3));
                    // (x, y, z, r) of four partners to x, y, z and r of the four.
                    let (t0, t1) = (_mm256_unpacklo_pd(v0, v1), _mm256_unpackhi_pd(v0, v1));
                    let (t2, t3) = (_mm256_unpacklo_pd(v2, v3), _mm256_unpackhi_pd(v2, v3));
                    let xm = [
                        _mm256_permute2f128_pd::<0x20>(t0, t2),
                        _mm256_permute2f128_pd::<0x20>(t1, t3),
                        _mm256_permute2f128_pd::<0x31>(t0, t2),
                    ];
                    let r_m = _mm256_permute2f128_pd::<0x31>(t1, t3);
                    // Lanes whose partner is the higher: rho = x_m - x_l; else x_l - x_m.
                    let higher =
                        _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm_cmpgt_epi32(mi, li)));
                    let mut rho = [zero; 3];
                    for c in 0..3 {
                        let up = _mm256_sub_pd(xm[c], own[c]);
                        let down = _mm256_sub_pd(own[c], xm[c]);
                        rho[c] = _mm256_blendv_pd(down, up, higher);
                    }
                    let d2 = _mm256_add_pd(
                        _mm256_add_pd(_mm256_mul_pd(rho[0], rho[0]), _mm256_mul_pd(rho[1], rho[1])),
                        _mm256_mul_pd(rho[2], rho[2]),
                    );
                    let soft = _mm256_add_pd(r_own, r_m);
                    // max(d, s) as f64::max gives it: d is no NaN unless the positions are.
                    let d = _mm256_max_pd(_mm256_sqrt_pd(d2), soft);
                    let w = _mm256_div_pd(one, _mm256_mul_pd(_mm256_mul_pd(d, d), d));
                    let mass = _mm256_i32gather_pd::<8>(self.mass.as_ptr(), mi);
                    let sm = _mm256_blendv_pd(_mm256_sub_pd(zero, mass), mass, higher);
                    let (tx, ty, tz) = (
                        _mm256_mul_pd(_mm256_mul_pd(rho[0], w), sm),
                        _mm256_mul_pd(_mm256_mul_pd(rho[1], w), sm),
                        _mm256_mul_pd(_mm256_mul_pd(rho[2], w), sm),
                    );
                    // The four (x, y, z, 0) products, added in partner order.
                    let lo_xy = _mm256_unpacklo_pd(tx, ty);
                    let hi_xy = _mm256_unpackhi_pd(tx, ty);
                    let lo_z = _mm256_unpacklo_pd(tz, zero);
                    let hi_z = _mm256_unpackhi_pd(tz, zero);
                    sum = _mm256_add_pd(sum, _mm256_permute2f128_pd::<0x20>(lo_xy, lo_z));
                    sum = _mm256_add_pd(sum, _mm256_permute2f128_pd::<0x20>(hi_xy, hi_z));
                    sum = _mm256_add_pd(sum, _mm256_permute2f128_pd::<0x31>(lo_xy, lo_z));
                    sum = _mm256_add_pd(sum, _mm256_permute2f128_pd::<0x31>(hi_xy, hi_z));
                }
                _mm256_storeu_pd(a.as_mut_ptr(), sum);
            }
            *o = self.summed(g, l, from + 4 * quads, a, |m, c| xyzr[m][c]);
        }
    }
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
        let cfg = crate::config::parse_scene(json, "t").unwrap();
        let s = crate::scene::resolve(&cfg, std::path::Path::new("."), "t").unwrap();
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

    /// A scene spread far wider than its reach gets wider cells, and still every near pair.
    #[test]
    fn a_sparse_scene_keeps_its_pairs() {
        let json = r#"{ "name": "c", "dt": 1.0, "contact": { "enabled": false },
            "species": [ { "name": "a", "count": 40, "radius": 40.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 2000.0, "seed": 2 } }"#;
        let cfg = crate::config::parse_scene(json, "t").unwrap();
        let s = crate::scene::resolve(&cfg, std::path::Path::new("."), "t").unwrap();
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
