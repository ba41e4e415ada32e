//! Gravity: the two-body orbit, the cold collapse and the energy audit (MODEL.md 10.6-10.8).
use super::species;
use crate::config::ProtocolStep;
use crate::engine::EngineChoice;
use crate::validation::{base_config, engine_for, entry, resolve, Check};
use anyhow::{bail, Result};
use glam::DVec3;

/// The two-body orbit of docs/MODEL.md 10.6 (a = 2 km, e = 0.5, released at apocentre) and its period.
pub(crate) fn kepler_orbit() -> (crate::config::SceneConfig, f64) {
    let mut cfg = base_config("kepler");
    let (m, g) = (species(&cfg, "large").0, cfg.gravity.g);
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

/// docs/MODEL.md 10.6: a two-body Kepler orbit (a = 2000 m, e = 0.5) under leapfrog.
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
