//! The large-pile row of `rubblepile bench` (`bench --large` alone): a full step of a shipped
//! 10^5-particle rubble pile (configs/large/shake_bidisperse.json unless `--large-scene` names
//! another: tree gravity held to its `gravity.tolerance`, contacts with a Verlet skin) on the
//! CPU engine, amortised over a settle of the pile, beside one step of the same pile with the
//! exact direct sum, in one run.

use crate::engine::cpu::CpuEngine;
use crate::engine::{Engine, Ensemble};
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;

/// The scene the row steps unless told another (its particle file lies beside it).
pub const SCENE: &str = "configs/large/shake_bidisperse.json";

/// Steps of the settle the step is amortised over: long enough for the held gravity's
/// evaluations to space out as they do in a resting pile (they follow the measured limit).
const SETTLE_STEPS: u64 = 2000;
/// Steps between progress lines.
const CHUNK: u64 = 200;

#[derive(Debug, Clone, serde::Serialize)]
pub struct LargePileRow {
    /// The scene file settled.
    pub scene: String,
    pub particles: usize,
    /// Contacts at the end of the settle.
    pub contacts: u64,
    /// The opening angle the tolerance chose, and the tolerance.
    pub theta: f64,
    pub tolerance: f64,
    pub settle_steps: u64,
    /// Full gravity evaluations (tree builds and walks) during the settle.
    pub evaluations: u64,
    /// Wall seconds per step over the settle, everything included.
    pub seconds_per_step: f64,
    /// Wall seconds of one step with the exact direct sum every step.
    pub direct_seconds_per_step: f64,
    /// Seconds from reading the scene file to an engine ready to step (tree scene).
    pub start_seconds: f64,
}

/// The scene at `path`, or (`exact`) the same with the exact direct sum every step.
fn scene(path: &Path, exact: bool) -> Result<crate::scene::Scene> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {name} (run the bench from the repository)"))?;
    let mut v: serde_json::Value = serde_json::from_str(&text)?;
    if exact {
        let g = v["gravity"]
            .as_object_mut()
            .with_context(|| format!("{name}: the scene has no gravity"))?;
        for key in ["tolerance", "theta", "max_interval", "near"] {
            g.remove(key);
        }
        g.insert("method".into(), "direct".into());
    }
    let cfg = crate::config::parse_scene(&v.to_string(), &name)?;
    Ok(crate::scene::resolve(
        &cfg,
        path.parent().unwrap_or(Path::new(".")),
        &name,
    )?)
}

/// The row for the scene at `path` (`SCENE` for the bench's own).
pub fn measure(path: &Path, log: &mut impl FnMut(&str)) -> Result<LargePileRow> {
    let name = path.display().to_string();
    let t0 = Instant::now();
    let s = scene(path, false)?;
    let (crate::scene::GravityMethod::Tree(t), Some(b)) = (s.gravity_method, s.gravity_budget)
    else {
        anyhow::bail!(
            "{name}: the large-pile bench needs tree gravity with a tolerance: set \
             gravity.method to \"tree\" and gravity.tolerance (e.g. 1e-3)"
        );
    };
    let mut eng = CpuEngine::new(Ensemble::new(vec![s.clone()])?)?;
    let start_seconds = t0.elapsed().as_secs_f64();
    log(&format!(
        "cpu      large pile: {} particles, theta {} for tolerance {:e}, ready in {start_seconds:.1} s",
        s.particles.len(),
        t.theta,
        b.tolerance
    ));
    let before = eng.gravity_evaluations()?[0].unwrap_or(0);
    let t1 = Instant::now();
    // In chunks, with a line for each: the settle takes minutes on a small machine.
    let mut evaluations = 0;
    for done in (CHUNK..=SETTLE_STEPS).step_by(CHUNK as usize) {
        eng.advance(CHUNK)?;
        evaluations = eng.gravity_evaluations()?[0].unwrap_or(0) - before;
        log(&format!(
            "cpu      large pile: step {done} of {SETTLE_STEPS}, {:.1} ms/step so far, {evaluations} gravity evaluations",
            1e3 * t1.elapsed().as_secs_f64() / done as f64
        ));
    }
    let seconds_per_step = t1.elapsed().as_secs_f64() / SETTLE_STEPS as f64;
    let contacts = eng.diagnostics()?[0].contacts;
    log(&format!(
        "cpu      large pile: settle of {SETTLE_STEPS} steps {:.1} ms/step, {evaluations} gravity evaluations, {contacts} contacts",
        1e3 * seconds_per_step
    ));
    // The same pile with the exact sum (the engine's start evaluates it once; one step timed).
    let exact = scene(path, true)?;
    let mut direct = CpuEngine::new(Ensemble::new(vec![exact])?)?;
    let t2 = Instant::now();
    direct.advance(1)?;
    let direct_seconds_per_step = t2.elapsed().as_secs_f64();
    log(&format!(
        "cpu      large pile: direct sum {direct_seconds_per_step:.1} s/step ({:.0}x the tree with the tolerance)",
        direct_seconds_per_step / seconds_per_step
    ));
    Ok(LargePileRow {
        scene: name,
        particles: s.particles.len(),
        contacts,
        theta: t.theta,
        tolerance: b.tolerance,
        settle_steps: SETTLE_STEPS,
        evaluations,
        seconds_per_step,
        direct_seconds_per_step,
        start_seconds,
    })
}
