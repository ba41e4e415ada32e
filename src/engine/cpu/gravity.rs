//! Direct-sum self-gravity within each scene, the CPU twin of `shaders/gravity.wgsl`.
//! a_i = G sum_j m_j (r_j - r_i) / max(d, s_i + s_j)^3, summed in j order (docs/MODEL.md sec. 6).
//!
//! Speed without giving up the order: LANES particles i share one pass over j, each lane keeping
//! its own sum in j order, so the compiler can vectorize across lanes (not across j, which would
//! reassociate the sum) and every lane gets the bits the scalar loop would give.
//!
//! With `gravity.split` = S each body's sum runs over S contiguous chunks of its scene, and the
//! chunk sums are added in chunk order: what S GPU threads per body compute (`partial_sums` and
//! `combine` in shaders/gravity.wgsl).

use crate::engine::Ensemble;
use glam::DVec3;

pub const LANES: usize = 4;

/// Positions, radii and masses split into plain arrays, the layout the lanes stream through.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub r: Vec<f64>,
    pub m: Vec<f64>,
}

impl Columns {
    pub fn fill(&mut self, e: &Ensemble, pos: &[DVec3]) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.x.extend(pos.iter().map(|p| p.x));
        self.y.extend(pos.iter().map(|p| p.y));
        self.z.extend(pos.iter().map(|p| p.z));
        if self.r.len() != e.len() {
            self.r = e.radius.clone();
            self.m = e.mass.clone();
        }
    }
}

/// Gravitational acceleration of particle i, j in increasing order (the plain reference form).
pub fn acceleration(e: &Ensemble, pos: &[DVec3], i: usize) -> DVec3 {
    let k = e.scene_of[i] as usize;
    let Some(g) = e.scenes[k].gravity else {
        return DVec3::ZERO;
    };
    let ri = pos[i];
    let si = e.radius[i];
    let mut total = DVec3::ZERO;
    for c in 0..e.gravity_split as usize {
        let mut a = DVec3::ZERO;
        for j in e.gravity_chunk(k, c) {
            if j == i {
                continue;
            }
            let rho = pos[j] - ri;
            let d = rho.length().max(si + e.radius[j]);
            a += rho * (e.mass[j] / (d * d * d));
        }
        total = if c == 0 { a } else { total + a };
    }
    total * g
}

/// Accelerations of the LANES particles starting at `i0` (all in one scene; lanes past the scene
/// end repeat its last particle and are ignored by the caller). Bit-identical to `acceleration`:
/// for j == i the difference is +0 and adds nothing. With `TIDAL` each lane also sums its tidal
/// coefficient G sum_j m_j / max(d, s)^3 (the gravity budget's, src/engine/gravity_budget.rs)
/// beside the acceleration, which keeps its bits.
pub fn acceleration_block<const TIDAL: bool>(
    e: &Ensemble,
    c: &Columns,
    i0: usize,
) -> ([DVec3; LANES], [f64; LANES]) {
    let k = e.scene_of[i0] as usize;
    let Some(g) = e.scenes[k].gravity else {
        return ([DVec3::ZERO; LANES], [0.0; LANES]);
    };
    let end = e.scene_range(k).end;
    let lane = |l: usize| (i0 + l).min(end - 1);
    let (mut xi, mut yi, mut zi, mut si) = ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        (xi[l], yi[l], zi[l], si[l]) = (c.x[lane(l)], c.y[lane(l)], c.z[lane(l)], c.r[lane(l)]);
    }
    let (mut ax, mut ay, mut az) = ([0.0f64; LANES], [0.0f64; LANES], [0.0f64; LANES]);
    let mut tidal = [0.0f64; LANES];
    for part in 0..e.gravity_split as usize {
        let (mut px, mut py, mut pz) = ([0.0f64; LANES], [0.0f64; LANES], [0.0f64; LANES]);
        let mut pt = [0.0f64; LANES];
        for j in e.gravity_chunk(k, part) {
            let (xj, yj, zj, rj, mj) = (c.x[j], c.y[j], c.z[j], c.r[j], c.m[j]);
            for l in 0..LANES {
                let (dx, dy, dz) = (xj - xi[l], yj - yi[l], zj - zi[l]);
                let d = (dx * dx + dy * dy + dz * dz).sqrt().max(si[l] + rj);
                let w = mj / (d * d * d);
                px[l] += dx * w;
                py[l] += dy * w;
                pz[l] += dz * w;
                // The acceleration's self term is +0; the tidal sum must skip it.
                if TIDAL && j != i0 + l {
                    pt[l] += w;
                }
            }
        }
        // The chunks' sums in chunk order (the first taken as is, so split 1 is the plain sum).
        for l in 0..LANES {
            if part == 0 {
                (ax[l], ay[l], az[l]) = (px[l], py[l], pz[l]);
                tidal[l] = pt[l];
            } else {
                ax[l] += px[l];
                ay[l] += py[l];
                az[l] += pz[l];
                tidal[l] += pt[l];
            }
        }
    }
    (
        std::array::from_fn(|l| DVec3::new(ax[l], ay[l], az[l]) * g),
        std::array::from_fn(|l| tidal[l] * g),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_give_the_scalar_bits() {
        let json = r#"{ "name": "c", "dt": 1.0, "contact": { "enabled": false },
            "species": [ { "name": "a", "count": 37, "radius": 40.0, "density": 3000.0 },
                         { "name": "b", "count": 30, "radius": 80.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 1500.0, "seed": 4 } }"#;
        let cfg = crate::config::parse_scene(json, "t").unwrap();
        let s = crate::scene::resolve(&cfg, std::path::Path::new("."), "t").unwrap();
        let mut split = s.clone();
        split.gravity_split = 5;
        for e in [
            Ensemble::new(vec![s.clone(), s.clone()]).unwrap(),
            Ensemble::new(vec![split.clone(), split]).unwrap(),
        ] {
            check_lanes(&e);
        }
    }

    fn check_lanes(e: &Ensemble) {
        let e = e.clone();
        let pos = e.initial_state().pos;
        let mut c = Columns::default();
        c.fill(&e, &pos);
        for k in 0..2 {
            let r = e.scene_range(k);
            for i0 in r.clone().step_by(LANES) {
                let (block, _) = acceleration_block::<false>(&e, &c, i0);
                let (with_tidal, tidal) = acceleration_block::<true>(&e, &c, i0);
                assert_eq!(block, with_tidal, "the tidal sum changes no acceleration");
                for (l, lane) in block.iter().enumerate().take(r.end - i0) {
                    assert_eq!(*lane, acceleration(&e, &pos, i0 + l), "particle {}", i0 + l);
                    assert!(
                        tidal[l] > 0.0,
                        "particle {} has a tidal coefficient",
                        i0 + l
                    );
                }
            }
        }
    }
}
