//! The contact grid's size follows the largest scene (a cell per particle, from 16 to 128 a
//! side) and changes no bit of a result: contacts are summed in partner order whatever the
//! grid. The CPU engine with the grid forced to the smallest size against its own choice, and
//! the GPU engine (f64 forces) against the CPU on a grid larger than the smallest.
mod common;

use rubblepile::engine::cpu::{grid, CpuEngine};
use rubblepile::engine::ensemble::{MAX_GRID_DIM, MIN_GRID_DIM};
use rubblepile::engine::gpu::Precision;
use rubblepile::engine::{Engine, EngineState, Ensemble};

/// 6000 P16 spheres in contact within a few steps (G x 100, a dense cube), with a skin or not;
/// constant-torque rolling (spring rolling drifts the GPU from the CPU by an ulp: see
/// tests/gpu_scene_loop.rs).
fn crowd(skin: f64) -> Ensemble {
    let json = common::small_cloud(6000, 3800.0, 9)
        .replace("\"spring\"", "\"constant_torque\"")
        .replace("\"mu_r\": 0.1", &format!("\"mu_r\": 0.1, \"skin\": {skin}"));
    common::ensemble(&json)
}

fn run(e: Ensemble, steps: u64) -> EngineState {
    let mut c = CpuEngine::new(e).unwrap();
    c.advance(steps).unwrap();
    c.state().unwrap()
}

#[test]
fn the_grid_has_a_cell_a_particle_of_the_largest_scene() {
    let sizes = |n: u32| {
        let json = common::small_cloud(n, 4000.0 * (n as f64 / 1000.0).cbrt(), 1);
        common::ensemble(&json).grid_dim
    };
    assert_eq!(sizes(1000), MIN_GRID_DIM);
    assert_eq!(sizes(4096), 16);
    assert_eq!(sizes(5000), 32);
    assert_eq!(crowd(0.0).grid_dim, 32);
    assert_eq!(MAX_GRID_DIM, 128);
}

#[test]
fn the_grid_size_changes_no_bit() {
    for skin in [0.0, 4.0] {
        let e = crowd(skin);
        let mut small = e.clone();
        small.grid_dim = MIN_GRID_DIM;
        let (a, b) = (run(e, 30), run(small, 30));
        assert!(a
            .slots
            .iter()
            .any(|s| s.partner != rubblepile::engine::NO_PARTNER));
        common::assert_same_state(&a, &b, &format!("skin {skin}: 32 against 16 a side"));
        assert_eq!(a.acc, b.acc, "skin {skin}: accelerations");
    }
}

#[test]
fn the_gpu_on_a_larger_grid_gives_the_cpus_bits() {
    let e = crowd(0.0);
    let Some(mut g) = common::gpu(e.clone(), Precision::F64) else {
        return;
    };
    // The GPU bins into the same 32-a-side cells (the bits alone cannot tell a grid's size).
    let mut cpu_grid = grid::Grid::new(&e);
    grid::bin(&e, &e.initial_state().pos, &mut cpu_grid);
    assert_eq!(
        g.bin_for_test().unwrap().cell_of,
        cpu_grid.cell_of,
        "cell ids"
    );
    g.advance(30).unwrap();
    let (c, g) = (run(e, 30), g.state().unwrap());
    assert!(c
        .slots
        .iter()
        .any(|s| s.partner != rubblepile::engine::NO_PARTNER));
    common::assert_same_state(&c, &g, "grid every step");
    assert_eq!(c.acc, g.acc, "accelerations");
}

/// A random cube of small and large spheres at radius ratio `ratio`, equal solid volume per
/// size, packing 0.25 and G x 100 so that contacts form within tens of steps.
fn polydisperse(ratio: f64, particles: usize, skin: f64) -> Ensemble {
    let large = ((particles as f64 / (1.0 + ratio.powi(3))).round() as usize).max(1);
    let small = particles - large;
    let r = 10.0;
    let solid = 4.0 / 3.0 * std::f64::consts::PI * (small as f64 + large as f64 * ratio.powi(3));
    let side = (solid * r * r * r / 0.25).cbrt();
    let json = serde_json::json!({
        "name": format!("ratio{ratio}"), "dt": 0.01, "gravity": { "G": 6.674e-8 },
        "contact": { "k_n": 4.856e9, "eps_n": 0.2, "mu_s": 0.5, "mu_r": 0.1, "skin": skin,
                     "rolling_model": "constant_torque" },
        "max_contacts_per_particle": 64,
        "species": [ { "name": "large", "count": large, "radius": r * ratio, "density": 3000.0 },
                     { "name": "small", "count": small, "radius": r, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": side, "seed": 4 }
    });
    common::ensemble(&json.to_string())
}

/// The CPU engine's two grid levels (radii spanning more than a factor 2) give every particle
/// exactly the partners within contact distance + skin that a test of all pairs finds.
#[test]
fn two_grid_levels_find_every_candidate() {
    for (ratio, skin) in [(3.0, 0.0), (4.0, 2.0), (10.0, 1.0)] {
        let e = polydisperse(ratio, 3000, skin);
        let pos = e.initial_state().pos;
        let mut g = grid::Grid::new(&e);
        grid::bin(&e, &pos, &mut g);
        for i in 0..e.len() {
            let mut found = Vec::new();
            g.search_cells(&e, i, pos[i], |c| found.extend_from_slice(g.cell(c)));
            let near = |j: &u32| {
                let j = *j as usize;
                let reach = e.radius[i] + e.radius[j] + skin;
                j != i && (pos[j] - pos[i]).length_squared() < reach * reach
            };
            let mut listed: Vec<u32> = found.iter().copied().filter(near).collect();
            listed.sort_unstable();
            let mut cells = found.clone();
            cells.sort_unstable();
            cells.dedup();
            assert_eq!(
                cells.len(),
                found.len(),
                "1:{ratio}: particle {i} met a partner twice"
            );
            let all: Vec<u32> = (0..e.len() as u32).filter(near).collect();
            assert_eq!(listed, all, "1:{ratio}, particle {i}");
        }
    }
}

/// The same polydisperse run on the CPU engine and the GPU engine (both on two grid levels, f64
/// forces): the same cells, and the same bits, with the grid searched every step and with
/// Verlet lists, and at 1:10, where a large particle's block of fine cells is wide.
#[test]
fn two_grid_levels_give_the_cpus_bits_on_the_gpu() {
    for (ratio, skin) in [(4.0, 0.0), (4.0, 2.0), (10.0, 1.0)] {
        two_levels_on_both_engines(
            polydisperse(ratio, 2000, skin),
            &format!("1:{ratio}, skin {skin}"),
        );
    }
}

fn two_levels_on_both_engines(e: Ensemble, what: &str) {
    let Some(mut g) = common::gpu(e.clone(), Precision::F64) else {
        return;
    };
    let mut cpu_grid = grid::Grid::new(&e);
    grid::bin(&e, &e.initial_state().pos, &mut cpu_grid);
    let gpu_grid = g.bin_for_test().unwrap();
    assert_eq!(gpu_grid.cell_of, cpu_grid.cell_of, "{what}: cell ids");
    assert_eq!(gpu_grid.starts, cpu_grid.starts, "{what}: prefix sums");
    let mut c = CpuEngine::new(e.clone()).unwrap();
    // Random velocities of up to 20 m/s, so that contacts form within the run.
    let shake = rubblepile::driver::Shake {
        cycle: 0,
        v_max: 20.0,
        seed: 5,
    };
    let v = rubblepile::driver::shake_velocities(&e.scenes[0].particles, &shake);
    c.set_velocities(&v).unwrap();
    g.set_velocities(&v).unwrap();
    c.advance(40).unwrap();
    g.advance(40).unwrap();
    let (c, g) = (c.state().unwrap(), g.state().unwrap());
    assert!(c
        .slots
        .iter()
        .any(|s| s.partner != rubblepile::engine::NO_PARTNER));
    common::assert_same_state(&c, &g, what);
    assert_eq!(c.acc, g.acc, "{what}: accelerations");
}
