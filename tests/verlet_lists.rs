//! Verlet lists (`contact.skin`): contacts searched among candidates listed within contact
//! distance + skin, rebuilt when a particle has moved half a skin. Exact by construction, so the
//! tests hold every run with lists to the same run searching the grid every step, bit for bit,
//! and check that the lists really were reused (else the comparison tests nothing).
mod common;

use common::{gpu, scene_from};
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineError, Ensemble};
use rubblepile::scene::Scene;

/// A violent frictional collapse (spring rolling, G x 100): contacts form and break all the time.
fn collapse() -> Scene {
    scene_from(&common::small_cloud(400, 1300.0, 3)).unwrap()
}

fn with_skin(mut s: Scene, skin: f64) -> Ensemble {
    s.skin = skin;
    Ensemble::new(vec![s]).unwrap()
}

const STEPS: u64 = 1200;

#[test]
fn cpu_lists_change_no_bit_and_are_reused() {
    let s = collapse();
    let mut grid = CpuEngine::new(with_skin(s.clone(), 0.0)).unwrap();
    grid.advance(STEPS).unwrap();
    let reference = grid.state().unwrap();
    assert_eq!(grid.list_rebuilds(), Some(0), "skin 0 must search the grid");
    let contacts = reference
        .slots
        .iter()
        .filter(|s| s.partner != rubblepile::engine::NO_PARTNER)
        .count();
    assert!(
        contacts > 200,
        "only {contacts} contacts: the collapse tests little"
    );
    // The default skin (a tenth of the small radius) and the largest allowed (the small radius).
    for skin in [4.0, 40.0] {
        let mut lists = CpuEngine::new(with_skin(s.clone(), skin)).unwrap();
        lists.advance(STEPS).unwrap();
        common::assert_same_state(
            &lists.state().unwrap(),
            &reference,
            &format!("skin {skin} m"),
        );
        let rebuilds = lists.list_rebuilds().unwrap();
        assert!(
            (2..STEPS / 4).contains(&rebuilds),
            "skin {skin} m: {rebuilds} rebuilds in {STEPS} steps"
        );
    }
}

#[test]
fn gpu_lists_equal_the_gpu_grid_search_bit_for_bit() {
    // Against the GPU searching the grid every step: spring rolling on this driver is one ulp
    // off the CPU in places (docs/VALIDATION.md), which is not what is tested here;
    // tests/gpu_equivalence.rs holds the GPU with lists to the CPU with lists.
    let s = collapse();
    let Some(mut lists) = gpu(with_skin(s.clone(), 4.0), Precision::F64) else {
        return;
    };
    let mut grid = gpu(with_skin(s, 0.0), Precision::F64).unwrap();
    assert_eq!(grid.list_rebuilds(), None, "skin 0 must search the grid");
    lists.advance(STEPS).unwrap();
    grid.advance(STEPS).unwrap();
    common::assert_same_state(
        &lists.state().unwrap(),
        &grid.state().unwrap(),
        "GPU lists vs grid",
    );
    let rebuilds = lists.list_rebuilds().unwrap();
    assert!(
        (2..STEPS / 4).contains(&rebuilds),
        "GPU: {rebuilds} rebuilds in {STEPS} steps"
    );
}

#[test]
fn gpu_lists_resume_from_a_state_bit_for_bit() {
    // A restored state carries no lists: the engine must rebuild them before its first search.
    let e = with_skin(collapse(), 4.0);
    let Some(mut straight) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    straight.advance(STEPS).unwrap();
    let mut first = gpu(e.clone(), Precision::F64).unwrap();
    first.advance(STEPS / 2).unwrap();
    let half = first.state().unwrap();
    let mut resumed = gpu(e, Precision::F64).unwrap();
    resumed.set_state(&half).unwrap();
    resumed.advance(STEPS / 2).unwrap();
    common::assert_same_state(
        &resumed.state().unwrap(),
        &straight.state().unwrap(),
        "resumed",
    );
}

/// One large sphere (radius 10) in a shell of small ones (radius 1) within 12 of its centre:
/// some 180 candidates within contact distance + a skin of 1, more than a list holds.
fn crowded() -> String {
    let mut list = vec![r#"{ "species": "large", "pos": [0.0, 0.0, 0.0] }"#.to_string()];
    let a = 2.05;
    for x in -6..=6 {
        for y in -6..=6 {
            for z in -6..=6 {
                let p = [x as f64 * a, y as f64 * a, z as f64 * a];
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                if r > 11.05 && r < 12.0 {
                    list.push(format!(
                        r#"{{ "species": "small", "pos": [{}, {}, {}] }}"#,
                        p[0], p[1], p[2]
                    ));
                }
            }
        }
    }
    format!(
        r#"{{ "name": "crowded", "dt": 0.001, "gravity": {{ "enabled": false }},
  "contact": {{ "k_n": 1e4, "skin": 1.0 }},
  "species": [ {{ "name": "small", "radius": 1.0, "density": 1000.0 }},
               {{ "name": "large", "radius": 10.0, "density": 1000.0 }} ],
  "particles": {{ "list": [ {} ] }} }}"#,
        list.join(", ")
    )
}

fn assert_list_overflow(r: Result<(), EngineError>, engine: &str) {
    match r {
        Err(e @ EngineError::ListOverflow { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("contact.skin"), "{engine}: {msg}");
            let EngineError::ListOverflow {
                particle,
                candidates,
                ..
            } = e
            else {
                unreachable!()
            };
            assert_eq!(particle, 0, "{engine}: the large sphere overflows");
            assert!(candidates > 64, "{engine}: {candidates} candidates");
        }
        other => panic!("{engine}: expected a list overflow, got {other:?}"),
    }
}

#[test]
fn too_many_candidates_is_an_error_naming_contact_skin() {
    let s = scene_from(&crowded()).unwrap();
    assert!(s.particles.len() > 100, "{} particles", s.particles.len());
    let e = Ensemble::new(vec![s]).unwrap();
    assert_list_overflow(CpuEngine::new(e.clone()).map(|_| ()), "cpu");
    if common::gpu_available() {
        let r =
            rubblepile::engine::gpu::GpuEngine::new(e, rubblepile::engine::gpu::AdapterPolicy::Any)
                .map(|_| ());
        assert_list_overflow(r, "gpu");
    }
}
