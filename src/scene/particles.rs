//! What a scene is made of: its species and its particle arrays. Kept apart from the checks and
//! generators so that file formats (src/io/snapshot.rs) can use them without the rest.

use glam::DVec3;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Species {
    pub name: String,
    pub radius: f64,
    pub density: f64,
    pub mass: f64,
    pub inertia: f64,
    /// Contact-history slots of each particle of the species: the most contacts it can hold
    /// (`max_contacts`, or the scene's `max_contacts_per_particle`).
    pub slots: u32,
}

/// Particle arrays of one scene, in id order. Radius and mass come from the species.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    pub species: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub spin: Vec<DVec3>,
    pub fixed: Vec<bool>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.species.len()
    }
    pub fn is_empty(&self) -> bool {
        self.species.is_empty()
    }
    pub fn push(&mut self, species: u32, pos: DVec3, vel: DVec3, spin: DVec3, fixed: bool) {
        self.species.push(species);
        self.pos.push(pos);
        self.vel.push(vel);
        self.spin.push(spin);
        self.fixed.push(fixed);
    }
}

/// The index of the species called `name`.
pub fn species_index(species: &[Species], name: &str) -> Option<u32> {
    species
        .iter()
        .position(|s| s.name == name)
        .map(|i| i as u32)
}
