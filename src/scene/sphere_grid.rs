//! A hash grid of sphere centres for the work before the first step (random placement, the
//! overlap check of a particle file): cells a little wider than the largest diameter, so any two
//! spheres that touch lie in the same or in neighbouring cells, and each query looks at the 27
//! cells around a point instead of at every sphere placed so far.

use glam::DVec3;
use std::collections::HashMap;

pub struct SphereGrid {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl SphereGrid {
    /// A grid for spheres of radius at most `largest_radius`. The 0.1 % margin keeps the
    /// rounding of `x / cell` from separating two touching spheres by two cells.
    pub fn new(largest_radius: f64) -> SphereGrid {
        SphereGrid {
            cell: (2.0 * largest_radius * 1.001).max(f64::MIN_POSITIVE),
            cells: HashMap::new(),
        }
    }

    fn key(&self, c: DVec3) -> [i64; 3] {
        let k = (c / self.cell).floor();
        [k.x as i64, k.y as i64, k.z as i64]
    }

    pub fn insert(&mut self, id: u32, c: DVec3) {
        self.cells.entry(self.key(c)).or_default().push(id);
    }

    /// Every id in the 27 cells around `c`: a superset of the spheres that can touch a sphere
    /// of at most the largest radius centred at `c`.
    pub fn near(&self, c: DVec3) -> impl Iterator<Item = u32> + '_ {
        let [x, y, z] = self.key(c);
        (-1..=1)
            .flat_map(move |dx| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dz| (dx, dy, dz))))
            .filter_map(move |(dx, dy, dz)| {
                let k = [
                    x.saturating_add(dx),
                    y.saturating_add(dy),
                    z.saturating_add(dz),
                ];
                self.cells.get(&k)
            })
            .flatten()
            .copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The grid finds every pair closer than the largest diameter that a scan of all pairs finds.
    #[test]
    fn near_holds_every_touching_neighbour() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let r = 1.0;
        let pts: Vec<DVec3> = (0..2000)
            .map(|_| {
                DVec3::new(
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                    rng.random_range(-10.0..10.0),
                )
            })
            .collect();
        let mut g = SphereGrid::new(r);
        for (i, p) in pts.iter().enumerate() {
            g.insert(i as u32, *p);
        }
        for (i, p) in pts.iter().enumerate() {
            let mut near: Vec<u32> = g.near(*p).collect();
            near.sort();
            for (j, q) in pts.iter().enumerate() {
                if p.distance(*q) < 2.0 * r {
                    assert!(near.binary_search(&(j as u32)).is_ok(), "{i} {j}");
                }
            }
        }
    }
}
