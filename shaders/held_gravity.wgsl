// held_gravity.wgsl: the gravity a scene with a tolerance applies between two evaluations
// (src/engine/gravity_budget.rs). Composed after integrate.wgsl and gravity.wgsl, which declare
// scene_f, grav, grav_prev and grav_budget. CPU twin: CpuEngine::extrapolate_gravity.

// Whether scene k extrapolates now: a linear hold whose last two evaluations both follow the
// last change of its motion from outside (SceneBudget::sloped).
fn sloped(k: u32) -> bool {
    return BUDGET && scene_f[SCENE_F_STRIDE * k + SF_GRAV_LINEAR] != 0.0
        && grav_budget[BUDGET_STRIDE * k + B_SINCE_VOID] >= 2.0;
}

// Particle i's gravity at `step`: a1 + (a1 - a0) min((step - t1) / (t1 - t0), 1) where its
// scene k extrapolates, else the last evaluation's a1 (SceneBudget::slope_weight; the same
// operations as the CPU's).
fn held_gravity(i: u32, k: u32, step: u32) -> vec3<f64> {
    let a1 = vec3<f64>(grav[i].xyz);
    if (!sloped(k)) {
        return a1;
    }
    let b = BUDGET_STRIDE * k;
    let last = grav_budget[b + B_LAST];
    let w = min((f64(step) - last) / (last - grav_budget[b + B_PREV]), 1.0);
    return a1 + (a1 - vec3<f64>(grav_prev[i].xyz)) * w;
}
