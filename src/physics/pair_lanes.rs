//! The pair law of `pair.rs` on LANES pairs at once, for the CPU engine's contact pass. Every
//! operation is the scalar law's, in its order, lane by lane; each branch becomes a choice per
//! lane between both sides, computed in full. So every lane gets the scalar law's bits (the test
//! below holds it to them), and the divisions and square roots that bound the scalar law run
//! four to a vector instruction. Every model of the scalar law is here (tangential spring,
//! constant-torque and spring rolling with twisting, cohesion).

use super::lanes::{each, F, LANES, M, V};
use super::pair::{history_energy, History, PairConstants, PairResult};
use super::RollingModel;

/// One side of LANES pairs (`pair::PairBody` by lane).
pub struct Side {
    pub radius: F,
    pub inv_mass: F,
    pub inv_inertia: F,
    pub vel: V,
    pub spin: V,
    pub spin_half: V,
}

/// `pair::cos_sin` by lane: the series, and libm in the (rare) lanes beyond it.
#[inline(always)]
fn cos_sin(t: F) -> (F, F) {
    let k = F::splat;
    let one = k(1.0);
    let t2 = t * t;
    let mut c =
        one - t2 / k(2.0) * (one - t2 / k(12.0) * (one - t2 / k(30.0) * (one - t2 / k(56.0))));
    let mut s = t
        * (one - t2 / k(6.0) * (one - t2 / k(20.0) * (one - t2 / k(42.0) * (one - t2 / k(72.0)))));
    let series = t.abs().lt(k(0.1));
    if !series.all() {
        for l in 0..LANES {
            if !series.get(l) {
                (c.0[l], s.0[l]) = (t.0[l].cos(), t.0[l].sin());
            }
        }
    }
    (c, s)
}

/// `pair::rotate` by lane.
#[inline(always)]
fn rotate(v: V, axis: V, cos: F, sin: F) -> V {
    v * cos + axis.cross(v) * sin + axis * (axis.dot(v) * (F::splat(1.0) - cos))
}

/// `pair::carry_into_frame` by lane.
#[inline(always)]
fn carry_into_frame(v: V, n_old: V, nhat: V, twist: F, mhat: V) -> V {
    let (c, s) = cos_sin(twist);
    let out = rotate(v, mhat, c, s);
    let axis = n_old.cross(nhat);
    let sin = axis.length();
    let tilted = rotate(out, axis / sin, nhat.dot(n_old), sin);
    sin.gt(F::splat(0.0)).select_v(tilted, out)
}

/// -1, 0 or 1 by lane, as `pair::signum0`.
#[inline(always)]
fn signum0(v: F) -> F {
    F::from_fn(|l| {
        if v.0[l] > 0.0 {
            1.0
        } else if v.0[l] < 0.0 {
            -1.0
        } else {
            0.0
        }
    })
}

/// `contact_pair` for LANES pairs in canonical orientation (`rho` = r_n - r_p, `old` their
/// histories); call only where `serves(c)`.
#[inline(always)]
pub fn contact_pairs(
    c: &PairConstants,
    rho: V,
    p: &Side,
    n: &Side,
    old: &[Option<&History>; LANES],
) -> [PairResult; LANES] {
    let m = &c.m;
    let k = F::splat;
    let NormalPart {
        x,
        nhat,
        l_p,
        l_n,
        mu,
        u,
        u_n,
        f_spring,
        f_normal,
    } = normal_part(c, rho, p, n);
    let u_t = u - u_n;
    let f_n_mag = f_normal.length();

    let has_past = M::from_fn(|l| old[l].is_some());
    let prev: [History; LANES] = each!(l => old[l].copied().unwrap_or_default());
    let prev_n_old = V::from_fn(|l| prev[l].n_old);
    let mhat = (prev_n_old + nhat).normalize_or_zero();
    let twist = k(0.5 * c.dt) * (p.spin_half + n.spin_half).dot(mhat);

    let mut force = f_normal;
    let mut torque_p = V::ZERO;
    let mut torque_n = V::ZERO;
    let mut s_new = V::ZERO;

    if m.has_tangential() {
        let carried = carry_into_frame(V::from_fn(|l| prev[l].s), prev_n_old, nhat, twist, mhat);
        let s_prev = has_past.select_v(carried, V::ZERO);
        let s = s_prev + u_t * k(c.dt);
        let c_t = k(c.ct_factor) * mu.sqrt();
        let f_t = s * k(m.k_t) + u_t * c_t;
        let cap = k(m.mu_s) * f_n_mag;
        let slip = f_t.length().gt(cap);
        let ut_len = u_t.length();
        let that = ut_len.gt(k(0.0)).select_v(u_t / ut_len, V::ZERO);
        let f_slip = that * cap.min(c_t * ut_len);
        s_new = slip.select_v(V::ZERO, s);
        let f_t = slip.select_v(f_slip, f_t);
        force = force + f_t;
        torque_p = torque_p + nhat.cross(f_t) * l_p;
        torque_n = torque_n + nhat.cross(f_t) * l_n;
    }

    let mut theta_r = V::ZERO;
    let mut theta_t = k(0.0);
    if m.has_rolling() {
        match m.rolling {
            RollingModel::ConstantTorque => {
                let (tp, tn) = constant_torque_rolling(c, nhat, l_p, l_n, p, n, f_n_mag);
                torque_p = torque_p + tp;
                torque_n = torque_n + tn;
            }
            RollingModel::Spring => {
                let carried = carry_into_frame(
                    V::from_fn(|l| prev[l].theta_r),
                    prev_n_old,
                    nhat,
                    twist,
                    mhat,
                );
                let theta_prev = has_past.select_v(carried, V::ZERO);
                let prev_t = has_past.select(F::from_fn(|l| prev[l].theta_t), k(0.0));
                let r = spring_rolling(c, nhat, l_p, l_n, p, n, u, f_n_mag, mu, theta_prev, prev_t);
                (theta_r, theta_t) = (r.theta_r, r.theta_t);
                torque_p = torque_p + r.torque;
                torque_n = torque_n - r.torque;
            }
        }
    }

    let (force, f_spring) = with_cohesion(c, nhat, x, p, n, force, f_spring);

    each!(l => {
        let history = History {
            s: s_new.lane(l),
            n_old: nhat.lane(l),
            theta_r: theta_r.lane(l),
            theta_t: theta_t.0[l],
        };
        let (s_p, s_n) = (p.radius.0[l], n.radius.0[l]);
        let before = if has_past.get(l) {
            history_energy(m, s_p, s_n, &prev[l])
        } else {
            0.0
        };
        PairResult {
            force_p: force.lane(l),
            torque_p: torque_p.lane(l),
            torque_n: torque_n.lane(l),
            history,
            spring_force_p: f_spring.lane(l),
            released: before - history_energy(m, s_p, s_n, &history),
            overlap: x.0[l],
        }
    })
}

/// What a frictionless pair's result holds: the force on p, its conservative part and the
/// overlap (no torques, no history beyond the normal, which the caller has as `rho`).
pub struct NormalPairs {
    pub force_p: V,
    pub spring_force_p: V,
    pub overlap: F,
}

/// `contact_pairs` for a material without tangential, rolling or twisting friction, computing
/// only what such a pair's result holds: the same operations in the same order for those
/// outputs, so the same bits (the test below holds it), without the friction frame, the
/// normal force's magnitude and the history energies that a frictionless pair discards.
#[inline(always)]
pub fn normal_pairs(c: &PairConstants, rho: V, p: &Side, n: &Side) -> NormalPairs {
    debug_assert!(!c.m.has_tangential() && !c.m.has_rolling());
    let q = normal_part(c, rho, p, n);
    let (force, f_spring) = with_cohesion(c, q.nhat, q.x, p, n, q.f_normal, q.f_spring);
    NormalPairs {
        force_p: force,
        spring_force_p: f_spring,
        overlap: q.x,
    }
}

/// The part of the law every pair has, in the scalar law's order: overlap, normal, lever arms,
/// reduced mass, relative velocity at the contact and its normal part, the normal spring and the
/// spring-dashpot normal force.
struct NormalPart {
    x: F,
    nhat: V,
    l_p: F,
    l_n: F,
    mu: F,
    u: V,
    u_n: V,
    f_spring: V,
    f_normal: V,
}

#[inline(always)]
fn normal_part(c: &PairConstants, rho: V, p: &Side, n: &Side) -> NormalPart {
    let k = F::splat;
    let d = rho.length();
    let x = p.radius + n.radius - d;
    let nhat = rho / d;
    let l_p = (p.radius * p.radius + (p.radius - x) * (n.radius + d)) / (k(2.0) * d);
    let l_n = (n.radius * n.radius + (n.radius - x) * (p.radius + d)) / (k(2.0) * d);
    let mu = k(1.0) / (p.inv_mass + n.inv_mass);
    let u = n.vel - p.vel + nhat.cross(n.spin) * l_n + nhat.cross(p.spin) * l_p;
    let u_n = nhat * u.dot(nhat);
    let c_n = k(c.cn_factor) * mu.sqrt();
    let f_spring = nhat * (k(-c.m.k_n) * x);
    let f_normal = f_spring + u_n * c_n;
    NormalPart {
        x,
        nhat,
        l_p,
        l_n,
        mu,
        u,
        u_n,
        f_spring,
        f_normal,
    }
}

/// The force and its conservative part with a cohesive pair's pull added (unchanged without
/// cohesion), the scalar law's last step.
#[inline(always)]
fn with_cohesion(
    c: &PairConstants,
    nhat: V,
    x: F,
    p: &Side,
    n: &Side,
    force: V,
    f_spring: V,
) -> (V, V) {
    if c.cohesion_factor > 0.0 {
        let f_c =
            F::from_fn(|l| super::cohesive_force(c.cohesion_factor, p.radius.0[l], n.radius.0[l]));
        (force + nhat * f_c, nhat * (f_c - F::splat(c.m.k_n) * x))
    } else {
        (force, f_spring)
    }
}

/// `pair::constant_torque_rolling` by lane.
#[inline(always)]
fn constant_torque_rolling(
    c: &PairConstants,
    nhat: V,
    l_p: F,
    l_n: F,
    p: &Side,
    n: &Side,
    f_n_mag: F,
) -> (V, V) {
    let m = &c.m;
    let k = F::splat;
    let mut tp = V::ZERO;
    let mut tn = V::ZERO;
    let v_rot = p.spin.cross(nhat) * l_p - n.spin.cross(nhat) * l_n;
    let v_rot_len = v_rot.length();
    if m.mu_r > 0.0 {
        let rolls = v_rot_len.gt(k(0.0));
        let mut f_r = (v_rot / v_rot_len).cross(nhat) * (k(m.mu_r) * f_n_mag);
        let denom = k(c.dt) * (l_p * l_p * p.inv_inertia + l_n * l_n * n.inv_inertia);
        let f_r_len = f_r.length();
        let limited = f_r_len.gt(k(0.0)).and(v_rot_len.lt(f_r_len * denom));
        let limit = (p.spin.length() * l_p + n.spin.length() * l_n) / denom;
        f_r = limited.select_v(f_r * (limit / f_r_len), f_r);
        tp = rolls.select_v(tp + f_r * l_p, tp);
        tn = rolls.select_v(tn - f_r * l_n, tn);
    }
    if m.mu_t > 0.0 {
        let r_c = ((p.radius - l_p) * (p.radius + l_p)).max(k(0.0)).sqrt();
        let sign = signum0((n.spin - p.spin).dot(nhat));
        let t = nhat * (k(m.mu_t) * r_c * f_n_mag * sign);
        tp = tp + t;
        tn = tn - t;
    }
    (tp, tn)
}

struct SpringRolling {
    torque: V,
    theta_r: V,
    theta_t: F,
}

/// `pair::spring_rolling` by lane.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn spring_rolling(
    c: &PairConstants,
    nhat: V,
    l_p: F,
    l_n: F,
    p: &Side,
    n: &Side,
    u: V,
    f_n_mag: F,
    mu: F,
    theta_prev: V,
    theta_t_prev: F,
) -> SpringRolling {
    let m = &c.m;
    let k = F::splat;
    let dt = k(c.dt);
    let r_star = p.radius * n.radius / (p.radius + n.radius);
    let br2 = (k(m.beta) * r_star).squared();
    let k_r = k(m.k_n) * br2;
    let c_r = k(c.cn_factor) * mu.sqrt() * br2;
    let k_q = k(2.0 * m.k_t) * br2;
    let c_q = k(2.0 * c.ct_factor) * mu.sqrt() * br2;

    let dw = n.spin - p.spin;
    let w_tw = nhat.dot(dw);
    let w_roll = dw - nhat * w_tw + nhat.cross(u) * ((l_n - l_p) / (k(2.0) * l_p * l_n));

    let theta_r = theta_prev + w_roll * dt;
    let theta_t = theta_t_prev + w_tw * dt;

    let m_r_crit = k(m.mu_r * m.beta) * r_star * f_n_mag;
    let sticks_r = (theta_r * k_r).length().le(m_r_crit);
    let slipped_r = theta_r - w_roll * dt;
    let m_r = sticks_r.select_v(
        theta_r * k_r + w_roll * c_r,
        slipped_r.normalize_or_zero() * m_r_crit,
    );
    let theta_r = sticks_r.select_v(theta_r, slipped_r);

    let m_t_crit = k(m.mu_t * m.mu_s * m.beta) * r_star * f_n_mag;
    let sticks_t = (k_q * theta_t).abs().le(m_t_crit);
    let slipped_t = theta_t - w_tw * dt;
    let m_t = nhat * sticks_t.select(k_q * theta_t + c_q * w_tw, m_t_crit * signum0(slipped_t));
    let theta_t = sticks_t.select(theta_t, slipped_t);
    SpringRolling {
        torque: m_r + m_t,
        theta_r,
        theta_t,
    }
}

#[cfg(test)]
mod tests {
    use super::super::pair::{contact_pair, PairBody};
    use super::super::Material;
    use super::*;
    use glam::DVec3;
    use rand::{Rng, SeedableRng};

    /// One side of a batch from four `PairBody`s.
    fn side_of(b: &[PairBody; LANES]) -> Side {
        Side {
            radius: F::from_fn(|l| b[l].radius),
            inv_mass: F::from_fn(|l| b[l].inv_mass),
            inv_inertia: F::from_fn(|l| b[l].inv_inertia),
            vel: V::from_fn(|l| b[l].vel),
            spin: V::from_fn(|l| b[l].spin),
            spin_half: V::from_fn(|l| b[l].spin_half),
        }
    }

    fn material(mu_s: f64, mu_r: f64, mu_t: f64, cohesion: f64) -> Material {
        with_rolling(mu_s, mu_r, mu_t, cohesion, RollingModel::ConstantTorque)
    }

    fn with_rolling(
        mu_s: f64,
        mu_r: f64,
        mu_t: f64,
        cohesion: f64,
        rolling: RollingModel,
    ) -> Material {
        Material {
            k_n: 4.856e9,
            k_t: 4.856e9 * 2.0 / 7.0,
            eps_n: 0.2,
            eps_t: 0.5,
            mu_s,
            mu_r,
            mu_t,
            rolling,
            beta: 0.5,
            cohesion,
        }
    }

    /// A random vector of magnitude up to 10^e for e uniform in `exp`.
    fn v_log(rng: &mut impl Rng, exp: std::ops::Range<f64>) -> DVec3 {
        let scale = 10f64.powf(rng.random_range(exp));
        v(rng, scale)
    }

    fn v(rng: &mut impl Rng, scale: f64) -> DVec3 {
        DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * scale
    }

    fn bits(r: &PairResult) -> Vec<u64> {
        let h = &r.history;
        [
            r.force_p,
            r.torque_p,
            r.torque_n,
            r.spring_force_p,
            h.s,
            h.n_old,
            h.theta_r,
        ]
        .iter()
        .flat_map(|v| v.to_array())
        .chain([h.theta_t, r.released, r.overlap])
        .map(f64::to_bits)
        .collect()
    }

    /// Random pairs covering every branch (no past, sticking and slipping, rolling under and
    /// at its one-step limit, rolling and twisting springs sticking and slipping, twists beyond the series, a fixed partner, zero spins): each lane
    /// equals the scalar law bit for bit.
    #[test]
    fn every_lane_is_the_scalar_law() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let materials = [
            material(0.0, 0.0, 0.0, 0.0),
            material(0.0, 0.0, 0.0, 2e4),
            material(0.7, 0.0, 0.0, 0.0),
            material(0.7, 0.1, 0.0, 0.0),
            material(0.7, 0.1, 0.1, 0.0),
            material(0.0, 0.0, 0.2, 0.0),
            material(0.7, 0.1, 0.0, 2e4),
            with_rolling(0.7, 0.1, 0.0, 0.0, RollingModel::Spring),
            with_rolling(0.7, 1.0, 0.3, 0.0, RollingModel::Spring),
            with_rolling(0.7, 0.1, 0.1, 1e3, RollingModel::Spring),
        ];
        let mut lanes_seen = [0usize; 5];
        for m in materials {
            let c = PairConstants::new(m, 0.08523);
            for _ in 0..2000 {
                let pasts: [History; LANES] = std::array::from_fn(|_| History {
                    s: v_log(&mut rng, -6.0..0.0),
                    n_old: v(&mut rng, 1.0).normalize_or_zero(),
                    theta_r: v_log(&mut rng, -8.0..-1.0),
                    theta_t: rng.random_range(-1e-3..1e-3),
                });
                let body = |rng: &mut rand_chacha::ChaCha8Rng| {
                    let fixed = rng.random_bool(0.05);
                    let r: f64 = match rng.random_range(0..3) {
                        _ if fixed && rng.random_bool(0.5) => 1e6,
                        0 => 40.0,
                        1 => 80.0,
                        _ => rng.random_range(10.0..100.0),
                    };
                    let spin_scale = 10f64.powf(rng.random_range(-8.0..0.5));
                    let still = rng.random_bool(0.1);
                    PairBody {
                        radius: r,
                        inv_mass: if fixed {
                            0.0
                        } else {
                            1.0 / (r * r * r * 12566.0)
                        },
                        inv_inertia: if fixed {
                            0.0
                        } else {
                            1.0 / (r.powi(5) * 5026.0)
                        },
                        vel: v_log(rng, -6.0..0.0),
                        spin: if still {
                            DVec3::ZERO
                        } else {
                            v(rng, spin_scale)
                        },
                        spin_half: if still {
                            DVec3::ZERO
                        } else {
                            v(rng, spin_scale)
                        },
                    }
                };
                let p: [PairBody; LANES] = std::array::from_fn(|_| body(&mut rng));
                let n: [PairBody; LANES] = std::array::from_fn(|_| body(&mut rng));
                let rho: [DVec3; LANES] = std::array::from_fn(|l| {
                    let reach = p[l].radius + n[l].radius;
                    let dir = v(&mut rng, 1.0).normalize_or_zero();
                    dir * reach * (1.0 - 10f64.powf(rng.random_range(-7.0..-2.0)))
                });
                let past: [bool; LANES] = std::array::from_fn(|_| rng.random_bool(0.8));
                let old: [Option<&History>; LANES] =
                    std::array::from_fn(|l| past[l].then_some(&pasts[l]));
                let (sp, sn) = (side_of(&p), side_of(&n));
                let got = contact_pairs(&c, V::from_fn(|l| rho[l]), &sp, &sn, &old);
                let frictionless = !m.has_tangential() && !m.has_rolling();
                let normal =
                    frictionless.then(|| normal_pairs(&c, V::from_fn(|l| rho[l]), &sp, &sn));
                for l in 0..LANES {
                    let want = contact_pair(&c, rho[l], &p[l], &n[l], old[l]);
                    assert_eq!(bits(&got[l]), bits(&want), "material {m:?}, lane {l}");
                    if let Some(np) = &normal {
                        // The frictionless law's outputs are the full law's.
                        let lean = [np.force_p.lane(l), np.spring_force_p.lane(l)]
                            .iter()
                            .flat_map(|v| v.to_array())
                            .chain([np.overlap.0[l]])
                            .map(f64::to_bits)
                            .collect::<Vec<_>>();
                        let full = [want.force_p, want.spring_force_p]
                            .iter()
                            .flat_map(|v| v.to_array())
                            .chain([want.overlap])
                            .map(f64::to_bits)
                            .collect::<Vec<_>>();
                        assert_eq!(lean, full, "frictionless material {m:?}, lane {l}");
                        lanes_seen[4] += 1;
                    }
                    lanes_seen[0] += usize::from(want.history.s == DVec3::ZERO && past[l]);
                    lanes_seen[1] += usize::from(want.history.s != DVec3::ZERO);
                    lanes_seen[2] += usize::from(!past[l]);
                    lanes_seen[3] += usize::from(want.history.theta_r != DVec3::ZERO);
                }
            }
        }
        // The draws reached the branches they are meant to.
        assert!(
            lanes_seen
                .iter()
                .take(3)
                .chain(&lanes_seen[4..])
                .all(|&k| k > 100),
            "{lanes_seen:?}"
        );
    }
}
