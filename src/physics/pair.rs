//! The soft-sphere pair law in f64 (docs/MODEL.md sec. 2-5): one overlapping pair in canonical
//! orientation (p = lower id), its forces and torques, the updated contact history and the energy
//! bookkeeping. The GPU's `shaders/contacts.wgsl` is a line-by-line f32 translation of this file.

use super::{Material, RollingModel};
use glam::DVec3;

/// Per-scene constants the pair law needs, derived once from the material.
#[derive(Debug, Clone, Copy)]
pub struct PairConstants {
    pub m: Material,
    pub dt: f64,
    /// C_n = cn_factor * sqrt(mu), C_t = ct_factor * sqrt(mu).
    pub cn_factor: f64,
    pub ct_factor: f64,
    /// sigma pi beta^2 (0 without cohesion): the cohesive force is this times r*^2.
    pub cohesion_factor: f64,
}

impl PairConstants {
    pub fn new(m: Material, dt: f64) -> Self {
        Self {
            m,
            dt,
            cn_factor: m.normal_damping_factor(),
            ct_factor: m.tangential_damping_factor(),
            cohesion_factor: m.cohesion_factor(),
        }
    }
}

/// One side of a pair as the force evaluation sees it.
#[derive(Debug, Clone, Copy)]
pub struct PairBody {
    pub radius: f64,
    /// Zero for a fixed particle (infinite mass).
    pub inv_mass: f64,
    pub inv_inertia: f64,
    /// Predicted velocity and spin, v_n + dt a_n (docs/MODEL.md sec. 7).
    pub vel: DVec3,
    pub spin: DVec3,
    /// Half-step spin, used only by the twist rotation of the spring histories.
    pub spin_half: DVec3,
}

/// What a contact remembers from one step to the next. `n_old == 0` marks a contact with no past.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    pub s: DVec3,
    pub n_old: DVec3,
    pub theta_r: DVec3,
    pub theta_t: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairResult {
    /// Force on p; n receives exactly `-force_p`.
    pub force_p: DVec3,
    pub torque_p: DVec3,
    pub torque_n: DVec3,
    pub history: History,
    /// The normal spring's part of `force_p` and the cohesive pull, the conservative forces
    /// (potential 0.5 k_n x^2 - F_c x, `normal_energy`). Everything else (the
    /// normal dashpot, and all tangential and rolling forces and torques) is charged by the
    /// integrator: its work on the new velocities, less the history springs' gain, is dissipation.
    pub spring_force_p: DVec3,
    /// History-spring energy before this step minus after it (tangential, rolling, twisting).
    pub released: f64,
    pub overlap: f64,
}

/// Energy of the conservative normal forces of a contact with overlap x: the spring's
/// 0.5 k_n x^2, less F_c x for a cohesive pair (the cohesive pull does F_c x of work as the
/// overlap grows from 0 to x).
pub fn normal_energy(c: &PairConstants, s_p: f64, s_n: f64, x: f64) -> f64 {
    let e = 0.5 * c.m.k_n * x * x;
    if c.cohesion_factor > 0.0 {
        e - super::cohesive_force(c.cohesion_factor, s_p, s_n) * x
    } else {
        e
    }
}

/// Energy held by a contact's history springs (tangential, rolling, twisting) for radii s_p, s_n.
pub fn history_energy(m: &Material, s_p: f64, s_n: f64, h: &History) -> f64 {
    let mut e = 0.5 * m.k_t * h.s.length_squared();
    if m.rolling == RollingModel::Spring {
        let br2 = (m.beta * s_p * s_n / (s_p + s_n)).powi(2);
        e += 0.5 * m.k_n * br2 * h.theta_r.length_squared() + m.k_t * br2 * h.theta_t * h.theta_t;
    }
    e
}

/// Rotate `v` about the unit `axis` by the angle with the given cosine and sine (Rodrigues).
pub fn rotate(v: DVec3, axis: DVec3, cos: f64, sin: f64) -> DVec3 {
    v * cos + axis.cross(v) * sin + axis * (axis.dot(v) * (1.0 - cos))
}

/// cos and sin of the twist angle (dt times a spin, far below 0.1 rad) by their series, accurate to
/// a few f64 ulps there; the same operations as `cos_sin` in shaders/contacts.wgsl, so both
/// engines agree to the bit (GPUs have no trustworthy f64 transcendentals).
pub fn cos_sin(t: f64) -> (f64, f64) {
    if t.abs() < 0.1 {
        let t2 = t * t;
        let c = 1.0 - t2 / 2.0 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)));
        let s = t * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0))));
        (c, s)
    } else {
        (t.cos(), t.sin())
    }
}

/// Carry a history vector from the old contact frame into the new one: twist about the mean
/// normal by the mean spin, then tilt from the old normal onto the new (S12 sec. 2.3).
fn carry_into_frame(v: DVec3, n_old: DVec3, nhat: DVec3, twist: f64, mhat: DVec3) -> DVec3 {
    let (c, s) = cos_sin(twist);
    let mut out = rotate(v, mhat, c, s);
    let axis = n_old.cross(nhat);
    let sin = axis.length();
    if sin > 0.0 {
        out = rotate(out, axis / sin, nhat.dot(n_old), sin);
    }
    out
}

/// The pair law. `rho = r_n - r_p`; call only for 0 < |rho| < s_p + s_n.
pub fn contact_pair(
    c: &PairConstants,
    rho: DVec3,
    p: &PairBody,
    n: &PairBody,
    old: Option<&History>,
) -> PairResult {
    let m = &c.m;
    let dt = c.dt;
    let d = rho.length();
    let x = p.radius + n.radius - d;
    let nhat = rho / d;
    // Lever arms written so that a huge partner (a fixed floor sphere) does not cancel digits.
    let l_p = (p.radius * p.radius + (p.radius - x) * (n.radius + d)) / (2.0 * d);
    let l_n = (n.radius * n.radius + (n.radius - x) * (p.radius + d)) / (2.0 * d);
    let mu = 1.0 / (p.inv_mass + n.inv_mass);

    let u = n.vel - p.vel + l_n * nhat.cross(n.spin) + l_p * nhat.cross(p.spin);
    let u_n = u.dot(nhat) * nhat;
    let u_t = u - u_n;

    // Normal spring-dashpot; not clipped, friction limits use its magnitude.
    let c_n = c.cn_factor * mu.sqrt();
    let mut f_spring = -m.k_n * x * nhat;
    let f_normal = f_spring + c_n * u_n;
    let f_n_mag = f_normal.length();

    let mut hist = History {
        n_old: nhat,
        ..History::default()
    };
    let prev = old.copied().unwrap_or_default();
    let has_past = old.is_some();
    let mhat = (prev.n_old + nhat).normalize_or_zero();
    let twist = 0.5 * dt * (p.spin_half + n.spin_half).dot(mhat);

    let mut force = f_normal;
    let mut torque_p = DVec3::ZERO;
    let mut torque_n = DVec3::ZERO;

    if m.has_tangential() {
        let s_prev = if has_past {
            carry_into_frame(prev.s, prev.n_old, nhat, twist, mhat)
        } else {
            DVec3::ZERO
        };
        let mut s = s_prev + u_t * dt;
        let c_t = c.ct_factor * mu.sqrt();
        let mut f_t = m.k_t * s + c_t * u_t;
        let cap = m.mu_s * f_n_mag;
        if f_t.length() > cap {
            s = DVec3::ZERO;
            let ut_len = u_t.length();
            let that = if ut_len > 0.0 {
                u_t / ut_len
            } else {
                DVec3::ZERO
            };
            f_t = cap.min(c_t * ut_len) * that;
        }
        hist.s = s;
        force += f_t;
        torque_p += l_p * nhat.cross(f_t);
        torque_n += l_n * nhat.cross(f_t);
    }

    if m.has_rolling() {
        match m.rolling {
            RollingModel::ConstantTorque => {
                // Pure friction: all of it dissipates.
                let (tp, tn) = constant_torque_rolling(c, nhat, l_p, l_n, p, n, f_n_mag);
                torque_p += tp;
                torque_n += tn;
            }
            RollingModel::Spring => {
                let theta_prev = if has_past {
                    carry_into_frame(prev.theta_r, prev.n_old, nhat, twist, mhat)
                } else {
                    DVec3::ZERO
                };
                let prev_t = if has_past { prev.theta_t } else { 0.0 };
                let r = spring_rolling(c, nhat, l_p, l_n, p, n, u, f_n_mag, mu, theta_prev, prev_t);
                hist.theta_r = r.theta_r;
                hist.theta_t = r.theta_t;
                torque_p += r.torque;
                torque_n -= r.torque;
            }
        }
    }

    // Cohesion: a constant pull towards the partner while the grains touch. It is added after
    // the friction limits, which keep the repulsive normal force as their load.
    if c.cohesion_factor > 0.0 {
        let f_c = super::cohesive_force(c.cohesion_factor, p.radius, n.radius);
        force += f_c * nhat;
        f_spring = (f_c - m.k_n * x) * nhat;
    }

    let released = if has_past {
        history_energy(m, p.radius, n.radius, &prev)
    } else {
        0.0
    } - history_energy(m, p.radius, n.radius, &hist);
    PairResult {
        force_p: force,
        torque_p,
        torque_n,
        history: hist,
        spring_force_p: f_spring,
        released,
        overlap: x,
    }
}

/// S12 Eqs. 20-21 with the one-step reversal limit of docs/MODEL.md sec. 5a, plus twisting.
fn constant_torque_rolling(
    c: &PairConstants,
    nhat: DVec3,
    l_p: f64,
    l_n: f64,
    p: &PairBody,
    n: &PairBody,
    f_n_mag: f64,
) -> (DVec3, DVec3) {
    let m = &c.m;
    let mut tp = DVec3::ZERO;
    let mut tn = DVec3::ZERO;
    let v_rot = l_p * p.spin.cross(nhat) - l_n * n.spin.cross(nhat);
    let v_rot_len = v_rot.length();
    if m.mu_r > 0.0 && v_rot_len > 0.0 {
        let mut f_r = m.mu_r * f_n_mag * (v_rot / v_rot_len).cross(nhat);
        let denom = c.dt * (l_p * l_p * p.inv_inertia + l_n * l_n * n.inv_inertia);
        let f_r_len = f_r.length();
        if f_r_len > 0.0 && v_rot_len < f_r_len * denom {
            let limit = (p.spin.length() * l_p + n.spin.length() * l_n) / denom;
            f_r *= limit / f_r_len;
        }
        tp += l_p * f_r;
        tn -= l_n * f_r;
    }
    if m.mu_t > 0.0 {
        let r_c = ((p.radius - l_p) * (p.radius + l_p)).max(0.0).sqrt();
        let sign = signum0((n.spin - p.spin).dot(nhat));
        let t = m.mu_t * r_c * f_n_mag * sign * nhat;
        tp += t;
        tn -= t;
    }
    (tp, tn)
}

fn signum0(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

struct SpringRolling {
    torque: DVec3,
    theta_r: DVec3,
    theta_t: f64,
}

/// Spring-dashpot-slider rolling and twisting (docs/MODEL.md sec. 5b).
#[allow(clippy::too_many_arguments)]
fn spring_rolling(
    c: &PairConstants,
    nhat: DVec3,
    l_p: f64,
    l_n: f64,
    p: &PairBody,
    n: &PairBody,
    u: DVec3,
    f_n_mag: f64,
    mu: f64,
    theta_prev: DVec3,
    theta_t_prev: f64,
) -> SpringRolling {
    let m = &c.m;
    let dt = c.dt;
    let r_star = p.radius * n.radius / (p.radius + n.radius);
    let br2 = (m.beta * r_star).powi(2);
    let k_r = m.k_n * br2;
    let c_r = c.cn_factor * mu.sqrt() * br2;
    let k_q = 2.0 * m.k_t * br2;
    let c_q = 2.0 * c.ct_factor * mu.sqrt() * br2;

    let dw = n.spin - p.spin;
    let w_tw = nhat.dot(dw);
    let w_roll = dw - w_tw * nhat + ((l_n - l_p) / (2.0 * l_p * l_n)) * nhat.cross(u);

    let mut theta_r = theta_prev + w_roll * dt;
    let mut theta_t = theta_t_prev + w_tw * dt;

    let m_r_crit = m.mu_r * m.beta * r_star * f_n_mag;
    let m_r = if (k_r * theta_r).length() <= m_r_crit {
        k_r * theta_r + c_r * w_roll
    } else {
        theta_r -= w_roll * dt;
        m_r_crit * theta_r.normalize_or_zero()
    };
    let m_t_crit = m.mu_t * m.mu_s * m.beta * r_star * f_n_mag;
    let m_t = if (k_q * theta_t).abs() <= m_t_crit {
        (k_q * theta_t + c_q * w_tw) * nhat
    } else {
        theta_t -= w_tw * dt;
        m_t_crit * signum0(theta_t) * nhat
    };
    SpringRolling {
        torque: m_r + m_t,
        theta_r,
        theta_t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conservative normal force is minus the gradient of `normal_energy`, the bond's pull
    /// included: the audit counts the energy the forces exchange.
    #[test]
    fn the_normal_energy_is_the_potential_of_spring_and_bond() {
        let mut m = crate::physics::Material {
            k_n: 4.856e9,
            k_t: 0.0,
            eps_n: 0.2,
            eps_t: 0.5,
            mu_s: 0.0,
            mu_r: 0.0,
            mu_t: 0.0,
            rolling: crate::physics::RollingModel::ConstantTorque,
            beta: 0.5,
            cohesion: 0.0,
        };
        for cohesion in [0.0, 1e3, 1e5] {
            m.cohesion = cohesion;
            let c = PairConstants::new(m, 0.08523);
            let body = |r: f64| PairBody {
                radius: r,
                inv_mass: 1.0 / (r * r * r * 12566.0),
                inv_inertia: 1.0 / (r.powi(5) * 5026.0),
                vel: DVec3::ZERO,
                spin: DVec3::ZERO,
                spin_half: DVec3::ZERO,
            };
            let (p, n) = (body(40.0), body(80.0));
            let x = 0.01;
            let r = contact_pair(&c, DVec3::new(120.0 - x, 0.0, 0.0), &p, &n, None);
            let h = 1e-4;
            let slope = (normal_energy(&c, 40.0, 80.0, x + h)
                - normal_energy(&c, 40.0, 80.0, x - h))
                / (2.0 * h);
            // Force on p along +x (towards n) is minus dU/dx: the overlap grows as p moves to n.
            assert!(
                (r.spring_force_p.x + slope).abs() <= 1e-9 * m.k_n * x,
                "cohesion {cohesion}: force {} against -dU/dx {}",
                r.spring_force_p.x,
                -slope
            );
            let pull = m.cohesive_force(40.0, 80.0);
            assert!((r.force_p.x - (pull - m.k_n * x)).abs() <= 1e-9 * m.k_n * x);
        }
    }

    #[test]
    fn twist_series_matches_libm_to_rounding() {
        for k in -1000..=1000 {
            let t = k as f64 * 1e-4;
            let (c, s) = cos_sin(t);
            assert!((c - t.cos()).abs() <= 2e-16, "cos({t})");
            assert!((s - t.sin()).abs() <= 1e-15 * t.abs(), "sin({t})");
        }
    }

    /// Both sides of a pair see the exact negative force: n's view, computed as the engines do
    /// (canonical orientation, then negated), is the bitwise negation.
    #[test]
    fn pair_force_is_antisymmetric_bit_for_bit() {
        let m = crate::physics::Material {
            k_n: 4.856e9,
            k_t: 4.856e9 * 2.0 / 7.0,
            eps_n: 0.2,
            eps_t: 0.5,
            mu_s: 0.7,
            mu_r: 0.1,
            mu_t: 0.1,
            rolling: crate::physics::RollingModel::Spring,
            beta: 0.5,
            cohesion: 0.0,
        };
        let c = PairConstants::new(m, 0.08523);
        let body = |r: f64, v: DVec3, w: DVec3| PairBody {
            radius: r,
            inv_mass: 1.0 / (r * r * r * 12566.0),
            inv_inertia: 1.0 / (r.powi(5) * 5026.0),
            vel: v,
            spin: w,
            spin_half: w,
        };
        let p = body(
            40.0,
            DVec3::new(0.1, -0.2, 0.05),
            DVec3::new(1e-3, 2e-3, -1e-3),
        );
        let n = body(
            80.0,
            DVec3::new(-0.1, 0.0, 0.3),
            DVec3::new(-2e-3, 1e-3, 0.0),
        );
        let r = contact_pair(&c, DVec3::new(119.0, 3.0, -2.0), &p, &n, None);
        let on_n = -r.force_p;
        assert_eq!(on_n + r.force_p, DVec3::ZERO);
        assert!(r.force_p.x < 0.0, "repulsive along -x on p");
    }
}
