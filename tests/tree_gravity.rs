//! `gravity.method = "tree"`: the CPU engine's accelerations against the direct sum's, the same
//! bits run to run, the GPU engine's tree against the CPU's bit for bit (alone, in an ensemble,
//! on hard cases), and clear errors for bad settings. The tree's own accuracy is tested in src/engine/tree/tests.rs.
mod common;

use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineState, Ensemble};

/// A gravity-only cloud of 3000 P16 spheres in a 20 km cube, with the given gravity settings.
fn cloud(gravity: serde_json::Value) -> String {
    serde_json::json!({
        "name": "cloud", "dt": 10.0, "gravity": gravity, "contact": { "enabled": false },
        "species": [ { "name": "small", "count": 1500, "radius": 40.0, "density": 3000.0 },
                     { "name": "large", "count": 1500, "radius": 80.0, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": 20000.0, "seed": 7 }
    })
    .to_string()
}

/// The accelerations at the initial positions (the engine evaluates them when it starts).
fn accelerations(json: &str) -> Vec<glam::DVec3> {
    CpuEngine::new(common::ensemble(json))
        .unwrap()
        .state()
        .unwrap()
        .acc
}

#[test]
fn the_tree_matches_the_direct_sum_within_its_error() {
    let direct = accelerations(&cloud(serde_json::json!({ "method": "direct" })));
    let n = direct.len() as f64;
    let a_rms = (direct.iter().map(|a| a.length_squared()).sum::<f64>() / n).sqrt();
    let rms_error = |theta: f64| {
        let tree = accelerations(&cloud(
            serde_json::json!({ "method": "tree", "theta": theta }),
        ));
        let e2: f64 = tree
            .iter()
            .zip(&direct)
            .map(|(t, d)| (*t - *d).length_squared())
            .sum();
        (e2 / n).sqrt() / a_rms
    };
    let (fine, usual) = (rms_error(0.3), rms_error(0.5));
    assert!(fine < usual, "theta 0.3: {fine:e}, 0.5: {usual:e}");
    assert!(usual < 3.9e-3 && usual > 0.0, "theta 0.5: {usual:e}");
}

#[test]
fn tree_runs_repeat_to_the_bit() {
    let json = cloud(serde_json::json!({ "method": "tree" }));
    let run = || {
        let mut c = CpuEngine::new(common::ensemble(&json)).unwrap();
        c.advance(20).unwrap();
        c.state().unwrap()
    };
    common::assert_same_state(&run(), &run(), "two tree runs");
}

#[test]
fn auto_takes_the_tree_from_the_crossover() {
    let scene = common::scene_from(&cloud(serde_json::json!({ "method": "auto" }))).unwrap();
    assert_eq!(
        matches!(
            scene.gravity_method,
            rubblepile::scene::GravityMethod::Tree(_)
        ),
        scene.particles.len() >= rubblepile::scene::TREE_CROSSOVER
    );
}

/// Two states equal bit for bit, accelerations and gravity budgets included; names the first
/// field and particle that differ.
fn assert_same_bits(cpu: &EngineState, gpu: &EngineState, what: &str) {
    fn first<T: PartialEq + std::fmt::Debug>(what: &str, name: &str, x: &[T], y: &[T]) {
        assert_eq!(x.len(), y.len(), "{what}: {name} lengths");
        if let Some(i) = x.iter().zip(y).position(|(p, q)| p != q) {
            panic!("{what}: {name}[{i}]: CPU {:?}, GPU {:?}", x[i], y[i]);
        }
    }
    assert_eq!(cpu.step, gpu.step, "{what}: step");
    first(what, "acc", &cpu.acc, &gpu.acc);
    first(what, "pos", &cpu.pos, &gpu.pos);
    first(what, "vel", &cpu.vel, &gpu.vel);
    first(what, "spin", &cpu.spin, &gpu.spin);
    first(what, "slots", &cpu.slots, &gpu.slots);
    first(what, "dissipated", &cpu.dissipated, &gpu.dissipated);
    first(what, "overflow", &cpu.overflow, &gpu.overflow);
    first(
        what,
        "gravity_origin",
        &cpu.gravity_origin,
        &gpu.gravity_origin,
    );
    first(
        what,
        "gravity_budget",
        &cpu.gravity_budget,
        &gpu.gravity_budget,
    );
    first(what, "tree_origin", &cpu.tree_origin, &gpu.tree_origin);
}

/// The GPU engine (f64 forces) against the CPU engine, bit for bit: the accelerations the
/// engines start with, and the state after `steps` steps.
fn assert_gpu_matches_cpu(e: Ensemble, steps: u64, what: &str) {
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    assert_same_bits(&cpu.state().unwrap(), &gpu.state().unwrap(), what);
    cpu.advance(steps).unwrap();
    gpu.advance(steps).unwrap();
    assert_same_bits(&cpu.state().unwrap(), &gpu.state().unwrap(), what);
}

#[test]
fn the_gpu_tree_gives_the_cpus_bits() {
    for (gravity, what) in [
        (
            serde_json::json!({ "method": "tree" }),
            "quadrupole, theta 0.5",
        ),
        (
            serde_json::json!({ "method": "tree", "theta": 0.7, "order": "monopole" }),
            "monopole, theta 0.7",
        ),
    ] {
        assert_gpu_matches_cpu(common::ensemble(&cloud(gravity)), 10, what);
    }
}

/// small_cloud with the given gravity settings merged in, and constant-torque rolling (with
/// spring rolling the GPU's torques drift from the CPU's by an ulp within a few hundred steps,
/// whatever the gravity: tests/gpu_scene_loop.rs).
fn pile(n: u32, side: f64, seed: u64, gravity: serde_json::Value) -> rubblepile::scene::Scene {
    let json = common::small_cloud(n, side, seed).replace("\"spring\"", "\"constant_torque\"");
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    for (key, value) in gravity.as_object().unwrap() {
        v["gravity"][key] = value.clone();
    }
    common::scene_from(&v.to_string()).unwrap()
}

/// An ensemble of two contact-rich tree scenes of different sizes (one holding its gravity
/// within a tolerance, so trees are built only at some steps) beside a direct-sum scene: each
/// scene has its own tree, and the GPU gives the CPU's bits.
#[test]
fn a_gpu_tree_ensemble_gives_the_cpus_bits() {
    let scenes = vec![
        pile(
            600,
            1400.0,
            1,
            serde_json::json!({ "method": "tree", "tolerance": 1e-3 }),
        ),
        pile(300, 1100.0, 2, serde_json::json!({ "method": "tree" })),
        pile(200, 1000.0, 3, serde_json::json!({ "method": "direct" })),
    ];
    assert_gpu_matches_cpu(Ensemble::new(scenes).unwrap(), 200, "ensemble");
}

/// A tree held within a tolerance keeps its cells and refits them, building them again at every
/// REBUILD_EVERY-th evaluation: over more evaluations than that the GPU gives the CPU's bits,
/// and a state taken between two builds (its cells built before its last evaluation, some
/// particles since moved across cell boundaries) resumes, through a checkpoint, on either engine
/// to the bits of the run that went on.
#[test]
fn kept_tree_cells_refit_rebuild_and_resume_as_the_cpu_does() {
    use rubblepile::engine::tree::REBUILD_EVERY;
    use rubblepile::io::checkpoint;
    let kept = serde_json::json!({ "method": "tree", "tolerance": 1e-3, "max_interval": 3 });
    let e = Ensemble::new(vec![pile(600, 1400.0, 1, kept)]).unwrap();
    assert!(e.scenes[0].keeps_tree_cells());
    // Some metres per 10 steps, so that cells built at the start and at step 10 differ.
    let stir: Vec<glam::DVec3> = (0..e.len())
        .map(|i| {
            let t = i as f64;
            5.0 * glam::DVec3::new(t.sin(), (1.3 * t).cos(), (2.1 * t).sin())
        })
        .collect();
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.set_velocities(&stir).unwrap();
    cpu.advance(10).unwrap();
    let mid = checkpoint::decode(&checkpoint::encode(&cpu.state().unwrap())).unwrap();
    assert!(mid.gravity_budget[0].evaluations < REBUILD_EVERY);
    assert_ne!(
        mid.tree_origin, mid.gravity_origin,
        "cells built before the last evaluation"
    );
    cpu.advance(20).unwrap();
    let end = cpu.state().unwrap();
    assert!(
        end.gravity_budget[0].evaluations > REBUILD_EVERY + 1,
        "a build and refits after it"
    );
    assert_ne!(
        end.tree_origin, mid.tree_origin,
        "the cells were built again"
    );
    // A checkpoint of an earlier version has no tree_origin: its cells were built at its last
    // evaluation, which is where a state just after a build has them.
    let loaded = CpuEngine::new(e.clone()).unwrap().state().unwrap();
    assert_eq!(loaded.tree_origin, loaded.gravity_origin);
    let earlier = EngineState {
        tree_origin: Vec::new(),
        ..loaded.clone()
    };
    assert_eq!(earlier.upgraded(&e), loaded);
    let mut resumed = CpuEngine::new(e.clone()).unwrap();
    resumed.set_state(&mid).unwrap();
    resumed.advance(20).unwrap();
    assert_same_bits(&end, &resumed.state().unwrap(), "CPU, resumed");
    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    gpu.set_velocities(&stir).unwrap();
    gpu.advance(30).unwrap();
    assert_same_bits(&end, &gpu.state().unwrap(), "GPU");
    gpu.set_state(&mid).unwrap();
    gpu.advance(20).unwrap();
    assert_same_bits(&end, &gpu.state().unwrap(), "GPU, resumed");
}

/// Hard cases for the GPU's build: a knot of particles closer than the keys resolve (one leaf
/// beyond LEAF_SIZE at the last level), a lone far particle (a deep chain of one-child cells),
/// and the same scene expanded a hundredfold mid-run.
#[test]
fn the_gpu_tree_handles_coincident_keys_a_far_particle_and_expansion() {
    let mut s = common::scene_from(&cloud(serde_json::json!({ "method": "tree" }))).unwrap();
    let knot = s.particles.pos[10];
    for i in 11..31 {
        s.particles.pos[i] = knot + glam::DVec3::splat(1e-5 * (i - 10) as f64);
    }
    s.particles.pos[0] = glam::DVec3::new(3e6, -2e6, 1e6);
    let e = Ensemble::new(vec![s]).unwrap();
    assert_gpu_matches_cpu(e.clone(), 4, "knot and far particle");
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    cpu.advance(2).unwrap();
    let mut st = cpu.state().unwrap();
    for p in &mut st.pos {
        *p *= 100.0;
    }
    cpu.set_state(&st).unwrap();
    gpu.set_state(&st).unwrap();
    cpu.advance(2).unwrap();
    gpu.advance(2).unwrap();
    assert_same_bits(&cpu.state().unwrap(), &gpu.state().unwrap(), "expanded");
}

#[test]
fn the_scene_loop_design_refuses_a_tree_scene_by_name() {
    let scene = pile(300, 1100.0, 2, serde_json::json!({ "method": "tree" }));
    let e = Ensemble::new(vec![scene]).unwrap();
    let why = rubblepile::engine::gpu::GpuEngine::scene_loop_refusal(&e).expect("refused");
    assert!(
        why.contains("gravity.method") && why.contains("--engine gpu"),
        "{why}"
    );
}

#[test]
fn bad_tree_settings_name_their_field() {
    for (gravity, field) in [
        (
            serde_json::json!({ "method": "tree", "theta": 1.2 }),
            "gravity.theta",
        ),
        (
            serde_json::json!({ "method": "tree", "theta": 0.0 }),
            "gravity.theta",
        ),
        (
            serde_json::json!({ "method": "tree", "order": "octupole" }),
            "gravity.order",
        ),
        (
            serde_json::json!({ "method": "tree", "split": 4 }),
            "gravity.split",
        ),
        (serde_json::json!({ "method": "fmm" }), "gravity.method"),
    ] {
        let err = common::scene_from(&cloud(gravity.clone())).unwrap_err();
        assert!(err.contains(field), "{gravity}: {err}");
    }
}

/// The shipped P16 aggregate (the quick scene's particles) with tree gravity and `gravity`'s
/// extra settings.
fn p16_tree_aggregate(gravity: serde_json::Value) -> rubblepile::scene::Scene {
    let path = std::path::Path::new("configs/quick/shake.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for (key, value) in gravity.as_object().unwrap() {
        v["gravity"][key] = value.clone();
    }
    v["gravity"]["method"] = "tree".into();
    let cfg = rubblepile::config::parse_scene(&v.to_string(), "shake.json").unwrap();
    rubblepile::scene::resolve(&cfg, path.parent().unwrap(), "shake.json").unwrap()
}

fn theta(s: &rubblepile::scene::Scene) -> f64 {
    match s.gravity_method {
        rubblepile::scene::GravityMethod::Tree(t) => t.theta,
        rubblepile::scene::GravityMethod::Direct => panic!("{}: not a tree scene", s.name),
    }
}

/// With a tolerance and no theta the tolerance chooses the opening angle: the measured error of
/// the chosen tree fits the tree's share, a looser tolerance takes a coarser tree, and the
/// measurement is the scene's true error (every particle of a 3000-particle cloud is sampled,
/// so it equals the error of the engine's own accelerations against the exact sum).
#[test]
fn a_tolerance_chooses_theta_from_the_measured_error() {
    use rubblepile::scene::{SAMPLE_MARGIN, TREE_SHARE};
    let scene = |tol: f64| {
        common::scene_from(&cloud(
            serde_json::json!({ "method": "tree", "tolerance": tol }),
        ))
        .unwrap()
    };
    let (fine, coarse) = (scene(1e-3), scene(1e-2));
    assert!(
        theta(&fine) < theta(&coarse),
        "{} vs {}",
        theta(&fine),
        theta(&coarse)
    );
    for (s, tol) in [(&fine, 1e-3), (&coarse, 1e-2)] {
        let a = s.tree_accuracy.expect("measured at load");
        assert!(a.theta_chosen && a.sampled == s.particles.len());
        assert!(a.max_error > 0.0 && a.max_error <= TREE_SHARE * tol / SAMPLE_MARGIN);
        // The tree takes what it measured, with the sample's margin; held gravity the rest.
        assert_eq!(s.held_tolerance(), Some(tol - SAMPLE_MARGIN * a.max_error));
        assert!(s.held_tolerance().unwrap() >= tol * (1.0 - TREE_SHARE));
    }
    // The measured error is the engine's: its tree accelerations against the exact sum.
    let direct = accelerations(&cloud(serde_json::json!({ "method": "direct" })));
    let tree = CpuEngine::new(Ensemble::new(vec![fine.clone()]).unwrap())
        .unwrap()
        .state()
        .unwrap()
        .acc;
    let n = direct.len() as f64;
    let a_rms = (direct.iter().map(|a| a.length_squared()).sum::<f64>() / n).sqrt();
    let worst = tree
        .iter()
        .zip(&direct)
        .map(|(t, d)| (*t - *d).length() / a_rms)
        .fold(0.0, f64::max);
    let measured = fine.tree_accuracy.unwrap().max_error;
    assert!(
        (worst - measured).abs() <= 1e-6 * worst,
        "engine {worst:e}, measured at load {measured:e}"
    );
    // Without a tolerance nothing is measured and theta keeps its default.
    let plain = common::scene_from(&cloud(serde_json::json!({ "method": "tree" }))).unwrap();
    assert_eq!(theta(&plain), rubblepile::scene::DEFAULT_THETA);
    assert!(plain.tree_accuracy.is_none());
}

#[test]
fn a_theta_too_coarse_for_the_tolerance_is_refused_with_the_fix() {
    let err = common::scene_from(&cloud(
        serde_json::json!({ "method": "tree", "theta": 0.7, "tolerance": 1e-3 }),
    ))
    .unwrap_err();
    assert!(
        err.contains("gravity.theta") && err.contains("remove \"theta\""),
        "{err}"
    );
    let err = common::scene_from(&cloud(
        serde_json::json!({ "method": "tree", "tolerance": 1e-9 }),
    ))
    .unwrap_err();
    assert!(
        err.contains("gravity.tolerance") && err.contains("\"direct\""),
        "{err}"
    );
    // A stated theta that fits is kept, and its error measured.
    let s = common::scene_from(&cloud(
        serde_json::json!({ "method": "tree", "theta": 0.2, "tolerance": 1e-2 }),
    ))
    .unwrap();
    assert_eq!(theta(&s), 0.2);
    assert!(!s.tree_accuracy.unwrap().theta_chosen);
}

/// The whole error a user states: the P16 aggregate shaken at 46 % of its escape speed with a
/// tree and a tolerance; what the engine applies (the tree's field where the last evaluation
/// saw the particles) against the exact sum at the current positions stays inside the
/// tolerance, the tree's own error included.
#[test]
fn a_shaken_tree_pile_stays_within_the_whole_tolerance() {
    const TOL: f64 = 1e-3;
    let s = p16_tree_aggregate(serde_json::json!({ "tolerance": TOL }));
    let e = Ensemble::new(vec![s.clone()]).unwrap();
    let mut eng = CpuEngine::new(e.clone()).unwrap();
    let shake = rubblepile::driver::Shake {
        cycle: 0,
        v_max: 0.343461,
        seed: 3,
    };
    eng.set_velocities(&rubblepile::driver::shake_velocities(&s.particles, &shake))
        .unwrap();
    let mut worst = 0.0f64;
    for _ in 0..60 {
        eng.advance(20).unwrap();
        let st = eng.state().unwrap();
        worst = worst.max(rubblepile::engine::cpu::gravity::realised_error(&e, &st, 0).0);
    }
    let evaluations = eng.gravity_evaluations().unwrap()[0].unwrap();
    eprintln!(
        "theta {} chosen, tree's error {:.2e}; realised {worst:.3e}, {evaluations} evaluations in 1200 steps",
        theta(&s),
        s.tree_accuracy.unwrap().max_error
    );
    assert!(
        worst <= TOL,
        "realised error {worst:e} over the tolerance {TOL:e}"
    );
    assert!(
        worst > s.tree_accuracy.unwrap().max_error * 0.5,
        "the tree's error is counted"
    );
    assert!(evaluations < 1200, "the budget saved no evaluation");
}

/// The tree's error is measured again at every sample, not only at load: a packed ball of
/// 2000 spheres (theta chosen for it) flung apart tenfold by a Hubble flow is another state,
/// where the softened close pairs no longer smooth the field. The series' first row is the
/// load's measurement, the last row is the measurement of the final snapshot's state, the error
/// grew, and the run says so when it leaves the tree's share.
#[test]
fn the_trees_error_is_measured_again_as_the_scene_expands() {
    const TOL: f64 = 1e-2;
    let dir = common::scratch("tree", "expanding");
    let ball = |particles: serde_json::Value, gravity: serde_json::Value| {
        serde_json::json!({
            "name": "ball", "dt": 10.0, "gravity": gravity, "contact": { "enabled": false },
            "species": [ { "name": "small", "count": 1000, "radius": 40.0, "density": 3000.0 },
                         { "name": "large", "count": 1000, "radius": 80.0, "density": 3000.0 } ],
            "particles": particles,
            "protocol": [ { "settle": { "steps": 100 } } ],
            "output": { "sample_every": 25, "snapshot_every": 100, "checkpoint_every": 100 }
        })
    };
    let packed = common::scene_from(
        &ball(
            serde_json::json!({ "generator": "random_ball", "radius": 1350.0, "seed": 5 }),
            serde_json::json!({ "method": "direct" }),
        )
        .to_string(),
    )
    .unwrap();
    // Outward at 9 ball radii per 1000 s: the ball ends ten times its size (gravity's pull,
    // under 1 m/s of escape speed, hardly slows it).
    let mut p = packed.particles.clone();
    for i in 0..p.len() {
        p.vel[i] = p.pos[i] * (9.0 / 1000.0);
    }
    std::fs::write(
        dir.join("ball.csv"),
        rubblepile::io::snapshot::to_csv(&packed.species, &p),
    )
    .unwrap();
    let tree = serde_json::json!({ "method": "tree", "tolerance": TOL });
    let scene_json = ball(serde_json::json!({ "file": "ball.csv" }), tree).to_string();
    std::fs::write(dir.join("ball.json"), &scene_json).unwrap();
    let loaded = rubblepile::scene::resolve(
        &rubblepile::config::parse_scene(&scene_json, "ball.json").unwrap(),
        &dir,
        "ball.json",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(["run", "--engine", "cpu", "--quiet", "--out"])
        .arg(dir.join("run"))
        .arg(dir.join("ball.json"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let series = std::fs::read_to_string(dir.join("run/series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "tree_error").unwrap();
    let errors: Vec<f64> = series
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(errors.len(), 5, "{series}");
    let at_load = loaded.tree_accuracy.unwrap().max_error;
    assert_eq!(errors[0], at_load, "step 0 is the load's state");
    let last = *errors.last().unwrap();
    assert!(last > 2.0 * at_load, "load {at_load:e}, expanded {last:e}");
    // The last row measures the final state: the tree's accelerations there against the sum's.
    let end = |gravity: serde_json::Value| {
        let mut v = ball(
            serde_json::json!({ "file": "run/snapshots/ball-0000000100.csv" }),
            gravity,
        );
        v["contact"] = serde_json::json!({ "enabled": false });
        let s = rubblepile::scene::resolve(
            &rubblepile::config::parse_scene(&v.to_string(), "end.json").unwrap(),
            &dir,
            "end.json",
        )
        .unwrap();
        CpuEngine::new(Ensemble::new(vec![s]).unwrap())
            .unwrap()
            .state()
            .unwrap()
            .acc
    };
    let exact = end(serde_json::json!({ "method": "direct" }));
    let walked = end(serde_json::json!({ "method": "tree", "theta": theta(&loaded) }));
    let rms = (exact.iter().map(|a| a.length_squared()).sum::<f64>() / exact.len() as f64).sqrt();
    let worst = walked
        .iter()
        .zip(&exact)
        .map(|(t, x)| (*t - *x).length() / rms)
        .fold(0.0, f64::max);
    assert!(
        (worst - last).abs() <= 1e-9 * worst,
        "final state {worst:e}, series {last:e}"
    );
    let warned = stderr.contains("the tree's force error is");
    assert_eq!(warned, last > loaded.tree_tolerance().unwrap(), "{stderr}");
    eprintln!(
        "theta {}: tree error at load {at_load:.2e}, at the samples {errors:?}",
        theta(&loaded)
    );
}
