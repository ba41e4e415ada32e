// leapfrog.wgsl: the per-particle arithmetic of a step as pure functions of values, shared by
// both GPU designs - integrate.wgsl works on storage, scene_loop.wgsl on registers - so that they
// run the same operations in the same order by construction (CPU twin:
// src/engine/cpu/integrate.rs). Also the fault words every stepping kernel raises.

// v + (dt / 2) a: every half kick, the predictions, and (with t = k dt / 2) a gravity impulse.
fn half_kick(v: vec3<f64>, h: f64, a: vec3<f64>) -> vec3<f64> {
    return v + h * a;
}

// A free particle's linear acceleration; gravity is left out when it is kicked as impulses.
fn linear_acceleration(f: vec3<f64>, inv_mass: f64, g: vec3<f64>, ext: vec3<f64>, with_gravity: bool) -> vec3<f64> {
    if (with_gravity) {
        return f * inv_mass + g + ext;
    }
    return f * inv_mass + ext;
}

// This step's dissipated energy, charged on v_{n+1}: the history springs' released energy minus
// the work of the non-conservative force and of the torque (charge_dissipation in the CPU twin).
fn dissipation(released: f64, f_nc: vec3<f64>, t: vec3<f64>, v: vec3<f64>, w: vec3<f64>, dt: f64) -> f64 {
    return released - dt * (dot(f_nc, v) + dot(t, w));
}

fn is_finite3(v: vec3<f64>) -> bool {
    // NaN fails every comparison; infinities exceed any finite bound.
    let m: f64 = 1.0e300;
    return all(abs(v) < vec3<f64>(m));
}

// Raise fault `code` for particle i (partner or count j) at `step`; needs the includer's `status`.
fn raise_fault(code: u32, i: u32, j: u32, step: u32) {
    let s = 4u * code;
    atomicAdd(&status[s], 1u);
    atomicMin(&status[s + 1u], i);
    atomicMin(&status[s + 2u], step);
    atomicStore(&status[s + 3u], j);
}
