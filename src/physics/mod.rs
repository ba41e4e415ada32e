//! The contact model's constants (docs/MODEL.md sec. 3-5, 8) and the f64 pair law both engines follow.

pub mod lanes;
pub mod pair;
pub mod pair_lanes;

use std::f64::consts::PI;

/// Rolling and twisting friction model (docs/MODEL.md sec. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RollingModel {
    ConstantTorque,
    Spring,
}

/// One scene's material: everything the pair law needs besides the two particles.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    pub k_n: f64,
    pub k_t: f64,
    pub eps_n: f64,
    pub eps_t: f64,
    pub mu_s: f64,
    pub mu_r: f64,
    pub mu_t: f64,
    pub rolling: RollingModel,
    pub beta: f64,
    /// Tensile strength of a bond between touching grains (Pa); 0: cohesionless
    /// (docs/MODEL.md sec. 5c).
    #[serde(default)]
    pub cohesion: f64,
}

impl Material {
    /// C = damping_factor * sqrt(mu): the eps-dependent part of S12 Eqs. 15-16, once per scene.
    pub fn normal_damping_factor(&self) -> f64 {
        damping_factor(self.k_n, self.eps_n)
    }
    pub fn tangential_damping_factor(&self) -> f64 {
        damping_factor(self.k_t, self.eps_t)
    }
    /// Does any tangential force exist? With mu_s = 0 the Coulomb cap removes it entirely.
    pub fn has_tangential(&self) -> bool {
        self.mu_s > 0.0
    }
    pub fn has_rolling(&self) -> bool {
        self.mu_r > 0.0 || self.mu_t > 0.0
    }
    pub fn has_cohesion(&self) -> bool {
        self.cohesion > 0.0
    }
    /// The cohesive force of a touching pair of radii s_1, s_2: the tensile strength times the
    /// contact area pi (beta r*)^2, r* = s_1 s_2 / (s_1 + s_2) (docs/MODEL.md sec. 5c).
    pub fn cohesive_force(&self, s_1: f64, s_2: f64) -> f64 {
        cohesive_force(self.cohesion_factor(), s_1, s_2)
    }
    /// sigma pi beta^2: times r*^2 this is the cohesive force (computed once per scene).
    pub fn cohesion_factor(&self) -> f64 {
        self.cohesion * PI * self.beta * self.beta
    }
}

/// A bond's pull for radii s_1, s_2: `factor` (sigma pi beta^2) times r*^2.
pub fn cohesive_force(factor: f64, s_1: f64, s_2: f64) -> f64 {
    let r_star = s_1 * s_2 / (s_1 + s_2);
    factor * r_star * r_star
}

/// -2 ln(eps) sqrt(k / (pi^2 + ln^2 eps)); times sqrt(mu) this is the dashpot coefficient.
pub fn damping_factor(k: f64, eps: f64) -> f64 {
    let l = eps.ln();
    -2.0 * l * (k / (PI * PI + l * l)).sqrt()
}

/// Dashpot coefficient C for spring k, restitution eps and reduced mass mu.
pub fn damping_coefficient(k: f64, mu: f64, eps: f64) -> f64 {
    damping_factor(k, eps) * mu.sqrt()
}

/// Damped normal contact duration tau = pi sqrt(mu / (k_n (1 - xi^2))) (S12 Eq. 37).
pub fn contact_duration(k_n: f64, mu: f64, eps_n: f64) -> f64 {
    let l = eps_n.ln();
    let one_minus_xi2 = PI * PI / (PI * PI + l * l);
    PI * (mu / (k_n * one_minus_xi2)).sqrt()
}

/// Undamped half period pi sqrt(mu / k_n): P16 chose dt as this over 30 for a large-large pair.
pub fn undamped_half_period(k_n: f64, mu: f64) -> f64 {
    PI * (mu / k_n).sqrt()
}

pub fn reduced_mass(m1: f64, m2: f64) -> f64 {
    m1 * m2 / (m1 + m2)
}

pub fn sphere_mass(radius: f64, density: f64) -> f64 {
    4.0 / 3.0 * PI * radius.powi(3) * density
}
