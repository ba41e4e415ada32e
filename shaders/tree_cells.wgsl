// tree_cells.wgsl: the tree's cell layout, composed into tree_build.wgsl (which writes the cells)
// and tree_walk.wgsl (which reads them); each declares `tree_cell_f`. Cell words:
// (first position, count, next cell, level | LEAF_BIT) in tree_cell_u; in tree_cell_f,
// TREE_CELL_F f64 per cell at the offsets below. Scene k's cells start at 4 start + k
// (layout::tree_cell_capacity).

const LEAF_BIT: u32 = 256u;
const C_MASS: u32 = 0u;
const C_WEIGHTED: u32 = 1u;
const C_CENTRE: u32 = 4u;
const C_QUAD: u32 = 7u;
const C_B_MAX: u32 = 13u;
const C_S_MAX: u32 = 14u;

fn cell_vec(c: u32, at: u32) -> vec3<f64> {
    let f = TREE_CELL_F * c + at;
    return vec3<f64>(tree_cell_f[f], tree_cell_f[f + 1u], tree_cell_f[f + 2u]);
}

// x.x y.x + ..., left to right: glam's dot, so lengths round as on the CPU.
fn dot3(a: vec3<f64>, b: vec3<f64>) -> f64 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
