//! The validation cases of docs/MODEL.md sec. 10. Expected numbers are analytic or the reference
//! values docs/MODEL.md gives; each tolerance is stated beside its check and argued in a comment.

use super::{base_config, engine_for, entry, resolve, Check};
use crate::config::ProtocolStep;
use crate::engine::{Engine, EngineChoice};
use crate::physics::{self, contact_duration};
use anyhow::{bail, Result};
use glam::DVec3;

const M_SMALL: f64 = 8.042_477_193_189_871e8; // (4/3) pi 40^3 3000
const M_LARGE: f64 = 6.433_981_754_551_897e9;
const G_FLOOR: f64 = 0.01;

fn mass_of(species: &str) -> f64 {
    if species == "small" {
        M_SMALL
    } else {
        M_LARGE
    }
}
fn radius_of(species: &str) -> f64 {
    if species == "small" {
        40.0
    } else {
        80.0
    }
}

/// Step until the first two particles have touched and separated; returns the steps in contact.
fn collide(eng: &mut dyn Engine, s_sum: f64, max_steps: u64) -> Result<u64> {
    let mut in_contact = 0;
    for _ in 0..max_steps {
        eng.advance(1)?;
        let st = eng.state()?;
        if st.pos[0].distance(st.pos[1]) < s_sum {
            in_contact += 1;
        } else if in_contact > 0 {
            return Ok(in_contact);
        }
    }
    bail!("the pair did not separate within {max_steps} steps")
}

struct HeadOn {
    eps: f64,
    duration: f64,
    momentum_error: f64,
}

/// Two spheres approach along x at relative speed v in the centre-of-mass frame. The gap is
/// half a step of approach, so the contact always starts at the same phase of a step.
fn head_on_run(choice: EngineChoice, a: &str, b: &str, v: f64, dt: f64) -> Result<HeadOn> {
    let (ma, mb) = (mass_of(a), mass_of(b));
    let s = radius_of(a) + radius_of(b);
    let (va, vb) = (v * mb / (ma + mb), -v * ma / (ma + mb));
    let mut cfg = base_config("pair");
    cfg.dt = dt;
    cfg.particles.list = Some(vec![
        entry(a, [0.0, 0.0, 0.0], [va, 0.0, 0.0], [0.0; 3], false),
        entry(
            b,
            [s + 0.5 * v * dt, 0.0, 0.0],
            [vb, 0.0, 0.0],
            [0.0; 3],
            false,
        ),
    ]);
    let mut eng = engine_for(choice, resolve(&cfg)?)?;
    let steps = collide(&mut *eng, s, 200_000)?;
    let st = eng.state()?;
    let p0 = ma * va + mb * vb;
    let p1 = ma * st.vel[0] + mb * st.vel[1];
    Ok(HeadOn {
        eps: (st.vel[1].x - st.vel[0].x) / v,
        duration: steps as f64 * dt,
        momentum_error: (p1 - DVec3::new(p0, 0.0, 0.0)).length() / (ma * va.abs() + mb * vb.abs()),
    })
}

/// docs/MODEL.md 10.1: eps_n recovered (reference values at P16's dt, 0.200 at dt/20), speed
/// independent; duration against tau; momentum to round-off.
pub fn head_on(choice: EngineChoice) -> Result<Vec<Check>> {
    let dt = base_config("pair").dt;
    let mut out = Vec::new();
    for (a, b, at_p16, label) in [
        ("large", "large", 0.194, "L-L"),
        ("small", "large", 0.192, "S-L"),
        ("small", "small", 0.188, "S-S"),
    ] {
        let coarse = head_on_run(choice, a, b, 0.5, dt)?;
        let other_speed = head_on_run(choice, a, b, 0.05, dt)?;
        let fine = head_on_run(choice, a, b, 0.5, dt / 20.0)?;
        let mu = physics::reduced_mass(mass_of(a), mass_of(b));
        let tau = contact_duration(4.856e9, mu, 0.2);
        // Reference values from docs/MODEL.md, +-0.003 at P16's dt and +-0.002 at dt/20.
        out.push(Check::new(
            "head_on",
            &format!("{label} eps_n at dt"),
            at_p16,
            coarse.eps,
            0.003,
        ));
        out.push(Check::new(
            "head_on",
            &format!("{label} eps_n at dt/20"),
            0.200,
            fine.eps,
            0.002,
        ));
        // The model is linear in the speed, so eps must not depend on it beyond round-off.
        out.push(Check::new(
            "head_on",
            &format!("{label} eps_n(0.05 m/s) - eps_n(0.5 m/s)"),
            0.0,
            other_speed.eps - coarse.eps,
            1e-9,
        ));
        // At dt/20 a contact lasts hundreds of steps; the step count resolves tau to 1%.
        out.push(Check::new(
            "head_on",
            &format!("{label} contact duration at dt/20 (s)"),
            tau,
            fine.duration,
            0.01 * tau,
        ));
        out.push(Check::at_most(
            "head_on",
            &format!("{label} relative momentum change"),
            coarse.momentum_error.max(fine.momentum_error),
            1e-12,
        ));
    }
    Ok(out)
}

/// Contact-point relative velocity of particles 0 (p) and 1 (n), lever arms at the radii.
fn contact_velocity(st: &crate::engine::EngineState, s_p: f64, s_n: f64) -> (DVec3, DVec3) {
    let nhat = (st.pos[1] - st.pos[0]).normalize();
    let u = st.vel[1] - st.vel[0] + s_n * nhat.cross(st.spin[1]) + s_p * nhat.cross(st.spin[0]);
    (u - u.dot(nhat) * nhat, nhat)
}

/// Tangential restitution of an L-L impact with tangential/normal speed ratio `ratio`, and
/// whether the Coulomb cap ever reset the spring (a slip) during the contact.
fn oblique_run(choice: EngineChoice, dt: f64, ratio: f64) -> Result<(f64, bool)> {
    let vn = 0.5;
    let vt = ratio * vn;
    let mut cfg = base_config("pair");
    cfg.dt = dt;
    cfg.contact.mu_s = 0.7;
    cfg.particles.list = Some(vec![
        entry(
            "large",
            [0.0, 0.0, 0.0],
            [0.5 * vn, -0.5 * vt, 0.0],
            [0.0; 3],
            false,
        ),
        entry(
            "large",
            [160.0 + 0.5 * vn * dt, 0.0, 0.0],
            [-0.5 * vn, 0.5 * vt, 0.0],
            [0.0; 3],
            false,
        ),
    ]);
    let mut eng = engine_for(choice, resolve(&cfg)?)?;
    let mut slipped = false;
    let mut steps_in = 0;
    for _ in 0..200_000 {
        eng.advance(1)?;
        let st = eng.state()?;
        let slot = st.slots[0];
        if slot.partner == crate::engine::NO_PARTNER {
            if steps_in > 0 {
                let (ut, _) = contact_velocity(&st, 80.0, 80.0);
                return Ok((ut.y / vt, slipped));
            }
            continue;
        }
        steps_in += 1;
        slipped |= slot.history.s == DVec3::ZERO;
    }
    bail!("the oblique pair did not separate")
}

/// docs/MODEL.md 10.2: tangential restitution of the sticking spring-dashpot (S12 Eq. 35). Near
/// separation the dashpot drives |F_N| through zero, where any tangential force exceeds the cap;
/// a small tangential speed keeps that window narrower than a step, so the contact never slips
/// (checked) and the analytic no-slip value applies.
pub fn oblique(choice: EngineChoice) -> Result<Vec<Check>> {
    let dt = base_config("pair").dt;
    let (fine, fine_slip) = oblique_run(choice, dt / 20.0, 1e-3)?;
    let (coarse, coarse_slip) = oblique_run(choice, dt, 1e-3)?;
    // Reference values from docs/MODEL.md; +-0.01 covers the step phase of contact start and end.
    Ok(vec![
        Check::at_most(
            "oblique",
            "slips during the contact (dt/20 and dt)",
            (fine_slip as u8 + coarse_slip as u8) as f64,
            0.0,
        ),
        Check::new(
            "oblique",
            "tangential restitution at dt/20",
            -0.231,
            fine,
            0.003,
        ),
        Check::new(
            "oblique",
            "tangential restitution at dt",
            -0.214,
            coarse,
            0.01,
        ),
    ])
}

/// A ball on the fixed floor sphere (top at z = 0), just touching, under the field g.
fn floor_config(g: DVec3) -> crate::config::SceneConfig {
    let mut cfg = base_config("floor");
    cfg.external_acceleration = Some(g.to_array());
    let list = cfg.particles.list.as_mut().expect("floor.json has a list");
    list[1] = entry("ball", [0.0, 0.0, 40.0], [0.0; 3], [0.0; 3], false);
    cfg
}

/// Let the ball settle onto the floor for 30 s (the bounce dies within a few 1.4 s contacts),
/// then give it the velocity and spin under test.
fn settled_ball(
    choice: EngineChoice,
    cfg: &crate::config::SceneConfig,
    vel: DVec3,
    spin: DVec3,
) -> Result<Box<dyn Engine>> {
    let mut eng = engine_for(choice, resolve(cfg)?)?;
    eng.advance((30.0 / cfg.dt) as u64)?;
    let mut st = eng.state()?;
    st.vel[1] = vel;
    st.spin[1] = spin;
    eng.set_state(&st)?;
    Ok(eng)
}

/// docs/MODEL.md 10.2: a sphere hitting a wall conserves m R v_t + I w about the contact point.
pub fn wall_angular_momentum(choice: EngineChoice) -> Result<Vec<Check>> {
    let mut cfg = base_config("floor");
    cfg.external_acceleration = None;
    let dt = cfg.dt / 20.0;
    cfg.dt = dt;
    let (vx, vz) = (0.1, -0.5);
    let list = cfg.particles.list.as_mut().expect("floor.json has a list");
    list[1] = entry(
        "ball",
        [0.0, 0.0, 40.0 - 0.5 * vz * dt],
        [vx, 0.0, vz],
        [0.0, 0.0, 0.0],
        false,
    );
    let mut eng = engine_for(choice, resolve(&cfg)?)?;
    let inertia = 0.4 * M_SMALL * 1600.0;
    let l0 = M_SMALL * 40.0 * vx;
    collide(&mut *eng, 40.0 + 1.0e6, 200_000)?;
    let st = eng.state()?;
    let l1 = M_SMALL * 40.0 * st.vel[1].x + inertia * st.spin[1].y;
    let peak = eng.diagnostics()?[0].max_overlap_fraction;
    // The lever arm shrinks by the overlap x during contact, so L changes by at most x_max / R.
    Ok(vec![Check::new(
        "wall_angular_momentum",
        "relative change of m R v_t + I w",
        0.0,
        (l1 - l0) / l0,
        peak,
    )])
}

/// (time since the call, velocity, position) of the ball (particle 1) every `every` steps.
fn ball_series(eng: &mut dyn Engine, seconds: f64, every: u64) -> Result<Vec<(f64, DVec3, DVec3)>> {
    let dt = eng.ensemble().dt;
    let start = eng.step_count();
    let mut out = Vec::new();
    for _ in 0..(seconds / dt) as u64 / every {
        eng.advance(every)?;
        let st = eng.state()?;
        out.push(((st.step - start) as f64 * dt, st.vel[1], st.pos[1]));
    }
    Ok(out)
}

/// docs/MODEL.md 10.3: sliding turns into rolling at 5/7 (v0 + 0.4 R w0) (mu_s = 0.7).
pub fn slide_to_roll(choice: EngineChoice) -> Result<Vec<Check>> {
    let cfg = floor_config(DVec3::new(0.0, 0.0, -G_FLOOR));
    let v0 = 0.5;
    let mut out = Vec::new();
    for w0 in [0.0, -0.25 * v0 / 40.0] {
        let mut eng = settled_ball(
            choice,
            &cfg,
            DVec3::new(v0, 0.0, 0.0),
            DVec3::new(0.0, w0, 0.0),
        )?;
        // Rolling starts after 2 v0 / (7 mu_s g) = 20 s; 100 s leaves time for the spring to ring down.
        let series = ball_series(&mut *eng, 100.0, 100)?;
        let v_end = series.last().expect("samples").1.x;
        let expected = 5.0 / 7.0 * (v0 + 0.4 * 40.0 * w0);
        // 0.5% of v0: the floor sphere's curvature over the 40 m travelled tilts g by < 4e-5.
        out.push(Check::new(
            "slide_to_roll",
            &format!("final speed, w0 = {w0:.5} rad/s (m/s)"),
            expected,
            v_end,
            0.005 * v0,
        ));
    }
    Ok(out)
}

/// Least-squares slope of v_x against t for samples with t in [t0, t1].
fn slope(series: &[(f64, DVec3, DVec3)], t0: f64, t1: f64) -> f64 {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .filter(|s| s.0 >= t0 && s.0 <= t1)
        .map(|s| (s.0, s.1.x))
        .collect();
    let n = pts.len() as f64;
    let (mt, mv) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let cov: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum();
    let var: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    cov / var
}

fn rolling_floor(mu_r: f64, g: DVec3) -> crate::config::SceneConfig {
    let mut cfg = floor_config(g);
    cfg.contact.mu_r = mu_r;
    cfg
}

/// docs/MODEL.md 10.4: constant-torque rolling friction decelerates a rolling ball at (5/7) mu_r g.
pub fn rolling_friction(choice: EngineChoice) -> Result<Vec<Check>> {
    let (mu_r, v0) = (0.1, 0.1);
    let cfg = rolling_floor(mu_r, DVec3::new(0.0, 0.0, -G_FLOOR));
    let mut eng = settled_ball(
        choice,
        &cfg,
        DVec3::new(v0, 0.0, 0.0),
        DVec3::new(0.0, v0 / 40.0, 0.0),
    )?;
    // The ball stops after v0 / a = 140 s; fit the slope well inside that.
    let series = ball_series(&mut *eng, 100.0, 10)?;
    let expected = -5.0 / 7.0 * mu_r * G_FLOOR;
    // 2%: the lever arm is R minus the overlap, and the fit starts after the spring has settled.
    Ok(vec![Check::new(
        "rolling_friction",
        "deceleration (m/s^2)",
        expected,
        slope(&series, 10.0, 90.0),
        0.02 * expected.abs(),
    )])
}

/// docs/MODEL.md 10.4: on an incline the ball stays put while tan(theta) <= mu_r, and rolls down
/// at (5/7) g (sin - mu_r cos) beyond. The field is tilted, the floor stays put.
pub fn incline(choice: EngineChoice) -> Result<Vec<Check>> {
    let mu_r = 0.1;
    let mut out = Vec::new();
    let g_at = |tan: f64| {
        let th = tan.atan();
        DVec3::new(G_FLOOR * th.sin(), 0.0, -G_FLOOR * th.cos())
    };
    // Held. The constant-torque law gives no torque at zero spin, so under KDK with predicted
    // spins the limiter settles at a creep spin w* = dt tau / I, i.e. a creep speed
    // v* = dt g sin(theta) / 0.4 that vanishes with dt (derived in docs/VALIDATION.md). Check the
    // creep against that formula at dt and dt/10 instead of accelerating down the slope.
    let g_hold = g_at(0.8 * mu_r);
    let sin_th = (0.8 * mu_r).atan().sin();
    for refine in [1.0, 10.0] {
        let mut hold = rolling_floor(mu_r, g_hold);
        hold.dt /= refine;
        let mut eng = engine_for(choice, resolve(&hold)?)?;
        let series = ball_series(&mut *eng, 300.0, (10.0 * refine) as u64)?;
        let (mid, end) = (series[series.len() / 2], *series.last().expect("samples"));
        let creep = (end.2 - mid.2).length() / (end.0 - mid.0);
        let theory = hold.dt * G_FLOOR * sin_th / 0.4;
        out.push(Check::new(
            "incline",
            &format!("tan = 0.8 mu_r, dt/{refine}: creep speed / (dt g sin / 0.4)"),
            1.0,
            creep / theory,
            0.05,
        ));
    }

    let th = (1.5 * mu_r).atan();
    let roll = rolling_floor(mu_r, g_at(1.5 * mu_r));
    let mut eng = engine_for(choice, resolve(&roll)?)?;
    let series = ball_series(&mut *eng, 100.0, 10)?;
    let expected = 5.0 / 7.0 * G_FLOOR * (th.sin() - mu_r * th.cos());
    out.push(Check::new(
        "incline",
        "tan = 1.5 mu_r: acceleration down the slope (m/s^2)",
        expected,
        slope(&series, 20.0, 95.0),
        0.03 * expected,
    ));
    Ok(out)
}

/// docs/MODEL.md 10.5: a rigidly co-rotating touching pair of equal spheres, held in contact by
/// gravity at its exact equilibrium overlap, feels no tangential, rolling or twisting response.
pub fn objectivity(choice: EngineChoice) -> Result<Vec<Check>> {
    let mut out = Vec::new();
    for model in ["constant_torque", "spring"] {
        let mut cfg = base_config("pair");
        cfg.gravity.enabled = true;
        cfg.contact.mu_s = 0.7;
        cfg.contact.mu_r = 0.1;
        cfg.contact.mu_t = 0.1;
        cfg.contact.rolling_model = model.into();
        let (m, s, g, k) = (M_LARGE, 160.0, cfg.gravity.g, cfg.contact.k_n);
        let omega = 2e-4;
        // Force balance per sphere: k_n x = G m^2 d / s^3 (softened) - m omega^2 d / 2.
        let d = k * s / (k + g * m * m / s.powi(3) - m * omega * omega / 2.0);
        let w = DVec3::new(0.0, 0.0, omega);
        let (ra, rb) = (
            DVec3::new(-d / 2.0, 0.0, 0.0),
            DVec3::new(d / 2.0, 0.0, 0.0),
        );
        cfg.particles.list = Some(vec![
            entry(
                "large",
                ra.to_array(),
                w.cross(ra).to_array(),
                w.to_array(),
                false,
            ),
            entry(
                "large",
                rb.to_array(),
                w.cross(rb).to_array(),
                w.to_array(),
                false,
            ),
        ]);
        let mut eng = engine_for(choice, resolve(&cfg)?)?;
        let d0 = eng.diagnostics()?[0].clone();
        let mut spin_err: f64 = 0.0;
        let mut side_force: f64 = 0.0;
        for _ in 0..20 {
            eng.advance(100)?;
            let st = eng.state()?;
            let nhat = (st.pos[1] - st.pos[0]).normalize();
            for i in 0..2 {
                spin_err = spin_err.max((st.spin[i] - w).length() / omega);
                side_force = side_force.max(st.acc[i].cross(nhat).length() / st.acc[i].length());
            }
        }
        let d1 = eng.diagnostics()?[0].clone();
        let p_scale = m * omega * d;
        let dp =
            (DVec3::from_array(d1.momentum) - DVec3::from_array(d0.momentum)).length() / p_scale;
        let l0 = DVec3::from_array(d0.angular_momentum);
        let dl = (DVec3::from_array(d1.angular_momentum) - l0).length() / l0.length();
        if d1.contacts != 1 {
            bail!("objectivity: the pair lost contact; the equilibrium set-up is wrong");
        }
        // Every response is zero in exact arithmetic. The predicted velocity differs from the
        // rigid rotation by O((omega dt)^2), which the tangential dashpot turns into a sideways
        // force of ~1e-9 of the net force; a law that is not objective gives O(100) here.
        out.push(Check::at_most(
            "objectivity",
            &format!("{model}: spin change / omega"),
            spin_err,
            1e-9,
        ));
        out.push(Check::at_most(
            "objectivity",
            &format!("{model}: sideways / net force"),
            side_force,
            1e-6,
        ));
        out.push(Check::at_most(
            "objectivity",
            &format!("{model}: momentum change / (m omega d)"),
            dp,
            1e-12,
        ));
        out.push(Check::at_most(
            "objectivity",
            &format!("{model}: relative angular momentum change"),
            dl,
            1e-10,
        ));
    }
    Ok(out)
}

/// docs/MODEL.md 10.6: a two-body Kepler orbit (a = 2000 m, e = 0.5) under leapfrog.
/// The two-body orbit of docs/MODEL.md 10.6 (a = 2 km, e = 0.5, released at apocentre) and its period.
pub(crate) fn kepler_orbit() -> (crate::config::SceneConfig, f64) {
    let mut cfg = base_config("kepler");
    let (m, g) = (M_LARGE, cfg.gravity.g);
    let (a, e) = (2000.0, 0.5);
    let gm = g * 2.0 * m;
    let r_apo = a * (1.0 + e);
    let v_apo = (gm * (1.0 - e) / r_apo).sqrt();
    cfg.particles.list = Some(vec![
        entry(
            "large",
            [-r_apo / 2.0, 0.0, 0.0],
            [0.0, -v_apo / 2.0, 0.0],
            [0.0; 3],
            false,
        ),
        entry(
            "large",
            [r_apo / 2.0, 0.0, 0.0],
            [0.0, v_apo / 2.0, 0.0],
            [0.0; 3],
            false,
        ),
    ]);
    let period = 2.0 * std::f64::consts::PI * (a.powi(3) / gm).sqrt();
    (cfg, period)
}

pub fn kepler(choice: EngineChoice) -> Result<Vec<Check>> {
    let (cfg, period) = kepler_orbit();
    let orbits = 20;
    let steps = (orbits as f64 * period / cfg.dt) as u64;
    let mut eng = engine_for(choice, resolve(&cfg)?)?;
    let d0 = eng.diagnostics()?[0].clone();
    let (e0, l0) = (d0.total_energy(), DVec3::from_array(d0.angular_momentum));
    let (mut first_orbit, mut last_orbit, mut l_err): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut apo_times = Vec::new();
    let st0 = eng.state()?;
    let mut sep = [st0.pos[0].distance(st0.pos[1]); 3];
    for step in 1..=steps {
        eng.advance(1)?;
        let d = eng.diagnostics()?[0].clone();
        let t = step as f64 * cfg.dt;
        let err = ((d.total_energy() - e0) / e0).abs();
        if t <= period {
            first_orbit = first_orbit.max(err);
        }
        if t >= (orbits - 1) as f64 * period {
            last_orbit = last_orbit.max(err);
        }
        l_err = l_err.max((DVec3::from_array(d.angular_momentum) - l0).length() / l0.length());
        let st = eng.state()?;
        sep = [sep[1], sep[2], st.pos[0].distance(st.pos[1])];
        if sep[1] > sep[0] && sep[1] >= sep[2] {
            // Parabolic peak through three samples gives the apocentre time to a fraction of dt.
            let off = 0.5 * (sep[0] - sep[2]) / (sep[0] - 2.0 * sep[1] + sep[2]);
            apo_times.push(t - cfg.dt + off * cfg.dt);
        }
    }
    if apo_times.len() < 2 {
        bail!("kepler: fewer than two apocentre passages seen");
    }
    let measured_period =
        (apo_times[apo_times.len() - 1] - apo_times[0]) / (apo_times.len() - 1) as f64;
    Ok(vec![
        // ~1000 steps per orbit: leapfrog's period error is O((dt/T)^2) ~ 1e-5.
        Check::new(
            "kepler",
            "period / analytic",
            1.0,
            measured_period / period,
            1e-3,
        ),
        Check::at_most("kepler", "relative angular momentum drift", l_err, 1e-12),
        Check::at_most(
            "kepler",
            "max relative energy error",
            first_orbit.max(last_orbit),
            1e-3,
        ),
        // Non-secular: the error in the last orbit is no larger than in the first (10% slack).
        Check::at_most(
            "kepler",
            "energy error last orbit / first orbit",
            last_orbit / first_orbit,
            1.1,
        ),
    ])
}

/// docs/MODEL.md 10.7: a cold uniform sphere collapses in the free-fall time; the median radius
/// halves at 0.8183 t_ff (the cycloid with cos^2(beta) = 1/2).
pub fn cold_collapse(choice: EngineChoice) -> Result<Vec<Check>> {
    let cfg = base_config("cold_collapse");
    let scene = resolve(&cfg)?;
    let centres_radius = cfg.particles.radius.expect("ball radius") - 40.0;
    let rho = scene.total_mass() / (4.0 / 3.0 * std::f64::consts::PI * centres_radius.powi(3));
    let t_ff = (3.0 * std::f64::consts::PI / (32.0 * cfg.gravity.g * rho)).sqrt();
    let mut eng = engine_for(choice, scene)?;
    let median_radius = |st: &crate::engine::EngineState| {
        let com = st.pos.iter().copied().sum::<DVec3>() / st.pos.len() as f64;
        let mut r: Vec<f64> = st.pos.iter().map(|p| p.distance(com)).collect();
        r.sort_by(f64::total_cmp);
        r[r.len() / 2]
    };
    let r0 = median_radius(&eng.state()?);
    let (mut t_prev, mut r_prev) = (0.0, r0);
    let mut t_half = f64::NAN;
    for _ in 0..(2.0 * t_ff / cfg.dt) as u64 {
        eng.advance(1)?;
        let st = eng.state()?;
        let (t, r) = (st.step as f64 * cfg.dt, median_radius(&st));
        if r <= 0.5 * r0 {
            t_half = t_prev + (r_prev - 0.5 * r0) / (r_prev - r) * (t - t_prev);
            break;
        }
        (t_prev, r_prev) = (t, r);
    }
    // 5%: 500 discrete bodies are not a smooth fluid.
    Ok(vec![Check::new(
        "cold_collapse",
        "time to halve the median radius / t_ff",
        0.8183,
        t_half / t_ff,
        0.05 * 0.8183,
    )])
}

/// docs/MODEL.md 10.8: kinetic + gravitational + spring + dissipated energy stays constant through
/// a violent 1000-particle collapse with friction (G x 100 so it happens in 6000 steps).
pub fn energy_audit(choice: EngineChoice) -> Result<Vec<Check>> {
    energy_audit_of("energy_audit", base_config("energy_audit"), choice)
}

/// The energy audit of `cfg` (the energy_audit scene, maybe with a lever changed).
pub(crate) fn energy_audit_of(
    case: &str,
    cfg: crate::config::SceneConfig,
    choice: EngineChoice,
) -> Result<Vec<Check>> {
    let steps = match cfg.protocol.first() {
        Some(ProtocolStep::Settle(s)) => s.steps,
        _ => bail!("energy_audit.json must start with a settle step"),
    };
    let every = cfg.output.sample_every;
    let mut eng = engine_for(choice, resolve(&cfg)?)?;
    let d0 = eng.diagnostics()?[0].clone();
    let (e0, scale) = (d0.total_energy(), d0.gravitational.abs());
    let mut worst: f64 = 0.0;
    let mut last = d0.clone();
    for _ in 0..steps / every {
        eng.advance(every)?;
        last = eng.diagnostics()?[0].clone();
        worst = worst.max((last.total_energy() - e0).abs() / scale);
    }
    Ok(vec![
        // The collapse must really have happened: contacts formed and energy was dissipated.
        Check::at_least(case, "contacts at the end", last.contacts as f64, 1000.0),
        Check::at_least(
            case,
            "dissipated / abs(E_grav(0))",
            last.dissipated / scale,
            0.05,
        ),
        // Leapfrog's bounded error in a stiff contact system; a bug in any term shows as O(0.1).
        Check::at_most(
            case,
            "max abs(E_total - E_total(0)) / abs(E_grav(0))",
            worst,
            5e-3,
        ),
    ])
}
