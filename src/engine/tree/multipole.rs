//! A cell's multipole expansion about its centre of mass: mass, centre, and the traceless
//! quadrupole Q_ab = sum m (3 x_a x_b - |x|^2 delta_ab), x = r - centre (the dipole vanishes
//! there). The field at r (R = r - centre, acceleration over G):
//!   a = -M R / |R|^3 + Q R / |R|^5 - (5/2) (R . Q R) R / |R|^7.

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

#[cfg(test)]
mod tests {
    use super::*;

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
