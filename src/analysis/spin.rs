//! The rotation of a pile about a chosen axis through its centre of mass, and its shape: what a
//! spin-up protocol step sets and what its series columns record.
//!
//! For the free particles (fixed ones are walls, not pile), with c and u the mass-weighted
//! centre and velocity, a the unit axis and I_i = 0.4 m_i R_i^2:
//! - moment of inertia about the axis: I = sum m_i |r_perp|^2 + sum I_i, r_perp the part of
//!   r_i - c across the axis;
//! - angular momentum along it: L = sum m_i ((r_i - c) x (v_i - u)) . a + sum I_i w_i . a;
//! - the pile's spin rate w = L / I and period 2 pi / w.
//!
//! Setting the spin to w' adds the rigid rotation (w' - w) a x (r_i - c) to every velocity and
//! (w' - w) a to every particle spin: afterwards L / I is w' (to round-off), and relative motion
//! between grains, so every contact's spring, is unchanged.

use crate::scene::Scene;
use glam::{DMat3, DVec3};

/// Spin and shape of one pile at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpinSample {
    /// 2 pi / (L / I) in s; infinite for a pile at rest about the axis.
    pub period: f64,
    /// Axis ratios of the mass within the shedding radius, from the eigenvalues of its second
    /// moments (for an ellipsoid a >= b >= c they are proportional to a^2, b^2, c^2).
    pub b_over_a: f64,
    pub c_over_a: f64,
    /// Fraction of the free mass farther than the shedding radius from the centre of mass.
    pub mass_beyond: f64,
}

pub const CSV_HEADER: &str = "spin_period,axis_b_over_a,axis_c_over_a,mass_beyond";

pub fn csv_fields(s: Option<&SpinSample>) -> String {
    match s {
        None => ",,,".into(),
        Some(s) => format!(
            "{},{},{},{}",
            s.period, s.b_over_a, s.c_over_a, s.mass_beyond
        ),
    }
}

/// Mass-weighted centre and velocity of the free particles of `scene`.
fn centre(scene: &Scene, pos: &[DVec3], vel: &[DVec3]) -> (DVec3, DVec3) {
    let (mut m, mut c, mut u) = (0.0, DVec3::ZERO, DVec3::ZERO);
    for i in (0..pos.len()).filter(|&i| !scene.particles.fixed[i]) {
        let mi = scene.mass(i);
        m += mi;
        c += mi * pos[i];
        u += mi * vel[i];
    }
    (c / m, u / m)
}

/// (L, I) about `axis` (unit) through the centre of mass.
pub fn angular_momentum_and_inertia(
    scene: &Scene,
    pos: &[DVec3],
    vel: &[DVec3],
    spin: &[DVec3],
    axis: DVec3,
) -> (f64, f64) {
    let (c, u) = centre(scene, pos, vel);
    let (mut l, mut inertia) = (0.0, 0.0);
    for i in (0..pos.len()).filter(|&i| !scene.particles.fixed[i]) {
        let (m, r) = (scene.mass(i), scene.radius(i));
        let d = pos[i] - c;
        let across = d - d.dot(axis) * axis;
        let own = 0.4 * m * r * r;
        inertia += m * across.length_squared() + own;
        l += m * d.cross(vel[i] - u).dot(axis) + own * spin[i].dot(axis);
    }
    (l, inertia)
}

/// New velocities and spins that give the pile the spin rate `omega` about `axis` (unit),
/// everything else as it was.
pub fn set_spin_rate(
    scene: &Scene,
    pos: &[DVec3],
    vel: &[DVec3],
    spin: &[DVec3],
    axis: DVec3,
    omega: f64,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let (l, inertia) = angular_momentum_and_inertia(scene, pos, vel, spin, axis);
    let dw = omega - l / inertia;
    let (c, _) = centre(scene, pos, vel);
    let mut v = vel.to_vec();
    let mut w = spin.to_vec();
    for i in (0..pos.len()).filter(|&i| !scene.particles.fixed[i]) {
        v[i] += dw * axis.cross(pos[i] - c);
        w[i] += dw * axis;
    }
    (v, w)
}

/// The axis a spin-up step names: Some(unit vector), or None for "largest_inertia".
pub fn fixed_axis(a: &crate::config::SpinAxis) -> Option<DVec3> {
    match a {
        crate::config::SpinAxis::Fixed(v) => Some(DVec3::from_array(*v).normalize()),
        crate::config::SpinAxis::Named(_) => None,
    }
}

/// The pile's principal axis of largest moment of inertia (grain inertia included), pointing
/// along its angular momentum (or, for a pile at rest, with its largest component positive).
pub fn largest_inertia_axis(scene: &Scene, pos: &[DVec3], vel: &[DVec3], spin: &[DVec3]) -> DVec3 {
    let (c, u) = centre(scene, pos, vel);
    let mut t = DMat3::ZERO;
    let mut l = DVec3::ZERO;
    for i in (0..pos.len()).filter(|&i| !scene.particles.fixed[i]) {
        let (m, r) = (scene.mass(i), scene.radius(i));
        let d = pos[i] - c;
        let own = 0.4 * m * r * r;
        t += DMat3::from_diagonal(DVec3::splat(m * d.length_squared() + own))
            - DMat3::from_cols(d * d.x, d * d.y, d * d.z) * m;
        l += m * d.cross(vel[i] - u) + own * spin[i];
    }
    let largest = eigenvalues(t)[0];
    let a = t - DMat3::from_diagonal(DVec3::splat(largest));
    let rows = [a.row(0), a.row(1), a.row(2)];
    let axis = [
        rows[0].cross(rows[1]),
        rows[0].cross(rows[2]),
        rows[1].cross(rows[2]),
    ]
    .into_iter()
    .max_by(|x, y| x.length_squared().total_cmp(&y.length_squared()))
    .filter(|v| v.length_squared() > 0.0)
    .map(|v| v.normalize())
    .unwrap_or(DVec3::Z);
    let along = if l.length_squared() > 0.0 {
        l.dot(axis)
    } else {
        axis.max_element() + axis.min_element()
    };
    if along < 0.0 {
        -axis
    } else {
        axis
    }
}

/// Eigenvalues of a symmetric 3x3 matrix, largest first (the trigonometric closed form).
fn eigenvalues(m: DMat3) -> [f64; 3] {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let p1 = a.y * a.y + a.z * a.z + b.z * b.z;
    let q = (a.x + b.y + c.z) / 3.0;
    if p1 == 0.0 {
        let mut e = [a.x, b.y, c.z];
        e.sort_by(|x, y| y.total_cmp(x));
        return e;
    }
    let p2 = (a.x - q).powi(2) + (b.y - q).powi(2) + (c.z - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let bm = (m - DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
    let r = (bm.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [e1, 3.0 * q - e1 - e3, e3]
}

pub fn sample(
    scene: &Scene,
    pos: &[DVec3],
    vel: &[DVec3],
    spin: &[DVec3],
    axis: DVec3,
    shed_radius: f64,
) -> SpinSample {
    let (l, inertia) = angular_momentum_and_inertia(scene, pos, vel, spin, axis);
    let (c, _) = centre(scene, pos, vel);
    let (mut total, mut beyond) = (0.0, 0.0);
    let mut second = DMat3::ZERO;
    let mut held = 0.0;
    for i in (0..pos.len()).filter(|&i| !scene.particles.fixed[i]) {
        let m = scene.mass(i);
        let d = pos[i] - c;
        total += m;
        if d.length() > shed_radius {
            beyond += m;
        } else {
            held += m;
            second += DMat3::from_cols(d * d.x, d * d.y, d * d.z) * m;
        }
    }
    let [e1, e2, e3] = eigenvalues(second * (1.0 / held.max(f64::MIN_POSITIVE)));
    let omega = l / inertia;
    SpinSample {
        period: 2.0 * std::f64::consts::PI / omega.abs(),
        b_over_a: (e2 / e1).max(0.0).sqrt(),
        c_over_a: (e3 / e1).max(0.0).sqrt(),
        mass_beyond: beyond / total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An elongated cloud (long along x, flat along z): the largest-inertia axis is z.
    #[test]
    fn the_largest_inertia_axis_of_a_flattened_cloud() {
        let cfg = crate::config::parse_scene(
            r#"{ "name": "t", "dt": 1e-4, "contact": { "k_n": 1e9, "eps_n": 0.5 },
                 "species": [ { "name": "s", "radius": 1.0, "density": 1000.0 } ],
                 "particles": { "list": [
                   { "species": "s", "pos": [-30, 0, 0] }, { "species": "s", "pos": [30, 0, 0] },
                   { "species": "s", "pos": [0, -10, 0] }, { "species": "s", "pos": [0, 10, 0] },
                   { "species": "s", "pos": [0, 0, -3] }, { "species": "s", "pos": [0, 0, 3] } ] } }"#,
            "t.json",
        )
        .unwrap();
        let s = crate::scene::resolve(&cfg, std::path::Path::new("."), "t.json").unwrap();
        let p = &s.particles;
        let a = largest_inertia_axis(&s, &p.pos, &p.vel, &p.spin);
        assert!((a - DVec3::Z).length() < 1e-12, "{a}");
    }

    #[test]
    fn eigenvalues_of_a_rotated_diagonal_matrix() {
        let rot = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1);
        let m = rot * DMat3::from_diagonal(DVec3::new(9.0, 4.0, 1.0)) * rot.transpose();
        let e = eigenvalues(m);
        for (got, want) in e.iter().zip([9.0, 4.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
        assert_eq!(
            eigenvalues(DMat3::from_diagonal(DVec3::new(1.0, 3.0, 2.0))),
            [3.0, 2.0, 1.0]
        );
    }
}
