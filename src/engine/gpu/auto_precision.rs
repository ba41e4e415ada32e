//! `--engine auto` on a hardware adapter: f64 forces (the reference precision) unless every scene
//! states a gravity tolerance that f32 forces meet and a short measurement on this adapter finds
//! f64 steps much slower than f32 ones (GeForce and most RTX workstation cards run f64 at 1/32 to
//! 1/64 of the f32 rate; data-centre GPUs at 1/2). Decided by timing, not by a list of names.

use super::{AdapterPolicy, GpuEngine, Precision};
use crate::engine::{Engine, EngineError, Ensemble};
use std::time::Instant;

/// Error of f32 forces relative to |a|: gravity against f64 measured at 2.7e-6 (N = 1000) and
/// 9.6e-6 (N = 4096) (docs/PERFORMANCE.md); a scene must accept ten times this.
pub const F32_FORCE_ERROR: f64 = 1e-5;

/// f64 steps must take this many times as long as f32 ones before auto leaves the reference.
pub const SLOW_F64: f64 = 2.0;

/// Steps each probe times (after one untimed step that compiles and warms up).
const PROBE_STEPS: u64 = 8;

/// Whether every scene's stated accuracy admits f32 forces: gravity on, with a tolerance of at
/// least ten times their error (a scene without a tolerance asks for the exact sum).
pub fn f32_admissible(e: &Ensemble) -> bool {
    e.scenes.iter().all(|s| {
        s.gravity.is_some()
            && s.gravity_budget
                .is_some_and(|b| b.tolerance >= 10.0 * F32_FORCE_ERROR)
    })
}

/// The precision for measured step times, and why, in words.
pub fn decide(admissible: bool, f64_step: f64, f32_step: f64) -> (Precision, String) {
    if !admissible {
        return (
            Precision::F64,
            format!(
                "f64 forces: some scene states no gravity.tolerance of at least {:e}, which f32 forces' error ({F32_FORCE_ERROR:e} of |a|) needs",
                10.0 * F32_FORCE_ERROR
            ),
        );
    }
    let times = format!(
        "a step took {:.3} ms with f64 forces and {:.3} ms with f32 forces on this adapter",
        1e3 * f64_step,
        1e3 * f32_step
    );
    if f64_step > SLOW_F64 * f32_step {
        (
            Precision::F32,
            format!("f32 forces: {times}, and every scene's gravity.tolerance admits their {F32_FORCE_ERROR:e} error"),
        )
    } else {
        (Precision::F64, format!("f64 forces: {times}"))
    }
}

fn probe(e: &Ensemble, p: Precision) -> Result<f64, EngineError> {
    let mut g = GpuEngine::with_precision(e.clone(), AdapterPolicy::HardwareOnly, p)?;
    g.advance(1)?;
    let t0 = Instant::now();
    g.advance(PROBE_STEPS)?;
    Ok(t0.elapsed().as_secs_f64() / PROBE_STEPS as f64)
}

/// Keep `f64_engine` (untouched) or replace it with a fresh f32 engine, and say why.
pub fn choose(e: &Ensemble, f64_engine: GpuEngine) -> Result<(GpuEngine, String), EngineError> {
    if !f32_admissible(e) {
        return Ok((f64_engine, decide(false, 0.0, 0.0).1));
    }
    let (t64, t32) = (probe(e, Precision::F64)?, probe(e, Precision::F32)?);
    match decide(true, t64, t32) {
        (Precision::F32, why) => Ok((
            GpuEngine::with_precision(e.clone(), AdapterPolicy::HardwareOnly, Precision::F32)?,
            why,
        )),
        (_, why) => Ok((f64_engine, why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_only_where_tolerated_and_f64_is_slow() {
        // Seconds per step.
        assert_eq!(decide(false, 0.010, 0.001).0, Precision::F64);
        assert_eq!(decide(true, 0.010, 0.001).0, Precision::F32);
        assert_eq!(decide(true, 0.0015, 0.001).0, Precision::F64);
        assert!(decide(true, 0.010, 0.001).1.contains("10.000 ms with f64"));
    }

    #[test]
    fn a_scene_without_a_tolerance_keeps_f64() {
        let json = |tol: f64| {
            format!(
                r#"{{ "name": "t", "dt": 0.1, "gravity": {{ "tolerance": {tol} }}, "contact": {{ "enabled": false }},
                "species": [ {{ "name": "a", "count": 4, "radius": 1.0, "density": 1000.0 }} ],
                "particles": {{ "generator": "random_cube", "side": 100.0, "seed": 1 }} }}"#
            )
        };
        let scene = |tol| {
            let cfg = crate::config::parse_scene(&json(tol), "t").unwrap();
            crate::scene::resolve(&cfg, std::path::Path::new("."), "t").unwrap()
        };
        let e = |tols: &[f64]| Ensemble::new(tols.iter().map(|&t| scene(t)).collect()).unwrap();
        assert!(f32_admissible(&e(&[1e-3, 1e-4])));
        assert!(!f32_admissible(&e(&[1e-3, 0.0])));
        assert!(!f32_admissible(&e(&[1e-5])));
    }
}
