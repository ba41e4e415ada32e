//! Where a scene's particles come from: a generator (random cube or ball), a list, or a snapshot
//! file; and the check that they start without overlap.

use super::sphere_grid::SphereGrid;
use super::{Checker, Particles, Scene, Species};
use crate::config::{ConfigError, ListEntry, SceneConfig};
use crate::io::snapshot;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

pub(super) fn build_particles(
    ck: &Checker,
    cfg: &SceneConfig,
    scene: &Scene,
    dir: &Path,
) -> Result<Particles, ConfigError> {
    let p = &cfg.particles;
    let sources = [p.generator.is_some(), p.file.is_some(), p.list.is_some()]
        .iter()
        .filter(|b| **b)
        .count();
    if sources != 1 {
        return Err(ck.err(
            "particles",
            "give exactly one of \"generator\", \"file\" or \"list\"",
        ));
    }
    if let Some(gen) = &p.generator {
        let seed = p
            .seed
            .ok_or_else(|| ck.err("particles.seed", "a generator needs an integer seed"))?;
        for (i, s) in cfg.species.iter().enumerate() {
            if s.count == 0 {
                return Err(ck.err(
                    format!("species[{i}].count"),
                    "is 0; a generator needs a count of at least 1 for every species",
                ));
            }
        }
        let counts: Vec<u32> = cfg.species.iter().map(|s| s.count).collect();
        let n: u64 = counts.iter().map(|&c| c as u64).sum();
        let slots = (counts.iter().zip(&scene.species))
            .map(|(&c, s)| c as u64 * s.slots as u64)
            .sum();
        if let Some(why) = super::memory::refusal(n, slots, super::memory::physical_memory()) {
            return Err(ck.err("species", why));
        }
        let region = match gen.as_str() {
            "random_cube" => {
                let side = p.side.ok_or_else(|| {
                    ck.err(
                        "particles.side",
                        "random_cube needs the cube's side length in m",
                    )
                })?;
                ck.positive("particles.side", side, "the cube side")?;
                Region::Cube { side }
            }
            "random_ball" => {
                let radius = p.radius.ok_or_else(|| {
                    ck.err(
                        "particles.radius",
                        "random_ball needs the ball's radius in m",
                    )
                })?;
                ck.positive("particles.radius", radius, "the ball radius")?;
                Region::Ball { radius }
            }
            other => {
                return Err(ck.err(
                    "particles.generator",
                    format!(
                        "unknown generator \"{other}\"; use \"random_cube\" or \"random_ball\""
                    ),
                ));
            }
        };
        let field = if matches!(region, Region::Cube { .. }) {
            "particles.side"
        } else {
            "particles.radius"
        };
        return random_placement(&scene.species, &counts, region, seed)
            .map_err(|m| ck.err(field, m.to_string()));
    }
    if p.side.is_some() || p.seed.is_some() || p.radius.is_some() {
        return Err(ck.err("particles", "\"side\", \"radius\" and \"seed\" belong to a generator; remove them or use \"generator\""));
    }
    let parts = if let Some(list) = &p.list {
        from_list(ck, scene, list)?
    } else {
        let file = p.file.as_ref().expect("one source is set");
        let path = dir.join(file);
        snapshot::read_particles(&path, &scene.species)
            .map_err(|m| ck.err("particles.file", format!("{}: {m}", path.display())))?
    };
    if parts.is_empty() {
        return Err(ck.err("particles", "the scene has no particles"));
    }
    check_no_overlap(ck, scene, &parts, p.list.is_some())?;
    Ok(parts)
}

fn from_list(ck: &Checker, scene: &Scene, list: &[ListEntry]) -> Result<Particles, ConfigError> {
    let mut out = Particles::default();
    for (i, e) in list.iter().enumerate() {
        let sp = scene.species_index(&e.species).ok_or_else(|| {
            let names: Vec<&str> = scene.species.iter().map(|s| s.name.as_str()).collect();
            ck.err(
                format!("particles.list[{i}].species"),
                format!(
                    "no species named \"{}\"; the species are {names:?}",
                    e.species
                ),
            )
        })?;
        let pos = ck.finite3(&format!("particles.list[{i}].pos"), e.pos)?;
        let vel = ck.finite3(&format!("particles.list[{i}].vel"), e.vel)?;
        let spin = ck.finite3(&format!("particles.list[{i}].spin"), e.spin)?;
        if e.fixed && (vel != DVec3::ZERO || spin != DVec3::ZERO) {
            return Err(ck.err(
                format!("particles.list[{i}].vel"),
                "a fixed particle cannot move; give it zero vel and spin",
            ));
        }
        out.push(sp, pos, vel, spin, e.fixed);
    }
    Ok(out)
}

/// Overlapping initial particles would start with enormous spring energy; refuse them.
fn check_no_overlap(
    ck: &Checker,
    scene: &Scene,
    parts: &Particles,
    is_list: bool,
) -> Result<(), ConfigError> {
    // A list is hand-made: touching within rounding (1e-6 of the smaller radius) is allowed.
    const LIST_OVERLAP_LIMIT: f64 = 1e-6;
    // A file may come from a settled pile, where contacts overlap by about 1%.
    const FILE_OVERLAP_LIMIT: f64 = 0.1;
    let radius = |i: usize| scene.species[parts.species[i] as usize].radius;
    let limit = if is_list {
        LIST_OVERLAP_LIMIT
    } else {
        FILE_OVERLAP_LIMIT
    };
    let offends = |i: usize, j: usize| {
        let (ri, rj) = (radius(i), radius(j));
        let d = parts.pos[i].distance(parts.pos[j]);
        d == 0.0 || ri + rj - d > limit * ri.min(rj)
    };
    let largest = (0..parts.len()).map(radius).fold(0.0, f64::max);
    let mut grid = SphereGrid::new(largest);
    for (i, p) in parts.pos.iter().enumerate() {
        grid.insert(i as u32, *p);
    }
    // The first offending pair in (i, j) order, as a scan of all pairs would report it: pairs
    // that overlap are less than a diameter apart, so in neighbouring cells.
    for i in 0..parts.len() {
        let first = grid
            .near(parts.pos[i])
            .map(|j| j as usize)
            .filter(|&j| j > i && offends(i, j))
            .min();
        let Some(j) = first else { continue };
        let (ri, rj) = (radius(i), radius(j));
        let s = ri + rj;
        let d = parts.pos[i].distance(parts.pos[j]);
        let where_ = if is_list {
            format!("particles.list[{j}].pos")
        } else {
            "particles.file".to_string()
        };
        if d == 0.0 {
            return Err(ck.err(
                where_,
                format!("particles {i} and {j} are at the same position; move one of them"),
            ));
        }
        return Err(ck.err(
            where_,
            format!("particles {i} and {j} overlap by {:.4} m (centres {d:.4} m apart, radii sum {s:.4} m); move them apart", s - d),
        ));
    }
    Ok(())
}

/// Where a generator places particles, centred on the origin.
#[derive(Debug, Clone, Copy)]
pub enum Region {
    Cube { side: f64 },
    Ball { radius: f64 },
}

impl Region {
    fn volume(&self) -> f64 {
        match *self {
            Region::Cube { side } => side.powi(3),
            Region::Ball { radius } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        }
    }
    /// Half-width of the bounding cube that keeps a sphere of radius `r` inside.
    fn half(&self, r: f64) -> f64 {
        match *self {
            Region::Cube { side } => side / 2.0 - r,
            Region::Ball { radius } => radius - r,
        }
    }
    fn contains(&self, c: DVec3, r: f64) -> bool {
        match *self {
            Region::Cube { .. } => true,
            Region::Ball { radius } => c.length() <= radius - r,
        }
    }
}

/// Why a random region could not be filled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    #[error("the region cannot hold a sphere of radius {radius} m; make it larger")]
    RegionTooSmall { radius: f64 },
    #[error("the species fill {:.0} % of the region's volume, more than random placement can reach (it jams near {:.0} %); make the region larger or the counts smaller", 100.0 * fraction, 100.0 * JAMMING)]
    TooDense { fraction: f64 },
    #[error("could not place particle {particle} without overlap after {attempts} tries (packing fraction so far {packing:.2}); make the region larger")]
    NoRoom {
        particle: usize,
        attempts: u32,
        packing: f64,
    },
}

/// Random sequential placement of spheres jams near a packing fraction of 0.38 (0.384 for
/// equal spheres, a little more for mixtures); a request above this bound cannot be met, and is
/// refused before the first try instead of after minutes of them.
const JAMMING: f64 = 0.45;

/// Uniform random positions in the region, no overlaps, from a portable seeded RNG (ChaCha8):
/// the same seed gives the same particles on every machine. Species are placed in listed order.
pub fn random_placement(
    species: &[Species],
    counts: &[u32],
    region: Region,
    seed: u64,
) -> Result<Particles, PlacementError> {
    let wanted: f64 = species
        .iter()
        .zip(counts)
        .map(|(s, &n)| n as f64 * 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3))
        .sum();
    if wanted > JAMMING * region.volume() {
        return Err(PlacementError::TooDense {
            fraction: wanted / region.volume(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Particles::default();
    let mut radii: Vec<f64> = Vec::new();
    let largest = species.iter().map(|s| s.radius).fold(0.0, f64::max);
    let mut grid = SphereGrid::new(largest);
    const ATTEMPTS: u32 = 100_000;
    for (sp, (s, &count)) in species.iter().zip(counts).enumerate() {
        let half = region.half(s.radius);
        if half <= 0.0 {
            return Err(PlacementError::RegionTooSmall { radius: s.radius });
        }
        for _ in 0..count {
            let mut placed = false;
            for _ in 0..ATTEMPTS {
                let c = DVec3::new(
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                );
                // Spheres outside the 27 cells around c are farther than a diameter: they pass.
                if region.contains(c, s.radius)
                    && grid.near(c).all(|j| {
                        let j = j as usize;
                        out.pos[j].distance(c) >= radii[j] + s.radius
                    })
                {
                    grid.insert(out.len() as u32, c);
                    out.push(sp as u32, c, DVec3::ZERO, DVec3::ZERO, false);
                    radii.push(s.radius);
                    placed = true;
                    break;
                }
            }
            if !placed {
                let volume: f64 = radii
                    .iter()
                    .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
                    .sum();
                return Err(PlacementError::NoRoom {
                    particle: out.len(),
                    attempts: ATTEMPTS,
                    packing: volume / region.volume(),
                });
            }
        }
    }
    Ok(out)
}
