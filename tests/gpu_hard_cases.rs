//! Hard cases on the GPU engine (and the CPU where the check is engine-independent): a settled
//! pile that must not heat, coordinates far from the origin, and faults that must stop the run
//! with a clear error instead of NaN.
mod common;

use common::gpu;
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineError, EngineState, Ensemble};
use rubblepile::io::checkpoint;

/// The settled 200-particle pile of tests/data: the final checkpoint of
/// tests/data/pile200.json (a frictionless G x 100 collapse, 60,000 steps), histories included.
fn pile(slots: u32) -> (Ensemble, EngineState) {
    let mut cfg: serde_json::Value =
        serde_json::from_str(include_str!("data/pile200.json")).unwrap();
    cfg["max_contacts_per_particle"] = slots.into();
    let e = Ensemble::new(vec![common::scene_from(&cfg.to_string()).unwrap()]).unwrap();
    let mut st = checkpoint::decode(include_bytes!("data/pile200.ckpt")).unwrap();
    st.step = 0;
    assert_eq!(
        st.pos.len(),
        e.len(),
        "tests/data/pile200.ckpt must come from tests/data/pile200.json"
    );
    if slots < 24 {
        st.slots = vec![rubblepile::engine::Slot::EMPTY; e.len() * slots as usize];
    }
    (e, st)
}

fn engine_at(
    e: &Ensemble,
    st: &EngineState,
    p: Precision,
) -> Option<rubblepile::engine::gpu::GpuEngine> {
    let mut g = gpu(e.clone(), p)?;
    g.set_state(st).unwrap();
    Some(g)
}

/// 100,000 more steps of the settled pile on both force precisions. Its kinetic energy rings
/// (kinetic and spring energy trade, ~2e-8 of the binding energy) and the dashpots can only take
/// energy out: the peak over the last 50,000 steps must not exceed the peak over the first 10,000.
#[test]
fn a_settled_pile_does_not_heat_up() {
    let (e, st) = pile(24);
    for p in [Precision::F64, Precision::F32] {
        let Some(mut g) = engine_at(&e, &st, p) else {
            return;
        };
        let binding = g.diagnostics().unwrap()[0].gravitational.abs();
        let (mut early, mut late): (f64, f64) = (0.0, 0.0);
        for k in 0..100 {
            g.advance(1000).unwrap();
            let ke = g.diagnostics().unwrap()[0].kinetic();
            if k < 10 {
                early = early.max(ke);
            } else if k >= 50 {
                late = late.max(ke);
            }
        }
        eprintln!("settled pile {p:?}: peak kinetic energy {early:.3e} J (steps 0-10k), {late:.3e} J (50k-100k); binding {binding:.3e} J");
        assert!(early < 1e-7 * binding, "{p:?}: the pile must start settled");
        assert!(
            late <= early,
            "{p:?}: the pile heated from {early:e} J to {late:e} J"
        );
    }
}

/// The same pile 1e5 m from the origin evolves like the original: positions are f64 (ulp
/// 1.5e-11 m there) and pair differences are taken in f64, so 2000 steps later the relative
/// configurations agree to well under a micrometre with either force precision.
#[test]
fn coordinates_far_from_the_origin_give_the_same_physics() {
    let (e, st) = pile(24);
    let mut moved = st.clone();
    moved
        .pos
        .iter_mut()
        .for_each(|x| *x += glam::DVec3::splat(1e5));
    for (p, bound) in [(Precision::F64, 1e-6), (Precision::F32, 1e-6)] {
        let (Some(mut near), Some(mut far)) = (engine_at(&e, &st, p), engine_at(&e, &moved, p))
        else {
            return;
        };
        near.advance(2000).unwrap();
        far.advance(2000).unwrap();
        let (a, b) = (near.state().unwrap(), far.state().unwrap());
        let worst = (0..a.pos.len())
            .map(|i| (b.pos[i] - glam::DVec3::splat(1e5)).distance(a.pos[i]))
            .fold(0.0, f64::max);
        eprintln!(
            "offset 1e5 m, {p:?}: max relative-position difference after 2000 steps {worst:.3e} m"
        );
        assert!(worst < bound, "{p:?}: {worst:e} m");
    }
}

/// Run a faulty state one step on both engines; both must return the same kind of error.
fn both_fail(edit: impl Fn(&mut EngineState)) -> Vec<EngineError> {
    let (e, mut st) = pile(24);
    let mut out = Vec::new();
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    edit(&mut st);
    cpu.set_state(&st).unwrap();
    out.push(
        cpu.advance(1)
            .expect_err("the CPU engine must refuse this state"),
    );
    if let Some(mut g) = gpu(e.clone(), Precision::F32) {
        g.set_state(&st).unwrap();
        out.push(
            g.advance(1)
                .expect_err("the GPU engine must refuse this state"),
        );
    }
    out
}

#[test]
fn coincident_particles_give_a_clear_error() {
    let same = |st: &mut EngineState| {
        st.pos[7] = st.pos[3];
        st.vel[7] = st.vel[3];
        st.acc[7] = st.acc[3];
    };
    for err in both_fail(same) {
        assert!(
            matches!(err, EngineError::Coincident { i: 3, j: 7, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("same position"), "{err}");
    }
}

#[test]
fn deep_overlaps_stop_the_run() {
    for err in both_fail(|st| st.pos[7] = st.pos[3] + glam::DVec3::new(10.0, 0.0, 0.0)) {
        assert!(
            matches!(err, EngineError::DeepOverlap { fraction, .. } if fraction > 0.5),
            "{err}"
        );
        assert!(err.to_string().contains("limit 50%"), "{err}");
    }
}

#[test]
fn non_finite_state_is_reported_not_propagated() {
    // Through gravity a NaN reaches every particle within the step; the lowest id is reported.
    for err in both_fail(|st| st.vel[5].x = f64::NAN) {
        assert!(matches!(err, EngineError::NonFinite { .. }), "{err}");
        assert!(err.to_string().contains("non-finite"), "{err}");
    }
}

#[test]
fn slot_overflow_is_reported() {
    // Two slots cannot hold a settled pile's contacts (up to 12 per particle).
    let (e, st) = pile(2);
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.set_state(&st).unwrap();
    let mut errors = vec![cpu
        .advance(1)
        .expect_err("the CPU engine must report the overflow")];
    if let Some(mut g) = engine_at(&e, &st, Precision::F32) {
        errors.push(
            g.advance(1)
                .expect_err("the GPU engine must report the overflow"),
        );
    }
    for err in errors {
        assert!(
            matches!(err, EngineError::SlotOverflow { slots: 2, .. }),
            "{err}"
        );
        assert!(
            err.to_string().contains("max_contacts_per_particle"),
            "{err}"
        );
    }
}
