//! The GPU engine held to the f64 CPU reference: integer stages exactly, forces within stated
//! tolerances, trajectories within a derived bound. On lavapipe in CI; outside CI a machine
//! without any adapter skips these tests and says so.
mod common;

use common::gpu;
use rubblepile::engine::cpu::{grid, CpuEngine};
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, Ensemble, NO_PARTNER};

use common::ensemble;

#[test]
fn grid_stages_equal_the_cpu_exactly() {
    // Three scenes: the prefix sum runs one workgroup per scene, offset by the scene's first id.
    let scenes = [11, 12, 13]
        .map(|seed| common::scene_from(&common::dense_cloud(seed, 0.0)).unwrap())
        .to_vec();
    let e = Ensemble::new(scenes).unwrap();
    let Some(mut g) = gpu(e.clone(), Precision::F64) else {
        return;
    };
    let gpu_grid = g.bin_for_test().unwrap();
    let mut cpu = grid::Grid::new(&e);
    grid::bin(&e, &e.initial_state().pos, &mut cpu);
    assert_eq!(gpu_grid.cell_of, cpu.cell_of, "cell ids");
    assert_eq!(gpu_grid.counts, cpu.counts, "cell counts");
    assert_eq!(gpu_grid.starts, cpu.starts, "prefix sums");
    // Within a cell the GPU scatter order depends on scheduling; the sets must agree.
    for c in 0..e.total_cells() {
        let (a, b) = (cpu.starts[c] as usize, cpu.starts[c + 1] as usize);
        let mut gs = gpu_grid.sorted[a..b].to_vec();
        gs.sort_unstable();
        assert_eq!(gs, cpu.sorted[a..b], "cell {c}");
    }
}

/// Relative difference of two vectors, scaled by the larger reference magnitude `scale`.
fn rel(a: glam::DVec3, b: glam::DVec3, scale: f64) -> f64 {
    (a - b).length() / scale
}

/// Gravity alone on random clouds: per particle within 1e-5 of |a| (f32 forces), 1e-12 (f64).
#[test]
fn gravity_matches_the_f64_reference() {
    for (count, side) in [(500, 6000.0), (2048, 12000.0)] {
        let json = format!(
            r#"{{ "name": "cloud", "dt": 1.0, "contact": {{ "enabled": false }},
              "species": [ {{ "name": "a", "count": {count}, "radius": 40.0, "density": 3000.0 }},
                           {{ "name": "b", "count": {count}, "radius": 80.0, "density": 3000.0 }} ],
              "particles": {{ "generator": "random_cube", "side": {side}, "seed": 3 }} }}"#
        );
        let e = ensemble(&json);
        let cpu = CpuEngine::new(e.clone()).unwrap().state().unwrap();
        for (p, tol) in [(Precision::F32, 1e-5), (Precision::F64, 1e-12)] {
            let Some(mut g) = gpu(e.clone(), p) else {
                return;
            };
            let st = g.state().unwrap();
            let worst = (0..e.len())
                .map(|i| rel(st.acc[i], cpu.acc[i], cpu.acc[i].length()))
                .fold(0.0, f64::max);
            assert!(
                worst <= tol,
                "N = {}: worst relative gravity error {worst:e} > {tol:e} ({p:?})",
                2 * count
            );
            eprintln!(
                "gravity N = {}, {p:?}: worst relative error {worst:.2e}",
                2 * count
            );
        }
    }
}

/// Many pairs far apart with random velocities and spins, placed 1 m apart (a scene file may
/// not overlap); `overlapped` then pushes each pair into overlaps of up to 5% of the smaller radius.
fn random_pairs(mu_s: f64, mu_r: f64, mu_t: f64, model: &str) -> String {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut list = Vec::new();
    for k in 0..64 {
        let (a, b) = [("small", "small"), ("small", "large"), ("large", "large")][k % 3];
        let radius = |s: &str| if s == "small" { 40.0f64 } else { 80.0 };
        let (ra, rb) = (radius(a), radius(b));
        let mut r3 = |s: f64| {
            glam::DVec3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let dir = r3(1.0).normalize();
        let c = glam::DVec3::new((k % 8) as f64 * 1000.0, (k / 8) as f64 * 1000.0, 0.0);
        let (va, vb, wa, wb) = (r3(0.3), r3(0.3), r3(3e-3), r3(3e-3));
        list.push(serde_json::json!({ "species": a, "pos": c.to_array(), "vel": va.to_array(), "spin": wa.to_array() }));
        list.push(serde_json::json!({ "species": b, "pos": (c + (ra + rb + 1.0) * dir).to_array(), "vel": vb.to_array(), "spin": wb.to_array() }));
    }
    serde_json::json!({
        "name": "pairs", "dt": 0.01, "gravity": { "enabled": false },
        "contact": { "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": mu_s, "mu_r": mu_r, "mu_t": mu_t, "rolling_model": model },
        "species": [ { "name": "small", "radius": 40.0, "density": 3000.0 }, { "name": "large", "radius": 80.0, "density": 3000.0 } ],
        "particles": { "list": list }
    })
    .to_string()
}

fn overlapped(e: &Ensemble) -> rubblepile::engine::EngineState {
    let mut st = e.initial_state();
    for k in 0..e.len() / 2 {
        let (a, b) = (2 * k, 2 * k + 1);
        let dir = (st.pos[b] - st.pos[a]).normalize();
        let overlap = e.radius[a].min(e.radius[b]) * 0.05 * (k as f64 + 0.5) / (e.len() / 2) as f64;
        st.pos[b] = st.pos[a] + (e.radius[a] + e.radius[b] - overlap) * dir;
    }
    st
}

/// Contact forces and torques on randomized overlapping pairs, fresh contacts and contacts with
/// history (one step later), both rolling models, with and without friction.
#[test]
fn contact_forces_match_the_f64_reference() {
    let cases = [
        (0.0, 0.0, 0.0, "constant_torque"),
        (0.7, 0.1, 0.1, "constant_torque"),
        (0.7, 0.1, 0.1, "spring"),
        (0.3, 0.0, 0.0, "spring"),
    ];
    for (mu_s, mu_r, mu_t, model) in cases {
        let e = ensemble(&random_pairs(mu_s, mu_r, mu_t, model));
        let start = overlapped(&e);
        let mut cpu = CpuEngine::new(e.clone()).unwrap();
        cpu.set_state(&start).unwrap();
        cpu.advance(1).unwrap();
        let fresh = cpu.state().unwrap();
        assert_eq!(
            fresh
                .slots
                .iter()
                .filter(|s| s.partner != NO_PARTNER)
                .count(),
            128,
            "every pair is in contact"
        );
        cpu.advance(1).unwrap();
        let reference = cpu.state().unwrap();
        for (p, tol) in [(Precision::F32, 1e-4), (Precision::F64, 1e-10)] {
            let Some(mut g) = gpu(e.clone(), p) else {
                return;
            };
            g.set_state(&start).unwrap();
            g.advance(1).unwrap();
            let first = g.state().unwrap();
            // The step with history starts from the reference's state, so only the force differs.
            g.set_state(&fresh).unwrap();
            g.advance(1).unwrap();
            let second = g.state().unwrap();
            for (got, want, what) in [
                (&first, &fresh, "fresh"),
                (&second, &reference, "with history"),
            ] {
                for i in 0..e.len() {
                    let fa = rel(got.acc[i], want.acc[i], want.acc[i].length());
                    let ta = rel(
                        got.spin_acc[i],
                        want.spin_acc[i],
                        want.spin_acc[i].length().max(1e-300),
                    );
                    assert!(
                        fa <= tol,
                        "{model} mu_s {mu_s} {what} {p:?}: particle {i} force error {fa:e}"
                    );
                    if want.spin_acc[i].length() > 0.0 {
                        assert!(
                            ta <= tol,
                            "{model} mu_s {mu_s} {what} {p:?}: particle {i} torque error {ta:e}"
                        );
                    }
                }
                let gp: Vec<u32> = got.slots.iter().map(|s| s.partner).collect();
                let wp: Vec<u32> = want.slots.iter().map(|s| s.partner).collect();
                assert_eq!(gp, wp, "contact lists ({what}, {p:?})");
            }
        }
    }
}

/// Max position difference between two engines started from `start`, at each mark.
fn divergence(
    e: &Ensemble,
    start: &rubblepile::engine::EngineState,
    p: Precision,
    marks: &[u64],
) -> Option<Vec<f64>> {
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.set_state(start).unwrap();
    let mut g = gpu(e.clone(), p)?;
    g.set_state(start).unwrap();
    let mut at = 0;
    let mut out = Vec::new();
    for &m in marks {
        cpu.advance(m - at).unwrap();
        g.advance(m - at).unwrap();
        at = m;
        let (a, b) = (cpu.state().unwrap(), g.state().unwrap());
        out.push(
            (0..e.len())
                .map(|i| a.pos[i].distance(b.pos[i]))
                .fold(0.0, f64::max),
        );
    }
    let shown: Vec<String> = out.iter().map(|d| format!("{d:.3e}")).collect();
    eprintln!("divergence {p:?} after {marks:?} steps: {shown:?} m");
    Some(out)
}

/// A violently colliding 1000-particle cloud (G x 100, 7 m/s impacts, friction), contacts
/// established by 1500 CPU steps. Dense granular contact networks are chaotic: a difference
/// grows about e-fold every 30 steps (measured), so the bounds are set where that growth leaves
/// them meaningful. f64 forces do the CPU's operations in the CPU's order: the same bits on
/// lavapipe; 1e-6 m allows another adapter's contraction of a multiply-add. f32 forces carry
/// 6e-8 relative error per evaluation: within 1e-5 m after 100 steps (measured 7e-7 m); by 1000
/// steps this cloud has forgotten its initial state (measured 18 m) and only statistics compare.
#[test]
fn short_trajectories_in_a_colliding_cloud() {
    let e = ensemble(&common::dense_cloud(3, 0.7));
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(1500).unwrap();
    let start = cpu.state().unwrap();
    let contacts = start
        .slots
        .iter()
        .filter(|s| s.partner != NO_PARTNER)
        .count()
        / 2;
    assert!(
        contacts > 100,
        "the scenario must be contact-dominated ({contacts} contacts)"
    );
    let Some(d64) = divergence(&e, &start, Precision::F64, &[10, 100, 1000]) else {
        return;
    };
    assert!(
        d64[2] <= 1e-6,
        "f64 forces: {:e} m after 1000 steps",
        d64[2]
    );
    let d32 = divergence(&e, &start, Precision::F32, &[10, 100, 1000]).unwrap();
    assert!(d32[1] <= 1e-5, "f32 forces: {:e} m after 100 steps", d32[1]);
}

/// A settled aggregate (the frictionless pile of tests/data) is far less chaotic: 1000 steps of
/// f32 forces stay within 1e-5 m of the f64 reference (measured 8.5e-7 m), 4e4 times below the
/// 0.4 m overlaps that matter.
#[test]
fn short_trajectories_in_a_settled_aggregate() {
    let json = include_str!("data/pile200.json");
    let e = ensemble(json);
    let start = rubblepile::io::checkpoint::decode(include_bytes!("data/pile200.ckpt")).unwrap();
    for (p, bound) in [(Precision::F64, 1e-6), (Precision::F32, 1e-5)] {
        let Some(d) = divergence(&e, &start, p, &[10, 100, 1000]) else {
            return;
        };
        assert!(d[2] <= bound, "{p:?}: {:e} m after 1000 steps", d[2]);
    }
}
