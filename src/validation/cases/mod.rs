//! The validation cases of docs/MODEL.md sec. 10, one file per family. Expected numbers are
//! analytic or the reference values docs/MODEL.md gives; each tolerance is stated beside its
//! check and argued in a comment. Masses and radii come from the case's own config.

mod cohesion;
mod floor;
mod gravity;
mod objectivity;
mod pair;

pub use cohesion::cohesive_spin;
pub use floor::{incline, rolling_friction, slide_to_roll, wall_angular_momentum};
pub(crate) use gravity::{cold_collapse, energy_audit, energy_audit_of, kepler, kepler_orbit};
pub use objectivity::objectivity;
pub use pair::{head_on, oblique};

use crate::config::SceneConfig;
use crate::engine::Engine;
use anyhow::{bail, Result};

/// The floor cases' field strength (m/s^2).
const G_FLOOR: f64 = 0.01;

/// (mass, radius) of the species `name` of `cfg`, the mass as the scene computes it.
fn species(cfg: &SceneConfig, name: &str) -> (f64, f64) {
    let s = cfg
        .species
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("the validation config has no species {name}"));
    (crate::physics::sphere_mass(s.radius, s.density), s.radius)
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
