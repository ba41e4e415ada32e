//! Same inputs, same adapter -> the same bits; a scene in an ensemble gets the bits it gets alone.
mod common;

use common::{gpu, small_cloud};
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineState, Ensemble, NO_PARTNER};
use rubblepile::io::checkpoint;

fn run(e: &Ensemble, p: Precision, steps: u64) -> Option<EngineState> {
    let mut g = gpu(e.clone(), p)?;
    g.advance(steps).unwrap();
    Some(g.state().unwrap())
}

#[test]
fn two_gpu_runs_give_identical_bits() {
    let e = Ensemble::new(vec![
        common::scene_from(&small_cloud(200, 1000.0, 3)).unwrap()
    ])
    .unwrap();
    for p in [Precision::F32, Precision::F64] {
        let (Some(a), Some(b)) = (run(&e, p, 800), run(&e, p, 800)) else {
            return;
        };
        assert!(
            a.slots.iter().any(|s| s.partner != NO_PARTNER),
            "contacts must have formed"
        );
        assert_eq!(checkpoint::encode(&a), checkpoint::encode(&b), "{p:?}");
    }
}

/// Particle k of scene `s` in an ensemble state, as (pos, vel, spin, slots with local partner ids).
fn scene_view(e: &Ensemble, st: &EngineState, s: usize) -> Vec<String> {
    let r = e.scene_range(s);
    let base = r.start as u32;
    r.map(|i| {
        let slots: Vec<String> = st.slots[e.slots_of(i)]
            .iter()
            .map(|sl| {
                if sl.partner == NO_PARTNER {
                    "-".into()
                } else {
                    format!("{}:{:?}", sl.partner - base, sl.history)
                }
            })
            .collect();
        format!(
            "{:?} {:?} {:?} {:?} {:?} {}",
            st.pos[i],
            st.vel[i],
            st.spin[i],
            st.acc[i],
            st.dissipated[i],
            slots.join(",")
        )
    })
    .collect()
}

#[test]
fn a_scene_in_a_12_scene_ensemble_gets_its_solo_bits() {
    let scenes: Vec<_> = (0..12)
        .map(|k| common::scene_from(&small_cloud(60 + 2 * k, 900.0, 20 + k as u64)).unwrap())
        .collect();
    let all = Ensemble::new(scenes.clone()).unwrap();
    for p in [Precision::F32, Precision::F64] {
        let Some(together) = run(&all, p, 600) else {
            return;
        };
        for s in [0usize, 5, 11] {
            let alone_e = Ensemble::new(vec![scenes[s].clone()]).unwrap();
            let alone = run(&alone_e, p, 600).unwrap();
            assert!(
                alone.slots.iter().any(|sl| sl.partner != NO_PARTNER),
                "scene {s} must have contacts"
            );
            assert_eq!(
                scene_view(&all, &together, s),
                scene_view(&alone_e, &alone, 0),
                "scene {s}, {p:?}"
            );
        }
    }
}
