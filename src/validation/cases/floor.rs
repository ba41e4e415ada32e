//! A ball on a fixed floor sphere: angular momentum at the wall, sliding to rolling, rolling
//! friction and the incline (MODEL.md 10.2-10.4).
use super::{collide, species, G_FLOOR};
use crate::engine::{Engine, EngineChoice};
use crate::validation::{base_config, engine_for, entry, resolve, Check};
use anyhow::Result;
use glam::DVec3;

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
    let (m, r) = species(&cfg, "ball");
    let inertia = 0.4 * m * r * r;
    let l0 = m * r * vx;
    collide(&mut *eng, 40.0 + 1.0e6, 200_000)?;
    let st = eng.state()?;
    let l1 = m * r * st.vel[1].x + inertia * st.spin[1].y;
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
