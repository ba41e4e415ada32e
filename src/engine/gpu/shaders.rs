//! Shader composition: the common prelude followed by one kernel, with the force precision
//! chosen by rewriting the prelude's `alias real` line.

use super::Precision;

pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");
pub const GRID: &str = include_str!("../../../shaders/grid.wgsl");
pub const GRAVITY: &str = include_str!("../../../shaders/gravity.wgsl");
pub const CONTACTS: &str = include_str!("../../../shaders/contacts.wgsl");
pub const INTEGRATE: &str = include_str!("../../../shaders/integrate.wgsl");
pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");
pub const SCENE_LOOP: &str = include_str!("../../../shaders/scene_loop.wgsl");

/// Every kernel source, by name (for the naga validation test and for errors).
pub const KERNELS: [(&str, &str); 6] = [
    ("grid", GRID),
    ("gravity", GRAVITY),
    ("contacts", CONTACTS),
    ("integrate", INTEGRATE),
    ("reduce", REDUCE),
    ("scene_loop", SCENE_LOOP),
];

const REAL_LINE: &str = "alias real = f32;";

pub fn compose(kernel: &str, precision: Precision) -> String {
    assert!(
        COMMON.contains(REAL_LINE),
        "common.wgsl must declare `{REAL_LINE}`"
    );
    let prelude = match precision {
        Precision::F32 => COMMON.to_string(),
        Precision::F64 => COMMON.replace(REAL_LINE, "alias real = f64;"),
    };
    format!("{prelude}\n{kernel}")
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
