//! The CPU engine per core, on the P16 aggregate, in the cases a user would hold against the tools
//! they might pick instead: the contact path alone (against LAMMPS, benches/lammps_contacts.sh),
//! the direct sum alone and the whole frictional step (against REBOUND's gravity-only step,
//! benches/rebound_gravity.py). Each case runs on one thread and on all of them, with wall time
//! and the process's CPU time per step.

use super::{median, scene_with_particles};
use crate::engine::cpu::CpuEngine;
use crate::engine::{Engine, Ensemble};
use crate::scene::Scene;
use anyhow::Result;
use std::time::Instant;

/// Steps of the contact-floor case: the aggregate with gravity off relaxes apart, so most of the
/// run is candidate tests and integration, as in LAMMPS's run of the same length.
pub const FLOOR_STEPS: u64 = 4000;

#[derive(Debug, Clone, serde::Serialize)]
pub struct PerCoreRow {
    pub case: String,
    pub threads: usize,
    pub steps: u64,
    /// Medians over the repeats.
    pub wall_seconds_per_step: f64,
    pub cpu_seconds_per_step: f64,
    /// Gravity pair interactions per second of CPU time (direct sum cases).
    pub pair_interactions_per_cpu_second: Option<f64>,
}

/// The P16 aggregate (configs/perera2016/aggregate.csv) under one of the bench scenes of
/// configs/bench.
fn aggregate(config: &str) -> Result<Scene> {
    let mut v: serde_json::Value = serde_json::from_str(config)?;
    // Resolved with a stand-in generator, then given the aggregate's particles: the binary
    // carries them, so the bench needs no files.
    v["particles"] = serde_json::json!({ "generator": "random_cube", "side": 4000.0, "seed": 1 });
    for s in v["species"].as_array_mut().into_iter().flatten() {
        s["count"] = 500.into();
    }
    scene_with_particles(&v, include_str!("../../configs/perera2016/aggregate.csv"))
}

fn contact_floor() -> Result<Scene> {
    aggregate(include_str!("../../configs/bench/contact_floor.json"))
}

fn full_step() -> Result<Scene> {
    aggregate(include_str!("../../configs/bench/full_step.json"))
}

/// The direct sum alone: the full step's scene with contacts off.
fn gravity_only() -> Result<Scene> {
    let mut s = full_step()?;
    s.name = "gravity_only".into();
    s.material = None;
    Ok(s)
}

/// CPU time of the whole process (all threads) so far, in seconds (NaN where unknown).
#[cfg(not(unix))]
fn process_cpu_seconds() -> f64 {
    f64::NAN
}

/// CPU time of the whole process (all threads) so far, in seconds.
#[cfg(unix)]
fn process_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}

/// Wall and CPU seconds per step of `steps` steps of a fresh engine, median of `repeats`.
fn time_fresh(scene: &Scene, threads: usize, steps: u64, repeats: usize) -> Result<(f64, f64)> {
    let e = Ensemble::new(vec![scene.clone()])?;
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        let mut eng = CpuEngine::with_threads(e.clone(), threads)?;
        let (t0, c0) = (Instant::now(), process_cpu_seconds());
        eng.advance(steps)?;
        wall.push(t0.elapsed().as_secs_f64() / steps as f64);
        cpu.push((process_cpu_seconds() - c0) / steps as f64);
    }
    Ok((median(wall), median(cpu)))
}

/// Every case (or those whose name contains `only`), on one thread and on all.
pub fn measure(
    quick: bool,
    only: Option<&str>,
    mut log: impl FnMut(&str),
) -> Result<Vec<PerCoreRow>> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads: Vec<usize> = if cores > 1 { vec![1, cores] } else { vec![1] };
    let repeats = if quick { 3 } else { 5 };
    let n = 1000.0_f64;
    let cases = [
        (
            "contact floor: P16 aggregate, gravity off (mu_s 0.7, mu_r 0.1)",
            contact_floor()?,
            FLOOR_STEPS,
            None,
        ),
        (
            "direct sum: P16 aggregate, contacts off (split 16)",
            gravity_only()?,
            if quick { 100 } else { 300 },
            Some(n * (n - 1.0)),
        ),
        (
            "full P16 step: gravity (split 16) + contacts (mu_s 0.7, mu_r 0.1)",
            full_step()?,
            if quick { 100 } else { 300 },
            Some(n * (n - 1.0)),
        ),
    ];
    let mut rows = Vec::new();
    for (case, scene, steps, pairs) in cases {
        if only.is_some_and(|o| !case.contains(o)) {
            continue;
        }
        for &t in &threads {
            let (wall, cpu) = time_fresh(&scene, t, steps, repeats)?;
            let r = PerCoreRow {
                case: case.into(),
                threads: t,
                steps,
                wall_seconds_per_step: wall,
                cpu_seconds_per_step: cpu,
                pair_interactions_per_cpu_second: pairs.map(|p| p / cpu),
            };
            log(&format!(
                "cpu x{t:<2} {case:<66} {:>9.1} us/step wall {:>9.1} us/step CPU{}",
                1e6 * wall,
                1e6 * cpu,
                r.pair_interactions_per_cpu_second
                    .map(|p| format!("  {p:.3e} pairs per CPU second"))
                    .unwrap_or_default()
            ));
            rows.push(r);
        }
    }
    Ok(rows)
}
