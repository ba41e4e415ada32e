//! One accuracy for a tree scene: with `gravity.tolerance`, the tree's own force error counts
//! inside the tolerance. The tree takes at most `TREE_SHARE` of it and held gravity the rest
//! (the gravity budget is built on the rest), and the tree's share is measured, at load, on the
//! scene's own particles against the exact direct sum (src/engine/tree/accuracy.rs). Without a
//! `gravity.theta` the tolerance chooses it: the largest opening angle of `THETAS` whose
//! measured error fits.

use super::{Checker, GravityMethod, Scene};
use crate::config::{ConfigError, SceneConfig};
use crate::engine::tree::accuracy::{sample, Reference};
use crate::engine::tree::{Bodies, Tree, TreeSettings};

/// The tree's part of the tolerance; held gravity has the rest.
pub const TREE_SHARE: f64 = 0.5;

/// A sample's largest error understates the scene's (the worst particles are rare), so the
/// measured error must fit with this factor to spare (docs/MODEL.md sec. 6.4 gives the
/// measured ratio of the whole scene's largest error to the sample's).
pub const SAMPLE_MARGIN: f64 = 1.5;

/// Opening angles the tolerance chooses from, the cheapest first.
pub const THETAS: [f64; 12] = [
    0.7, 0.6, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2, 0.15, 0.1, 0.05,
];

/// What the load measured of a tree scene with a tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeAccuracy {
    /// Largest error of the sample over its rms acceleration, at the scene's theta.
    pub max_error: f64,
    /// Particles the exact sum was taken for, of the scene's.
    pub sampled: usize,
    /// Whether the tolerance chose theta (no `gravity.theta` in the scene).
    pub theta_chosen: bool,
}

/// For a tree scene with a tolerance: measure the tree on the scene's particles, choose theta
/// if the scene leaves it open, and refuse a stated theta whose error does not fit.
pub(super) fn fit_tree_to_tolerance(
    ck: &Checker,
    cfg: &SceneConfig,
    scene: &mut Scene,
) -> Result<(), ConfigError> {
    let (GravityMethod::Tree(settings), Some(budget)) =
        (scene.gravity_method, scene.gravity_budget)
    else {
        return Ok(());
    };
    let p = &scene.particles;
    let mass: Vec<f64> = p
        .species
        .iter()
        .map(|&k| scene.species[k as usize].mass)
        .collect();
    let radius: Vec<f64> = p
        .species
        .iter()
        .map(|&k| scene.species[k as usize].radius)
        .collect();
    let b = Bodies {
        pos: &p.pos,
        mass: &mass,
        radius: &radius,
    };
    let reference = Reference::new(&b, sample(p.len()));
    let mut tree = Tree::default();
    tree.build(&b);
    let allowed = TREE_SHARE * budget.tolerance / SAMPLE_MARGIN;
    let measure = |theta: f64| {
        let t = TreeSettings { theta, ..settings };
        (t, reference.max_error(&b, &tree, &t))
    };
    let (chosen, max_error) = match cfg.gravity.theta {
        Some(theta) => {
            let (t, err) = measure(theta);
            if err > allowed {
                return Err(ck.err(
                    "gravity.theta",
                    format!(
                        "{theta} gives a force error of {err:.2e} of the rms acceleration on this scene's particles (measured on {} of them), but the tree may take only {allowed:.2e} of gravity.tolerance {:e} (half, with a margin of {SAMPLE_MARGIN} for the sample); remove \"theta\" and the tolerance chooses it, or raise the tolerance to {:.1e}",
                        reference.sampled(),
                        budget.tolerance,
                        err * SAMPLE_MARGIN / TREE_SHARE
                    ),
                ));
            }
            (t, err)
        }
        None => {
            let mut fits = THETAS.iter().map(|&theta| measure(theta));
            let found = fits.find(|(_, err)| *err <= allowed);
            found.ok_or_else(|| {
                ck.err(
                    "gravity.tolerance",
                    format!(
                        "{:e} asks more of the tree than an opening angle of {} gives on this scene; use gravity.method \"direct\" (exact) or a larger tolerance",
                        budget.tolerance,
                        THETAS[THETAS.len() - 1]
                    ),
                )
            })?
        }
    };
    scene.gravity_method = GravityMethod::Tree(chosen);
    scene.tree_accuracy = Some(TreeAccuracy {
        max_error,
        sampled: reference.sampled(),
        theta_chosen: cfg.gravity.theta.is_none(),
    });
    Ok(())
}
