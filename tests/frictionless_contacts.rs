//! Frictionless contacts: the CPU engine keeps no contact histories while it steps (they change
//! none of a frictionless pair's results), yet the state it hands out has the GPU's slots to the
//! bit, partners and normals, and a resume from it continues to the same bits.
mod common;

use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, Ensemble, NO_PARTNER};

/// The bench's settled 1000-particle pile (frictionless, G x 100), in contact from the start;
/// `friction` gives it static friction instead.
fn pile(friction: bool) -> Ensemble {
    let json = common::bench_pile_json().replace(
        r#""mu_s": 0.0"#,
        if friction {
            r#""mu_s": 0.5"#
        } else {
            r#""mu_s": 0.0"#
        },
    );
    let e = common::ensemble(&json);
    assert_eq!(e.frictionless(0), !friction);
    e
}

fn contacts(st: &rubblepile::engine::EngineState) -> usize {
    st.slots.iter().filter(|s| s.partner != NO_PARTNER).count()
}

#[test]
fn frictionless_slots_are_written_from_the_contacts_with_the_gpus_bits() {
    let e = pile(false);
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(10).unwrap();
    let half = cpu.state().unwrap();
    cpu.advance(10).unwrap();
    let whole = cpu.state().unwrap();
    assert!(
        contacts(&whole) > 2000,
        "the pile is in contact: {}",
        contacts(&whole)
    );

    // The written slots hold a frictionless contact's history: its normal and nothing else.
    for s in whole.slots.iter().filter(|s| s.partner != NO_PARTNER) {
        let h = &s.history;
        assert!((h.n_old.length() - 1.0).abs() < 1e-12, "a unit normal");
        assert_eq!((h.s, h.theta_r, h.theta_t), Default::default());
    }

    // A resume from the state taken halfway continues to the same bits.
    let mut resumed = CpuEngine::new(e.clone()).unwrap();
    resumed.set_state(&half).unwrap();
    resumed.advance(10).unwrap();
    common::assert_same_state(&resumed.state().unwrap(), &whole, "resumed at step 10");

    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    gpu.advance(20).unwrap();
    common::assert_same_state(&gpu.state().unwrap(), &whole, "GPU against CPU");
}

/// The same pile with friction keeps its histories on the CPU as before: they are the GPU's.
#[test]
fn a_pile_with_friction_keeps_its_histories_on_both_engines() {
    let e = pile(true);
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(20).unwrap();
    let want = cpu.state().unwrap();
    let sliding = want
        .slots
        .iter()
        .filter(|s| s.partner != NO_PARTNER && s.history.s != glam::DVec3::ZERO)
        .count();
    assert!(sliding > 1000, "tangential springs are kept: {sliding}");
    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    gpu.advance(20).unwrap();
    common::assert_same_state(&gpu.state().unwrap(), &want, "GPU against CPU");
}
