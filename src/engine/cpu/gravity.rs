//! Direct-sum self-gravity within each scene, the CPU twin of `shaders/gravity.wgsl`.
//! a_i = G sum_j m_j (r_j - r_i) / max(d, s_i + s_j)^3, summed in j order (docs/MODEL.md sec. 6).
//!
//! Speed without giving up the order: LANES particles i share one pass over j, each lane keeping
//! its own sum in j order, so the compiler can vectorize across lanes (not across j, which would
//! reassociate the sum) and every lane gets the bits the scalar loop would give. The same loop is
//! compiled for the widest vector unit the processor has (AVX-512, AVX2, else SSE2) and chosen at
//! run time: IEEE square roots and divisions give the same bits at every width, and no operation
//! is fused, so the bits do not depend on the processor.
//!
//! With `gravity.split` = S each body's sum runs over S contiguous chunks of its scene, and the
//! chunk sums are added in chunk order: what S GPU threads per body compute (`partial_sums` and
//! `combine` in shaders/gravity.wgsl).

use crate::engine::Ensemble;
use crate::scene::GravityMethod;
use glam::DVec3;

pub const LANES: usize = 8;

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

/// As `acceleration_block`, for a scene whose gravity is a tree (`gravity.method`): the lanes
/// read the tree's field over G of the scene (`field`, by scene-local id; the scene starts at
/// ensemble id `start`).
pub fn tree_block(
    field: &[(DVec3, f64)],
    g: f64,
    start: usize,
    i0: usize,
) -> ([DVec3; LANES], [f64; LANES]) {
    let last = field.len() - 1;
    let mut a = [DVec3::ZERO; LANES];
    let mut tidal = [0.0; LANES];
    for l in 0..LANES {
        let (al, tl) = field[(i0 - start + l).min(last)];
        (a[l], tidal[l]) = (al * g, tl * g);
    }
    (a, tidal)
}

/// Accelerations of the LANES particles starting at `i0` (all in one scene; lanes past the scene
/// end repeat its last particle and are ignored by the caller). Bit-identical to `acceleration`:
/// for j == i the difference is +0 and adds nothing. With `tidal` each lane also sums its tidal
/// coefficient G sum_j m_j / max(d, s)^3 (the gravity budget's, src/engine/gravity_budget.rs)
/// beside the acceleration, which keeps its bits.
pub fn acceleration_block(
    e: &Ensemble,
    c: &Columns,
    i0: usize,
    tidal: bool,
) -> ([DVec3; LANES], [f64; LANES]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has the feature the function is compiled for.
            return unsafe { wide::avx512(e, c, i0, tidal) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { wide::avx2(e, c, i0, tidal) };
        }
    }
    if tidal {
        lanes::<true>(e, c, i0)
    } else {
        lanes::<false>(e, c, i0)
    }
}

/// The lane loop for wider vector units: AVX-512 written out (the compiler's own vectorization
/// of `lanes` shuffles between register widths), AVX2 compiled from `lanes`.
#[cfg(target_arch = "x86_64")]
mod wide {
    use super::*;
    use std::arch::x86_64::*;

    /// `lanes` with one 8-wide register per quantity: the same operations in the same order
    /// (no fused multiply-add), so the same bits.
    #[target_feature(enable = "avx512f")]
    pub fn avx512(
        e: &Ensemble,
        c: &Columns,
        i0: usize,
        tidal: bool,
    ) -> ([DVec3; LANES], [f64; LANES]) {
        let k = e.scene_of[i0] as usize;
        let Some(g) = e.scenes[k].gravity else {
            return ([DVec3::ZERO; LANES], [0.0; LANES]);
        };
        let end = e.scene_range(k).end;
        let lane: [usize; LANES] = std::array::from_fn(|l| (i0 + l).min(end - 1));
        let gather = |v: &[f64]| {
            let a: [f64; LANES] = std::array::from_fn(|l| v[lane[l]]);
            // SAFETY: `a` holds LANES = 8 f64.
            unsafe { _mm512_loadu_pd(a.as_ptr()) }
        };
        let (xi, yi, zi, si) = (gather(&c.x), gather(&c.y), gather(&c.z), gather(&c.r));
        let ids: [i64; LANES] = std::array::from_fn(|l| (i0 + l) as i64);
        // SAFETY: `ids` holds 8 i64.
        let ids = unsafe { _mm512_loadu_si512(ids.as_ptr().cast()) };
        let zero = _mm512_setzero_pd();
        let (mut ax, mut ay, mut az, mut at) = (zero, zero, zero, zero);
        for part in 0..e.gravity_split as usize {
            let (mut px, mut py, mut pz, mut pt) = (zero, zero, zero, zero);
            let r = e.gravity_chunk(k, part);
            let (x, y, z) = (&c.x[r.clone()], &c.y[r.clone()], &c.z[r.clone()]);
            let (rad, m) = (&c.r[r.clone()], &c.m[r.clone()]);
            for (o, j) in r.enumerate() {
                let dx = _mm512_sub_pd(_mm512_set1_pd(x[o]), xi);
                let dy = _mm512_sub_pd(_mm512_set1_pd(y[o]), yi);
                let dz = _mm512_sub_pd(_mm512_set1_pd(z[o]), zi);
                let r2 = _mm512_add_pd(
                    _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                    _mm512_mul_pd(dz, dz),
                );
                // max returns its second operand where the first is NaN, as f64::max does.
                let d = _mm512_max_pd(
                    _mm512_sqrt_pd(r2),
                    _mm512_add_pd(si, _mm512_set1_pd(rad[o])),
                );
                let w = _mm512_div_pd(_mm512_set1_pd(m[o]), _mm512_mul_pd(_mm512_mul_pd(d, d), d));
                px = _mm512_add_pd(px, _mm512_mul_pd(dx, w));
                py = _mm512_add_pd(py, _mm512_mul_pd(dy, w));
                pz = _mm512_add_pd(pz, _mm512_mul_pd(dz, w));
                if tidal {
                    let others = _mm512_cmpneq_epi64_mask(ids, _mm512_set1_epi64(j as i64));
                    pt = _mm512_mask_add_pd(pt, others, pt, w);
                }
            }
            if part == 0 {
                (ax, ay, az, at) = (px, py, pz, pt);
            } else {
                ax = _mm512_add_pd(ax, px);
                ay = _mm512_add_pd(ay, py);
                az = _mm512_add_pd(az, pz);
                at = _mm512_add_pd(at, pt);
            }
        }
        let out = |v: __m512d| {
            let mut a = [0.0; LANES];
            // SAFETY: `a` holds 8 f64.
            unsafe { _mm512_storeu_pd(a.as_mut_ptr(), v) };
            a
        };
        let (ax, ay, az, at) = (out(ax), out(ay), out(az), out(at));
        (
            std::array::from_fn(|l| DVec3::new(ax[l], ay[l], az[l]) * g),
            std::array::from_fn(|l| at[l] * g),
        )
    }

    #[target_feature(enable = "avx2")]
    pub fn avx2(
        e: &Ensemble,
        c: &Columns,
        i0: usize,
        tidal: bool,
    ) -> ([DVec3; LANES], [f64; LANES]) {
        if tidal {
            lanes::<true>(e, c, i0)
        } else {
            lanes::<false>(e, c, i0)
        }
    }
}

#[inline(always)]
fn lanes<const TIDAL: bool>(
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

/// The realised error of scene k's held gravity in `st`: max and rms over its particles of
/// |held - exact| / rms |held|, where `held` is what the engine applies, the scene's own method
/// (the direct sum or its tree) at the positions its last evaluation saw (and, where it
/// extrapolates, the one before; where it has a near field, less the near sum there and with
/// the near sum here; where its tree keeps its cells, those built at `tree_origin`), and
/// `exact` the exact sum at the current positions. O(N^2):
/// for tests and the bench.
pub fn realised_error(e: &Ensemble, st: &crate::engine::EngineState, k: usize) -> (f64, f64) {
    let r = e.scene_range(k);
    let n = r.len() as f64;
    let field_at = |origin: &[DVec3]| -> Vec<DVec3> {
        match (e.scenes[k].gravity_method, e.scenes[k].gravity) {
            (GravityMethod::Tree(t), Some(g)) => {
                let b = crate::engine::tree::Bodies::of_scene(e, origin, k);
                let mut tree = crate::engine::tree::Tree::default();
                if e.scenes[k].keeps_tree_cells() {
                    tree.build(&crate::engine::tree::Bodies::of_scene(
                        e,
                        &st.tree_origin,
                        k,
                    ));
                    tree.refit(&b);
                } else {
                    tree.build(&b);
                }
                tree.field(&b, &t).iter().map(|f| f.0 * g).collect()
            }
            _ => r.clone().map(|i| acceleration(e, origin, i)).collect(),
        }
    };
    // With `gravity.near` the near pairs listed at the last evaluation are summed afresh and
    // only the rest is held (src/engine/cpu/near_gravity.rs).
    let near = e.near_reach(k).map(|reach| {
        let workers = super::workers::Workers::new(1);
        super::near_gravity::NearList::build(e, &st.gravity_origin, k, reach, &workers)
    });
    let g = e.scenes[k].gravity.unwrap_or(0.0);
    let far_at = |origin: &[DVec3]| -> Vec<DVec3> {
        let mut field = field_at(origin);
        if let Some(list) = &near {
            for (a, i) in field.iter_mut().zip(r.clone()) {
                *a -= list.acceleration(origin, g, i);
            }
        }
        field
    };
    let mut held = far_at(&st.gravity_origin);
    let weight = crate::engine::gravity_budget::BudgetConstants::of(e, k)
        .and_then(|c| st.gravity_budget[k].slope_weight(&c, st.step));
    if let Some(w) = weight {
        let before = far_at(&st.gravity_origin_prev);
        for (a1, a0) in held.iter_mut().zip(before) {
            *a1 = *a1 + (*a1 - a0) * w;
        }
    }
    if let Some(list) = &near {
        for (a, i) in held.iter_mut().zip(r.clone()) {
            *a += list.acceleration(&st.pos, g, i);
        }
    }
    let (mut held2, mut max_err, mut err2) = (0.0, 0.0f64, 0.0);
    for (i, held) in r.clone().zip(held) {
        let err = (held - acceleration(e, &st.pos, i)).length();
        held2 += held.length_squared();
        max_err = max_err.max(err);
        err2 += err * err;
    }
    let rms = (held2 / n).sqrt();
    (max_err / rms, (err2 / n).sqrt() / rms)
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
        let s = crate::bench::scene_from(json).unwrap();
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
                let (block, _) = acceleration_block(&e, &c, i0, false);
                let (with_tidal, tidal) = acceleration_block(&e, &c, i0, true);
                assert_eq!(
                    block,
                    lanes::<false>(&e, &c, i0).0,
                    "SSE2 and the widest unit agree"
                );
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
