//! `gravity.method`: the exact direct sum, or a Barnes-Hut tree (src/engine/tree) for large
//! scenes; "auto" takes the tree from the crossover N that the bench measures.

use super::Checker;
use crate::config::{ConfigError, SceneConfig};
use crate::engine::tree::TreeSettings;

/// How a scene's self-gravity is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GravityMethod {
    Direct,
    Tree(TreeSettings),
}

/// From this many particles "auto" uses the tree: where a theta = 0.5 quadrupole tree
/// evaluation costs less than the direct sum on the CPU engine (docs/PERFORMANCE.md).
pub const TREE_CROSSOVER: usize = 2048;

/// The opening angle of a tree scene that states neither `gravity.theta` nor a tolerance.
pub const DEFAULT_THETA: f64 = 0.5;

pub(super) fn resolve_gravity_method(
    ck: &Checker,
    cfg: &SceneConfig,
    particles: usize,
) -> Result<GravityMethod, ConfigError> {
    let g = &cfg.gravity;
    let tree = || -> Result<GravityMethod, ConfigError> {
        let theta = g.theta.unwrap_or(DEFAULT_THETA);
        if !(theta.is_finite() && theta > 0.0 && theta < 1.0) {
            return Err(ck.err(
                "gravity.theta",
                format!(
                    "the opening angle must be between 0 and 1 (exclusive), got {}; 0.5 is usual, smaller is more accurate and slower",
                    theta
                ),
            ));
        }
        let quadrupole = match g.order.as_str() {
            "quadrupole" => true,
            "monopole" => false,
            other => {
                return Err(ck.err(
                    "gravity.order",
                    format!(
                        "unknown multipole order \"{other}\"; use \"quadrupole\" or \"monopole\""
                    ),
                ))
            }
        };
        if g.split > 1 {
            return Err(ck.err(
                "gravity.split",
                "splits the direct sum into chunks and does not apply to the tree; remove it or use gravity.method \"direct\"",
            ));
        }
        Ok(GravityMethod::Tree(TreeSettings { theta, quadrupole }))
    };
    match g.method.as_str() {
        "direct" => Ok(GravityMethod::Direct),
        "tree" => tree(),
        "auto" if particles >= TREE_CROSSOVER && g.split == 1 => tree(),
        "auto" => Ok(GravityMethod::Direct),
        other => Err(ck.err(
            "gravity.method",
            format!("unknown method \"{other}\"; use \"direct\", \"tree\" or \"auto\""),
        )),
    }
}
