//! Shader composition: the common prelude followed by one kernel, with the force precision
//! chosen by rewriting the prelude's `alias real` line.

use super::Precision;

pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");
pub const GRID: &str = include_str!("../../../shaders/grid.wgsl");
pub const GRAVITY: &str = include_str!("../../../shaders/gravity.wgsl");
pub const CONTACT_LAW: &str = include_str!("../../../shaders/contact_law.wgsl");
pub const CONTACT_SUM: &str = include_str!("../../../shaders/contact_sum.wgsl");
pub const CONTACTS_SEARCH: &str = include_str!("../../../shaders/contacts.wgsl");
/// The contacts kernel: the fault words (leapfrog.wgsl), the pair law, the per-particle sum, then
/// the grid search and entry point.
pub const CONTACTS: &[&str] = &[LEAPFROG, CONTACT_LAW, CONTACT_SUM, CONTACTS_SEARCH];
pub const LEAPFROG: &str = include_str!("../../../shaders/leapfrog.wgsl");
pub const INTEGRATE_MAIN: &str = include_str!("../../../shaders/integrate.wgsl");
/// The integration kernels: the shared step arithmetic, then the kernels on storage.
pub const HELD_GRAVITY: &str = include_str!("../../../shaders/held_gravity.wgsl");
pub const INTEGRATE: &[&str] = &[LEAPFROG, INTEGRATE_MAIN, HELD_GRAVITY];
pub const TREE_DUE: &str = include_str!("../../../shaders/tree_due.wgsl");
pub const TREE_PLAN_MAIN: &str = include_str!("../../../shaders/tree_plan.wgsl");
/// The tree's plan: whether any tree scene evaluates, by the predicate the build and walk use.
pub const TREE_PLAN: &[&str] = &[TREE_PLAN_MAIN, TREE_DUE];
pub const TREE_CELLS: &str = include_str!("../../../shaders/tree_cells.wgsl");
pub const TREE_BUILD_MAIN: &str = include_str!("../../../shaders/tree_build.wgsl");
pub const TREE_WALK: &str = include_str!("../../../shaders/tree_walk.wgsl");
/// The tree build: its stages, then the cell layout it writes and its predicate.
pub const TREE_BUILD: &[&str] = &[TREE_BUILD_MAIN, TREE_CELLS, TREE_DUE];
/// The tree walk: the direct sum's module (its bindings and `store`), the walk, then the cell
/// layout it reads and its predicate.
pub const GRAVITY_DIRECT: &[&str] = &[GRAVITY, HELD_GRAVITY];
pub const GRAVITY_TREE: &[&str] = &[GRAVITY, HELD_GRAVITY, TREE_WALK, TREE_CELLS, TREE_DUE];
pub const SCENE_LOOP_MAIN: &str = include_str!("../../../shaders/scene_loop.wgsl");
/// The scene-loop kernel: the step arithmetic, the pair law, the per-particle sum, then the loop
/// over steps.
pub const SCENE_LOOP: &[&str] = &[LEAPFROG, CONTACT_LAW, CONTACT_SUM, SCENE_LOOP_MAIN];

/// Every kernel source, by name (for the naga validation test and for errors).
pub const KERNELS: [(&str, &[&str]); 8] = [
    ("grid", &[GRID]),
    ("gravity", GRAVITY_DIRECT),
    ("contacts", CONTACTS),
    ("integrate", INTEGRATE),
    ("scene_loop", SCENE_LOOP),
    ("tree_plan", TREE_PLAN),
    ("tree_build", TREE_BUILD),
    ("gravity_tree", GRAVITY_TREE),
];

const REAL_LINE: &str = "alias real = f32;";
const GRID_LINE: &str = "const GRID_DIM: u32 = 16u;";
const CELLS_LINE: &str = "const CELLS_PER_SCENE: u32 = 4096u;";
const LEVEL_LINE: &str = "const LEVEL_CELLS: u32 = 4096u;";
const CANDIDATES_LINE: &str = "const MAX_CANDIDATES: u32 = 64u;";

/// What the prelude is composed with: the force precision and the ensemble's grid size.
#[derive(Debug, Clone, Copy)]
pub struct Prelude {
    pub precision: Precision,
    pub grid_dim: u32,
    /// Levels of each scene's grid (src/engine/grid_levels.rs): 1 or 2.
    pub grid_levels: u32,
    /// The most contact slots a particle has (`Ensemble::max_slots`): the size of each
    /// invocation's partner array.
    pub max_slots: u32,
}

/// The prelude with the chosen precision and grid size, then the kernel's parts in order.
pub fn compose(parts: &[&str], prelude: Prelude) -> String {
    for line in [
        REAL_LINE,
        GRID_LINE,
        CELLS_LINE,
        LEVEL_LINE,
        CANDIDATES_LINE,
    ] {
        assert!(COMMON.contains(line), "common.wgsl must declare `{line}`");
    }
    let d = prelude.grid_dim;
    let mut out = COMMON
        .replace(GRID_LINE, &format!("const GRID_DIM: u32 = {d}u;"))
        .replace(
            LEVEL_LINE,
            &format!("const LEVEL_CELLS: u32 = {}u;", d * d * d),
        )
        .replace(
            CANDIDATES_LINE,
            &format!("const MAX_CANDIDATES: u32 = {}u;", prelude.max_slots),
        )
        .replace(
            CELLS_LINE,
            &format!(
                "const CELLS_PER_SCENE: u32 = {}u;",
                prelude.grid_levels * d * d * d
            ),
        );
    if prelude.precision == Precision::F64 {
        out = out.replace(REAL_LINE, "alias real = f64;");
    }
    for part in parts {
        out.push('\n');
        out.push_str(part);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every composed shader parses and validates with naga, in both precisions (no GPU needed).
    #[test]
    fn composed_shaders_validate_with_naga() {
        for precision in [Precision::F32, Precision::F64] {
            for (name, src) in KERNELS {
                let text = compose(
                    src,
                    Prelude {
                        precision,
                        grid_dim: 64,
                        grid_levels: 2,
                        max_slots: 64,
                    },
                );
                let module = naga::front::wgsl::parse_str(&text).unwrap_or_else(|e| {
                    panic!("{name} ({precision:?}): {}", e.emit_to_string(&text))
                });
                let caps =
                    naga::valid::Capabilities::FLOAT64 | naga::valid::Capabilities::IMMEDIATES;
                naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
                    .validate(&module)
                    .unwrap_or_else(|e| {
                        panic!("{name} ({precision:?}): {}", e.emit_to_string(&text))
                    });
            }
        }
    }
}
