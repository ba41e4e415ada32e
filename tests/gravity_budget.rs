//! `gravity.tolerance`: held gravity re-evaluated within an error budget. The realised error is
//! measured against a fresh exact sum on hard cases; the GPU gives the CPU's bits; a resume
//! between two evaluations continues to the same bits.

mod common;

use rubblepile::driver::{shake_velocities, Shake};
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{self, Engine, EngineChoice, EngineState, Ensemble};
use rubblepile::scene::{self, GravityBudget, GravityHold, Scene};
use std::path::Path;

const TOL: f64 = 1e-3;

/// The shipped P16 aggregate (the quick scene's particles) with a gravity tolerance.
fn p16_aggregate(tolerance: f64) -> Scene {
    held_as(p16_aggregate_held(tolerance), GravityHold::Constant)
}

fn p16_aggregate_held(tolerance: f64) -> Scene {
    let mut s = scene::load(Path::new("configs/quick/shake.json")).expect("quick scene");
    s.gravity_budget = Some(GravityBudget {
        tolerance,
        max_interval: 1000,
        hold: GravityHold::Constant,
        near: 0.0,
    });
    s
}

/// `s` with its held gravity applied as `hold`.
fn held_as(mut s: Scene, hold: GravityHold) -> Scene {
    if let Some(b) = &mut s.gravity_budget {
        b.hold = hold;
    }
    s
}

/// `s` with its near pairs (closer than `reach` x (r_i + r_j)) summed afresh every step.
fn with_near(mut s: Scene, reach: f64) -> Scene {
    if let Some(b) = &mut s.gravity_budget {
        b.near = reach;
    }
    s
}

fn realised_error(e: &Ensemble, st: &EngineState) -> (f64, f64) {
    rubblepile::engine::cpu::gravity::realised_error(e, st, 0)
}

/// Shake scene 0 at `v_max`, then advance `steps` steps, measuring the realised error every
/// `every` steps; returns the worst max and rms errors and the evaluations made.
fn shaken_error(eng: &mut dyn Engine, v_max: f64, steps: u64, every: u64) -> (f64, f64, u64) {
    let e = eng.ensemble().clone();
    let shake = Shake {
        cycle: 0,
        v_max,
        seed: 3,
    };
    let v = shake_velocities(&e.scenes[0].particles, &shake);
    eng.set_velocities(&v).unwrap();
    let before = eng.gravity_evaluations().unwrap()[0].unwrap();
    let (mut worst_max, mut worst_rms) = (0.0f64, 0.0f64);
    for _ in 0..steps / every {
        eng.advance(every).unwrap();
        let (m, r) = realised_error(&e, &eng.state().unwrap());
        worst_max = worst_max.max(m);
        worst_rms = worst_rms.max(r);
    }
    let evaluations = eng.gravity_evaluations().unwrap()[0].unwrap() - before;
    (worst_max, worst_rms, evaluations)
}

/// The first field in which two states differ, and where (None: the same bits). Peak overlaps
/// are left out: the GPU keeps them in f32.
fn difference(a: &EngineState, b: &EngineState) -> Option<String> {
    fn first<T: PartialEq + std::fmt::Debug>(name: &str, x: &[T], y: &[T]) -> Option<String> {
        if x.len() != y.len() {
            return Some(format!("{name}: {} vs {} entries", x.len(), y.len()));
        }
        let i = x.iter().zip(y).position(|(p, q)| p != q)?;
        Some(format!("{name}[{i}]: {:?} vs {:?}", x[i], y[i]))
    }
    if a.step != b.step {
        return Some(format!("step {} vs {}", a.step, b.step));
    }
    first("pos", &a.pos, &b.pos)
        .or_else(|| first("vel", &a.vel, &b.vel))
        .or_else(|| first("spin", &a.spin, &b.spin))
        .or_else(|| first("acc", &a.acc, &b.acc))
        .or_else(|| first("spin_acc", &a.spin_acc, &b.spin_acc))
        .or_else(|| first("slots", &a.slots, &b.slots))
        .or_else(|| first("dissipated", &a.dissipated, &b.dissipated))
        .or_else(|| first("overflow", &a.overflow, &b.overflow))
        .or_else(|| first("gravity_origin", &a.gravity_origin, &b.gravity_origin))
        .or_else(|| first("gravity_budget", &a.gravity_budget, &b.gravity_budget))
        .or_else(|| {
            first(
                "gravity_origin_prev",
                &a.gravity_origin_prev,
                &b.gravity_origin_prev,
            )
        })
}

fn cpu(scenes: Vec<Scene>) -> Box<dyn Engine> {
    common::engine(EngineChoice::Cpu, scenes)
}

#[test]
fn p16_shaken_at_46_percent_stays_within_the_tolerance() {
    shaken_at_46_percent_within_the_tolerance(p16_aggregate(TOL), "46 %");
}

/// Shake `s` at 46.21 % of the aggregate's escape speed (the quick scene's amplitude) for 1200
/// steps: the realised error stays inside the tolerance and the budget saves evaluations.
fn shaken_at_46_percent_within_the_tolerance(s: Scene, label: &str) {
    let mut eng = cpu(vec![s]);
    let (max, rms, evals) = shaken_error(eng.as_mut(), 0.343461, 1200, 20);
    eprintln!("{label}: max {max:.3e}, rms {rms:.3e}, {evals} evaluations in 1200 steps");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(rms <= max);
    assert!(evals < 1200, "the budget saved no evaluation ({evals})");
}

/// The extrapolated hold on the same shake: inside the tolerance with fewer evaluations.
#[test]
fn p16_shaken_at_46_percent_linear_hold_stays_within_the_tolerance_with_fewer_evaluations() {
    let shaken = |hold| {
        let mut eng = cpu(vec![held_as(p16_aggregate_held(TOL), hold)]);
        shaken_error(eng.as_mut(), 0.343461, 1200, 20)
    };
    let (max, rms, evals) = shaken(GravityHold::Linear);
    let (_, _, constant) = shaken(GravityHold::Constant);
    eprintln!("46 %, linear: max {max:.3e}, rms {rms:.3e}, {evals} evaluations in 1200 steps (constant: {constant})");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(rms <= max);
    assert!(
        evals < constant,
        "the extrapolated hold evaluated {evals} times, the constant one {constant}"
    );
}

/// The near pairs summed afresh with the far field held, on the same shake: inside the
/// tolerance. (On a shaken P16 pile its lower target costs about as many evaluations as the
/// whole field held; it pays on a creeping pile, docs/PERFORMANCE.md.)
#[test]
fn p16_shaken_at_46_percent_near_field_stays_within_the_tolerance() {
    shaken_at_46_percent_within_the_tolerance(with_near(p16_aggregate(TOL), 1.5), "46 %, near 1.5");
}

/// A gently shaken pile creeps: there the near field holds longer than the whole field held.
#[test]
fn p16_shaken_at_0_92_percent_near_field_stays_within_the_tolerance_with_fewer_evaluations() {
    let shaken = |s| {
        let mut eng = cpu(vec![s]);
        shaken_error(eng.as_mut(), 0.00692, 2000, 50)
    };
    let (max, _, evals) = shaken(with_near(p16_aggregate(TOL), 1.5));
    let (_, _, whole) = shaken(p16_aggregate(TOL));
    eprintln!("0.92 %, near 1.5: max {max:.3e}, {evals} evaluations in 2000 steps (whole field held: {whole})");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(
        evals < whole,
        "the near field evaluated {evals} times, the whole field held {whole}"
    );
}

/// What the engine applies, not only what the budget models: in a cloud without contacts the
/// acceleration each step uses is gravity alone, and it stays within the tolerance of a fresh
/// exact sum as the cloud collapses through its near pairs.
#[test]
fn the_applied_acceleration_with_a_near_field_stays_within_the_tolerance() {
    let json = r#"{ "name": "free", "dt": 0.08523, "gravity": { "G": 6.674e-9 },
        "contact": { "enabled": false },
        "species": [ { "name": "small", "count": 200, "radius": 40.0, "density": 3000.0 },
                     { "name": "large", "count": 200, "radius": 80.0, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": 1500.0, "seed": 9 } }"#;
    let mut s = common::scene_from(json).unwrap();
    s.gravity_budget = Some(GravityBudget {
        tolerance: TOL,
        max_interval: 1000,
        hold: GravityHold::Constant,
        near: 1.5,
    });
    let mut whole = cpu(vec![with_near(s.clone(), 0.0)]);
    whole.advance(600).unwrap();
    let whole = whole.state().unwrap().gravity_budget[0].evaluations;
    let e = Ensemble::new(vec![s]).unwrap();
    let mut eng = cpu(e.scenes.clone());
    let (mut worst, mut evaluations) = (0.0f64, 0);
    for _ in 0..30 {
        eng.advance(20).unwrap();
        let st = eng.state().unwrap();
        let exact: Vec<_> = (0..e.len())
            .map(|i| rubblepile::engine::cpu::gravity::acceleration(&e, &st.pos, i))
            .collect();
        let rms = (exact.iter().map(|a| a.length_squared()).sum::<f64>() / e.len() as f64).sqrt();
        for (a, x) in st.acc.iter().zip(&exact) {
            worst = worst.max((*a - *x).length() / rms);
        }
        evaluations = st.gravity_budget[0].evaluations;
    }
    eprintln!(
        "applied within {worst:.3e} of the exact sum, {evaluations} evaluations in 600 steps (whole field held: {whole})"
    );
    assert!(worst <= TOL, "the applied acceleration is {worst:e} off");
    assert!(
        evaluations < 600,
        "the budget saved no evaluation ({evaluations})"
    );
}

/// The near sums and lists are per particle in a fixed order: one thread or two, the same bits.
#[test]
fn a_near_field_gives_the_same_bits_on_one_thread_and_two() {
    let scenes: Vec<Scene> = mixed_ensemble()
        .into_iter()
        .map(|s| with_near(s, 1.5))
        .collect();
    let run = |threads| {
        let e = Ensemble::new(scenes.clone()).unwrap();
        let mut eng = rubblepile::engine::cpu::CpuEngine::with_threads(e, threads).unwrap();
        eng.advance(300).unwrap();
        eng.state().unwrap()
    };
    let one = run(1);
    assert!(
        one.gravity_budget[0].evaluations > 2,
        "the near scene re-evaluated"
    );
    assert_eq!(difference(&run(2), &one), None, "two threads");
}

/// The GPU engine has no near field: asked for one it refuses by name, and `auto` takes the CPU.
#[test]
fn the_gpu_refuses_a_near_field_and_auto_runs_it_on_the_cpu() {
    let scenes = vec![with_near(mixed_ensemble().remove(0), 1.5)];
    let e = Ensemble::new(scenes).unwrap();
    let why = match rubblepile::engine::gpu::GpuEngine::new(
        e.clone(),
        rubblepile::engine::gpu::AdapterPolicy::Any,
    ) {
        Err(why) => why.to_string(),
        Ok(_) => panic!("the GPU engine took a near field"),
    };
    assert!(
        why.contains("gravity.near") && why.contains("--engine cpu"),
        "{why}"
    );
    let auto = engine::create_quiet(EngineChoice::Auto, e).unwrap();
    assert!(auto.label().starts_with("cpu"), "{}", auto.label());
}

#[test]
fn p16_shaken_at_0_92_percent_linear_hold_stays_within_the_tolerance() {
    let mut eng = cpu(vec![held_as(p16_aggregate_held(TOL), GravityHold::Linear)]);
    let (max, _, evals) = shaken_error(eng.as_mut(), 0.00692, 2000, 50);
    eprintln!("0.92 %, linear: max {max:.3e}, {evals} evaluations in 2000 steps");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(evals <= 100, "{evals} evaluations in 2000 steps");
}

#[test]
fn p16_shaken_at_0_92_percent_stays_within_the_tolerance_and_rarely_evaluates() {
    let mut eng = cpu(vec![p16_aggregate(TOL)]);
    let (max, rms, evals) = shaken_error(eng.as_mut(), 0.00692, 2000, 50);
    eprintln!("0.92 %: max {max:.3e}, rms {rms:.3e}, {evals} evaluations in 2000 steps");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(
        evals <= 100,
        "{evals} evaluations in 2000 steps of a gently shaken pile"
    );
}

/// The energy-audit collapse (contacts, friction, G x 100): the error stays inside the budget and
/// the audit's drift within twice the exact sum's.
#[test]
fn energy_audit_collapse_within_the_tolerance_and_the_audit_within_2x() {
    let base = scene::load(Path::new("configs/validation/energy_audit.json")).unwrap();
    let mut held = base.clone();
    held.gravity_budget = Some(GravityBudget {
        tolerance: TOL,
        max_interval: 1000,
        hold: GravityHold::Constant,
        near: 0.0,
    });
    let linear = held_as(held.clone(), GravityHold::Linear);
    let steps = 3000;
    let mut drift = Vec::new();
    for s in [base, held, linear] {
        let budget = s.gravity_budget.is_some();
        let mut eng = cpu(vec![s]);
        let e0 = eng.diagnostics().unwrap()[0].total_energy();
        let mut worst = 0.0f64;
        let mut peak_ke = 0.0f64;
        let mut max_drift = 0.0f64;
        for _ in 0..steps / 100 {
            eng.advance(100).unwrap();
            let st = eng.state().unwrap();
            if budget {
                worst = worst.max(realised_error(eng.ensemble(), &st).0);
            }
            let d = eng.diagnostics().unwrap().remove(0);
            peak_ke = peak_ke.max(d.kinetic_translational);
            max_drift = max_drift.max((d.total_energy() - e0).abs());
        }
        if budget {
            let evals = eng.gravity_evaluations().unwrap()[0].unwrap();
            eprintln!("collapse: max error {worst:.3e}, {evals} evaluations in {steps} steps");
            assert!(worst <= TOL, "max error {worst:e} exceeds {TOL:e}");
        }
        drift.push(max_drift / peak_ke);
    }
    eprintln!(
        "audit drift / peak KE: exact {:.3e}, tolerance {:.3e}, linear hold {:.3e}",
        drift[0], drift[1], drift[2]
    );
    for (hold, d) in ["constant", "linear"].iter().zip(&drift[1..]) {
        assert!(
            *d <= 2.0 * drift[0],
            "the {hold} hold's audit drift {d:e} exceeds twice the exact sum's {:e}",
            drift[0]
        );
    }
}

/// A contact-rich cloud with a tolerance beside one without, in one ensemble. Constant-torque
/// rolling: with spring rolling the GPU's torques drift from the CPU's by an ulp within a few
/// hundred steps, tolerance or not (tests/gpu_scene_loop.rs).
fn mixed_ensemble() -> Vec<Scene> {
    mixed_ensemble_held(GravityHold::Constant)
}

fn mixed_ensemble_held(hold: GravityHold) -> Vec<Scene> {
    let cloud = |n, side, seed| {
        common::small_cloud(n, side, seed).replace("\"spring\"", "\"constant_torque\"")
    };
    let mut a = common::scene_from(&cloud(200, 1000.0, 5)).unwrap();
    a.gravity_budget = Some(GravityBudget {
        tolerance: 1e-4,
        max_interval: 40,
        hold,
        near: 0.0,
    });
    let b = common::scene_from(&cloud(120, 900.0, 6)).unwrap();
    vec![a, b]
}

#[test]
fn gpu_gives_the_cpu_bits_with_a_tolerance() {
    let scenes = mixed_ensemble();
    let e = Ensemble::new(scenes.clone()).unwrap();
    let Some(mut g) = common::gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = cpu(scenes);
    for chunk in [1, 37, 162, 200] {
        c.advance(chunk).unwrap();
        g.advance(chunk).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        assert_eq!(
            difference(&sc, &sg),
            None,
            "GPU and CPU at step {}",
            sc.step
        );
    }
    let evals = c.gravity_evaluations().unwrap();
    assert_eq!(evals, g.gravity_evaluations().unwrap());
    assert!(
        evals[0].unwrap() < 400 && evals[0].unwrap() > 1,
        "{evals:?}"
    );
    assert_eq!(evals[1], Some(401));
}

/// The extrapolated hold on both engines, through a shake and a quench of the held scene (each
/// voids its slope): the same bits, and the slope in use for most of the run.
#[test]
fn gpu_gives_the_cpu_bits_with_a_linear_hold() {
    let scenes = mixed_ensemble_held(GravityHold::Linear);
    let e = Ensemble::new(scenes.clone()).unwrap();
    let Some(mut g) = common::gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = cpu(scenes);
    let mut sloped = 0;
    for chunk in [1, 37, 62, 100, 60, 140] {
        c.advance(chunk).unwrap();
        g.advance(chunk).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        assert_eq!(
            difference(&sc, &sg),
            None,
            "GPU and CPU at step {}",
            sc.step
        );
        sloped += usize::from(sc.gravity_budget[0].since_void >= 2);
        match sc.step {
            100 => {
                let shake = Shake {
                    cycle: 0,
                    v_max: 0.05,
                    seed: 9,
                };
                let mut v = sc.vel.clone();
                let r = e.scene_range(0);
                v[r].copy_from_slice(&shake_velocities(&e.scenes[0].particles, &shake));
                c.set_velocities(&v).unwrap();
                g.set_velocities(&v).unwrap();
            }
            200 => {
                c.stop_scenes(&[0]).unwrap();
                g.stop_scenes(&[0]).unwrap();
            }
            _ => {}
        }
    }
    assert_eq!(
        c.gravity_evaluations().unwrap(),
        g.gravity_evaluations().unwrap()
    );
    assert!(
        sloped >= 3,
        "the slope was in use at only {sloped} of 6 checks"
    );
}

/// Take the state at a step between two evaluations, resume a fresh engine from it, and compare
/// with the uninterrupted run.
fn resume_between_evaluations(choice: EngineChoice) {
    resume_between_evaluations_held(choice, GravityHold::Constant);
}

fn resume_between_evaluations_held(choice: EngineChoice, hold: GravityHold) {
    resume_between_evaluations_of(choice, hold, mixed_ensemble_held(hold));
}

fn resume_between_evaluations_of(choice: EngineChoice, hold: GravityHold, scenes: Vec<Scene>) {
    let mut run = engine::create_quiet(choice, Ensemble::new(scenes.clone()).unwrap()).unwrap();
    run.advance(150).unwrap();
    // Step on until the state sits strictly between two evaluations of the budget scene.
    let mut mid = run.state().unwrap();
    while mid.gravity_budget[0].last == mid.step
        || (hold == GravityHold::Linear && mid.gravity_budget[0].since_void < 2)
    {
        run.advance(1).unwrap();
        mid = run.state().unwrap();
    }
    run.advance(250).unwrap();
    let end = run.state().unwrap();

    let mut resumed = engine::create_quiet(choice, Ensemble::new(scenes).unwrap()).unwrap();
    resumed.set_state(&mid).unwrap();
    resumed.advance(250).unwrap();
    assert_eq!(
        difference(&resumed.state().unwrap(), &end),
        None,
        "{choice:?}: resumed run"
    );
}

#[test]
fn resume_between_evaluations_gives_the_same_bits_cpu() {
    resume_between_evaluations(EngineChoice::Cpu);
}

#[test]
fn resume_between_evaluations_gives_the_same_bits_gpu() {
    if common::gpu_available() {
        resume_between_evaluations(EngineChoice::Gpu);
    }
}

#[test]
fn resume_with_a_linear_hold_gives_the_same_bits_cpu() {
    resume_between_evaluations_held(EngineChoice::Cpu, GravityHold::Linear);
}

/// The near lists are functions of the saved origins.
#[test]
fn resume_with_a_near_field_gives_the_same_bits_cpu() {
    let scenes = mixed_ensemble()
        .into_iter()
        .map(|s| with_near(s, 1.5))
        .collect();
    resume_between_evaluations_of(EngineChoice::Cpu, GravityHold::Constant, scenes);
}

#[test]
fn resume_with_a_linear_hold_gives_the_same_bits_gpu() {
    if common::gpu_available() {
        resume_between_evaluations_held(EngineChoice::Gpu, GravityHold::Linear);
    }
}

/// Checkpoints carry the budget; runs without one keep the version-1 bytes.
#[test]
fn checkpoints_round_trip_the_budget() {
    use rubblepile::io::checkpoint::{decode, encode};
    let mut eng = cpu(mixed_ensemble());
    eng.advance(30).unwrap();
    let st = eng.state().unwrap();
    assert_eq!(decode(&encode(&st)).unwrap(), st);
    assert_eq!(&encode(&st)[..8], b"RPCKPT02");
    let plain = cpu(vec![
        common::scene_from(&common::small_cloud(50, 700.0, 2)).unwrap()
    ])
    .state()
    .unwrap();
    assert!(plain.gravity_origin.is_empty());
    assert_eq!(&encode(&plain)[..8], b"RPCKPT01");
    let mut linear = cpu(mixed_ensemble_held(GravityHold::Linear));
    linear.advance(60).unwrap();
    let st = linear.state().unwrap();
    assert!(
        st.gravity_budget[0].since_void >= 2,
        "{:?}",
        st.gravity_budget[0]
    );
    assert_eq!(decode(&encode(&st)).unwrap(), st);
    assert_eq!(&encode(&st)[..8], b"RPCKPT03");
}

#[test]
fn the_scene_loop_design_refuses_a_tolerance() {
    let e = Ensemble::new(mixed_ensemble()).unwrap();
    let why = rubblepile::engine::gpu::GpuEngine::scene_loop_refusal(&e).expect("refused");
    assert!(why.contains("gravity.tolerance"), "{why}");
}

/// f32 forces keep the budget as well (their own error, about 1e-6 of |a|, is far inside it).
#[test]
fn gpu_f32_forces_stay_within_the_tolerance() {
    let e = Ensemble::new(vec![p16_aggregate(TOL)]).unwrap();
    let Some(mut g) = common::gpu(e, Precision::F32) else {
        return;
    };
    let (max, _, evals) = shaken_error(&mut g, 0.343461, 300, 20);
    eprintln!("gpu-f32, 46 %: max {max:.3e}, {evals} evaluations in 300 steps");
    assert!(
        max <= TOL,
        "max error {max:e} exceeds the tolerance {TOL:e}"
    );
    assert!(evals < 300);
}
