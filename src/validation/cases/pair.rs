//! Two spheres meeting: head-on restitution and contact duration, oblique impacts (MODEL.md 10.1-10.2).
use super::{collide, species};
use crate::engine::EngineChoice;
use crate::physics::{self, contact_duration};
use crate::validation::{base_config, engine_for, entry, resolve, Check};
use anyhow::{bail, Result};
use glam::DVec3;

struct HeadOn {
    eps: f64,
    duration: f64,
    momentum_error: f64,
}

/// Two spheres approach along x at relative speed v in the centre-of-mass frame. The gap is
/// half a step of approach, so the contact always starts at the same phase of a step.
fn head_on_run(choice: EngineChoice, a: &str, b: &str, v: f64, dt: f64) -> Result<HeadOn> {
    let mut cfg = base_config("pair");
    let ((ma, ra), (mb, rb)) = (species(&cfg, a), species(&cfg, b));
    let s = ra + rb;
    let (va, vb) = (v * mb / (ma + mb), -v * ma / (ma + mb));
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
        let pair = base_config("pair");
        let mu = physics::reduced_mass(species(&pair, a).0, species(&pair, b).0);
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
