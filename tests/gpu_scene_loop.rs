//! The scene-loop GPU design (one workgroup per scene looping whole steps in one dispatch) held
//! to the CPU reference bit for bit, gravity alone and with contacts, and refused with a reason
//! where it cannot run.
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

/// The scene-loop engine (f64) and the CPU reference on the same ensemble.
fn scene_loop_and_cpu(e: &Ensemble) -> (GpuEngine, CpuEngine) {
    let g = GpuEngine::with_design(
        e.clone(),
        AdapterPolicy::Any,
        Precision::F64,
        Design::SceneLoop,
    )
    .unwrap();
    (g, CpuEngine::new(e.clone()).unwrap())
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
    let (mut g, mut c) = scene_loop_and_cpu(&e);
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

/// The scene-loop design with contacts equals the dispatch design bit for bit, and the CPU
/// wherever the dispatch design does: a frictional collapse with constant-torque rolling (the
/// first scene). With spring rolling (the second scene) both GPU designs differ from the CPU by
/// one ulp in a torque after 168 steps (found here; the pair tests bound it at 1e-10), so that
/// scene is held to the dispatch design only.
#[test]
fn scene_loop_with_contacts_equals_the_dispatch_design_bit_for_bit() {
    if !gpu_available() {
        return;
    }
    let friction = scene_from(&common::dense_cloud(11, 0.7)).unwrap();
    let spring = scene_from(&common::small_cloud(400, 1600.0, 3)).unwrap();
    let e = Ensemble::new(vec![friction, spring]).unwrap();
    let design = |d| GpuEngine::with_design(e.clone(), AdapterPolicy::Any, Precision::F64, d);
    let mut looped = design(Design::SceneLoop).unwrap();
    let mut dispatched = design(Design::Dispatches).unwrap();
    let mut c = CpuEngine::new(e.clone()).unwrap();
    let first = e.scene_range(0);
    for _ in 0..2 {
        looped.advance(300).unwrap();
        dispatched.advance(300).unwrap();
        c.advance(300).unwrap();
        let (sl, sd, sc) = (
            looped.state().unwrap(),
            dispatched.state().unwrap(),
            c.state().unwrap(),
        );
        let step = sc.step;
        same(&sl.pos, &sd.pos, "positions (designs)", step);
        same(&sl.vel, &sd.vel, "velocities (designs)", step);
        same(&sl.spin, &sd.spin, "spins (designs)", step);
        assert!(
            sl.slots == sd.slots,
            "contact histories (designs) after step {step}"
        );
        assert!(
            sl.dissipated == sd.dissipated,
            "dissipation (designs) after step {step}"
        );
        same(
            &sl.pos[first.clone()],
            &sc.pos[first.clone()],
            "positions (CPU)",
            step,
        );
        same(
            &sl.vel[first.clone()],
            &sc.vel[first.clone()],
            "velocities (CPU)",
            step,
        );
        same(
            &sl.spin[first.clone()],
            &sc.spin[first.clone()],
            "spins (CPU)",
            step,
        );
    }
    // 59 and 14 contacts at the end here: both scenes exercise the contact code and histories.
    let d = c.diagnostics().unwrap();
    assert!(
        d.iter().all(|x| x.contacts >= 10),
        "too few contacts to test contacts: {:?}",
        d.iter().map(|x| x.contacts).collect::<Vec<_>>()
    );
}

#[test]
fn scene_loop_with_gravity_impulses_equals_the_cpu_bit_for_bit() {
    if !gpu_available() {
        return;
    }
    let json = common::dense_cloud(11, 0.7)
        .replace(r#""G": 6.674e-9 }"#, r#""G": 6.674e-9, "interval": 4 }"#);
    assert!(
        json.contains("interval"),
        "the helper's gravity block changed"
    );
    let e = Ensemble::new(vec![scene_from(&json).unwrap()]).unwrap();
    let (mut g, mut c) = scene_loop_and_cpu(&e);
    g.advance(600).unwrap();
    c.advance(600).unwrap();
    let (sg, sc) = (g.state().unwrap(), c.state().unwrap());
    same(&sg.pos, &sc.pos, "positions", 600);
    same(&sg.vel, &sc.vel, "velocities", 600);
    same(&sg.spin, &sc.spin, "spins", 600);
    assert!(sg.slots == sc.slots, "contact histories");
}

#[test]
fn scene_loop_refuses_what_it_cannot_run() {
    let big = Ensemble::new(vec![cloud(1026, 4)]).unwrap();
    let why = GpuEngine::scene_loop_refusal(&big).expect("1026 particles do not fit");
    assert!(why.contains("1026"), "{why}");
    assert!(GpuEngine::scene_loop_refusal(&Ensemble::new(vec![cloud(1000, 5)]).unwrap()).is_none());
}
