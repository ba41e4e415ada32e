//! Split gravity sums (`gravity.split`): each body's sum over its scene runs in S contiguous
//! chunks, added in chunk order - S GPU threads per body, and the same order on the CPU, so the
//! engines stay bit-identical. Against the one-pass sum it differs by round-off only.
mod common;

use common::{gpu, scene_from};
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::{GpuEngine, Precision};
use rubblepile::engine::{Engine, Ensemble};
use rubblepile::scene::Scene;

/// A gravity-only cloud of `n` particles (half 40 m, half 80 m) that falls inward.
fn cloud(n: u32, seed: u64, split: u32) -> Scene {
    scene_from(&format!(
        r#"{{ "name": "cloud{seed}", "dt": 5.0, "gravity": {{ "split": {split} }},
          "contact": {{ "enabled": false }},
          "species": [ {{ "name": "small", "count": {h}, "radius": 40.0, "density": 3000.0 }},
                       {{ "name": "large", "count": {h}, "radius": 80.0, "density": 3000.0 }} ],
          "particles": {{ "generator": "random_cube", "side": 6000.0, "seed": {seed} }} }}"#,
        h = n / 2
    ))
    .unwrap()
}

/// Scenes of different sizes, one smaller than the split (empty chunks).
fn ensemble(split: u32) -> Ensemble {
    Ensemble::new(vec![
        cloud(1000, 1, split),
        cloud(200, 2, split),
        cloud(10, 3, split),
    ])
    .unwrap()
}

#[test]
fn split_sums_differ_from_one_pass_by_round_off_only() {
    let one = CpuEngine::new(ensemble(1)).unwrap().state().unwrap();
    let split = CpuEngine::new(ensemble(16)).unwrap().state().unwrap();
    let mut differ = 0;
    for (a, b) in one.acc.iter().zip(&split.acc) {
        let rel = (*a - *b).length() / a.length();
        assert!(
            rel < 1e-13,
            "split changed an acceleration by {rel:e} of itself"
        );
        differ += (a != b) as usize;
    }
    assert!(
        differ > 100,
        "only {differ} accelerations changed: the split did nothing"
    );
}

#[test]
fn gpu_split_gravity_equals_the_cpu_bit_for_bit() {
    let e = ensemble(16);
    let Some(mut g) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = CpuEngine::new(e).unwrap();
    for steps in [0, 60] {
        g.advance(steps).unwrap();
        c.advance(steps).unwrap();
        let (sg, sc) = (g.state().unwrap(), c.state().unwrap());
        assert_eq!(sg.acc, sc.acc, "accelerations after {} steps", sc.step);
        assert_eq!(sg.pos, sc.pos, "positions after {} steps", sc.step);
        assert_eq!(sg.vel, sc.vel, "velocities after {} steps", sc.step);
    }
}

#[test]
fn gpu_split_gravity_with_contacts_and_impulses_equals_the_cpu() {
    let json = common::dense_cloud(11, 0.7).replace(
        r#""G": 6.674e-9 }"#,
        r#""G": 6.674e-9, "interval": 4, "split": 8 }"#,
    );
    assert!(json.contains("split"), "the helper's gravity block changed");
    let e = Ensemble::new(vec![scene_from(&json).unwrap()]).unwrap();
    let Some(mut g) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = CpuEngine::new(e).unwrap();
    g.advance(400).unwrap();
    c.advance(400).unwrap();
    let (sg, sc) = (g.state().unwrap(), c.state().unwrap());
    assert_eq!(sg.pos, sc.pos, "positions");
    assert_eq!(sg.vel, sc.vel, "velocities");
    assert!(sg.slots == sc.slots, "contact histories");
}

#[test]
fn gpu_f32_split_gravity_is_within_f32_error() {
    let e = ensemble(16);
    let Some(g) = gpu(e.clone(), Precision::F32) else {
        return;
    };
    let mut g = g;
    let (sg, sc) = (
        g.state().unwrap(),
        CpuEngine::new(e).unwrap().state().unwrap(),
    );
    let worst = sg
        .acc
        .iter()
        .zip(&sc.acc)
        .map(|(a, b)| (*a - *b).length() / b.length())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "f32 split gravity off by {worst:e}");
}

#[test]
fn the_scene_loop_design_refuses_a_split() {
    let why = GpuEngine::scene_loop_refusal(&ensemble(4)).expect("refused");
    assert!(why.contains("gravity.split"), "{why}");
    let mixed = Ensemble::new(vec![cloud(100, 1, 1), cloud(100, 2, 4)]);
    assert!(
        mixed.unwrap_err().to_string().contains("gravity.split"),
        "an ensemble shares one split"
    );
}
