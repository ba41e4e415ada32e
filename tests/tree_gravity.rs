//! `gravity.method = "tree"` in the CPU engine: its accelerations against the direct sum's,
//! the same bits run to run, a clear refusal on the GPU engine, and clear errors for bad
//! settings. The tree's own accuracy is tested in src/engine/tree/tests.rs.
mod common;

use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::{Engine, EngineChoice, Ensemble};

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

#[test]
fn the_gpu_engine_refuses_a_tree_scene_by_name() {
    let e: Ensemble = common::ensemble(&cloud(serde_json::json!({ "method": "tree" })));
    let err = rubblepile::engine::create_quiet(EngineChoice::Gpu, e)
        .err()
        .expect("the GPU engine has no tree");
    let text = err.to_string();
    assert!(
        text.contains("gravity.method") && text.contains("--engine cpu"),
        "{text}"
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
