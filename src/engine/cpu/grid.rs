//! Uniform-grid binning, the CPU twin of `shaders/grid.wgsl`: cell ids, counts per cell, an
//! exclusive prefix sum, and a scatter into cell order (in id order within a cell).

use crate::engine::Ensemble;
use glam::DVec3;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Grid {
    /// Cell of each particle.
    pub cell_of: Vec<u32>,
    pub counts: Vec<u32>,
    /// Exclusive prefix sum of `counts`, one extra entry at the end holding the total.
    pub starts: Vec<u32>,
    /// Particle ids in cell order.
    pub sorted: Vec<u32>,
}

impl Grid {
    pub fn new(e: &Ensemble) -> Self {
        Grid {
            cell_of: vec![0; e.len()],
            counts: vec![0; e.total_cells()],
            starts: vec![0; e.total_cells() + 1],
            sorted: vec![0; e.len()],
        }
    }

    /// Particles binned into cell `c`.
    pub fn cell(&self, c: u32) -> &[u32] {
        &self.sorted[self.starts[c as usize] as usize..self.starts[c as usize + 1] as usize]
    }
}

pub fn cell_ids(e: &Ensemble, pos: &[DVec3], grid: &mut Grid) {
    for (i, x) in pos.iter().enumerate() {
        let k = e.scene_of[i] as usize;
        grid.cell_of[i] = e.cell_id(k, e.cell_coords(k, *x));
    }
}

pub fn count_cells(grid: &mut Grid) {
    grid.counts.fill(0);
    for &c in &grid.cell_of {
        grid.counts[c as usize] += 1;
    }
}

pub fn prefix_sum(grid: &mut Grid) {
    let mut acc = 0;
    for (c, &n) in grid.counts.iter().enumerate() {
        grid.starts[c] = acc;
        acc += n;
    }
    *grid.starts.last_mut().expect("starts has the extra entry") = acc;
}

pub fn scatter(grid: &mut Grid) {
    let mut fill = grid.starts.clone();
    for (i, &c) in grid.cell_of.iter().enumerate() {
        grid.sorted[fill[c as usize] as usize] = i as u32;
        fill[c as usize] += 1;
    }
}

/// All four stages in order.
pub fn bin(e: &Ensemble, pos: &[DVec3], grid: &mut Grid) {
    cell_ids(e, pos, grid);
    count_cells(grid);
    prefix_sum(grid);
    scatter(grid);
}

/// The 27 cells around (and including) a particle's cell, in a fixed order.
pub fn neighbour_cells(e: &Ensemble, k: usize, x: DVec3) -> [u32; 27] {
    let d = e.grid_dim;
    let c = e.cell_coords(k, x);
    let mut out = [0u32; 27];
    let mut n = 0;
    for dx in [d - 1, 0, 1] {
        for dy in [d - 1, 0, 1] {
            for dz in [d - 1, 0, 1] {
                out[n] = e.cell_id(k, [(c[0] + dx) % d, (c[1] + dy) % d, (c[2] + dz) % d]);
                n += 1;
            }
        }
    }
    debug_assert!(out.iter().all(|&c| c / e.cells_per_scene() == k as u32));
    out
}
