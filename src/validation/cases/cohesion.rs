//! Cohesion (MODEL.md 10.9): a large and a small grain in contact, spun up about their centre of
//! mass until they part. The pair holds while the bond's pull and gravity supply the centripetal
//! force, mu w^2 d <= F_c + G M m / d^2, and parts above it: without gravity this is the pull of
//! the bond alone, with gravity the spin at which a grain sheds rises with the cohesion as that
//! balance says.
use super::species;
use crate::analysis::spin;
use crate::config::SceneConfig;
use crate::engine::EngineChoice;
use crate::validation::{base_config, engine_for, entry, resolve, Check};
use anyhow::{bail, Result};
use glam::DVec3;

/// The spin ramp: to START of the predicted parting spin in RAMP_HOLDS holds, then up by STEP
/// of it per hold until the pair is found apart at the end of a hold. A pair that parts at the
/// predicted spin is found there or one hold later (the gap opens slowly so near the balance);
/// the ring-down of each increment's small extra load (damped with eps_n = 0.2) may part it a
/// fraction of a STEP early.
const START: f64 = 0.9;
const STEP: f64 = 0.001;
const RAMP_HOLDS: u32 = 20;
const HOLD_STEPS: u64 = 50;
const MOST_STEPS: u32 = 200;
/// Steps for the pair to meet and come to rest before the ramp.
const SETTLE_STEPS: u64 = 2000;

/// The variants: (label, gravity on, cohesion in units of the config's).
const VARIANTS: [(&str, bool, f64); 4] = [
    ("bond alone", false, 1.0),
    ("gravity alone", true, 0.0),
    ("gravity and bond", true, 1.0),
    ("gravity and 3x bond", true, 3.0),
];

/// docs/MODEL.md 10.9: the spin at which a cohesive pair parts, against the force balance.
pub fn cohesive_spin(choice: EngineChoice) -> Result<Vec<Check>> {
    let base = base_config("cohesion");
    let mut checks = Vec::new();
    for (label, gravity, scale) in VARIANTS {
        let mut cfg = base.clone();
        cfg.gravity.enabled = gravity;
        cfg.contact.cohesion *= scale;
        let (predicted, found) = parting_spin(choice, &cfg)?;
        checks.push(Check::new(
            "cohesive_spin",
            &format!("{label}: parting spin / force balance"),
            // Found one hold late at most: half a step above on average.
            1.0 + STEP / 2.0,
            found / predicted,
            // Two ramp steps: 0.2 % of the spin, 0.4 % of the force balance.
            2.0 * STEP,
        ));
    }
    Ok(checks)
}

/// (predicted, measured) spin (rad/s) at which the pair of `cfg` parts.
fn parting_spin(choice: EngineChoice, cfg: &SceneConfig) -> Result<(f64, f64)> {
    let (m_l, s_l) = species(cfg, "large");
    let (m_s, s_s) = species(cfg, "small");
    let mu = m_l * m_s / (m_l + m_s);
    let d = s_l + s_s;
    let f_g = if cfg.gravity.enabled {
        cfg.gravity.g * m_l * m_s / (d * d)
    } else {
        0.0
    };
    // Start a millimetre apart, closing at a millimetre a second, and let the pair come to
    // rest in contact (scenes may not start overlapping).
    let mut cfg = cfg.clone();
    let (gap, closing) = (1e-3, 1e-3);
    let (f_l, f_s) = (m_s / (m_l + m_s), m_l / (m_l + m_s));
    cfg.particles.list = Some(vec![
        entry(
            "large",
            [-(d + gap) * f_l, 0.0, 0.0],
            [closing * f_l, 0.0, 0.0],
            [0.0; 3],
            false,
        ),
        entry(
            "small",
            [(d + gap) * f_s, 0.0, 0.0],
            [-closing * f_s, 0.0, 0.0],
            [0.0; 3],
            false,
        ),
    ]);
    let scene = resolve(&cfg)?;
    let f_c = scene.material.map_or(0.0, |m| m.cohesive_force(s_l, s_s));
    let predicted = ((f_c + f_g) / (mu * d)).sqrt();
    let mut eng = engine_for(choice, scene.clone())?;
    let spin_to = |eng: &mut dyn crate::engine::Engine, w: f64| -> Result<()> {
        let st = eng.state()?;
        let (v, s) = spin::set_spin_rate(&scene, &st.pos, &st.vel, &st.spin, DVec3::Z, w);
        eng.set_velocities(&v)?;
        eng.set_spins(&s)?;
        Ok(())
    };
    let apart = |eng: &mut dyn crate::engine::Engine| -> Result<bool> {
        let st = eng.state()?;
        Ok(st.pos[0].distance(st.pos[1]) >= d)
    };
    eng.advance(SETTLE_STEPS)?;
    if apart(eng.as_mut())? {
        bail!("the pair did not come to rest in contact");
    }
    for k in 1..=RAMP_HOLDS {
        spin_to(
            eng.as_mut(),
            predicted * START * k as f64 / RAMP_HOLDS as f64,
        )?;
        eng.advance(HOLD_STEPS)?;
        if apart(eng.as_mut())? {
            bail!("the pair parted during the ramp to {START} of the predicted spin");
        }
    }
    for k in 1..=MOST_STEPS {
        let w = predicted * (START + STEP * k as f64);
        spin_to(eng.as_mut(), w)?;
        eng.advance(HOLD_STEPS)?;
        if apart(eng.as_mut())? {
            return Ok((predicted, w));
        }
    }
    bail!(
        "the pair did not part up to {} of the predicted spin",
        START + STEP * MOST_STEPS as f64
    )
}
