//! Whole P16 cycles with a gravity tolerance: the cost of a step now depends on how agitated the
//! pile is, so the projection for P16's twelve runs comes from full shake-and-settle cycles (one
//! shake, 200,000 steps) at a low and a high amplitude, beside the exact sum measured in the same
//! bench run. P16's twelve runs are six amplitudes without friction and the same six with
//! friction, so both kinds of pile are measured. `--quick` uses the first 15,000 steps of each
//! cycle as a proxy, times a GPU engine on the frictionless piles alone, and says so. The CPU
//! engine is also timed on one thread, for the twelve runs as one campaign (a run per thread).

use super::{build, name, p16_pile, Which, P16_STEPS};
use crate::driver::{shake_velocities, Shake};
use crate::engine::{cpu::CpuEngine, Engine, Ensemble};
use crate::scene::{GravityBudget, GravityHold};
use anyhow::Result;
use std::time::Instant;

/// One engine's cycle at one amplitude.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CycleRow {
    pub engine: String,
    /// The gravity tolerance of the cycle.
    pub tolerance: f64,
    /// The pile's static and rolling friction coefficients (P16: none, or 0.7 and 0.1).
    pub mu_s: f64,
    pub mu_r: f64,
    /// Shake amplitude, % of the aggregate's escape speed.
    pub amplitude_percent: f64,
    /// Steps after the shake: 200,000 (a whole cycle) or the quick proxy's 15,000.
    pub steps: u64,
    pub gravity_evaluations_per_step: f64,
    /// Seconds per step with the tolerance, and with the exact sum every step.
    pub seconds_per_step: f64,
    pub exact_seconds_per_step: f64,
    /// How the tolerance row was obtained.
    pub method: String,
}

/// P16's two ends of the ladder: runs 1 and 6 (frictionless) and 7 and 12 (friction), 0.92 % and
/// 46.21 %.
const AMPLITUDES: [f64; 2] = [0.9200, 46.21];
/// P16's two kinds of pile: (mu_s, mu_r) of runs 1-6 and of runs 7-12.
const FRICTIONS: [(f64, f64); 2] = [(0.0, 0.0), (0.7, 0.1)];

/// Steps after the shake that the exact sum is timed over on the CPU (its cost hardly depends on
/// agitation), and a GPU engine's holding and exact steps (fewer with `--quick`: lavapipe is slow).
const CPU_EXACT_STEPS: u64 = 1000;
fn gpu_window(quick: bool) -> u64 {
    if quick {
        100
    } else {
        1000
    }
}

/// The engine name of the CPU rows timed on one thread: P16's twelve runs as one campaign, a run
/// on each thread at a time (an ensemble is stepped scene group by scene group, the groups over
/// the threads: engine/cpu/scene_major.rs), so each run's step costs what it costs on one thread.
pub const CAMPAIGN: &str = "cpu, campaign";

/// Runs side by side in the campaign schedule: one per thread the CPU engine would use, at
/// most the twelve.
fn campaign_threads() -> usize {
    CpuEngine::machine_threads().min(12)
}

/// The P16 pile shaken at `amplitude` % of its escape speed, on the engine `w` picks.
fn shaken(
    w: Which,
    tolerance: f64,
    amplitude: f64,
    friction: (f64, f64),
) -> Result<Box<dyn Engine>> {
    let (e, v) = shaken_pile(tolerance, amplitude, friction)?;
    let mut eng = build(w, e)?;
    eng.set_velocities(&v)?;
    Ok(eng)
}

/// `shaken` on the CPU engine with `threads` threads.
fn shaken_cpu(
    threads: usize,
    tolerance: f64,
    amplitude: f64,
    friction: (f64, f64),
) -> Result<Box<dyn Engine>> {
    let (e, v) = shaken_pile(tolerance, amplitude, friction)?;
    let mut eng = Box::new(CpuEngine::with_threads(e, threads)?);
    eng.set_velocities(&v)?;
    Ok(eng)
}

/// The P16 pile as an ensemble, and its velocities after the cycle's shake.
fn shaken_pile(
    tolerance: f64,
    amplitude: f64,
    (mu_s, mu_r): (f64, f64),
) -> Result<(Ensemble, Vec<glam::DVec3>)> {
    let mut s = p16_pile(mu_s, mu_r)?;
    if tolerance > 0.0 {
        s.gravity_budget = Some(GravityBudget {
            tolerance,
            max_interval: 1000,
            hold: GravityHold::Constant,
            near: 0.0,
        });
    }
    let b = crate::params::scene_bulk(&s, s.gravity.unwrap_or(0.0));
    let shake = Shake {
        cycle: 0,
        v_max: amplitude / 100.0 * b.escape_speed,
        seed: 1,
    };
    let v = shake_velocities(&s.particles, &shake);
    Ok((Ensemble::new(vec![s])?, v))
}

fn seconds_per_step(eng: &mut dyn Engine, steps: u64) -> Result<f64> {
    let t0 = Instant::now();
    eng.advance(steps)?;
    eng.state()?;
    Ok(t0.elapsed().as_secs_f64() / steps as f64)
}

/// A tolerance so loose that a GPU engine's holding window evaluates almost only at the longest
/// interval: its steps are the holding cost itself, not a mix with the agitated pile's
/// evaluations (which the cycle's own rate then adds back).
const HOLDING_TOLERANCE: f64 = 1.0;

/// The CPU runs every cycle in full (the schedule of evaluations is measured there); a GPU engine,
/// which makes the same decisions bit for bit, is timed at both ends (holding, and evaluating
/// every step) and its cycle cost taken at the CPU's evaluation rate.
pub fn measure(
    quick: bool,
    tolerance: f64,
    engines: &[Which],
    mut log: impl FnMut(&str),
) -> Result<Vec<CycleRow>> {
    let steps = if quick { 15_000 } else { 200_000 };
    let window = gpu_window(quick);
    let mut rows = Vec::new();
    for friction in FRICTIONS {
        for amplitude in AMPLITUDES {
            let mut cpu = shaken(Which::Cpu, tolerance, amplitude, friction)?;
            let held = seconds_per_step(cpu.as_mut(), steps)?;
            let f = cpu.gravity_evaluations()?[0].unwrap_or(0) as f64 / steps as f64;
            let exact = seconds_per_step(
                shaken(Which::Cpu, 0.0, amplitude, friction)?.as_mut(),
                CPU_EXACT_STEPS,
            )?;
            // This pile's row for an engine: its step with the tolerance, exact, and how.
            let row = |engine: &str, seconds_per_step, exact_seconds_per_step, method| CycleRow {
                engine: engine.into(),
                tolerance,
                mu_s: friction.0,
                mu_r: friction.1,
                amplitude_percent: amplitude,
                steps,
                gravity_evaluations_per_step: f,
                seconds_per_step,
                exact_seconds_per_step,
                method,
            };
            let method = if quick {
                "first 15,000 steps after the shake (a proxy for the whole cycle)".to_string()
            } else {
                "a whole cycle of 200,000 steps".to_string()
            };
            rows.push(row("cpu", held, exact, method));
            if !quick {
                // The campaign schedule: the same cycle and the exact sum on one thread.
                let one = |tolerance| shaken_cpu(1, tolerance, amplitude, friction);
                let held = seconds_per_step(one(tolerance)?.as_mut(), steps)?;
                let exact = seconds_per_step(one(0.0)?.as_mut(), CPU_EXACT_STEPS)?;
                let n = campaign_threads();
                let how = format!("a whole cycle of 200,000 steps on one thread; the twelve runs as one campaign, {n} side by side on {n} threads");
                rows.push(row(CAMPAIGN, held, exact, how));
            }
            // lavapipe is slow: `--quick` times a GPU engine on the frictionless piles alone.
            let gpu_here = !quick || friction == FRICTIONS[0];
            for &w in engines.iter().filter(|&&w| w == super::GPU && gpu_here) {
                // Holding (evaluations rare) and exact, each timed on the shaken pile.
                let mut g = shaken(w, HOLDING_TOLERANCE, amplitude, friction)?;
                g.advance(2 * window)?;
                let before = g.gravity_evaluations()?[0].unwrap_or(0);
                let hold = seconds_per_step(g.as_mut(), window)?;
                let hold_f =
                    (g.gravity_evaluations()?[0].unwrap_or(0) - before) as f64 / window as f64;
                let exact =
                    seconds_per_step(shaken(w, 0.0, amplitude, friction)?.as_mut(), window)?;
                // hold = base + hold_f x eval and exact = base + eval: an evaluation's cost, and
                // the step at the cycle's rate of evaluations.
                let eval = (exact - hold).max(0.0) / (1.0 - hold_f).max(1e-9);
                let t = hold + (f - hold_f) * eval;
                rows.push(row(
                    name(w),
                    t,
                    exact,
                    format!(
                        "timed holding (tolerance {HOLDING_TOLERANCE}: {hold_f:.3} evaluations/step) and exact; at the CPU's evaluation rate (same decisions)"
                    ),
                ));
            }
        }
    }
    for r in &rows {
        log(&format!(
            "cycle {:<5} mu_s {:.1} {:>6.2} %  {:.4} evaluations/step  {:.3} ms/step (exact {:.3} ms/step, {:.1}x)",
            r.engine,
            r.mu_s,
            r.amplitude_percent,
            r.gravity_evaluations_per_step,
            1e3 * r.seconds_per_step,
            1e3 * r.exact_seconds_per_step,
            r.exact_seconds_per_step / r.seconds_per_step
        ));
    }
    Ok(rows)
}

/// Hours for P16's twelve runs per engine, (with the tolerance, exact): each run's step costs the
/// mean of its kind of pile's two amplitudes (the ladder lies between them), six runs of each
/// kind; an engine timed on one kind alone is projected from that kind. The runs follow one
/// another, each on all threads, except in the campaign schedule (`CAMPAIGN`), where as many run
/// side by side as there are threads (perfect scaling assumed for both columns alike).
pub fn projection(rows: &[CycleRow]) -> Vec<(String, f64, f64)> {
    let mut out: Vec<(String, f64, f64)> = Vec::new();
    for r in rows {
        if out.iter().any(|(e, _, _)| *e == r.engine) {
            continue;
        }
        let mine: Vec<&CycleRow> = rows.iter().filter(|x| x.engine == r.engine).collect();
        let mean =
            |f: fn(&CycleRow) -> f64| mine.iter().map(|x| f(x)).sum::<f64>() / mine.len() as f64;
        let side_by_side = if r.engine == CAMPAIGN {
            campaign_threads() as f64
        } else {
            1.0
        };
        let hours = |s: f64| 12.0 * P16_STEPS * s / 3600.0 / side_by_side;
        out.push((
            r.engine.clone(),
            hours(mean(|x| x.seconds_per_step)),
            hours(mean(|x| x.exact_seconds_per_step)),
        ));
    }
    out
}
