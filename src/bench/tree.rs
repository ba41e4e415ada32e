//! The tree rows of `rubblepile bench`: the tree's force error against the exact direct sum at
//! several N and opening angles, and what one evaluation costs beside the direct sum, on the CPU
//! engine and (theta 0.5) on the GPU engine with f64 forces, whose tree gives the CPU's bits.

use crate::engine::cpu::CpuEngine;
use crate::engine::Engine;
use crate::engine::Ensemble;
use anyhow::Result;
use glam::DVec3;

#[derive(Debug, Clone, serde::Serialize)]
pub struct TreeRow {
    /// "cpu" or "gpu".
    pub engine: String,
    pub particles: usize,
    pub theta: f64,
    /// rms and max of |a_tree - a_direct| over the rms |a_direct|.
    pub rms_error: f64,
    pub max_error: f64,
    /// Median seconds per gravity-only step, the tree's and the direct sum's (same run; NaN
    /// where the direct sum was not timed: the GPU's at 10^5, and at 10^4 with `--quick`).
    pub tree_seconds: f64,
    pub direct_seconds: f64,
}

/// N P16 spheres uniform in a ball of 1 km times N^(1/3) (a cloud as dense at every N).
fn cloud(n: usize, method: &str, theta: f64) -> Result<Ensemble> {
    let json = serde_json::json!({
        "name": "tree", "dt": 10.0,
        "gravity": { "method": method, "theta": theta }, "contact": { "enabled": false },
        "species": [ { "name": "small", "count": n / 2, "radius": 40.0, "density": 3000.0 },
                     { "name": "large", "count": n - n / 2, "radius": 80.0, "density": 3000.0 } ],
        "particles": { "generator": "random_ball", "radius": 1000.0 * (n as f64).cbrt(), "seed": 11 }
    });
    Ok(Ensemble::new(vec![super::scene_from(&json.to_string())?])?)
}

/// Median seconds per step over `repeats` runs of `steps` steps, and the step-0 accelerations.
fn timed(e: Ensemble, steps: u64, repeats: usize) -> Result<(f64, Vec<DVec3>)> {
    let mut eng = CpuEngine::new(e)?;
    let acc = eng.state()?.acc;
    Ok((
        super::median_seconds_per_step(&mut eng, steps, repeats)?,
        acc,
    ))
}

/// rms and max of |a - exact| over the rms |exact|.
fn errors(acc: &[DVec3], exact: &[DVec3]) -> (f64, f64) {
    let n = exact.len() as f64;
    let a_rms = (exact.iter().map(|a| a.length_squared()).sum::<f64>() / n).sqrt();
    let e: Vec<f64> = acc
        .iter()
        .zip(exact)
        .map(|(a, b)| (*a - *b).length() / a_rms)
        .collect();
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (rms, e.iter().copied().fold(0.0, f64::max))
}

pub(super) fn measure(
    quick: bool,
    engines: &[super::Which],
    log: &mut impl FnMut(&str),
) -> Result<Vec<TreeRow>> {
    let sizes: &[usize] = if quick {
        &[1000, 10000]
    } else {
        &[1000, 10000, 100000]
    };
    let mut rows = Vec::new();
    for &n in sizes {
        // Direct: a few steps at 10^4, one at 10^5 (27 s on 2 cores).
        let direct_steps = ((4e7 / (n * n) as f64).ceil() as u64).clamp(1, 20);
        let direct_repeats = if n >= 100000 { 1 } else { 3 };
        let (direct_seconds, exact) =
            timed(cloud(n, "direct", 0.5)?, direct_steps, direct_repeats)?;
        for theta in [0.3, 0.5, 0.7] {
            let steps = if n >= 100000 { 2 } else { 5 };
            let (tree_seconds, acc) = timed(cloud(n, "tree", theta)?, steps, 3)?;
            let (rms_error, max_error) = errors(&acc, &exact);
            log(&format!(
                "cpu      tree N = {n:<6} theta {theta}: rms error {rms_error:.2e}, max {max_error:.2e}, {:.2} ms/step (direct {:.2} ms)",
                1e3 * tree_seconds,
                1e3 * direct_seconds
            ));
            rows.push(TreeRow {
                engine: "cpu".into(),
                particles: n,
                theta,
                rms_error,
                max_error,
                tree_seconds,
                direct_seconds,
            });
        }
        if engines.contains(&super::GPU) {
            // An adapter too small for the scene (lavapipe's 128 MiB buffers at 10^5) loses
            // that row, not the table.
            match gpu_row(n, &exact, quick, log) {
                Ok(row) => rows.push(row),
                Err(err) => log(&format!("gpu      tree N = {n:<6} not run: {err:#}")),
            }
        }
    }
    Ok(rows)
}

/// The GPU engine (f64 forces) at theta 0.5: its tree's error (its bits are the CPU's) and cost
/// beside its own direct sum.
fn gpu_row(n: usize, exact: &[DVec3], quick: bool, log: &mut impl FnMut(&str)) -> Result<TreeRow> {
    use crate::engine::gpu::{AdapterPolicy, GpuEngine, Precision};
    let repeats = if quick { 1 } else { 3 };
    let mut tree =
        GpuEngine::with_precision(cloud(n, "tree", 0.5)?, AdapterPolicy::Any, Precision::F64)?;
    let (rms_error, max_error) = errors(&tree.state()?.acc, exact);
    tree.advance(1)?;
    let tree_seconds = super::median_seconds_per_step(&mut tree, 2, repeats)?;
    // The GPU's direct sum takes 3.4 s a step at 10^4 and 20 s at 10^5 on a software adapter.
    let direct_seconds = if n >= 100000 || (quick && n >= 10000) {
        f64::NAN
    } else {
        let mut direct = GpuEngine::with_precision(
            cloud(n, "direct", 0.5)?,
            AdapterPolicy::Any,
            Precision::F64,
        )?;
        direct.advance(1)?;
        super::median_seconds_per_step(&mut direct, 2, repeats)?
    };
    log(&format!(
        "gpu      tree N = {n:<6} theta 0.5: rms error {rms_error:.2e}, max {max_error:.2e}, {:.2} ms/step (direct {})",
        1e3 * tree_seconds,
        if direct_seconds.is_nan() {
            "not timed".to_string()
        } else {
            format!("{:.2} ms", 1e3 * direct_seconds)
        }
    ));
    Ok(TreeRow {
        engine: "gpu".into(),
        particles: n,
        theta: 0.5,
        rms_error,
        max_error,
        tree_seconds,
        direct_seconds,
    })
}
