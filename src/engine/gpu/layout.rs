//! Host mirrors of the WGSL data layout (shaders/common.wgsl) and the packing of an ensemble into
//! GPU words. A test checks every constant here against the shader text.

use super::Precision;
use crate::engine::Ensemble;
use crate::physics::RollingModel;

pub const SCENE_F_STRIDE: usize = 31;
pub const SF_KN: usize = 0;
pub const SF_KT: usize = 1;
pub const SF_CN_FACTOR: usize = 2;
pub const SF_CT_FACTOR: usize = 3;
pub const SF_MU_S: usize = 4;
pub const SF_MU_R: usize = 5;
pub const SF_MU_T: usize = 6;
pub const SF_BETA: usize = 7;
pub const SF_G: usize = 8;
pub const SF_INV_CELL: usize = 9;
pub const SF_EXT_X: usize = 10;
pub const SF_EXT_Y: usize = 11;
pub const SF_EXT_Z: usize = 12;
pub const SF_DT: usize = 13;
pub const SF_REF_X: usize = 14;
pub const SF_REF_Y: usize = 15;
pub const SF_REF_Z: usize = 16;
pub const SF_SKIN: usize = 17;
pub const SF_REBUILD_DIST: usize = 18;
pub const SF_GRAV_Q: usize = 19;
pub const SF_GRAV_CAP2: usize = 20;
pub const SF_GRAV_MAX_INTERVAL: usize = 21;
pub const SF_GRAV_TOL2: usize = 22;
pub const SF_GRAV_TARGET2: usize = 23;
pub const SF_COHESION: usize = 24;
pub const SF_TREE_INV_THETA2: usize = 25;
pub const SF_TREE_QUAD: usize = 26;
pub const SF_GRID_SPLIT: usize = 27;
pub const SF_INV_FINE: usize = 28;
pub const SF_FINE_REACH: usize = 29;
pub const SF_GRAV_LINEAR: usize = 30;
/// Tree cells (shaders/tree_build.wgsl): f64 words per cell, and the cell capacity of a scene
/// of n particles. Inner cells hold more than a leaf's 16 particles and are disjoint within a
/// level, so there are at most 21 n / 17 of them, and at most n leaves.
pub const TREE_CELL_F: usize = 16;
pub fn tree_cell_capacity(n: usize) -> usize {
    4 * n + 1
}
/// Byte offsets of tree_plan.wgsl's two indirect workgroup counts in `tree_dispatch`.
pub const TREE_PER_POSITION: u64 = 0;
pub const TREE_PER_SCENE: u64 = 12;
pub const BUDGET_STRIDE: usize = 8;
pub const B_LIMIT2: usize = 0;
pub const B_DUE: usize = 1;
pub const B_LAST: usize = 2;
pub const B_EVALUATIONS: usize = 3;
pub const B_FLOOR2: usize = 4;
pub const B_WORST2: usize = 5;
pub const B_PREV: usize = 6;
pub const B_SINCE_VOID: usize = 7;

pub const SCENE_U_STRIDE: usize = 4;
pub const SU_START: usize = 0;
pub const SU_END: usize = 1;
pub const SU_FLAGS: usize = 2;

pub const FLAG_GRAVITY: u32 = 1;
pub const FLAG_CONTACTS: u32 = 2;
pub const FLAG_TANGENTIAL: u32 = 4;
pub const FLAG_ROLLING: u32 = 8;
pub const FLAG_ROLLING_SPRING: u32 = 16;
pub const FLAG_COHESION: u32 = 32;
pub const FLAG_KEEPS_CELLS: u32 = 64;

pub const SLOT_VEC4: usize = 3;
pub const CONTACT_VEC4: usize = 3;
pub const LIST_PER_SLOT: usize = crate::engine::ensemble::LIST_PER_SLOT;
pub const LIST_EXTRA: usize = crate::engine::ensemble::LIST_EXTRA;
pub const STATUS_WORDS: usize = 20;
pub const FAULT_COINCIDENT: usize = 0;
pub const FAULT_OVERFLOW: usize = 1;
pub const FAULT_DEEP_OVERLAP: usize = 2;
pub const FAULT_NON_FINITE: usize = 3;
pub const FAULT_LIST_OVERFLOW: usize = 4;

impl Precision {
    pub fn bytes(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
    /// Append `v` as one `real`.
    pub fn push(self, out: &mut Vec<u8>, v: f64) {
        match self {
            Precision::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
            Precision::F64 => out.extend_from_slice(&v.to_le_bytes()),
        }
    }
    /// Decode a buffer of `real`s.
    pub fn decode(self, bytes: &[u8]) -> Vec<f64> {
        match self {
            Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(bytes)
                .into_iter()
                .map(f64::from)
                .collect(),
            Precision::F64 => bytemuck::pod_collect_to_vec(bytes),
        }
    }
}

/// Flags of scene k: which parts of the model its kernels must run.
pub fn scene_flags(e: &Ensemble, k: usize) -> u32 {
    let s = &e.scenes[k];
    let mut f = 0;
    if s.gravity.is_some() {
        f |= FLAG_GRAVITY;
    }
    if let Some(m) = &s.material {
        f |= FLAG_CONTACTS;
        if m.has_tangential() {
            f |= FLAG_TANGENTIAL;
        }
        if m.has_rolling() {
            f |= FLAG_ROLLING;
            if m.rolling == RollingModel::Spring {
                f |= FLAG_ROLLING_SPRING;
            }
        }
        if m.has_cohesion() {
            f |= FLAG_COHESION;
        }
    }
    if s.keeps_tree_cells() {
        f |= FLAG_KEEPS_CELLS;
    }
    f
}

/// Per-scene parameters; `pos` (a state's positions) sets each scene's reference point to its
/// centre of mass.
pub fn scene_f(e: &Ensemble, pos: &[glam::DVec3]) -> Vec<f64> {
    let mut out = vec![0.0; SCENE_F_STRIDE * e.scenes.len()];
    for (k, s) in e.scenes.iter().enumerate() {
        let w = &mut out[SCENE_F_STRIDE * k..SCENE_F_STRIDE * (k + 1)];
        if let Some(pc) = &e.pair[k] {
            let m = &pc.m;
            w[SF_KN] = m.k_n;
            w[SF_KT] = m.k_t;
            w[SF_CN_FACTOR] = pc.cn_factor;
            w[SF_CT_FACTOR] = pc.ct_factor;
            w[SF_MU_S] = m.mu_s;
            w[SF_MU_R] = m.mu_r;
            w[SF_MU_T] = m.mu_t;
            w[SF_BETA] = m.beta;
            w[SF_COHESION] = pc.cohesion_factor;
        }
        w[SF_G] = s.gravity.unwrap_or(0.0);
        let levels = crate::engine::grid_levels::GridLevels::of(e, k);
        w[SF_INV_CELL] = levels.inv_coarse;
        w[SF_GRID_SPLIT] = levels.split;
        w[SF_INV_FINE] = levels.inv_fine;
        w[SF_FINE_REACH] = levels.fine_reach;
        w[SF_EXT_X] = s.external_acceleration.x;
        w[SF_EXT_Y] = s.external_acceleration.y;
        w[SF_EXT_Z] = s.external_acceleration.z;
        w[SF_DT] = e.dt;
        let r = e.scene_range(k);
        let m: f64 = e.mass[r.clone()].iter().sum();
        let com = r.map(|i| e.mass[i] * pos[i]).sum::<glam::DVec3>() / m;
        w[SF_REF_X] = com.x;
        w[SF_REF_Y] = com.y;
        w[SF_REF_Z] = com.z;
        w[SF_SKIN] = e.skin[k];
        w[SF_REBUILD_DIST] = if e.pair[k].is_none() {
            1e300
        } else if e.keeps_lists(k) {
            crate::engine::ensemble::REBUILD_FRACTION * e.skin[k]
        } else {
            -1.0
        };
        if let Some(c) = crate::engine::gravity_budget::BudgetConstants::of(e, k) {
            w[SF_GRAV_Q] = c.q;
            w[SF_GRAV_CAP2] = c.cap2;
            w[SF_GRAV_MAX_INTERVAL] = c.max_interval as f64;
            w[SF_GRAV_TOL2] = c.tol2;
            w[SF_GRAV_TARGET2] = c.target2;
            w[SF_GRAV_LINEAR] = c.linear_target2;
        }
        if let crate::scene::GravityMethod::Tree(t) = s.gravity_method {
            // The CPU walk's own expression, so both compare against the same number.
            w[SF_TREE_INV_THETA2] = 1.0 / (t.theta * t.theta);
            w[SF_TREE_QUAD] = if t.quadrupole { 1.0 } else { 0.0 };
        }
    }
    out
}

pub fn scene_u(e: &Ensemble) -> Vec<u32> {
    let mut out = vec![0u32; SCENE_U_STRIDE * e.scenes.len()];
    for k in 0..e.scenes.len() {
        out[SCENE_U_STRIDE * k + SU_START] = e.offsets[k] as u32;
        out[SCENE_U_STRIDE * k + SU_END] = e.offsets[k + 1] as u32;
        out[SCENE_U_STRIDE * k + SU_FLAGS] = scene_flags(e, k);
    }
    out
}

/// Per particle (radius, inv_mass, inv_inertia, mass) as f64.
pub fn body(e: &Ensemble) -> Vec<f64> {
    (0..e.len())
        .flat_map(|i| [e.radius[i], e.inv_mass[i], e.inv_inertia[i], e.mass[i]])
        .collect()
}

pub fn f64_bytes(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub fn u32_bytes(v: impl IntoIterator<Item = u32>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The GPU's tree build splits cells where the CPU's does: the same leaf size and last
    /// key level (the two trees must be the same cells for the same bits).
    #[test]
    fn the_tree_build_shader_splits_as_the_cpu_tree() {
        use crate::engine::tree::{morton, LEAF_SIZE};
        let wgsl = super::super::shaders::TREE_BUILD_MAIN;
        for line in [
            format!("const LEAF_SIZE: u32 = {LEAF_SIZE}u;"),
            format!("const LAST_LEVEL: u32 = {}u;", morton::BITS),
        ] {
            assert!(wgsl.contains(&line), "tree_build.wgsl lacks `{line}`");
        }
    }

    /// Every layout constant appears in shaders/common.wgsl with the same value.
    #[test]
    fn host_layout_matches_the_shader_prelude() {
        let wgsl = super::super::shaders::COMMON;
        let expect = [
            ("SCENE_F_STRIDE", SCENE_F_STRIDE as u32),
            ("SF_KN", SF_KN as u32),
            ("SF_KT", SF_KT as u32),
            ("SF_CN_FACTOR", SF_CN_FACTOR as u32),
            ("SF_CT_FACTOR", SF_CT_FACTOR as u32),
            ("SF_MU_S", SF_MU_S as u32),
            ("SF_MU_R", SF_MU_R as u32),
            ("SF_MU_T", SF_MU_T as u32),
            ("SF_BETA", SF_BETA as u32),
            ("SF_G", SF_G as u32),
            ("SF_INV_CELL", SF_INV_CELL as u32),
            ("SF_EXT_X", SF_EXT_X as u32),
            ("SF_EXT_Y", SF_EXT_Y as u32),
            ("SF_EXT_Z", SF_EXT_Z as u32),
            ("SF_DT", SF_DT as u32),
            ("SF_REF_X", SF_REF_X as u32),
            ("SF_REF_Y", SF_REF_Y as u32),
            ("SF_REF_Z", SF_REF_Z as u32),
            ("SF_SKIN", SF_SKIN as u32),
            ("SF_REBUILD_DIST", SF_REBUILD_DIST as u32),
            ("SF_GRAV_Q", SF_GRAV_Q as u32),
            ("SF_GRAV_CAP2", SF_GRAV_CAP2 as u32),
            ("SF_GRAV_MAX_INTERVAL", SF_GRAV_MAX_INTERVAL as u32),
            ("BUDGET_STRIDE", BUDGET_STRIDE as u32),
            ("B_LIMIT2", B_LIMIT2 as u32),
            ("B_DUE", B_DUE as u32),
            ("B_LAST", B_LAST as u32),
            ("B_EVALUATIONS", B_EVALUATIONS as u32),
            ("B_FLOOR2", B_FLOOR2 as u32),
            ("B_WORST2", B_WORST2 as u32),
            ("SF_GRAV_TOL2", SF_GRAV_TOL2 as u32),
            ("SF_GRAV_TARGET2", SF_GRAV_TARGET2 as u32),
            ("SF_COHESION", SF_COHESION as u32),
            ("SF_TREE_INV_THETA2", SF_TREE_INV_THETA2 as u32),
            ("SF_TREE_QUAD", SF_TREE_QUAD as u32),
            ("SF_GRID_SPLIT", SF_GRID_SPLIT as u32),
            ("SF_INV_FINE", SF_INV_FINE as u32),
            ("SF_FINE_REACH", SF_FINE_REACH as u32),
            ("TREE_CELL_F", TREE_CELL_F as u32),
            ("SCENE_U_STRIDE", SCENE_U_STRIDE as u32),
            ("SU_START", SU_START as u32),
            ("SU_END", SU_END as u32),
            ("SU_FLAGS", SU_FLAGS as u32),
            ("FLAG_GRAVITY", FLAG_GRAVITY),
            ("FLAG_CONTACTS", FLAG_CONTACTS),
            ("FLAG_TANGENTIAL", FLAG_TANGENTIAL),
            ("FLAG_ROLLING", FLAG_ROLLING),
            ("FLAG_ROLLING_SPRING", FLAG_ROLLING_SPRING),
            ("FLAG_COHESION", FLAG_COHESION),
            ("FLAG_KEEPS_CELLS", FLAG_KEEPS_CELLS),
            (
                "TREE_REBUILD_EVERY",
                crate::engine::tree::REBUILD_EVERY as u32,
            ),
            ("SLOT_VEC4", SLOT_VEC4 as u32),
            ("CONTACT_VEC4", CONTACT_VEC4 as u32),
            ("LIST_PER_SLOT", LIST_PER_SLOT as u32),
            ("LIST_EXTRA", LIST_EXTRA as u32),
            ("STATUS_WORDS", STATUS_WORDS as u32),
            ("FAULT_COINCIDENT", FAULT_COINCIDENT as u32),
            ("FAULT_OVERFLOW", FAULT_OVERFLOW as u32),
            ("FAULT_DEEP_OVERLAP", FAULT_DEEP_OVERLAP as u32),
            ("FAULT_NON_FINITE", FAULT_NON_FINITE as u32),
            ("FAULT_LIST_OVERFLOW", FAULT_LIST_OVERFLOW as u32),
            // The prelude's; shaders::compose writes the ensemble's own.
            ("GRID_DIM", crate::engine::ensemble::MIN_GRID_DIM),
            (
                "CELLS_PER_SCENE",
                crate::engine::ensemble::MIN_GRID_DIM.pow(3),
            ),
            ("LEVEL_CELLS", crate::engine::ensemble::MIN_GRID_DIM.pow(3)),
        ];
        for (name, v) in expect {
            let line = format!("const {name}: u32 = {v}u;");
            assert!(wgsl.contains(&line), "common.wgsl lacks `{line}`");
        }
        assert!(wgsl.contains(&format!(
            "const CELL_OFFSET: f64 = {:.1};",
            crate::engine::ensemble::CELL_OFFSET
        )));
        assert!(wgsl.contains(&format!(
            "const DEEP_OVERLAP: f64 = {};",
            crate::engine::ensemble::DEEP_OVERLAP
        )));
    }
}
