//! The scene-loop GPU design (one workgroup per scene looping whole steps in one dispatch) held
//! to the CPU reference bit for bit, and refused with a reason where it cannot run.
mod common;

use common::{gpu_available, scene_from};
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::{AdapterPolicy, Design, GpuEngine, Precision};
use rubblepile::engine::{Engine, Ensemble};

/// A gravity-only cloud of `n` particles (half 40 m, half 80 m), compact enough to fall inward.
fn cloud(n: u32, seed: u64) -> rubblepile::scene::Scene {
    scene_from(&format!(
        r#"{{ "name": "cloud{seed}", "dt": 5.0, "contact": {{ "enabled": false }},
          "species": [ {{ "name": "small", "count": {h}, "radius": 40.0, "density": 3000.0 }},
                       {{ "name": "large", "count": {h}, "radius": 80.0, "density": 3000.0 }} ],
          "particles": {{ "generator": "random_cube", "side": 6000.0, "seed": {seed} }} }}"#,
        h = n / 2
    ))
    .unwrap()
}

/// Equal to the bit, or a message naming the first particle that differs and by how much.
fn same(a: &[glam::DVec3], b: &[glam::DVec3], what: &str, step: u64) {
    if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
        let worst = (0..a.len())
            .map(|j| a[j].distance(b[j]))
            .fold(0.0, f64::max);
        panic!(
            "{what} after step {step}: particle {i} differs ({} vs {}); largest difference {worst:e}",
            a[i], b[i]
        );
    }
}

#[test]
fn scene_loop_equals_the_cpu_bit_for_bit() {
    if !gpu_available() {
        return;
    }
    // Scenes of different sizes, one filling the workgroup, one smaller than a position tile.
    let e = Ensemble::new(vec![cloud(1000, 1), cloud(200, 2), cloud(1024, 3)]).unwrap();
    let mut g = GpuEngine::with_design(
        e.clone(),
        AdapterPolicy::Any,
        Precision::F64,
        Design::SceneLoop,
    )
    .unwrap();
    let mut c = CpuEngine::new(e).unwrap();
    // 300 steps: two submits (256 + 44) of many dispatches; then an odd remainder.
    for steps in [300, 7] {
        g.advance(steps).unwrap();
        c.advance(steps).unwrap();
        let (sg, sc) = (g.state().unwrap(), c.state().unwrap());
        same(&sg.pos, &sc.pos, "positions", sc.step);
        same(&sg.vel, &sc.vel, "velocities", sc.step);
        same(&sg.acc, &sc.acc, "accelerations", sc.step);
    }
    let moved = c.state().unwrap().pos[0].distance(cloud(1000, 1).particles.pos[0]);
    assert!(
        moved > 1.0,
        "the cloud barely moved ({moved} m): the test would test nothing"
    );
}

#[test]
fn scene_loop_refuses_what_it_cannot_run() {
    let contacts = scene_from(&common::dense_cloud(1, 0.0)).unwrap();
    let why = GpuEngine::scene_loop_refusal(&Ensemble::new(vec![contacts]).unwrap());
    assert!(why.is_some_and(|w| w.contains("contacts")));
    let big = Ensemble::new(vec![cloud(1026, 4)]).unwrap();
    let why = GpuEngine::scene_loop_refusal(&big).expect("1026 particles do not fit");
    assert!(why.contains("1026"), "{why}");
    assert!(GpuEngine::scene_loop_refusal(&Ensemble::new(vec![cloud(1000, 5)]).unwrap()).is_none());
}
