//! Size sorting of one scene at one instant: small particles per radial shell, and the three K-S
//! tests of P16 (large vs small; large vs its initial distribution; small vs its initial one).

use super::ks::{two_sample, Ks};
use super::radial::{count_per_shell, distances, shell_of, SHELLS};
use crate::scene::Scene;
use glam::DVec3;

/// The smallest and largest species and their initial radial distributions.
#[derive(Debug, Clone)]
pub struct Baseline {
    pub small: u32,
    pub large: u32,
    pub small0: Vec<f64>,
    pub large0: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sorting {
    pub small_per_shell: [u64; SHELLS],
    pub large_vs_small: Ks,
    pub large_vs_initial: Ks,
    pub small_vs_initial: Ks,
}

fn masses(scene: &Scene) -> Vec<f64> {
    (0..scene.particles.len()).map(|i| scene.mass(i)).collect()
}

fn split(r: &[f64], species: &[u32], which: u32) -> Vec<f64> {
    r.iter()
        .zip(species)
        .filter(|(_, s)| **s == which)
        .map(|(x, _)| *x)
        .collect()
}

impl Baseline {
    /// None for a scene with fewer than two species (nothing to sort) or fewer than 10 particles.
    pub fn of(scene: &Scene) -> Option<Baseline> {
        if scene.species.len() < 2 || scene.particles.len() < SHELLS {
            return None;
        }
        let by_radius = |pick_max: bool| {
            let it = scene.species.iter().enumerate();
            let best = if pick_max {
                it.max_by(|a, b| a.1.radius.total_cmp(&b.1.radius))
            } else {
                it.min_by(|a, b| a.1.radius.total_cmp(&b.1.radius))
            };
            best.map(|(k, _)| k as u32).expect("species exist")
        };
        let (small, large) = (by_radius(false), by_radius(true));
        let r = distances(&masses(scene), &scene.particles.pos);
        let species = &scene.particles.species;
        Some(Baseline {
            small,
            large,
            small0: split(&r, species, small),
            large0: split(&r, species, large),
        })
    }
}

pub fn sample(scene: &Scene, b: &Baseline, pos: &[DVec3]) -> Sorting {
    let r = distances(&masses(scene), pos);
    let species = &scene.particles.species;
    let (rs, rl) = (split(&r, species, b.small), split(&r, species, b.large));
    Sorting {
        small_per_shell: count_per_shell(&shell_of(&r), species, b.small),
        large_vs_small: two_sample(&rl, &rs),
        large_vs_initial: two_sample(&rl, &b.large0),
        small_vs_initial: two_sample(&rs, &b.small0),
    }
}

/// CSV header fragment and row fragment (empty fields for a scene without a baseline).
pub const CSV_HEADER: &str = "small_shell_1,small_shell_2,small_shell_3,small_shell_4,small_shell_5,small_shell_6,small_shell_7,small_shell_8,small_shell_9,small_shell_10,ks_ls_d,ks_ls_p,ks_l0_d,ks_l0_p,ks_s0_d,ks_s0_p";

pub fn csv_fields(s: Option<&Sorting>) -> String {
    match s {
        None => ",".repeat(SHELLS + 5),
        Some(s) => {
            let shells: Vec<String> = s.small_per_shell.iter().map(|c| c.to_string()).collect();
            // p in exponent form: deep sorting drives it to 1e-100 and below, which plain
            // decimals would spell out digit by digit (both forms round-trip exactly).
            format!(
                "{},{},{:e},{},{:e},{},{:e}",
                shells.join(","),
                s.large_vs_small.d,
                s.large_vs_small.p,
                s.large_vs_initial.d,
                s.large_vs_initial.p,
                s.small_vs_initial.d,
                s.small_vs_initial.p
            )
        }
    }
}
