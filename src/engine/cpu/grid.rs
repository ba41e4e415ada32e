//! Uniform-grid binning, the CPU twin of `shaders/grid.wgsl`: cell ids, counts per cell, an
//! exclusive prefix sum, and a scatter into cell order (in id order within a cell), on one or
//! two levels per scene (src/engine/grid_levels.rs).

use crate::engine::grid_levels::{levels_per_scene, GridLevels};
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
    levels: Vec<GridLevels>,
    /// Cells per level of a scene, and levels per scene (1, or 2 where some scene splits).
    level_cells: u32,
    scene_cells: u32,
}

impl Grid {
    pub fn new(e: &Ensemble) -> Self {
        let levels: Vec<GridLevels> = (0..e.scenes.len()).map(|k| GridLevels::of(e, k)).collect();
        let level_cells = e.cells_per_scene();
        let scene_cells = level_cells * levels_per_scene(e);
        let cells = e.scenes.len() * scene_cells as usize;
        Grid {
            cell_of: vec![0; e.len()],
            counts: vec![0; cells],
            starts: vec![0; cells + 1],
            sorted: vec![0; e.len()],
            levels,
            level_cells,
            scene_cells,
        }
    }

    /// Particles binned into cell `c`.
    pub fn cell(&self, c: u32) -> &[u32] {
        &self.sorted[self.starts[c as usize] as usize..self.starts[c as usize + 1] as usize]
    }

    /// Whether particle i (of scene k) is on the coarse level.
    fn coarse(&self, e: &Ensemble, k: usize, i: usize) -> bool {
        e.radius[i] > self.levels[k].split
    }

    fn id(&self, e: &Ensemble, k: usize, coarse: bool, c: [u32; 3]) -> u32 {
        let d = e.grid_dim;
        k as u32 * self.scene_cells
            + coarse as u32 * self.level_cells
            + (c[0] * d + c[1]) * d
            + c[2]
    }

    /// Call `f` with every cell particle i at x must search, each once.
    #[inline(always)]
    pub fn search_cells(&self, e: &Ensemble, i: usize, x: DVec3, mut f: impl FnMut(u32)) {
        let k = e.scene_of[i] as usize;
        let l = self.levels[k];
        if !l.two() {
            return self.block(e, k, false, l.inv_fine, 1, x, &mut f);
        }
        if self.coarse(e, k, i) {
            self.block(e, k, true, l.inv_coarse, 1, x, &mut f);
            let half = l.fine_half_block(e.radius[i]);
            self.block(e, k, false, l.inv_fine, half, x, &mut f);
        } else {
            self.block(e, k, false, l.inv_fine, 1, x, &mut f);
            self.block(e, k, true, l.inv_coarse, 1, x, &mut f);
        }
    }

    /// The cells of one level within `half` of x's cell along each axis, in increasing
    /// offset; a block as wide as the grid takes each cell once.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn block(
        &self,
        e: &Ensemble,
        k: usize,
        coarse: bool,
        inv: f64,
        half: u32,
        x: DVec3,
        f: &mut impl FnMut(u32),
    ) {
        let (d, mask) = (e.grid_dim, e.grid_dim - 1);
        let c = e.cell_coords(inv, x);
        let level = self.id(e, k, coarse, [0, 0, 0]);
        let (first, width) = if 2 * half + 1 >= d {
            (0, d)
        } else {
            (d - half, 2 * half + 1)
        };
        let start = |c: u32| if width == d { 0 } else { c + first };
        let [sx, sy, sz] = [start(c[0]), start(c[1]), start(c[2])];
        for ox in 0..width {
            let cx = (sx + ox) & mask;
            for oy in 0..width {
                let row = level + (cx * d + ((sy + oy) & mask)) * d;
                for oz in 0..width {
                    f(row + ((sz + oz) & mask));
                }
            }
        }
    }
}

pub fn cell_ids(e: &Ensemble, pos: &[DVec3], grid: &mut Grid) {
    for (i, x) in pos.iter().enumerate() {
        let k = e.scene_of[i] as usize;
        let coarse = grid.coarse(e, k, i);
        let l = grid.levels[k];
        let inv = if coarse { l.inv_coarse } else { l.inv_fine };
        grid.cell_of[i] = grid.id(e, k, coarse, e.cell_coords(inv, *x));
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
