// tree_due.wgsl: whether scene k has a tree and evaluates its gravity at `step`, the one
// predicate of the plan, the build and the walk (composed into tree_plan.wgsl, tree_build.wgsl
// and tree_walk.wgsl, which each declare scene_f, refresh_at and the BUDGET override). A scene
// with a tolerance evaluates at the steps kick_drift asked for, the others at every gravity step.

fn tree_evaluates(k: u32, step: u32) -> bool {
    let f = SCENE_F_STRIDE * k;
    if (scene_f[f + SF_TREE_INV_THETA2] == 0.0 || scene_f[f + SF_G] == 0.0) {
        return false;
    }
    return !BUDGET || scene_f[f + SF_GRAV_Q] == 0.0 || refresh_at[k] == step;
}
