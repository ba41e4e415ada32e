//! The GPU engine held to the f64 CPU reference: integer stages exactly, forces within stated
//! tolerances, trajectories within a derived bound. On lavapipe in CI; outside CI a machine
//! without any adapter skips these tests and says so.
mod common;

use rubblepile::engine::cpu::{grid, CpuEngine};
use rubblepile::engine::gpu::{AdapterPolicy, GpuEngine, Precision};
use rubblepile::engine::{Engine, Ensemble, NO_PARTNER};

/// A GPU engine, or None (with a note) where no adapter exists and CI did not demand one.
pub fn gpu(e: Ensemble, p: Precision) -> Option<GpuEngine> {
    match GpuEngine::with_precision(e, AdapterPolicy::Any, p) {
        Ok(g) => Some(g),
        Err(err)
            if std::env::var_os("RUBBLEPILE_REQUIRE_GPU").is_none()
                && err.to_string().contains("no GPU adapter") =>
        {
            eprintln!("GPU tests skipped: {err}");
            None
        }
        Err(err) => panic!("GPU engine failed: {err}"),
    }
}

fn ensemble(json: &str) -> Ensemble {
    Ensemble::new(vec![common::scene_from(json).unwrap()]).unwrap()
}

#[test]
fn grid_stages_equal_the_cpu_exactly() {
    let e = ensemble(&common::dense_cloud(11, 0.0));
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
