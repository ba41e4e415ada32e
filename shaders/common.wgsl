// common.wgsl: the prelude every kernel is composed with. Mirrors src/engine/gpu/layout.rs.

// Precision of forces, torques and histories. The host composes the shaders with this line as is
// (fast mode) or with f64 (reference mode); positions, velocities and spins are always f64.
alias real = f32;
alias vr = vec3<real>;

// Per-scene f64 parameters: scene_f[SCENE_F_STRIDE * k + index].
const SCENE_F_STRIDE: u32 = 31u;
const SF_KN: u32 = 0u;
const SF_KT: u32 = 1u;
const SF_CN_FACTOR: u32 = 2u;
const SF_CT_FACTOR: u32 = 3u;
const SF_MU_S: u32 = 4u;
const SF_MU_R: u32 = 5u;
const SF_MU_T: u32 = 6u;
const SF_BETA: u32 = 7u;
const SF_G: u32 = 8u;
const SF_INV_CELL: u32 = 9u;
const SF_EXT_X: u32 = 10u;
const SF_EXT_Y: u32 = 11u;
const SF_EXT_Z: u32 = 12u;
const SF_DT: u32 = 13u;
// Reference point (the centre of mass when the state was set) for relative-mode gravity.
const SF_REF_X: u32 = 14u;
const SF_REF_Y: u32 = 15u;
const SF_REF_Z: u32 = 16u;
// Verlet lists: the skin (m), and how far a particle may move before its scene's lists are
// rebuilt (< 0: every step, a scene without skin; 1e300: never, a scene without contacts).
const SF_SKIN: u32 = 17u;
const SF_REBUILD_DIST: u32 = 18u;
// Gravity budget (src/engine/gravity_budget.rs): q = tol^2 / (2 kappa)^2 (0: no budget, the
// exact sum every step), the squared displacement cap, the most steps between evaluations,
// tol^2 and (SAFETY tol)^2.
const SF_GRAV_Q: u32 = 19u;
const SF_GRAV_CAP2: u32 = 20u;
const SF_GRAV_MAX_INTERVAL: u32 = 21u;
const SF_GRAV_TOL2: u32 = 22u;
const SF_GRAV_TARGET2: u32 = 23u;
// Cohesion: tensile strength x pi beta^2 (0: cohesionless); times r*^2 it is a bond's pull.
const SF_COHESION: u32 = 24u;
// Tree gravity (gravity.method "tree"): 1 / theta^2 (0: the direct sum), and 1 for quadrupole
// cells (0: monopole).
const SF_TREE_INV_THETA2: u32 = 25u;
const SF_TREE_QUAD: u32 = 26u;
// The contact grid's levels (src/engine/grid_levels.rs): radii above SF_GRID_SPLIT are coarse
// (cells of 1 / SF_INV_CELL), the others fine (1 / SF_INV_FINE); SF_FINE_REACH is the largest
// fine radius plus the skin.
const SF_GRID_SPLIT: u32 = 27u;
const SF_INV_FINE: u32 = 28u;
const SF_FINE_REACH: u32 = 29u;
// gravity.hold "linear": the extrapolated hold's (SAFETY_LINEAR tol)^2; 0: a constant hold.
const SF_GRAV_LINEAR: u32 = 30u;
// f64 words per tree cell (tree_build.wgsl).
const TREE_CELL_F: u32 = 16u;

// Per-scene gravity budget state, f64 words: grav_budget[BUDGET_STRIDE * k + index]: the squared
// displacement that forces the next evaluation, the step at which the longest interval is up,
// the step of the last evaluation, evaluations so far (integers exact in f64), the rigorous
// floor of the limit, the largest measured (error / (tol a_rms))^2, and for a linear hold the
// step of the evaluation before the last and the evaluations since the last change from outside.
const BUDGET_STRIDE: u32 = 8u;
const B_LIMIT2: u32 = 0u;
const B_DUE: u32 = 1u;
const B_LAST: u32 = 2u;
const B_EVALUATIONS: u32 = 3u;
const B_FLOOR2: u32 = 4u;
const B_WORST2: u32 = 5u;
const B_PREV: u32 = 6u;
const B_SINCE_VOID: u32 = 7u;

// The step a dispatch completes, set by the host per dispatch as an immediate: no kernel
// writes it, so no kernel can race another over it (fault reports carry it).
struct Now {
    step: u32,
}

// Per-scene u32 parameters: scene_u[SCENE_U_STRIDE * k + index].
const SCENE_U_STRIDE: u32 = 4u;
const SU_START: u32 = 0u;
const SU_END: u32 = 1u;
const SU_FLAGS: u32 = 2u;

const FLAG_GRAVITY: u32 = 1u;
const FLAG_CONTACTS: u32 = 2u;
const FLAG_TANGENTIAL: u32 = 4u;
const FLAG_ROLLING: u32 = 8u;
const FLAG_ROLLING_SPRING: u32 = 16u;
const FLAG_COHESION: u32 = 32u;
// The scene's tree keeps its cells between evaluations and builds them anew at every
// TREE_REBUILD_EVERY-th (src/engine/tree/mod.rs).
const FLAG_KEEPS_CELLS: u32 = 64u;
const TREE_REBUILD_EVERY: u32 = 16u;

// Grid: GRID_DIM cells per axis per level, wrapped, one or two levels per scene (fine, then
// coarse; src/engine/grid_levels.rs). The host writes the ensemble's sizes into these three
// lines when it composes a kernel (shaders.rs).
const GRID_DIM: u32 = 16u;
const LEVEL_CELLS: u32 = 4096u;
const CELLS_PER_SCENE: u32 = 4096u;
const CELL_OFFSET: f64 = 1048576.0;

// Contact slots: SLOT_VEC4 vec4<real> per slot, max_slots per particle.
//   [0] = (S.xyz, partner id as a number, -1 for none)   [1] = (n_old.xyz, theta_t)
//   [2] = (theta_r.xyz, 0)
const SLOT_VEC4: u32 = 3u;
const NO_PARTNER: u32 = 0xffffffffu;

// The partner id a slot stores in its first vec4's w (exact up to 2^24 in f32; the host refuses
// larger ensembles).
fn slot_partner_id(w: real) -> u32 {
    if (w < 0.0) {
        return NO_PARTNER;
    }
    return u32(w);
}
// Candidates a particle can hold while searching: the most slots any particle has (the host
// composes the ensemble's own).
const MAX_CANDIDATES: u32 = 64u;
// Verlet-list entries of particle i (candidates within contact distance + skin): LIST_PER_SLOT
// per contact slot and LIST_EXTRA more, from LIST_PER_SLOT * slot_start[i] + LIST_EXTRA * i.
const LIST_PER_SLOT: u32 = 3u;
const LIST_EXTRA: u32 = 16u;

// Per-particle contact output: CONTACT_VEC4 vec4<real> per particle.
//   [0] = (force.xyz, released energy)  [1] = (torque.xyz, 0)  [2] = (spring force.xyz, 0)
const CONTACT_VEC4: u32 = 3u;

// Status words (atomic u32): for each fault code c, [4c] = count, [4c+1] = lowest particle id,
// [4c+2] = first step (atomicMin), [4c+3] = its partner (written racily, advisory).
const FAULT_COINCIDENT: u32 = 0u;
const FAULT_OVERFLOW: u32 = 1u;
const FAULT_DEEP_OVERLAP: u32 = 2u;
const FAULT_NON_FINITE: u32 = 3u;
const FAULT_LIST_OVERFLOW: u32 = 4u;
const STATUS_WORDS: u32 = 20u;

const DEEP_OVERLAP: f64 = 0.5;
// The largest finite f64 (the grid split of a scene with one level).
const MAX_F64: f64 = 1.7976931348623157e308;

fn cell_coord(x: f64, inv_cell: f64) -> u32 {
    return u32(i32(x * inv_cell + CELL_OFFSET)) % GRID_DIM;
}

// Wrapped cell coordinates of a position, per axis (CPU twin: Ensemble::cell_coords).
fn cell_coords(x: vec3<f64>, inv_cell: f64) -> vec3<u32> {
    return vec3<u32>(cell_coord(x.x, inv_cell), cell_coord(x.y, inv_cell), cell_coord(x.z, inv_cell));
}

// A cell of a scene's fine level (its only one where it has one), or of its coarse level.
fn level_cell_id(scene: u32, coarse: bool, c: vec3<u32>) -> u32 {
    return scene * CELLS_PER_SCENE + select(0u, LEVEL_CELLS, coarse) + (c.x * GRID_DIM + c.y) * GRID_DIM + c.z;
}

// The cell of a particle of radius r at x in scene k's grid, on its level: coarse above the
// scene's split (SF_GRID_SPLIT, SF_INV_FINE, SF_INV_CELL; CPU twin: grid::cell_ids).
fn level_cell_of(k: u32, r: f64, x: vec3<f64>, split: f64, inv_fine: f64, inv_coarse: f64) -> u32 {
    let coarse = r > split;
    return level_cell_id(k, coarse, cell_coords(x, select(inv_fine, inv_coarse, coarse)));
}

fn to_real3(v: vec3<f64>) -> vr {
    return vr(v);
}
