//! A cell's multipole expansion about its centre of mass: mass, centre, and the traceless
//! quadrupole Q_ab = sum m (3 x_a x_b - |x|^2 delta_ab), x = r - centre (the dipole vanishes
//! there). The field at r (R = r - centre, acceleration over G):
//!   a = -M R / |R|^3 + Q R / |R|^5 - (5/2) (R . Q R) R / |R|^7.

use crate::physics::lanes::{F, V};
use glam::DVec3;

/// Q as (xx, yy, zz, xy, xz, yz).
pub type Quadrupole = [f64; 6];

/// Q of a point mass m at offset x from the centre.
pub fn point_quadrupole(m: f64, x: DVec3) -> Quadrupole {
    let r2 = x.length_squared();
    [
        m * (3.0 * x.x * x.x - r2),
        m * (3.0 * x.y * x.y - r2),
        m * (3.0 * x.z * x.z - r2),
        m * 3.0 * x.x * x.y,
        m * 3.0 * x.x * x.z,
        m * 3.0 * x.y * x.z,
    ]
}

pub fn add(a: &mut Quadrupole, b: &Quadrupole) {
    for k in 0..6 {
        a[k] += b[k];
    }
}

fn times(q: &Quadrupole, r: DVec3) -> DVec3 {
    DVec3::new(
        q[0] * r.x + q[3] * r.y + q[4] * r.z,
        q[3] * r.x + q[1] * r.y + q[5] * r.z,
        q[4] * r.x + q[5] * r.y + q[2] * r.z,
    )
}

/// Acceleration over G at offset `r` from a cell of mass `m` and quadrupole `q` (None:
/// monopole only), and the tidal coefficient m / |r|^3.
pub fn field(m: f64, q: Option<&Quadrupole>, r: DVec3) -> (DVec3, f64) {
    let r2 = r.length_squared();
    let inv = 1.0 / r2.sqrt();
    let inv3 = inv * inv * inv;
    let mut a = r * (-m * inv3);
    if let Some(q) = q {
        let qr = times(q, r);
        let inv5 = inv3 * inv * inv;
        a += qr * inv5 - r * (2.5 * r.dot(qr) * inv5 * inv * inv);
    }
    (a, m * inv3)
}

/// `times` for LANES vectors at once (each lane its bits).
#[inline(always)]
fn times_lanes(q: &Quadrupole, r: V) -> V {
    let s = |k: usize| F::splat(q[k]);
    let (xx, yy, zz, xy, xz, yz) = (s(0), s(1), s(2), s(3), s(4), s(5));
    V {
        x: xx * r.x + xy * r.y + xz * r.z,
        y: xy * r.x + yy * r.y + yz * r.z,
        z: xz * r.x + yz * r.y + zz * r.z,
    }
}

/// `field` for LANES offsets at once (each lane the scalar's bits).
#[inline(always)]
pub fn field_lanes(m: f64, q: Option<&Quadrupole>, r: V) -> (V, F) {
    let r2 = r.dot(r);
    let inv = F::splat(1.0) / r2.sqrt();
    let inv3 = inv * inv * inv;
    let mut a = r * (F::splat(-m) * inv3);
    if let Some(q) = q {
        let qr = times_lanes(q, r);
        let inv5 = inv3 * inv * inv;
        a = a + (qr * inv5 - r * (F::splat(2.5) * r.dot(qr) * inv5 * inv * inv));
    }
    (a, F::splat(m) * inv3)
}

/// Potential over G at offset `r` from a cell: -m / |r| - (r . Q r) / (2 |r|^5).
pub fn potential(m: f64, q: Option<&Quadrupole>, r: DVec3) -> f64 {
    let inv = 1.0 / r.length();
    let mut phi = -m * inv;
    if let Some(q) = q {
        let inv5 = inv * inv * inv * inv * inv;
        phi -= 0.5 * r.dot(times(q, r)) * inv5;
    }
    phi
}

/// `potential` for LANES offsets at once (each lane the scalar's bits).
#[inline(always)]
pub fn potential_lanes(m: f64, q: Option<&Quadrupole>, r: V) -> F {
    let inv = F::splat(1.0) / r.length();
    let mut phi = F::splat(-m) * inv;
    if let Some(q) = q {
        let inv5 = inv * inv * inv * inv * inv;
        phi = phi - F::splat(0.5) * r.dot(times_lanes(q, r)) * inv5;
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane field and potential are the scalar ones' bits, lane by lane, with and without a
    /// quadrupole.
    #[test]
    fn the_lane_field_and_potential_give_the_scalar_bits() {
        let mut q = [0.0; 6];
        add(&mut q, &point_quadrupole(3.0, DVec3::new(0.3, -0.7, 0.2)));
        add(&mut q, &point_quadrupole(1.5, DVec3::new(-0.6, 1.4, -0.4)));
        let offsets = [
            DVec3::new(20.0, 1.0, -3.0),
            DVec3::new(-7.5, 12.25, 0.1),
            DVec3::new(1e-3, -4e4, 2.0),
            DVec3::new(0.0, -0.0, 9.0),
        ];
        let r = V::from_fn(|l| offsets[l]);
        for quad in [None, Some(&q)] {
            let (a, tidal) = field_lanes(4.5, quad, r);
            for (l, &offset) in offsets.iter().enumerate() {
                let (want, want_tidal) = field(4.5, quad, offset);
                let bits = |v: DVec3| v.to_array().map(f64::to_bits);
                assert_eq!(bits(a.lane(l)), bits(want), "lane {l}");
                assert_eq!(tidal.0[l].to_bits(), want_tidal.to_bits(), "lane {l}");
                let phi = potential_lanes(4.5, quad, r).0[l];
                assert_eq!(
                    phi.to_bits(),
                    potential(4.5, quad, offset).to_bits(),
                    "lane {l}"
                );
            }
        }
    }

    /// Two masses on the x axis: the quadrupole field matches the exact field to the order
    /// the expansion promises ((size / distance)^3 relative).
    #[test]
    fn the_quadrupole_field_approximates_two_points() {
        let (m, h) = (1.0, 1.0);
        let pts = [DVec3::new(-h, 0.0, 0.0), DVec3::new(h, 0.0, 0.0)];
        let mut q = [0.0; 6];
        for p in pts {
            add(&mut q, &point_quadrupole(m, p));
        }
        for dir in [DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.5).normalize()] {
            let r = dir * 20.0;
            let exact: DVec3 = pts
                .iter()
                .map(|&p| -(r - p) * (m / (r - p).length().powi(3)))
                .sum();
            let (mono, _) = field(2.0 * m, None, r);
            let (quad, _) = field(2.0 * m, Some(&q), r);
            let (em, eq) = ((mono - exact).length(), (quad - exact).length());
            assert!(
                eq < 0.02 * em,
                "{dir}: monopole error {em:e}, quadrupole {eq:e}"
            );
            // The next term, the hexadecapole: 5 (h / r)^4 = 3.1e-5 on the axis.
            assert!(eq < 4e-5 * exact.length(), "{dir}: {eq:e}");
        }
    }
}
