//! Per-scene diagnostics in f64 from an engine state: energies (kinetic, gravitational, spring,
//! dissipated), momenta, contact count, peak overlap and slot overflows. Engine-independent, so
//! both engines are audited by the same arithmetic.

use super::{EngineState, Ensemble, NO_PARTNER};
use crate::engine::tree::accuracy::{sample, Reference};
use crate::physics::pair::{history_energy, normal_energy};
use crate::scene::GravityMethod;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diagnostics {
    pub scene: usize,
    pub step: u64,
    pub time: f64,
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    /// Self-gravity plus the potential of any external field.
    pub gravitational: f64,
    /// Energy held in normal, tangential and rolling springs.
    pub spring: f64,
    pub dissipated: f64,
    pub momentum: [f64; 3],
    /// About the origin, orbital plus spin.
    pub angular_momentum: [f64; 3],
    pub contacts: u64,
    pub max_overlap_fraction: f64,
    pub slot_overflows: u64,
    /// For a tree scene with `gravity.tolerance`: the tree's largest force error at this state
    /// over the rms acceleration, measured against the exact sum as at load (the load chose
    /// theta on the starting positions; a pile that disperses or collapses changes the error).
    pub tree_error: Option<f64>,
}

impl Diagnostics {
    pub fn kinetic(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
    /// Kinetic + gravitational + spring + dissipated: constant up to the integrator's error.
    pub fn total_energy(&self) -> f64 {
        self.kinetic() + self.gravitational + self.spring + self.dissipated
    }
}

/// Gravitational pair potential, linear inside contact like the force (docs/MODEL.md sec. 6).
pub fn pair_potential(g: f64, m1: f64, m2: f64, d: f64, s: f64) -> f64 {
    if d >= s {
        -g * m1 * m2 / d
    } else {
        -g * m1 * m2 * (3.0 * s * s - d * d) / (2.0 * s * s * s)
    }
}

pub fn compute(e: &Ensemble, st: &EngineState) -> Vec<Diagnostics> {
    (0..e.scenes.len())
        .map(|k| scene_diagnostics(e, st, k))
        .collect()
}

fn scene_diagnostics(e: &Ensemble, st: &EngineState, k: usize) -> Diagnostics {
    let scene = &e.scenes[k];
    let range = e.scene_range(k);
    let mut d = Diagnostics {
        scene: k,
        step: st.step,
        time: st.step as f64 * e.dt,
        kinetic_translational: 0.0,
        kinetic_rotational: 0.0,
        gravitational: 0.0,
        spring: 0.0,
        dissipated: 0.0,
        momentum: [0.0; 3],
        angular_momentum: [0.0; 3],
        contacts: 0,
        max_overlap_fraction: 0.0,
        slot_overflows: 0,
        tree_error: None,
    };
    let mut p = glam::DVec3::ZERO;
    let mut l = glam::DVec3::ZERO;
    for i in range.clone() {
        if e.inv_mass[i] > 0.0 {
            let m = e.mass[i];
            let inertia = 1.0 / e.inv_inertia[i];
            d.kinetic_translational += 0.5 * m * st.vel[i].length_squared();
            d.kinetic_rotational += 0.5 * inertia * st.spin[i].length_squared();
            p += m * st.vel[i];
            l += m * st.pos[i].cross(st.vel[i]) + inertia * st.spin[i];
            d.gravitational -= m * scene.external_acceleration.dot(st.pos[i]);
        }
        d.dissipated += st.dissipated[i];
        d.max_overlap_fraction = d.max_overlap_fraction.max(st.peak_overlap[i]);
        d.slot_overflows += st.overflow[i] as u64;
        if let (Some(g), GravityMethod::Direct) = (scene.gravity, scene.gravity_method) {
            for j in i + 1..range.end {
                let dist = st.pos[i].distance(st.pos[j]);
                d.gravitational +=
                    pair_potential(g, e.mass[i], e.mass[j], dist, e.radius[i] + e.radius[j]);
            }
        }
        if let Some(pc) = &e.pair[k] {
            let m = &pc.m;
            for slot in &st.slots[e.slots_of(i)] {
                let j = slot.partner;
                if j == NO_PARTNER || (j as usize) < i {
                    continue;
                }
                let j = j as usize;
                d.contacts += 1;
                let x = (e.radius[i] + e.radius[j] - st.pos[i].distance(st.pos[j])).max(0.0);
                d.spring += normal_energy(pc, e.radius[i], e.radius[j], x)
                    + history_energy(m, e.radius[i], e.radius[j], &slot.history);
            }
        }
    }
    // A tree scene's potential comes from a tree of the same settings (the pair sum is O(N^2)).
    if let (Some(g), GravityMethod::Tree(t)) = (scene.gravity, scene.gravity_method) {
        let b = crate::engine::tree::Bodies::of_scene(e, &st.pos, k);
        let mut tree = crate::engine::tree::Tree::default();
        tree.build(&b);
        d.gravitational += g * tree.potential(&b, &t);
        if scene.tree_accuracy.is_some() {
            let reference = Reference::new(&b, sample(b.pos.len()));
            d.tree_error = Some(reference.max_error(&b, &tree, &t));
        }
    }
    d.momentum = p.to_array();
    d.angular_momentum = l.to_array();
    d
}
