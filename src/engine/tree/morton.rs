//! Morton (Z-order) keys: 21 bits per axis interleaved into 63, so that sorting particles by key
//! puts every octree cell's particles in one contiguous run.

use glam::DVec3;

/// Bits per axis; a key's cell at level L (0 = the root) is its top 3 L bits.
pub const BITS: u32 = 21;

/// Spread the low 21 bits of `v` so that bit b lands at bit 3 b.
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    x = (x | (x << 2)) & 0x1249249249249249;
    x
}

/// The key of `p` in the cube [lo, lo + side)^3: x in the lowest bit of each triple.
pub fn key(p: DVec3, lo: DVec3, side: f64) -> u64 {
    let cells = (1u64 << BITS) as f64;
    let q =
        |x: f64, l: f64| (((x - l) / side * cells).floor().max(0.0) as u64).min((1 << BITS) - 1);
    spread(q(p.x, lo.x)) | (spread(q(p.y, lo.y)) << 1) | (spread(q(p.z, lo.z)) << 2)
}

/// The octant (0..8) of a key at `level` (1 = the root's children).
pub fn octant(key: u64, level: u32) -> u32 {
    ((key >> (3 * (BITS - level))) & 7) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_interleave_the_axes() {
        let (lo, side) = (DVec3::ZERO, (1u64 << BITS) as f64);
        assert_eq!(key(DVec3::new(1.0, 0.0, 0.0), lo, side), 0b001);
        assert_eq!(key(DVec3::new(0.0, 1.0, 0.0), lo, side), 0b010);
        assert_eq!(key(DVec3::new(0.0, 0.0, 1.0), lo, side), 0b100);
        assert_eq!(key(DVec3::new(3.0, 0.0, 0.0), lo, side), 0b1001);
        let top = key(DVec3::splat(side - 0.5), lo, side);
        assert_eq!(top, (1u64 << 63) - 1);
        assert_eq!(octant(top, 1), 7);
        // Outside the cube: clamped to the edge cells, never wrapped.
        assert_eq!(key(DVec3::splat(-5.0), lo, side), 0);
        assert_eq!(key(DVec3::splat(2.0 * side), lo, side), top);
    }
}
