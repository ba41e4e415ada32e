//! Speed against error: every accuracy lever on the same shake-and-settle scenario of the P16
//! pile, its errors against the f64 CPU engine at P16's dt.

use super::{build, name, p16_pile, small_per_shell, LeverRow, Which};
use super::{GPU, GPU_SCENE_LOOP, GRAVITY_SPLIT, GRAVITY_TOLERANCE, IMPULSE_INTERVAL};
use crate::engine::{Engine, EngineState, Ensemble};
use crate::scene::Scene;
use anyhow::Result;
use std::time::Instant;

/// One accuracy lever: which engine, dt as a fraction of P16's, gravity interval, Verlet lists.
struct Lever {
    name: String,
    w: Which,
    dt_fraction: f64,
    gravity_interval: u64,
    lists: bool,
    gravity_split: u32,
    gravity_tolerance: f64,
}

impl Lever {
    fn new(name: impl Into<String>, w: Which) -> Self {
        Lever {
            name: name.into(),
            w,
            dt_fraction: 1.0,
            gravity_interval: 1,
            lists: true,
            gravity_split: 1,
            gravity_tolerance: 0.0,
        }
    }
}

/// What one lever's scenario gave.
struct LeverRun {
    steps_per_second: f64,
    end: EngineState,
    audit: f64,
    scene: Scene,
    steps_per_list_rebuild: Option<f64>,
    gravity_evaluations_per_step: Option<f64>,
    gravity_error_over_tolerance: Option<f64>,
}

/// One shake (v_max = 0.25 of the pile's escape speed) and `settle` steps, on a lever's engine and
/// dt; errors against the f64 CPU engine at P16's dt on the same scenario.
fn lever_scenario(l: &Lever, settle: u64) -> Result<LeverRun> {
    let mut s = p16_pile(0.0, 0.0)?;
    s.dt *= l.dt_fraction;
    s.gravity_interval = l.gravity_interval;
    s.gravity_split = l.gravity_split;
    if l.gravity_tolerance > 0.0 {
        s.gravity_budget = Some(crate::scene::GravityBudget {
            tolerance: l.gravity_tolerance,
            max_interval: 1000,
            hold: crate::scene::GravityHold::Constant,
            near: 0.0,
        });
    }
    if !l.lists {
        s.skin = 0.0;
    }
    let e = Ensemble::new(vec![s.clone()])?;
    // A shake at a quarter of the pile's escape speed, drawn like a protocol's shake.
    let b = crate::params::scene_bulk(&s, s.gravity.unwrap_or(0.0));
    let shake = crate::driver::Shake {
        cycle: 0,
        v_max: 0.25 * b.escape_speed,
        seed: 12,
    };
    let shaken = || -> Result<Box<dyn Engine>> {
        let mut eng = build(l.w, e.clone())?;
        eng.set_velocities(&crate::driver::shake_velocities(&s.particles, &shake))?;
        Ok(eng)
    };
    let mut eng = shaken()?;
    let d0 = eng.diagnostics()?[0].clone();
    let steps = (settle as f64 / l.dt_fraction).round() as u64;
    let rebuilds0 = eng.list_rebuilds();
    let t0 = Instant::now();
    eng.advance(steps)?;
    let end = eng.state()?;
    let secs = t0.elapsed().as_secs_f64();
    let d1 = crate::engine::diagnostics::compute(eng.ensemble(), &end)[0].clone();
    let audit = (d1.total_energy() - d0.total_energy()).abs() / d0.gravitational.abs();
    let steps_per_list_rebuild = match (eng.list_rebuilds(), rebuilds0) {
        (Some(b), Some(a)) if l.lists => Some(steps as f64 / (b - a).max(1) as f64),
        _ => None,
    };
    let (mut gravity_evaluations_per_step, mut gravity_error_over_tolerance) = (None, None);
    if l.gravity_tolerance > 0.0 {
        let evals = eng.gravity_evaluations()?[0].unwrap_or(0);
        gravity_evaluations_per_step = Some(evals as f64 / steps as f64);
        // The realised error, in an untimed second pass of the same scenario.
        let mut sampled = shaken()?;
        let mut worst = 0.0f64;
        for _ in 0..steps / 10 {
            sampled.advance(10)?;
            let st = sampled.state()?;
            worst = worst.max(crate::engine::cpu::gravity::realised_error(&e, &st, 0).0);
        }
        gravity_error_over_tolerance = Some(worst / l.gravity_tolerance);
    }
    Ok(LeverRun {
        steps_per_second: steps as f64 / secs,
        end,
        audit,
        scene: s,
        steps_per_list_rebuild,
        gravity_evaluations_per_step,
        gravity_error_over_tolerance,
    })
}

/// The lever table: the reference, then every lever on the CPU engine and on each GPU engine
/// given (`engines[0]` is the CPU engine).
pub fn measure(
    quick: bool,
    engines: &[Which],
    log: &mut impl FnMut(&str),
) -> Result<Vec<LeverRow>> {
    // Speed against error: every lever on the same shake-and-settle scenario.
    let settle = if quick { 300 } else { 2000 };
    let reference = lever_scenario(&Lever::new("reference", Which::Cpu), settle)?;
    let ref_shells = small_per_shell(&reference.scene, &reference.end.pos);
    let mut levers = vec![LeverRow {
        lever: "reference: f64 CPU, P16 dt".into(),
        engine: "cpu".into(),
        steps_per_second: reference.steps_per_second,
        max_position_error: 0.0,
        energy_audit_error: reference.audit,
        shell_count_change: 0,
        steps_per_list_rebuild: reference.steps_per_list_rebuild,
        gravity_evaluations_per_step: None,
        gravity_error_over_tolerance: None,
    }];
    let mut candidates = vec![
        Lever {
            dt_fraction: 0.5,
            ..Lever::new("CPU, dt / 2", Which::Cpu)
        },
        Lever {
            gravity_interval: 2,
            ..Lever::new("CPU, gravity every 2 steps", Which::Cpu)
        },
        Lever {
            gravity_interval: IMPULSE_INTERVAL,
            ..Lever::new(
                format!("CPU, gravity every {IMPULSE_INTERVAL} steps"),
                Which::Cpu,
            )
        },
        Lever {
            gravity_tolerance: GRAVITY_TOLERANCE,
            ..Lever::new(
                format!("CPU, gravity tolerance {GRAVITY_TOLERANCE:e}"),
                Which::Cpu,
            )
        },
        Lever {
            lists: false,
            ..Lever::new("CPU, no Verlet lists (grid every step)", Which::Cpu)
        },
        Lever {
            gravity_split: GRAVITY_SPLIT,
            ..Lever::new(format!("CPU, gravity split {GRAVITY_SPLIT}"), Which::Cpu)
        },
    ];
    for &w in &engines[1..] {
        candidates.push(Lever::new(format!("{}, P16 dt", name(w)), w));
        // A GPU's split and impulse levers and the scene-loop design give the CPU's bits (the
        // tests hold them to it): --quick keeps only each GPU engine's own P16-step row and the
        // tolerance row.
        if !quick {
            if w == GPU {
                candidates.push(Lever::new("gpu scene-loop, P16 dt", GPU_SCENE_LOOP));
            }
            candidates.push(Lever {
                gravity_split: GRAVITY_SPLIT,
                ..Lever::new(format!("{}, gravity split {GRAVITY_SPLIT}", name(w)), w)
            });
            candidates.push(Lever {
                gravity_interval: IMPULSE_INTERVAL,
                ..Lever::new(
                    format!("{}, gravity every {IMPULSE_INTERVAL} steps", name(w)),
                    w,
                )
            });
        }
        if w == GPU {
            candidates.push(Lever {
                gravity_tolerance: GRAVITY_TOLERANCE,
                ..Lever::new(
                    format!("{}, gravity tolerance {GRAVITY_TOLERANCE:e}", name(w)),
                    w,
                )
            });
        }
    }
    for l in candidates {
        let run = lever_scenario(&l, settle)?;
        let err = (0..run.end.pos.len())
            .map(|i| run.end.pos[i].distance(reference.end.pos[i]))
            .fold(0.0, f64::max);
        let shells = small_per_shell(&run.scene, &run.end.pos);
        let change = shells
            .iter()
            .zip(&ref_shells)
            .map(|(a, b)| a.abs_diff(*b))
            .sum();
        let rate = run.steps_per_second;
        let budget = match (
            run.gravity_evaluations_per_step,
            run.gravity_error_over_tolerance,
        ) {
            (Some(per), Some(over)) => {
                format!("  gravity evaluations/step {per:.3}, realised error {over:.2} x tolerance")
            }
            _ => String::new(),
        };
        log(&format!(
            "lever {:<24} {rate:>10.1} steps/s  max |dx| {err:.3e} m  audit {:.2e}  shell change {change}{budget}",
            l.name, run.audit
        ));
        levers.push(LeverRow {
            lever: l.name,
            engine: name(l.w).into(),
            steps_per_second: rate,
            max_position_error: err,
            energy_audit_error: run.audit,
            shell_count_change: change,
            steps_per_list_rebuild: run.steps_per_list_rebuild,
            gravity_evaluations_per_step: run.gravity_evaluations_per_step,
            gravity_error_over_tolerance: run.gravity_error_over_tolerance,
        });
    }
    Ok(levers)
}
