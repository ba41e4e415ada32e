//! Numbers and vectors of LANES independent f64 values, for running one formula on several
//! inputs at once. Each operation is the plain IEEE operation lane by lane (no fused multiply-add,
//! no reassociation), so a lane holds exactly the bits the scalar formula would give; written as
//! short loops over arrays, they compile to the processor's vector instructions (two lanes per SSE2
//! instruction, four per AVX2 one) wherever the caller is compiled for them.

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

pub const LANES: usize = 4;

/// `[e(0), e(1), e(2), e(3)]` written out, so that no lane loop is left to a call the
/// optimiser might not inline.
macro_rules! each {
    ($l:ident => $e:expr) => {
        [
            {
                let $l = 0;
                $e
            },
            {
                let $l = 1;
                $e
            },
            {
                let $l = 2;
                $e
            },
            {
                let $l = 3;
                $e
            },
        ]
    };
}
pub(crate) use each;

/// LANES f64 values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F(pub [f64; LANES]);

/// LANES truth values, the result of a comparison: all bits set for true, none for false (the
/// form vector compares give, so choosing by it is a bitwise blend).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct M(pub [u64; LANES]);

/// LANES 3-vectors, one component per array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl F {
    #[inline(always)]
    pub fn splat(v: f64) -> F {
        F([v; LANES])
    }
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> f64) -> F {
        F(each!(l => f(l)))
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F {
        F(each!(l => f(self.0[l])))
    }
    #[inline(always)]
    fn zip(self, o: F, f: impl Fn(f64, f64) -> f64) -> F {
        F(each!(l => f(self.0[l], o.0[l])))
    }
    #[inline(always)]
    fn test(self, o: F, f: impl Fn(f64, f64) -> bool) -> M {
        M(each!(l => mask(f(self.0[l], o.0[l]))))
    }
    #[inline(always)]
    pub fn sqrt(self) -> F {
        self.map(f64::sqrt)
    }
    /// `f64::powi(x, 2)` lane by lane.
    #[inline(always)]
    pub fn squared(self) -> F {
        self.map(|a| a.powi(2))
    }
    #[inline(always)]
    pub fn abs(self) -> F {
        self.map(f64::abs)
    }
    /// `f64::min` lane by lane (a NaN lane takes the other value, as the scalar does).
    #[inline(always)]
    pub fn min(self, o: F) -> F {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    pub fn max(self, o: F) -> F {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    pub fn gt(self, o: F) -> M {
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    pub fn lt(self, o: F) -> M {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    pub fn le(self, o: F) -> M {
        self.test(o, |a, b| a <= b)
    }
    #[inline(always)]
    pub fn is_finite(self) -> M {
        M(each!(l => mask(self.0[l].is_finite())))
    }
}

#[inline(always)]
fn mask(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

impl M {
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> bool) -> M {
        M(each!(l => mask(f(l))))
    }
    #[inline(always)]
    pub fn and(self, o: M) -> M {
        M(each!(l => self.0[l] & o.0[l]))
    }
    #[inline(always)]
    pub fn get(self, l: usize) -> bool {
        self.0[l] != 0
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().all(|&b| b != 0)
    }
    /// Lane by lane: `a` where true, `b` where false (a bitwise blend: every bit of the
    /// chosen value is kept).
    #[inline(always)]
    pub fn select(self, a: F, b: F) -> F {
        let m = self.0;
        F(each!(l => f64::from_bits((a.0[l].to_bits() & m[l]) | (b.0[l].to_bits() & !m[l]))))
    }
    #[inline(always)]
    pub fn select_v(self, a: V, b: V) -> V {
        V {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(each!(l => self.0[l] $op o.0[l]))
            }
        }
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V { x: self.x $op o.x, y: self.y $op o.y, z: self.z $op o.z }
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);

impl Mul for F {
    type Output = F;
    #[inline(always)]
    fn mul(self, o: F) -> F {
        self.zip(o, |a, b| a * b)
    }
}

impl Div for F {
    type Output = F;
    #[inline(always)]
    fn div(self, o: F) -> F {
        self.zip(o, |a, b| a / b)
    }
}

impl Neg for F {
    type Output = F;
    #[inline(always)]
    fn neg(self) -> F {
        self.map(|a| -a)
    }
}

/// A vector times a number per lane (each component times it, as glam's `f64 * DVec3`).
impl Mul<F> for V {
    type Output = V;
    #[inline(always)]
    fn mul(self, s: F) -> V {
        V {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

/// Each component divided by the lane's number (glam's `DVec3 / f64`).
impl Div<F> for V {
    type Output = V;
    #[inline(always)]
    fn div(self, s: F) -> V {
        V {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
}

impl V {
    pub const ZERO: V = V {
        x: F([0.0; LANES]),
        y: F([0.0; LANES]),
        z: F([0.0; LANES]),
    };

    /// The same vector in every lane.
    #[inline(always)]
    pub fn splat(v: DVec3) -> V {
        V {
            x: F::splat(v.x),
            y: F::splat(v.y),
            z: F::splat(v.z),
        }
    }
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> DVec3) -> V {
        let v: [DVec3; LANES] = each!(l => f(l));
        V {
            x: F::from_fn(|l| v[l].x),
            y: F::from_fn(|l| v[l].y),
            z: F::from_fn(|l| v[l].z),
        }
    }
    #[inline(always)]
    pub fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// glam's order: (x x' + y y') + z z'.
    #[inline(always)]
    pub fn dot(self, o: V) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// glam's order for every component.
    #[inline(always)]
    pub fn cross(self, o: V) -> V {
        V {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    #[inline(always)]
    pub fn length(self) -> F {
        self.dot(self).sqrt()
    }
    /// glam's `normalize_or_zero`: times the reciprocal length, zero where that is not finite
    /// and positive.
    #[inline(always)]
    pub fn normalize_or_zero(self) -> V {
        let rcp = F::splat(1.0) / self.length();
        let ok = rcp.is_finite().and(rcp.gt(F::splat(0.0)));
        ok.select_v(self * rcp, V::ZERO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane is the scalar glam result, bit for bit, on awkward values too.
    #[test]
    fn lanes_give_glams_bits() {
        let vs = [
            DVec3::new(1.0, -2.5e-3, 7.0e8),
            DVec3::new(0.0, -0.0, 0.0),
            DVec3::new(1e-300, 3e-310, -1e-320),
            DVec3::new(-119.0, 3.3333333333, 1.0 / 3.0),
        ];
        let ws = [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(5.0, 0.0, -1.0),
            DVec3::new(1e10, -1e-10, 2.0),
            DVec3::new(-0.0, 9.0, 1e-5),
        ];
        let (a, b) = (V::from_fn(|l| vs[l]), V::from_fn(|l| ws[l]));
        for l in 0..LANES {
            let (v, w) = (vs[l], ws[l]);
            assert_eq!(a.dot(b).0[l].to_bits(), v.dot(w).to_bits());
            assert_eq!(a.cross(b).lane(l), v.cross(w));
            assert_eq!(a.length().0[l].to_bits(), v.length().to_bits());
            let (n, m) = (a.normalize_or_zero().lane(l), v.normalize_or_zero());
            assert_eq!(
                n.to_array().map(f64::to_bits),
                m.to_array().map(f64::to_bits)
            );
        }
    }
}
