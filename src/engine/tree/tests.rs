//! The tree against the exact direct sum: error falling with theta and with the quadrupole,
//! the direct sum itself as theta -> 0, and the awkward inputs (coincident keys, a lone far
//! particle, a scene that expands a hundredfold).

use super::*;
use rand::{Rng, SeedableRng};

struct Cloud {
    pos: Vec<DVec3>,
    mass: Vec<f64>,
    radius: Vec<f64>,
}

impl Cloud {
    fn bodies(&self) -> Bodies<'_> {
        Bodies {
            pos: &self.pos,
            mass: &self.mass,
            radius: &self.radius,
        }
    }
}

/// n P16-like spheres (40 and 80 m, 3000 kg/m^3) uniform in a ball of radius `r`.
fn ball(n: usize, r: f64, seed: u64) -> Cloud {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut pos = Vec::new();
    while pos.len() < n {
        let p = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if p.length_squared() <= 1.0 {
            pos.push(p * r);
        }
    }
    let radius: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 40.0 } else { 80.0 })
        .collect();
    let mass = radius
        .iter()
        .map(|s| crate::physics::sphere_mass(*s, 3000.0))
        .collect();
    Cloud { pos, mass, radius }
}

fn direct(c: &Cloud, i: usize) -> DVec3 {
    let mut a = DVec3::ZERO;
    for j in 0..c.pos.len() {
        if j != i {
            let rho = c.pos[j] - c.pos[i];
            let d = rho.length().max(c.radius[i] + c.radius[j]);
            a += rho * (c.mass[j] / (d * d * d));
        }
    }
    a
}

/// |a_tree - a_direct| / a_rms for each particle, a_rms the rms of |a_direct| (the measure
/// `gravity.tolerance` uses, docs/MODEL.md sec. 6.3).
fn each_error(c: &Cloud, t: &TreeSettings) -> Vec<f64> {
    let mut tree = Tree::default();
    tree.build(&c.bodies());
    each_error_of(c, &tree.field(&c.bodies(), t))
}

/// `each_error` of a field a tree gave for c.
fn each_error_of(c: &Cloud, field: &[(DVec3, f64)]) -> Vec<f64> {
    let n = c.pos.len() as f64;
    let exact: Vec<DVec3> = (0..c.pos.len()).map(|i| direct(c, i)).collect();
    let a_rms = (exact.iter().map(|a| a.length_squared()).sum::<f64>() / n).sqrt();
    let each = exact.iter().enumerate();
    each.map(|(i, exact)| (field[i].0 - *exact).length() / a_rms)
        .collect()
}

/// (rms, max) of `each_error` over the particles.
fn errors(c: &Cloud, t: &TreeSettings) -> (f64, f64) {
    rms_max(&each_error(c, t))
}

fn rms_max(e: &[f64]) -> (f64, f64) {
    let sum2: f64 = e.iter().map(|e| e * e).sum();
    (
        (sum2 / e.len() as f64).sqrt(),
        e.iter().fold(0.0, |m, &e| m.max(e)),
    )
}

/// The theta = 0.5 envelope: rms below REBOUND's 3.9e-3, max below 5e-2 (measured 8.8e-3).
fn within_envelope(e: (f64, f64)) {
    assert!(e.0 < 3.9e-3 && e.1 < 5e-2, "rms {:e}, max {:e}", e.0, e.1);
}

fn quad(theta: f64) -> TreeSettings {
    TreeSettings {
        theta,
        quadrupole: true,
    }
}

#[test]
fn the_error_falls_with_theta_and_with_the_quadrupole() {
    let c = ball(2000, 5000.0, 1);
    let (e3, e5, e7) = (
        errors(&c, &quad(0.3)),
        errors(&c, &quad(0.5)),
        errors(&c, &quad(0.7)),
    );
    let mono = errors(
        &c,
        &TreeSettings {
            theta: 0.5,
            quadrupole: false,
        },
    );
    assert!(e3.0 < e5.0 && e5.0 < e7.0, "{e3:?} {e5:?} {e7:?}");
    assert!(e5.0 < 0.3 * mono.0, "quadrupole {e5:?}, monopole {mono:?}");
    // At theta = 0.5 the rms error is below REBOUND's quadrupole tree's at the same angle
    // (3.9e-3 on a 10^5-body cloud); measured 1.4e-3 here, 2.1e-4 at 0.3, 5.0e-3 at 0.7,
    // monopole 7.0e-3.
    within_envelope(e5);
}

#[test]
fn a_tiny_theta_is_the_direct_sum() {
    let c = ball(500, 3000.0, 2);
    let (rms, most) = errors(&c, &quad(1e-4));
    assert!(most < 1e-13, "rms {rms:e}, max {most:e}");
}

#[test]
fn the_same_input_gives_the_same_bits() {
    let c = ball(1000, 4000.0, 3);
    let (mut a, mut b) = (Tree::default(), Tree::default());
    a.build(&c.bodies());
    b.build(&ball(10, 1.0, 9).bodies()); // storage reused from another scene
    b.build(&c.bodies());
    assert_eq!(
        a.field(&c.bodies(), &quad(0.5)),
        b.field(&c.bodies(), &quad(0.5))
    );
}

/// 40 particles within a micrometre of each other (one key cell at the last level) beside a
/// cloud: the leaf holds them all, and the errors are no worse than those of the same cloud
/// with one particle of the 40's mass at that point (the same field without the shared keys):
/// the cloud's rms error (the 40 are one position counted 40 times) and the largest error of all.
#[test]
fn coincident_keys_stay_in_one_leaf() {
    let at = DVec3::new(100.0, 200.0, 300.0);
    let mut one = ball(300, 3000.0, 4);
    one.pos.push(at);
    one.radius.push(40.0);
    one.mass.push(40.0 * one.mass[0]);
    let mut c = ball(300, 3000.0, 4);
    for k in 0..40 {
        c.pos.push(at + DVec3::splat(1e-7 * k as f64));
        c.radius.push(40.0);
        c.mass.push(c.mass[0]);
    }
    let (alone, with) = (each_error(&one, &quad(0.5)), each_error(&c, &quad(0.5)));
    let (cloud_alone, cloud_with) = (rms_max(&alone[..300]).0, rms_max(&with[..300]).0);
    let (most_alone, most_with) = (rms_max(&alone).1, rms_max(&with).1);
    assert!(
        cloud_with <= 1.5 * cloud_alone && most_with <= 1.5 * most_alone,
        "cloud rms {cloud_alone:e} then {cloud_with:e}, largest {most_alone:e} then {most_with:e}"
    );
    let mut tree = Tree::default();
    tree.build(&c.bodies());
    assert!(tree.cells.iter().any(|cell| cell.leaf && cell.count >= 40));
}

/// One particle 10^4 radii away from a cloud: the cube is huge, the cloud sits in one deep
/// cell, and both the cloud and the far particle get their accelerations.
#[test]
fn a_lone_far_particle() {
    let mut c = ball(400, 2000.0, 5);
    c.pos.push(DVec3::new(2e7, 0.0, 0.0));
    c.radius.push(40.0);
    c.mass.push(c.mass[0]);
    within_envelope(errors(&c, &quad(0.5)));
}

/// The same cloud, then expanded a hundredfold (contacts gone, every pair far): the relative
/// error stays where it was.
#[test]
fn a_scene_that_expands_a_hundredfold() {
    let c = ball(1000, 3000.0, 6);
    let mut wide = ball(1000, 3000.0, 6);
    for p in &mut wide.pos {
        *p *= 100.0;
    }
    let (near, far) = (errors(&c, &quad(0.5)), errors(&wide, &quad(0.5)));
    assert!(far.0 < 2.0 * near.0, "{near:?} then {far:?}");
    within_envelope(far);
}

/// The tree's potential energy against the exact pair sum: within the force's error level at
/// theta 0.5, to round-off as theta -> 0.
#[test]
fn the_potential_matches_the_pair_sum() {
    let c = ball(800, 3000.0, 8);
    let mut exact = 0.0;
    for i in 0..c.pos.len() {
        for j in i + 1..c.pos.len() {
            let (d, s) = (c.pos[i].distance(c.pos[j]), c.radius[i] + c.radius[j]);
            exact += crate::engine::diagnostics::pair_potential(1.0, c.mass[i], c.mass[j], d, s);
        }
    }
    let mut tree = Tree::default();
    tree.build(&c.bodies());
    let rel = |theta: f64| (tree.potential(&c.bodies(), &quad(theta)) - exact).abs() / exact.abs();
    assert!(rel(1e-4) < 1e-12, "{:e}", rel(1e-4));
    assert!(rel(0.5) < 1e-3 && rel(0.5) > 0.0, "{:e}", rel(0.5));
}

/// The lane pair potential is the direct sum's, bit for bit, apart and inside contact.
#[test]
fn the_lane_pair_potential_gives_the_direct_sums_bits() {
    use crate::physics::lanes::F;
    let d = F([250.0, 119.5, 80.0, 1e-3]);
    let s = F([120.0, 120.0, 80.0, 160.0]);
    let got = super::pair_potential_lanes(7.5e9, d, s);
    for l in 0..4 {
        let want = crate::engine::diagnostics::pair_potential(1.0, 1.0, 7.5e9, d.0[l], s.0[l]);
        assert_eq!(got.0[l].to_bits(), want.to_bits(), "lane {l}");
    }
}

/// A refit takes the build's moments again: where the tree was built it gives the build's bits,
/// and after every particle has moved up to 60 m (some into other cells' octants) the refitted
/// cells err as little as a new build's, because the walk's test reads the refitted extents.
/// Cells left as they were would err far more.
#[test]
fn a_refit_keeps_the_builds_bits_in_place_and_its_accuracy_after_motion() {
    let c = ball(2000, 2000.0, 11);
    let t = quad(0.5);
    let mut tree = Tree::default();
    tree.build(&c.bodies());
    let built = tree.field(&c.bodies(), &t);
    tree.refit(&c.bodies());
    assert_eq!(tree.field(&c.bodies(), &t), built, "a refit in place");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut step = || 60.0 * rng.random_range(-1.0..1.0);
    let moved = Cloud {
        pos: c
            .pos
            .iter()
            .map(|p| *p + DVec3::new(step(), step(), step()))
            .collect(),
        mass: c.mass.clone(),
        radius: c.radius.clone(),
    };
    let stale = rms_max(&each_error_of(&moved, &tree.field(&moved.bodies(), &t)));
    tree.refit(&moved.bodies());
    let refitted = rms_max(&each_error_of(&moved, &tree.field(&moved.bodies(), &t)));
    let rebuilt = errors(&moved, &t);
    eprintln!("rms, max: refitted {refitted:?}, rebuilt {rebuilt:?}, stale {stale:?}");
    assert!(
        refitted.0 <= 1.5 * rebuilt.0 && refitted.1 <= 1.5 * rebuilt.1,
        "refitted {refitted:?} against rebuilt {rebuilt:?}"
    );
    assert!(
        stale.0 > 3.0 * rebuilt.0,
        "stale {stale:?}: the test can tell"
    );
}

/// The walk's opening test without its square root decides as the exact test does: on random
/// cells, and on cells placed at the edge itself, within a few rounding steps either side, where
/// only the exact test can say.
#[test]
fn the_opening_test_without_its_square_root_decides_as_the_exact_one() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut whole, mut open, mut at_edge) = (0, 0, 0);
    for k in 0..200_000 {
        let theta = [0.3, 0.35, 0.5, 0.7][k % 4];
        let t = TreeSettings {
            theta,
            quadrupole: true,
        };
        let group = Cell {
            centre: DVec3::new(
                rng.random_range(-1e3..1e3),
                rng.random_range(-1e3..1e3),
                rng.random_range(-1e3..1e3),
            ),
            b_max: rng.random_range(40.0..400.0),
            s_max: rng.random_range(40.0..80.0),
            ..Cell::default()
        };
        let test = OpeningTest::new(&group, &t);
        let (b_max, s_max) = (rng.random_range(40.0..3000.0), rng.random_range(40.0..80.0));
        let dir = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let edge = group.b_max + (b_max / theta).max(b_max + group.s_max + s_max);
        // Half the cells within a relative 1e-15 of the edge, the rest anywhere up to 3 edges.
        let distance = if k % 2 == 0 {
            edge * (1.0 + rng.random_range(-1e-15..1e-15))
        } else {
            edge * rng.random_range(0.0..3.0)
        };
        let c = Opening {
            centre: group.centre + dir * distance,
            b_max,
            s_max,
            ..Opening::default()
        };
        let exact = test.exact(&c);
        assert_eq!(test.takes_whole(&c), exact, "cell {k}: {c:?} for {theta}");
        let gap = group.centre - c.centre;
        let d2 = gap.dot(gap);
        at_edge += usize::from((d2 / (edge * edge) - 1.0).abs() <= 1e-9);
        (whole, open) = if exact {
            (whole + 1, open)
        } else {
            (whole, open + 1)
        };
    }
    // Both answers occur, and the edge cases (which the exact test decides) are many.
    assert!(
        whole > 50_000 && open > 50_000 && at_edge > 90_000,
        "{whole} {open} {at_edge}"
    );
}

/// Leaves walked in packs give each member the bits of its leaf walked alone: each leaf keeps
/// its own acts in its own order, and the lanes of the other leaves are left as they were.
#[test]
fn packs_of_leaves_give_each_leaf_walked_alone_its_bits() {
    for (n, r) in [(3000, 2000.0), (900, 50_000.0)] {
        let c = ball(n, r, 12);
        let mut tree = Tree::default();
        tree.build(&c.bodies());
        let several = (0..tree.packs())
            .filter(|&p| tree.pack(p).len() > 1)
            .count();
        assert!(several > 10, "packs of several leaves: {several}");
        for t in [
            quad(0.35),
            quad(0.7),
            TreeSettings {
                theta: 0.5,
                quadrupole: false,
            },
        ] {
            let packed = tree.field(&c.bodies(), &t);
            let mut alone = tree.clone();
            alone.packs = (0..=alone.leaves() as u32).collect();
            let bits = |f: &[(DVec3, f64)]| -> Vec<[u64; 4]> {
                f.iter()
                    .map(|(a, w)| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits(), w.to_bits()])
                    .collect()
            };
            let (phi, phi_alone) = (
                tree.potential(&c.bodies(), &t),
                alone.potential(&c.bodies(), &t),
            );
            assert_eq!(
                phi.to_bits(),
                phi_alone.to_bits(),
                "n {n}, theta {}",
                t.theta
            );
            assert_eq!(
                bits(&packed),
                bits(&alone.field(&c.bodies(), &t)),
                "n {n}, theta {}",
                t.theta
            );
        }
    }
}
