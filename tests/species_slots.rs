//! Contact-history slots per species (`species[i].max_contacts`): a large sphere crowned by 150
//! small ones holds every contact in its own slots while the small ones keep the default 24, on
//! both engines to the bit; too few slots stop the run naming the species and the field; the
//! scene-loop design, which gives every particle the same slots, refuses them by name.
mod common;

use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineChoice, Ensemble, NO_PARTNER};
use serde_json::json;

const CROWN: usize = 150;

/// One 100 m sphere and `CROWN` spheres of 10 m on a Fibonacci lattice 0.2 m outside its
/// surface (some 30 m apart, so they do not touch each other), each moving in at 1 m/s with a
/// sideways part, so all of them touch the large one from step 20 on for about 15 steps.
fn crown(large_slots: Option<u32>) -> Ensemble {
    let (big, small) = (100.0, 10.0);
    let shell = big + small + 0.2;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut list = vec![json!({ "species": "large", "pos": [0.0, 0.0, 0.0] })];
    for k in 0..CROWN {
        let z = 1.0 - (2 * k + 1) as f64 / CROWN as f64;
        let rho = (1.0 - z * z).sqrt();
        let phi = golden * k as f64;
        let u = glam::DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
        let side = u.cross(glam::DVec3::Z).normalize_or_zero() * 0.3;
        list.push(json!({ "species": "small", "pos": (u * shell).to_array(),
                          "vel": (side - u).to_array() }));
    }
    let mut large = json!({ "name": "large", "radius": big, "density": 3000.0 });
    if let Some(n) = large_slots {
        large["max_contacts"] = n.into();
    }
    let scene = json!({
        "name": "crown", "dt": 0.01, "gravity": { "G": 6.674e-8 },
        "contact": { "k_n": 4.856e9, "eps_n": 0.2, "mu_s": 0.5, "mu_r": 0.1, "skin": 1.0,
                     "rolling_model": "constant_torque" },
        "species": [ large, { "name": "small", "radius": small, "density": 3000.0 } ],
        "particles": { "list": list }
    });
    common::ensemble(&scene.to_string())
}

fn partners_of_the_large(e: &Ensemble, eng: &mut dyn Engine) -> usize {
    let st = eng.state().unwrap();
    st.slots[e.slots_of(0)]
        .iter()
        .filter(|s| s.partner != NO_PARTNER)
        .count()
}

#[test]
fn a_crowned_sphere_holds_its_contacts_in_its_own_slots_on_both_engines() {
    let e = crown(Some(160));
    assert_eq!(e.slot_count(0), 160);
    assert_eq!(e.slot_count(1), 24, "the small ones keep the default");
    assert_eq!(e.total_slots(), 160 + 24 * CROWN);
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(26).unwrap();
    assert_eq!(
        partners_of_the_large(&e, &mut cpu),
        CROWN,
        "every small one touches"
    );
    let Some(mut gpu) = common::gpu(e.clone(), Precision::F64) else {
        return;
    };
    gpu.advance(26).unwrap();
    common::assert_same_state(&cpu.state().unwrap(), &gpu.state().unwrap(), "in contact");
    // Through the contacts' end: the slots empty again, the same bits.
    cpu.advance(34).unwrap();
    gpu.advance(34).unwrap();
    let (c, g) = (cpu.state().unwrap(), gpu.state().unwrap());
    common::assert_same_state(&c, &g, "after the bounce");
    assert_eq!(c.acc, g.acc, "accelerations");
}

#[test]
fn too_few_slots_name_the_species_and_its_field() {
    // 100 slots: the list (3 a slot, and 16) holds the 150 candidates, the slots not.
    let e = crown(Some(100));
    let mut engines: Vec<Box<dyn Engine>> = vec![Box::new(CpuEngine::new(e.clone()).unwrap())];
    if let Some(g) = common::gpu(e.clone(), Precision::F64) {
        engines.push(Box::new(g));
    }
    for eng in &mut engines {
        let err = eng.advance(26).unwrap_err().to_string();
        assert!(
            err.contains("species \"large\"")
                && err.contains("has 150 contacts but only 100 history slots")
                && err.contains("\"max_contacts\""),
            "{err}"
        );
    }
    // The default 24: the large sphere's list (88) overflows first, at the start.
    let e = crown(None);
    let cpu = CpuEngine::new(e.clone())
        .err()
        .expect("refused")
        .to_string();
    let mut errors = vec![cpu];
    if common::gpu_available() {
        let gpu = rubblepile::engine::gpu::GpuEngine::with_precision(
            e,
            rubblepile::engine::gpu::AdapterPolicy::Any,
            Precision::F64,
        );
        errors.push(gpu.err().expect("refused").to_string());
    }
    for err in errors {
        assert!(
            err.contains("species \"large\"")
                && err.contains("150 contact candidates")
                && err.contains("its list holds 88")
                && err.contains("\"max_contacts\""),
            "{err}"
        );
    }
}

#[test]
fn the_scene_loop_design_refuses_slots_per_species() {
    if !common::engine_available(EngineChoice::GpuSceneLoop) {
        return;
    }
    let err = rubblepile::engine::create_quiet(EngineChoice::GpuSceneLoop, crown(Some(160)))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("max_contacts") && err.contains("--engine gpu"),
        "{err}"
    );
}

/// A scene without contacts keeps no contact histories: its particles get no slots on either
/// engine (the GPU's slot buffers shrink to one slot, so a gravity-only 10^5 cloud fits a
/// software adapter's buffer limit), and the GPU steps it to the CPU's state bit for bit.
#[test]
fn a_scene_without_contacts_keeps_no_slots() {
    let json = json!({
        "name": "cloud", "dt": 10.0, "gravity": { "G": 6.674e-11 }, "contact": { "enabled": false },
        "species": [ { "name": "small", "count": 300, "radius": 40.0, "density": 3000.0 },
                     { "name": "large", "count": 300, "radius": 80.0, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": 20000.0, "seed": 7 }
    })
    .to_string();
    let scene = common::scene_from(&json).unwrap();
    assert_eq!(scene.total_slots(), 0);
    let e = Ensemble::new(vec![scene]).unwrap();
    assert_eq!(e.total_slots(), 0);
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(20).unwrap();
    let st = cpu.state().unwrap();
    assert!(st.slots.is_empty());
    // An earlier version's checkpoint kept 24 empty slots a particle here.
    let earlier = rubblepile::engine::EngineState {
        slots: vec![rubblepile::engine::Slot::EMPTY; 24 * e.len()],
        ..st.clone()
    };
    assert_eq!(earlier.upgraded(&e), st);
    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    gpu.advance(20).unwrap();
    assert_eq!(gpu.state().unwrap(), st, "the GPU's state is the CPU's");
}
