//! The size-range rows of `rubblepile bench`: what each engine's contact search costs when the
//! radii span a range, with many small particles per large one (a power law's equal volume per
//! size). Past a factor 2 the grid has two levels (src/engine/grid_levels.rs), which keeps the
//! cost per particle near the 1:1 scene's.

use super::{build, name, Which, GPU};
use crate::engine::Ensemble;
use anyhow::Result;

#[derive(Debug, Clone, serde::Serialize)]
pub struct SizeRangeRow {
    pub engine: String,
    /// Large radius over small radius.
    pub ratio: f64,
    pub small: usize,
    pub large: usize,
    /// Median seconds per step with the grid built and searched every step.
    pub seconds_per_step: f64,
}

/// Spheres in all.
const PARTICLES: usize = 20_000;
const SMALL_RADIUS: f64 = 10.0;
const PACKING: f64 = 0.2;

/// Two species of equal solid volume (ratio^3 small spheres per large one), at random at a
/// packing fraction of 0.2 (no contacts), gravity off, no skin: every step bins and searches.
fn scene(ratio: f64) -> Result<(Ensemble, usize, usize)> {
    let large = ((PARTICLES as f64 / (1.0 + ratio.powi(3))).round() as usize).max(1);
    let small = PARTICLES - large;
    let r = SMALL_RADIUS;
    let solid = 4.0 / 3.0 * std::f64::consts::PI * (small as f64 + large as f64 * ratio.powi(3));
    let side = (solid * r.powi(3) / PACKING).cbrt();
    let json = serde_json::json!({
        "name": "size_range", "dt": 0.015, "gravity": { "enabled": false },
        "contact": { "k_n": 4.856e9, "eps_n": 0.2, "mu_s": 0.0, "skin": 0.0 },
        // The large spheres first: random placement puts the hard ones in an empty box.
        "species": [ { "name": "large", "count": large, "radius": r * ratio, "density": 3000.0 },
                     { "name": "small", "count": small, "radius": r, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": side, "seed": 1 }
    });
    let scene = super::scene_from(&json.to_string())?;
    Ok((Ensemble::new(vec![scene])?, small, large))
}

/// The CPU engine's rows, then (full bench, where the bench runs it) the GPU engine's with f64
/// forces.
pub fn measure(quick: bool, gpu: bool, log: &mut impl FnMut(&str)) -> Result<Vec<SizeRangeRow>> {
    let ratios: &[f64] = if quick {
        &[1.0, 4.0]
    } else {
        &[1.0, 2.0, 4.0, 10.0]
    };
    let mut rows = Vec::new();
    let engines: &[Which] = if gpu && !quick {
        &[Which::Cpu, GPU]
    } else {
        &[Which::Cpu]
    };
    for &w in engines {
        for &ratio in ratios {
            let (e, small, large) = scene(ratio)?;
            let mut eng = build(w, e)?;
            eng.advance(2)?;
            let steps = if ratio >= 10.0 || w == GPU { 10 } else { 40 };
            let row = SizeRangeRow {
                engine: name(w).into(),
                ratio,
                small,
                large,
                seconds_per_step: super::median_seconds_per_step(eng.as_mut(), steps, 3)?,
            };
            log(&format!(
                "{:<8} size range 1:{ratio}: {small} small, {large} large, grid every step {:.2} ms/step",
                name(w),
                1e3 * row.seconds_per_step
            ));
            rows.push(row);
        }
    }
    Ok(rows)
}
