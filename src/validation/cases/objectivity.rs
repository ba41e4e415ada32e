//! A rigidly co-rotating pair feels no frictional response (MODEL.md 10.5).
use super::species;
use crate::engine::EngineChoice;
use crate::validation::{base_config, engine_for, entry, resolve, Check};
use anyhow::{bail, Result};
use glam::DVec3;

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
        let (m, r) = species(&cfg, "large");
        let (s, g, k) = (2.0 * r, cfg.gravity.g, cfg.contact.k_n);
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
