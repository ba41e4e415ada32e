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
pub const INTEGRATE: &[&str] = &[LEAPFROG, INTEGRATE_MAIN];
pub const TREE_PLAN: &str = include_str!("../../../shaders/tree_plan.wgsl");
pub const TREE_BUILD: &str = include_str!("../../../shaders/tree_build.wgsl");
pub const TREE_WALK: &str = include_str!("../../../shaders/tree_walk.wgsl");
/// The tree walk: the direct sum's module (its bindings and `store`), then the walk.
pub const GRAVITY_TREE: &[&str] = &[GRAVITY, TREE_WALK];
pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");
pub const SCENE_LOOP_MAIN: &str = include_str!("../../../shaders/scene_loop.wgsl");
/// The scene-loop kernel: the step arithmetic, the pair law, the per-particle sum, then the loop
/// over steps.
pub const SCENE_LOOP: &[&str] = &[LEAPFROG, CONTACT_LAW, CONTACT_SUM, SCENE_LOOP_MAIN];

/// Every kernel source, by name (for the naga validation test and for errors).
pub const KERNELS: [(&str, &[&str]); 9] = [
    ("grid", &[GRID]),
    ("gravity", &[GRAVITY]),
    ("contacts", CONTACTS),
    ("integrate", INTEGRATE),
    ("reduce", &[REDUCE]),
    ("scene_loop", SCENE_LOOP),
    ("tree_plan", &[TREE_PLAN]),
    ("tree_build", &[TREE_BUILD]),
    ("gravity_tree", GRAVITY_TREE),
];

const REAL_LINE: &str = "alias real = f32;";

/// The prelude with the chosen precision, then the kernel's parts in order.
pub fn compose(parts: &[&str], precision: Precision) -> String {
    assert!(
        COMMON.contains(REAL_LINE),
        "common.wgsl must declare `{REAL_LINE}`"
    );
    let prelude = match precision {
        Precision::F32 => COMMON.to_string(),
        Precision::F64 => COMMON.replace(REAL_LINE, "alias real = f64;"),
    };
    let mut out = prelude;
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
                let text = compose(src, precision);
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
