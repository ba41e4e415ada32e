//! Same config, same seed -> the same bits; checkpoints restore those bits exactly.
mod common;

use rubblepile::engine::EngineChoice;
use rubblepile::io::checkpoint;

#[test]
fn two_cpu_runs_give_identical_bits() {
    let run = || {
        let mut e = common::engine(
            EngineChoice::Cpu,
            vec![common::scene_from(&common::dense_cloud(3, 0.7)).unwrap()],
        );
        e.advance(1500).unwrap();
        e.state().unwrap()
    };
    let (a, b) = (run(), run());
    assert!(
        a.slots
            .iter()
            .any(|s| s.partner != rubblepile::engine::NO_PARTNER),
        "the test must reach contacts"
    );
    assert_eq!(checkpoint::encode(&a), checkpoint::encode(&b));
}

#[test]
fn cpu_bits_do_not_depend_on_the_thread_count() {
    use rubblepile::engine::{cpu::CpuEngine, Engine};
    // Sixteen settled frictional piles as one ensemble: enough contacts that the contact passes,
    // not only gravity, run split over the threads (the engine splits them only above a
    // threshold of work).
    let pile = rubblepile::bench::p16_pile(0.7, 0.1).unwrap();
    let e = rubblepile::engine::Ensemble::new(vec![pile; 16]).unwrap();
    let run = |threads: usize| {
        let mut eng = CpuEngine::with_threads(e.clone(), threads).unwrap();
        eng.advance(60).unwrap();
        (eng.state().unwrap(), eng.split_contact_steps())
    };
    let (one, _) = run(1);
    for threads in [2, 3] {
        let (many, split) = run(threads);
        // Every step but the first, which has no contacts of a step before to estimate from.
        assert_eq!(
            split, 59,
            "{threads} threads: the contact passes must run split"
        );
        assert_eq!(
            checkpoint::encode(&one),
            checkpoint::encode(&many),
            "1 thread against {threads}"
        );
    }
}

#[test]
fn generator_is_seeded_and_portable() {
    let s1 = common::scene_from(&common::dense_cloud(5, 0.0)).unwrap();
    let s2 = common::scene_from(&common::dense_cloud(5, 0.0)).unwrap();
    let s3 = common::scene_from(&common::dense_cloud(6, 0.0)).unwrap();
    assert_eq!(s1.particles, s2.particles);
    assert_ne!(s1.particles.pos, s3.particles.pos);
    // ChaCha8 is specified bit for bit; this pins the first position so a change of RNG or of the
    // sampling shows up as a failure rather than silently new initial conditions.
    let p = s1.particles.pos[0];
    assert_eq!(
        format!("{:.6} {:.6} {:.6}", p.x, p.y, p.z),
        include_str!("data/first_position_seed5.txt").trim()
    );
}

#[test]
fn set_state_resumes_bit_identically() {
    let scene = common::scene_from(&common::dense_cloud(4, 0.7)).unwrap();
    let mut straight = common::engine(EngineChoice::Cpu, vec![scene.clone()]);
    straight.advance(1200).unwrap();
    let mid = straight.state().unwrap();
    straight.advance(300).unwrap();

    let restored = checkpoint::decode(&checkpoint::encode(&mid)).unwrap();
    assert_eq!(restored, mid);
    let mut resumed = common::engine(EngineChoice::Cpu, vec![scene]);
    resumed.set_state(&restored).unwrap();
    resumed.advance(300).unwrap();
    assert_eq!(
        checkpoint::encode(&resumed.state().unwrap()),
        checkpoint::encode(&straight.state().unwrap())
    );
}

#[test]
fn corrupted_checkpoints_are_refused() {
    let mut e = common::engine(
        EngineChoice::Cpu,
        vec![common::scene_from(&common::dense_cloud(4, 0.0)).unwrap()],
    );
    e.advance(2).unwrap();
    let bytes = checkpoint::encode(&e.state().unwrap());
    let truncated = &bytes[..bytes.len() - 100];
    assert!(checkpoint::decode(truncated)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
    let mut flipped = bytes.clone();
    flipped[200] ^= 1;
    assert!(checkpoint::decode(&flipped)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
    assert!(checkpoint::decode(b"hello")
        .unwrap_err()
        .to_string()
        .contains("not a rubblepile checkpoint"));
}

/// An ensemble of several scene groups is stepped group by group (`cpu::scene_major`): each
/// scene must get the bits the whole ensemble stepped at once gives it, through steps, a resume
/// from a state and a quench of one scene. The mix: groups with and without a gravity tolerance,
/// with and without friction, and a group of two scenes (so partner ids are renumbered).
#[test]
fn scene_groups_step_to_the_whole_ensembles_bits() {
    use rubblepile::engine::cpu::{scene_major::SceneMajor, CpuEngine};
    use rubblepile::engine::{Engine, Ensemble};
    let mut held = rubblepile::bench::p16_pile(0.7, 0.1).unwrap();
    held.name = "held".into();
    held.gravity_budget = Some(rubblepile::scene::GravityBudget {
        tolerance: 1e-3,
        max_interval: 1000,
        hold: rubblepile::scene::GravityHold::Constant,
        near: 0.0,
    });
    let mut frictionless = rubblepile::bench::p16_pile(0.0, 0.0).unwrap();
    frictionless.name = "frictionless".into();
    let small = |n, seed| common::scene_from(&common::small_cloud(n, 1500.0, seed)).unwrap();
    let e = Ensemble::new(vec![small(200, 1), held, frictionless, small(300, 2)]).unwrap();
    assert!(SceneMajor::splits(&e), "the ensemble must fall into groups");
    let mut whole = CpuEngine::new(e.clone()).unwrap();
    // The scene-major engine itself (the CPU engine `create` gives for this ensemble).
    let mut groups = SceneMajor::new(e.clone(), 2).unwrap();
    // A shake: every particle gets a velocity of its own.
    let vel: Vec<_> = (0..e.len())
        .map(|i| glam::DVec3::new(0.01, -0.02, 0.015) * ((i % 7) as f64 - 3.0))
        .collect();
    whole.set_velocities(&vel).unwrap();
    groups.set_velocities(&vel).unwrap();
    whole.advance(300).unwrap();
    groups.advance(300).unwrap();
    let at = whole.state().unwrap();
    assert!(
        at.slots
            .iter()
            .any(|s| s.partner != rubblepile::engine::NO_PARTNER && s.partner as usize >= 1200),
        "the test must reach contacts beyond the first group"
    );
    // Compared as checkpoints (every field, bit for bit); the first field that differs named.
    let grouped = groups.state().unwrap();
    common::assert_same_state(&at, &grouped, "after 300 steps");
    assert!(checkpoint::encode(&at) == checkpoint::encode(&grouped));
    // Resume both from the whole engine's state, quench the held pile, step on.
    let mut resumed = SceneMajor::new(e.clone(), 2).unwrap();
    resumed.set_state(&at).unwrap();
    for eng in [&mut whole as &mut dyn Engine, &mut resumed] {
        eng.stop_scenes(&[1]).unwrap();
        eng.advance(200).unwrap();
    }
    let (a, b) = (whole.state().unwrap(), resumed.state().unwrap());
    common::assert_same_state(&a, &b, "resumed, quenched and 200 steps on");
    assert!(checkpoint::encode(&a) == checkpoint::encode(&b));
    assert_eq!(
        whole.gravity_evaluations().unwrap(),
        resumed.gravity_evaluations().unwrap()
    );
}
