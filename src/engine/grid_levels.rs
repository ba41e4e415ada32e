//! The contact grid's levels, shared by both engines (src/engine/cpu/grid.rs and
//! shaders/grid.wgsl, contacts.wgsl). A scene whose radii span more than SPLIT_RATIO gets two
//! levels: the particles up to SPLIT_RATIO times the smallest radius in a fine grid sized by
//! them, the larger ones in a coarse grid sized by the largest. A small particle searches 27
//! fine and 27 coarse cells; a large one 27 coarse cells and the block of fine cells its reach
//! covers. With one grid sized by the largest particle, a small one would test every small
//! particle in 27 large cells (at radii 1:4 about 30 times those it can reach). The candidates
//! are the same either way and are sorted by id, so the levels change no bit of a result.

use super::ensemble::CELL_MARGIN;
use super::Ensemble;

/// Radii within this factor of a scene's smallest share its fine level.
pub const SPLIT_RATIO: f64 = 2.0;

/// One scene's levels: particles above `split` are coarse (f64::MAX: one level, all fine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLevels {
    pub split: f64,
    pub inv_fine: f64,
    pub inv_coarse: f64,
    /// The largest fine radius plus the skin: with a particle's own radius, how far its fine
    /// partners can be.
    pub fine_reach: f64,
}

impl GridLevels {
    /// Scene k's levels: two where its radii span more than SPLIT_RATIO.
    pub fn of(e: &Ensemble, k: usize) -> GridLevels {
        let r = e.scene_range(k);
        let radii = &e.radius[r];
        let smallest = radii.iter().copied().fold(f64::INFINITY, f64::min);
        let largest = radii.iter().copied().fold(0.0, f64::max);
        let skin = e.skin[k];
        let split = SPLIT_RATIO * smallest;
        if largest <= split {
            return GridLevels {
                split: f64::MAX,
                inv_fine: e.inv_cell[k],
                inv_coarse: e.inv_cell[k],
                fine_reach: largest + skin,
            };
        }
        let fine = radii
            .iter()
            .copied()
            .filter(|&s| s <= split)
            .fold(0.0, f64::max);
        GridLevels {
            split,
            inv_fine: 1.0 / ((2.0 * fine + skin) * CELL_MARGIN),
            inv_coarse: e.inv_cell[k],
            fine_reach: fine + skin,
        }
    }

    pub fn two(&self) -> bool {
        self.split < f64::MAX
    }

    /// Half the width of the block of fine cells a coarse particle of radius r searches: its
    /// fine partners lie within r + fine_reach, that many fine cells and one for the rounding
    /// of the coordinates.
    pub fn fine_half_block(&self, r: f64) -> u32 {
        ((r + self.fine_reach) * self.inv_fine) as u32 + 1
    }
}

/// Levels of every scene's grid: 2 where some scene splits (all scenes then have room for two).
pub fn levels_per_scene(e: &Ensemble) -> u32 {
    if (0..e.scenes.len()).any(|k| GridLevels::of(e, k).two()) {
        2
    } else {
        1
    }
}
