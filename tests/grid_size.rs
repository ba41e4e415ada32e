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
