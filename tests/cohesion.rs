//! Cohesion (docs/MODEL.md sec. 5c): the bond's pull on a touching pair, its energy in the audit,
//! GPU = CPU bit for bit with it, and a cohesionless scene unchanged by the option existing.
mod common;

use common::gpu;
use rubblepile::engine::cpu::CpuEngine;
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, Ensemble};

/// The dense colliding cloud with friction and a tensile strength of `cohesion` Pa.
fn cohesive_cloud(cohesion: f64) -> Ensemble {
    let mut v: serde_json::Value = serde_json::from_str(&common::dense_cloud(3, 0.7)).unwrap();
    v["contact"]["cohesion"] = cohesion.into();
    common::ensemble(&v.to_string())
}

/// After the cloud has collapsed into contact, a cohesive cloud's GPU run (f64 forces) equals
/// the CPU's in every bit, and cohesion changed the trajectories.
#[test]
fn gpu_cohesion_equals_the_cpu_bit_for_bit() {
    let e = cohesive_cloud(2e4);
    let Some(mut g) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut c = CpuEngine::new(e).unwrap();
    for _ in 0..3 {
        c.advance(500).unwrap();
        g.advance(500).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        common::assert_same_state(&sc, &sg, &format!("step {}", sc.step));
    }
    let contacts = c.diagnostics().unwrap()[0].contacts;
    assert!(
        contacts > 100,
        "only {contacts} contacts: the test would not test cohesion"
    );
}

/// The same cloud with and without a bond: cohesion moves the particles (so the tests above
/// exercise it), and a cohesion of 0 is the cohesionless model's bits.
#[test]
fn cohesion_acts_and_zero_is_cohesionless() {
    let run = |e: Ensemble| {
        let mut c = CpuEngine::new(e).unwrap();
        c.advance(1500).unwrap();
        c.state().unwrap()
    };
    let plain = run(common::ensemble(&common::dense_cloud(3, 0.7)));
    let zero = run(cohesive_cloud(0.0));
    let bonded = run(cohesive_cloud(2e4));
    common::assert_same_state(&plain, &zero, "cohesion 0");
    let moved = (0..plain.pos.len())
        .map(|i| plain.pos[i].distance(bonded.pos[i]))
        .fold(0.0, f64::max);
    assert!(moved > 1e-3, "cohesion moved no particle ({moved} m)");
}

/// The shipped aggregate, with `cohesion` Pa (configs/spinup/cohesion_1000.json otherwise).
fn spin_aggregate(cohesion: f64) -> Ensemble {
    let root = env!("CARGO_MANIFEST_DIR");
    let text =
        std::fs::read_to_string(format!("{root}/configs/spinup/cohesion_1000.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["particles"]["file"] = format!("{root}/configs/perera2016/aggregate.csv").into();
    v["contact"]["cohesion"] = cohesion.into();
    common::ensemble(&v.to_string())
}

/// Largest audit error (J) of the aggregate spun to a 3 h period over 2000 steps.
fn spun_audit(e: Ensemble) -> f64 {
    let mut c = CpuEngine::new(e.clone()).unwrap();
    let st = c.state().unwrap();
    let omega = 2.0 * std::f64::consts::PI / 10800.0;
    let (v, w) = rubblepile::analysis::spin::set_spin_rate(
        &e.scenes[0],
        &st.pos,
        &st.vel,
        &st.spin,
        glam::DVec3::Z,
        omega,
    );
    c.set_velocities(&v).unwrap();
    c.set_spins(&w).unwrap();
    let e0 = c.diagnostics().unwrap()[0].total_energy();
    let mut worst: f64 = 0.0;
    for _ in 0..4 {
        c.advance(500).unwrap();
        worst = worst.max((c.diagnostics().unwrap()[0].total_energy() - e0).abs());
    }
    worst
}

/// The audit of a cohesive pile under slow loading (the spin-up scenes) is as good as a
/// cohesionless one's: the aggregate spun to a 3 h period, 2000 steps, 1000 Pa against none.
/// (In violent collisions it is looser: a bond switches on within one step of a fast approach,
/// docs/MODEL.md sec. 5c.)
#[test]
fn the_energy_audit_closes_with_cohesion() {
    let plain = spun_audit(spin_aggregate(0.0));
    let bonded = spun_audit(spin_aggregate(1000.0));
    assert!(
        bonded <= 2.0 * plain,
        "audit error {bonded:e} J with cohesion against {plain:e} J without"
    );
}
