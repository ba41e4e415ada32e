//! The gravity-impulse lever (`gravity.interval`, r-RESPA): the GPU keeps the CPU's bits, a state
//! taken between blocks continues bit for bit, and states or ensembles that cannot work are
//! refused. Its accuracy is in the validation cases impulse_kepler and impulse_energy_audit.
mod common;

use common::{gpu, scene_from};
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, Ensemble};

const INTERVAL: u64 = 4;

/// The dense friction cloud of the equivalence tests with gravity every `interval` steps.
fn cloud(interval: u64) -> Ensemble {
    let json = common::dense_cloud(11, 0.7).replace(
        r#""G": 6.674e-9 }"#,
        &format!(r#""G": 6.674e-9, "interval": {interval} }}"#),
    );
    assert!(
        json.contains("interval"),
        "the helper's gravity block changed"
    );
    Ensemble::new(vec![scene_from(&json).unwrap()]).unwrap()
}

#[test]
fn impulses_change_the_trajectory_but_keep_it_close() {
    // The lever must act (else the cases below test nothing) and stay an approximation of the
    // reference: after 400 steps of collapse, positions within a tenth of a small radius.
    let (mut a, mut b) = (
        CpuEngine::new(cloud(1)).unwrap(),
        CpuEngine::new(cloud(INTERVAL)).unwrap(),
    );
    a.advance(400).unwrap();
    b.advance(400).unwrap();
    let (sa, sb) = (a.state().unwrap(), b.state().unwrap());
    let worst = (0..sa.pos.len())
        .map(|i| sa.pos[i].distance(sb.pos[i]))
        .fold(0.0, f64::max);
    assert!(worst > 0.0, "gravity.interval = {INTERVAL} changed nothing");
    assert!(
        worst < 4.0,
        "impulses moved a particle by {worst} m in 400 steps"
    );
}

#[test]
fn gpu_impulses_equal_the_cpu_bit_for_bit() {
    let e = cloud(INTERVAL);
    let Some(mut g) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = CpuEngine::new(e).unwrap();
    for _ in 0..3 {
        c.advance(400).unwrap();
        g.advance(400).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        common::assert_same_state(&sc, &sg, &format!("step {}", sc.step));
    }
    let contacts = c.diagnostics().unwrap()[0].contacts;
    assert!(
        contacts > 100,
        "only {contacts} contacts: the test would not test contacts"
    );
}

/// Run 400 steps, save, run 400 more; a fresh engine given the saved state must end identically.
fn resumes_bit_for_bit(mut make: impl FnMut() -> Box<dyn Engine>) {
    let mut whole = make();
    whole.advance(400).unwrap();
    let saved = whole.state().unwrap();
    whole.advance(400).unwrap();
    let mut resumed = make();
    resumed.set_state(&saved).unwrap();
    resumed.advance(400).unwrap();
    common::assert_same_state(
        &whole.state().unwrap(),
        &resumed.state().unwrap(),
        "resumed",
    );

    // A state inside a block cannot be taken up: its gravity half-impulse is pending.
    let mut inside = make();
    inside.advance(402).unwrap();
    let mid = inside.state().unwrap();
    let err = make()
        .set_state(&mid)
        .expect_err("a mid-block state must be refused");
    assert!(err.to_string().contains("gravity.interval"), "{err}");
}

#[test]
fn cpu_resumes_between_blocks_bit_for_bit() {
    resumes_bit_for_bit(|| Box::new(CpuEngine::new(cloud(INTERVAL)).unwrap()));
}

#[test]
fn gpu_resumes_between_blocks_bit_for_bit() {
    if gpu(cloud(INTERVAL), Precision::F64).is_none() {
        return;
    }
    resumes_bit_for_bit(|| Box::new(gpu(cloud(INTERVAL), Precision::F64).unwrap()));
}

#[test]
fn an_ensemble_shares_one_interval() {
    let scene = |interval: u64| cloud(interval).scenes[0].clone();
    let err = Ensemble::new(vec![scene(1), scene(INTERVAL)]).expect_err("mixed intervals");
    assert!(err.to_string().contains("gravity.interval"), "{err}");
    Ensemble::new(vec![scene(INTERVAL), scene(INTERVAL)]).unwrap();
}
