// contact_law.wgsl: the pair law, line by line from src/physics/pair.rs, for the kernels that
// compute contacts (contacts.wgsl, scene_loop.wgsl). Those declare the bindings it reads by
// name: scene_f, scene_u, body and pred.

// Compile-time switches: a frictionless ensemble carries no tangential or rolling code at all.
override HAS_TANGENTIAL: bool = true;
override HAS_ROLLING: bool = true;
override HAS_SPRING_ROLLING: bool = true;
// A cohesionless ensemble carries no cohesion code.
override HAS_COHESION: bool = true;

struct Material {
    k_n: real, k_t: real, cn: real, ct: real,
    mu_s: real, mu_r: real, mu_t: real, beta: real,
    dt: real, coh: real, flags: u32,
}

struct Body {
    radius: real, inv_mass: real, inv_inertia: real,
    vel: vr, spin: vr, spin_half: vr,
}

struct Hist {
    s: vr, n_old: vr, theta_r: vr, theta_t: real,
}

struct PairOut {
    force: vr, torque_p: vr, torque_n: vr, spring: vr,
    hist: Hist, released: real,
}

fn load_material(k: u32) -> Material {
    let b = SCENE_F_STRIDE * k;
    return Material(real(scene_f[b + SF_KN]), real(scene_f[b + SF_KT]), real(scene_f[b + SF_CN_FACTOR]),
                    real(scene_f[b + SF_CT_FACTOR]), real(scene_f[b + SF_MU_S]), real(scene_f[b + SF_MU_R]),
                    real(scene_f[b + SF_MU_T]), real(scene_f[b + SF_BETA]), real(scene_f[b + SF_DT]),
                    real(scene_f[b + SF_COHESION]), scene_u[SCENE_U_STRIDE * k + SU_FLAGS]);
}

fn load_body(j: u32) -> Body {
    let b = body[j];
    return Body(real(b.x), real(b.y), real(b.z), pred[3u * j].xyz, pred[3u * j + 1u].xyz, pred[3u * j + 2u].xyz);
}

fn rotate(v: vr, axis: vr, c: real, s: real) -> vr {
    return v * c + cross(axis, v) * s + axis * (dot(axis, v) * (1.0 - c));
}

// Multiplies by the reciprocal, as glam's normalize_or_zero does, so f64 results match the CPU.
fn normalize_or_zero(v: vr) -> vr {
    let l = length(v);
    if (l > 0.0) {
        return v * (1.0 / l);
    }
    return vr(0.0);
}

fn sign0(v: real) -> real {
    if (v > 0.0) { return 1.0; }
    if (v < 0.0) { return -1.0; }
    return 0.0;
}

// cos and sin of the twist angle. f64 transcendentals are not trustworthy on every backend, and
// f32 ones would round cos(1e-4) to 1; the angle is dt times a spin, far below 0.1 rad, where
// these series are accurate to a few f64 ulps (src/physics/pair.rs has the same operations, so
// both engines agree to the bit). Larger angles fall back to f32.
fn cos_sin(t: real) -> vec2<real> {
    if (abs(t) < 0.1) {
        let t2 = t * t;
        let c = 1.0 - t2 / 2.0 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)));
        let s = t * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0))));
        return vec2<real>(c, s);
    }
    return vec2<real>(real(cos(f32(t))), real(sin(f32(t))));
}

// Twist about the mean normal by the mean spin, then tilt from the old normal onto the new.
fn carry_into_frame(v: vr, n_old: vr, nhat: vr, twist: real, mhat: vr) -> vr {
    let cs = cos_sin(twist);
    var out = rotate(v, mhat, cs.x, cs.y);
    let axis = cross(n_old, nhat);
    let s = length(axis);
    if (s > 0.0) {
        out = rotate(out, axis / s, dot(nhat, n_old), s);
    }
    return out;
}

fn history_energy(m: Material, s_p: real, s_n: real, h: Hist) -> real {
    var e = 0.5 * m.k_t * dot(h.s, h.s);
    if ((m.flags & FLAG_ROLLING_SPRING) != 0u) {
        let r = m.beta * s_p * s_n / (s_p + s_n);
        let br2 = r * r;
        e += 0.5 * m.k_n * br2 * dot(h.theta_r, h.theta_r) + m.k_t * br2 * h.theta_t * h.theta_t;
    }
    return e;
}

fn constant_torque_rolling(m: Material, nhat: vr, l_p: real, l_n: real, p: Body, n: Body, f_n: real,
                           out: ptr<function, PairOut>) {
    let v_rot = l_p * cross(p.spin, nhat) - l_n * cross(n.spin, nhat);
    let v_len = length(v_rot);
    if (m.mu_r > 0.0 && v_len > 0.0) {
        var f_r = m.mu_r * f_n * cross(v_rot / v_len, nhat);
        let denom = m.dt * (l_p * l_p * p.inv_inertia + l_n * l_n * n.inv_inertia);
        let f_len = length(f_r);
        if (f_len > 0.0 && v_len < f_len * denom) {
            let limit = (length(p.spin) * l_p + length(n.spin) * l_n) / denom;
            f_r *= limit / f_len;
        }
        (*out).torque_p += l_p * f_r;
        (*out).torque_n -= l_n * f_r;
    }
    if (m.mu_t > 0.0) {
        let r_c = sqrt(max((p.radius - l_p) * (p.radius + l_p), 0.0));
        let t = m.mu_t * r_c * f_n * sign0(dot(n.spin - p.spin, nhat)) * nhat;
        (*out).torque_p += t;
        (*out).torque_n -= t;
    }
}

fn spring_rolling(m: Material, nhat: vr, l_p: real, l_n: real, p: Body, n: Body, u: vr, f_n: real,
                  mu: real, theta_prev: vr, theta_t_prev: real, out: ptr<function, PairOut>) {
    let r_star = p.radius * n.radius / (p.radius + n.radius);
    let br = m.beta * r_star;
    let br2 = br * br;
    let k_r = m.k_n * br2;
    let c_r = m.cn * sqrt(mu) * br2;
    let k_q = 2.0 * m.k_t * br2;
    let c_q = 2.0 * m.ct * sqrt(mu) * br2;
    let dw = n.spin - p.spin;
    let w_tw = dot(nhat, dw);
    let w_roll = dw - w_tw * nhat + ((l_n - l_p) / (2.0 * l_p * l_n)) * cross(nhat, u);
    var theta_r = theta_prev + w_roll * m.dt;
    var theta_t = theta_t_prev + w_tw * m.dt;
    let m_r_crit = m.mu_r * m.beta * r_star * f_n;
    var m_r: vr;
    if (length(k_r * theta_r) <= m_r_crit) {
        m_r = k_r * theta_r + c_r * w_roll;
    } else {
        theta_r -= w_roll * m.dt;
        m_r = m_r_crit * normalize_or_zero(theta_r);
    }
    let m_t_crit = m.mu_t * m.mu_s * m.beta * r_star * f_n;
    var m_t: vr;
    if (abs(k_q * theta_t) <= m_t_crit) {
        m_t = (k_q * theta_t + c_q * w_tw) * nhat;
    } else {
        theta_t -= w_tw * m.dt;
        m_t = m_t_crit * sign0(theta_t) * nhat;
    }
    (*out).hist.theta_r = theta_r;
    (*out).hist.theta_t = theta_t;
    (*out).torque_p += m_r + m_t;
    (*out).torque_n -= m_r + m_t;
}

// The pair law of src/physics/pair.rs. d and x come from f64 positions.
fn contact_pair(m: Material, nhat: vr, d: real, x: real, p: Body, n: Body, has_past: bool, prev: Hist) -> PairOut {
    let l_p = (p.radius * p.radius + (p.radius - x) * (n.radius + d)) / (2.0 * d);
    let l_n = (n.radius * n.radius + (n.radius - x) * (p.radius + d)) / (2.0 * d);
    let mu = 1.0 / (p.inv_mass + n.inv_mass);
    let u = n.vel - p.vel + l_n * cross(nhat, n.spin) + l_p * cross(nhat, p.spin);
    let u_n = dot(u, nhat) * nhat;
    let u_t = u - u_n;
    let c_n = m.cn * sqrt(mu);
    let f_spring = -m.k_n * x * nhat;
    let f_normal = f_spring + c_n * u_n;
    let f_n = length(f_normal);

    var out: PairOut;
    out.force = f_normal;
    out.spring = f_spring;
    out.torque_p = vr(0.0);
    out.torque_n = vr(0.0);
    out.hist = Hist(vr(0.0), nhat, vr(0.0), 0.0);
    let mhat = normalize_or_zero(prev.n_old + nhat);
    let twist = 0.5 * m.dt * dot(p.spin_half + n.spin_half, mhat);

    if (HAS_TANGENTIAL && (m.flags & FLAG_TANGENTIAL) != 0u) {
        var s_prev = vr(0.0);
        if (has_past) {
            s_prev = carry_into_frame(prev.s, prev.n_old, nhat, twist, mhat);
        }
        var s = s_prev + u_t * m.dt;
        let c_t = m.ct * sqrt(mu);
        var f_t = m.k_t * s + c_t * u_t;
        let cap = m.mu_s * f_n;
        if (length(f_t) > cap) {
            s = vr(0.0);
            let ut_len = length(u_t);
            var that = vr(0.0);
            if (ut_len > 0.0) {
                that = u_t / ut_len;
            }
            f_t = min(cap, c_t * ut_len) * that;
        }
        out.hist.s = s;
        out.force += f_t;
        out.torque_p += l_p * cross(nhat, f_t);
        out.torque_n += l_n * cross(nhat, f_t);
    }

    if (HAS_ROLLING && (m.flags & FLAG_ROLLING) != 0u) {
        if (HAS_SPRING_ROLLING && (m.flags & FLAG_ROLLING_SPRING) != 0u) {
            var theta_prev = vr(0.0);
            var theta_t_prev = real(0.0);
            if (has_past) {
                theta_prev = carry_into_frame(prev.theta_r, prev.n_old, nhat, twist, mhat);
                theta_t_prev = prev.theta_t;
            }
            spring_rolling(m, nhat, l_p, l_n, p, n, u, f_n, mu, theta_prev, theta_t_prev, &out);
        } else {
            constant_torque_rolling(m, nhat, l_p, l_n, p, n, f_n, &out);
        }
    }
    // Cohesion: a constant pull towards the partner while the grains touch, added after the
    // friction limits, which keep the repulsive normal force as their load.
    if (HAS_COHESION && m.coh > 0.0) {
        let r_star = p.radius * n.radius / (p.radius + n.radius);
        let f_c = m.coh * r_star * r_star;
        out.force += f_c * nhat;
        out.spring = (f_c - m.k_n * x) * nhat;
    }
    var before = real(0.0);
    if (has_past) {
        before = history_energy(m, p.radius, n.radius, prev);
    }
    out.released = before - history_energy(m, p.radius, n.radius, out.hist);
    return out;
}
