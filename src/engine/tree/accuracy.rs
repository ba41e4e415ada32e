//! The tree's force error on a given state, measured against the exact direct sum: for a scene
//! with `gravity.tolerance` the tree's error is part of the error the user accepts, so it is
//! measured on the scene's own particles (docs/MODEL.md sec. 6.4) rather than assumed from a
//! table. The exact sum costs N per particle, so large scenes are measured on a sample.

use super::{Bodies, Tree, TreeSettings};
use crate::physics::lanes::{each, F, LANES, M, V};
use glam::DVec3;
use rayon::prelude::*;

/// The exact sums of a measurement cost at most about this many pair terms (some 0.5 s on two
/// cores): every particle up to 16,384, a stride sample beyond.
pub const MEASURE_PAIRS: usize = 1 << 28;

/// The particles a measurement looks at: all of them, or every k-th so that the exact sums stay
/// within `MEASURE_PAIRS` (the positions of a generated or loaded scene carry no order in
/// space that a stride could alias with, and the sample is the same on every run).
pub fn sample(n: usize) -> Vec<u32> {
    let most = (MEASURE_PAIRS / n.max(1)).max(1);
    let stride = n.div_ceil(most).max(1);
    (0..n).step_by(stride).map(|i| i as u32).collect()
}

/// The exact acceleration over G of particle i: the direct sum's softened law, j in order (the
/// scalar form that `exact_lanes` must match bit for bit).
#[cfg(test)]
fn exact(b: &Bodies, i: usize) -> DVec3 {
    let (ri, si) = (b.pos[i], b.radius[i]);
    let mut a = DVec3::ZERO;
    for j in 0..b.pos.len() {
        if j != i {
            let rho = b.pos[j] - ri;
            let d = rho.length().max(si + b.radius[j]);
            a += rho * (b.mass[j] / (d * d * d));
        }
    }
    a
}

/// `exact` for up to LANES particles at once, the last repeated in the empty lanes (each lane
/// the scalar sum's bits: the same terms in the same order, a particle's own left out), compiled
/// for AVX2 where the processor has it.
fn exact_lanes(b: &Bodies, ids: &[u32]) -> Vec<DVec3> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has the feature the function is compiled for.
        return unsafe { exact_lanes_avx2(b, ids) };
    }
    exact_lanes_any(b, ids)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn exact_lanes_avx2(b: &Bodies, ids: &[u32]) -> Vec<DVec3> {
    exact_lanes_any(b, ids)
}

#[inline(always)]
fn exact_lanes_any(b: &Bodies, ids: &[u32]) -> Vec<DVec3> {
    let id = each!(l => ids[l.min(ids.len() - 1)] as usize);
    let pos = V::from_fn(|l| b.pos[id[l]]);
    let radius = F::from_fn(|l| b.radius[id[l]]);
    let mut a = V::ZERO;
    for j in 0..b.pos.len() {
        let other = M::from_fn(|l| id[l] != j);
        let rho = V::splat(b.pos[j]) - pos;
        let d = rho.length().max(radius + F::splat(b.radius[j]));
        let w = F::splat(b.mass[j]) / (d * d * d);
        a = other.select_v(a + rho * w, a);
    }
    (0..ids.len()).map(|l| a.lane(l)).collect()
}

/// Exact accelerations of a sample, and their rms: the scale errors are measured against.
pub struct Reference {
    sample: Vec<u32>,
    exact: Vec<DVec3>,
    rms: f64,
}

impl Reference {
    pub fn new(b: &Bodies, sample: Vec<u32>) -> Reference {
        let exact: Vec<DVec3> = sample
            .par_chunks(LANES)
            .flat_map_iter(|ids| exact_lanes(b, ids))
            .collect();
        let sum2: f64 = exact.iter().map(|a| a.length_squared()).sum();
        let rms = (sum2 / exact.len().max(1) as f64).sqrt();
        Reference { sample, exact, rms }
    }

    pub fn sampled(&self) -> usize {
        self.sample.len()
    }

    /// The largest |a_tree - a_exact| over the sample, over the sample's rms |a_exact|, for the
    /// tree `settings` builds on `b` (0 when the scene has no field at all).
    pub fn max_error(&self, b: &Bodies, tree: &Tree, settings: &TreeSettings) -> f64 {
        if self.rms == 0.0 || !self.rms.is_finite() {
            return 0.0;
        }
        // Which pack of leaves holds each particle, so that each pack with sampled members is
        // walked once.
        let mut pack_of = vec![u32::MAX; b.pos.len()];
        for pack in 0..tree.packs() {
            for &j in tree.pack_members(pack) {
                pack_of[j as usize] = pack as u32;
            }
        }
        let mut packs: Vec<u32> = self.sample.iter().map(|&i| pack_of[i as usize]).collect();
        packs.sort_unstable();
        packs.dedup();
        let walked: Vec<(u32, DVec3)> = packs
            .par_iter()
            .flat_map_iter(|&pack| {
                let mut out = Vec::new();
                tree.pack_field(b, pack as usize, settings, &mut out);
                out.into_iter().map(|(i, a, _)| (i, a))
            })
            .collect();
        let mut tree_acc = vec![DVec3::ZERO; b.pos.len()];
        for (i, a) in walked {
            tree_acc[i as usize] = a;
        }
        let worst = self
            .sample
            .iter()
            .zip(&self.exact)
            .map(|(&i, e)| (tree_acc[i as usize] - *e).length())
            .fold(0.0, f64::max);
        worst / self.rms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four sampled particles at a time give each one the scalar sum's bits, short groups too.
    #[test]
    fn the_lane_sums_are_the_scalar_sums_bits() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 301;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()) * 2000.0)
            .collect();
        let radius: Vec<f64> = (0..n).map(|i| [40.0, 80.0][i % 2]).collect();
        let mass: Vec<f64> = (0..n).map(|_| rng.random_range(1e9..1e10)).collect();
        let b = Bodies {
            pos: &pos,
            mass: &mass,
            radius: &radius,
        };
        for ids in [&[0u32, 1, 2, 3][..], &[7, 150, 300], &[299], &[4, 5, 6, 8]] {
            let lanes = exact_lanes(&b, ids);
            assert_eq!(lanes.len(), ids.len());
            for (&i, a) in ids.iter().zip(&lanes) {
                let e = exact(&b, i as usize);
                assert_eq!(
                    a.to_array().map(f64::to_bits),
                    e.to_array().map(f64::to_bits)
                );
            }
        }
    }

    #[test]
    fn a_sample_stays_within_the_pair_budget_and_covers_small_scenes() {
        assert_eq!(sample(1000).len(), 1000);
        assert_eq!(sample(16_384).len(), 16_384);
        for n in [16_385, 100_000, 1_000_000] {
            let s = sample(n);
            assert!(s.len() * n <= MEASURE_PAIRS + n, "{n}: {}", s.len());
            assert!(s.len() * n >= MEASURE_PAIRS / 2, "{n}: {}", s.len());
            assert!(s.windows(2).all(|w| w[0] < w[1]) && *s.last().unwrap() < n as u32);
        }
    }
}
