//! Direct-sum self-gravity within each scene, the CPU twin of `shaders/gravity.wgsl`.
//! a_i = sum_j G m_j (r_j - r_i) / max(d, s_i + s_j)^3, summed in j order (physics.md sec. 6).

use crate::engine::Ensemble;
use glam::DVec3;

/// Gravitational acceleration of particle i, j in increasing order.
pub fn acceleration(e: &Ensemble, pos: &[DVec3], i: usize) -> DVec3 {
    let k = e.scene_of[i] as usize;
    let Some(g) = e.scenes[k].gravity else {
        return DVec3::ZERO;
    };
    let ri = pos[i];
    let si = e.radius[i];
    let mut a = DVec3::ZERO;
    for j in e.scene_range(k) {
        if j == i {
            continue;
        }
        let rho = pos[j] - ri;
        let d = rho.length().max(si + e.radius[j]);
        a += rho * (e.mass[j] / (d * d * d));
    }
    a * g
}
