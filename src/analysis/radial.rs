//! Radial structure of one aggregate: distances from the centre of mass, shells of equal
//! particle number by rank (10 shells; 100 particles each for N = 1000), small-particle counts
//! per shell, and radial histograms.

use glam::DVec3;

pub const SHELLS: usize = 10;

/// The mass-weighted centre: sum m_i x_i / sum m_i, summed in particle order.
pub fn centre_of_mass(masses: &[f64], pos: &[DVec3]) -> DVec3 {
    let mt: f64 = masses.iter().sum();
    masses.iter().zip(pos).map(|(m, p)| *m * *p).sum::<DVec3>() / mt
}

/// Distances from the mass-weighted centre.
pub fn distances(masses: &[f64], pos: &[DVec3]) -> Vec<f64> {
    let com = centre_of_mass(masses, pos);
    pos.iter().map(|p| p.distance(com)).collect()
}

/// Shell index of every particle: ranks by distance (ties by id), SHELLS equal groups.
pub fn shell_of(r: &[f64]) -> Vec<usize> {
    let n = r.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| r[a].total_cmp(&r[b]).then(a.cmp(&b)));
    let mut out = vec![0; n];
    for (rank, &i) in order.iter().enumerate() {
        out[i] = (rank * SHELLS / n).min(SHELLS - 1);
    }
    out
}

/// How many particles of `species` each shell holds.
pub fn count_per_shell(shell: &[usize], species: &[u32], which: u32) -> [u64; SHELLS] {
    let mut c = [0u64; SHELLS];
    for (s, &sp) in shell.iter().zip(species) {
        if sp == which {
            c[*s] += 1;
        }
    }
    c
}

/// Counts in bins of `width` from 0.
pub fn histogram(r: &[f64], width: f64, bins: usize) -> Vec<u64> {
    let mut h = vec![0u64; bins];
    for &x in r {
        let b = ((x / width) as usize).min(bins - 1);
        h[b] += 1;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shells_hold_equal_numbers_and_add_up() {
        let r: Vec<f64> = (0..1000).map(|i| ((i * 7919) % 1000) as f64).collect();
        let shell = shell_of(&r);
        let species: Vec<u32> = (0..1000).map(|i| (i % 2) as u32).collect();
        let (a, b) = (
            count_per_shell(&shell, &species, 0),
            count_per_shell(&shell, &species, 1),
        );
        for s in 0..SHELLS {
            assert_eq!(a[s] + b[s], 100);
        }
        assert_eq!(shell.iter().filter(|&&s| s == 0).count(), 100);
        // The innermost shell holds the 100 smallest distances.
        assert!(r
            .iter()
            .zip(&shell)
            .filter(|(_, s)| **s == 0)
            .all(|(x, _)| *x < 100.0));
    }

    #[test]
    fn distances_are_from_the_mass_weighted_centre() {
        let d = distances(&[1.0, 3.0], &[DVec3::ZERO, DVec3::new(4.0, 0.0, 0.0)]);
        assert_eq!(d, vec![3.0, 1.0]);
    }
}
