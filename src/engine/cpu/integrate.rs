//! Leapfrog kick-drift-kick with predicted velocities (docs/MODEL.md sec. 7), the CPU twin of
//! `shaders/integrate.wgsl`. Fixed particles never move.

use crate::engine::{EngineState, Ensemble};
use glam::DVec3;

/// Half-step and predicted velocities made by the first kick, read by the force evaluation.
#[derive(Debug, Clone, Default)]
pub struct Predicted {
    pub vel_half: Vec<DVec3>,
    pub spin_half: Vec<DVec3>,
    pub vel_pred: Vec<DVec3>,
    pub spin_pred: Vec<DVec3>,
}

impl Predicted {
    pub fn new(n: usize) -> Self {
        let z = vec![DVec3::ZERO; n];
        Predicted {
            vel_half: z.clone(),
            spin_half: z.clone(),
            vel_pred: z.clone(),
            spin_pred: z,
        }
    }
    /// Before the first force evaluation the "predicted" state is the initial one.
    pub fn at_rest_of(&mut self, st: &EngineState) {
        self.vel_half.copy_from_slice(&st.vel);
        self.vel_pred.copy_from_slice(&st.vel);
        self.spin_half.copy_from_slice(&st.spin);
        self.spin_pred.copy_from_slice(&st.spin);
    }
}

/// v_{n+1/2} = v_n + dt/2 a_n, r_{n+1} = r_n + dt v_{n+1/2}, v_pred = v_n + dt a_n.
pub fn kick_drift(e: &Ensemble, st: &mut EngineState, p: &mut Predicted) {
    let h = 0.5 * e.dt;
    for i in 0..e.len() {
        if e.inv_mass[i] == 0.0 {
            continue;
        }
        p.vel_half[i] = st.vel[i] + h * st.acc[i];
        p.spin_half[i] = st.spin[i] + h * st.spin_acc[i];
        st.pos[i] += e.dt * p.vel_half[i];
        p.vel_pred[i] = p.vel_half[i] + h * st.acc[i];
        p.spin_pred[i] = p.spin_half[i] + h * st.spin_acc[i];
    }
}

/// v_{n+1} = v_{n+1/2} + dt/2 a_{n+1}.
pub fn kick(e: &Ensemble, st: &mut EngineState, p: &Predicted) {
    let h = 0.5 * e.dt;
    for i in 0..e.len() {
        if e.inv_mass[i] == 0.0 {
            continue;
        }
        st.vel[i] = p.vel_half[i] + h * st.acc[i];
        st.spin[i] = p.spin_half[i] + h * st.spin_acc[i];
    }
}

/// r-RESPA gravity half-impulse: v += (gravity_interval dt / 2) g, at both ends of a block.
pub fn gravity_impulse(e: &Ensemble, st: &mut EngineState, grav: &[DVec3]) {
    let t = e.impulse_time();
    for ((v, g), inv_mass) in st.vel.iter_mut().zip(grav).zip(&e.inv_mass) {
        if *inv_mass != 0.0 {
            *v += t * *g;
        }
    }
}

/// Dissipation of this step. The force evaluated at step n+1 acts in the second half-kick of
/// this step and the first of the next; together they change the kinetic energy by exactly
/// F . v_{n+1} dt. So the non-conservative forces' work charged on v_{n+1}, less what the
/// history springs stored, closes the energy audit up to the integrator's bounded error.
pub fn charge_dissipation(
    e: &Ensemble,
    st: &mut EngineState,
    sums: &[super::contacts::ParticleContacts],
) {
    for (i, c) in sums.iter().enumerate() {
        let work = (c.force - c.spring_force).dot(st.vel[i]) + c.torque.dot(st.spin[i]);
        st.dissipated[i] += c.released - e.dt * work;
    }
}
