// gravity.wgsl: tiled direct-sum self-gravity within each scene (CPU twin:
// src/engine/cpu/gravity.rs). a_i = G sum_j m_j (r_j - r_i) / max(d, s_i + s_j)^3, j in
// increasing order, so the sum does not depend on scheduling. A workgroup walks the union of its
// particles' scene ranges in tiles held in workgroup memory; each thread skips partners outside
// its own scene, so a scene gets the same bits alone or in an ensemble.

@group(0) @binding(0) var<storage, read> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read> body: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read> body_scene: array<u32>;
@group(0) @binding(3) var<storage, read> scene_u: array<u32>;
@group(0) @binding(4) var<storage, read> scene_f: array<f64>;
@group(0) @binding(5) var<storage, read_write> grav: array<vec4<real>>;
// Split mode: the chunk sums, chunk-major (SPLIT x N).
@group(0) @binding(6) var<storage, read_write> partial: array<vec4<real>>;
// Gravity budget (BUDGET): where each particle was at its scene's last evaluation, the step
// whose evaluation each scene asked for (kick_drift), and each scene's budget state.
@group(0) @binding(7) var<storage, read_write> grav_origin: array<vec4<f64>>;
@group(0) @binding(8) var<storage, read> refresh_at: array<u32>;
@group(0) @binding(9) var<storage, read_write> grav_budget: array<f64>;
// Per particle at its scene's last evaluation: (|a_new - a_held|^2, squared displacement).
@group(0) @binding(10) var<storage, read_write> grav_change: array<vec2<f64>>;
// A linear hold (held_gravity.wgsl): the evaluation before the last, and where it saw each
// particle.
@group(0) @binding(11) var<storage, read_write> grav_prev: array<vec4<real>>;
@group(0) @binding(12) var<storage, read_write> grav_origin_prev: array<vec4<f64>>;

var<immediate> now: Now;

override WG: u32 = 64u;
// Relative mode (f32 forces): positions enter the tile once as f32 offsets from their scene's
// reference point (its centre of mass when the state was set), so the pair loop is pure f32
// (6e-5 m rounding 1 km from the reference, 1e-6 of an 80 m separation; the target is 1e-5). Absolute mode (f64 forces) differences the
// f64 positions per pair, as the CPU does, and matches it bit for bit.
override RELATIVE: bool = false;
// Some scene holds gravity within a tolerance: a scene with one is evaluated only at the steps
// kick_drift asked for (the others every step), and each body also sums its tidal coefficient
// G sum_j m_j / max(d, s)^3 into grav.w (src/engine/gravity_budget.rs).
override BUDGET: bool = false;

// Whether scene k's gravity is evaluated at this dispatch's step.
fn due(k: u32) -> bool {
    return !BUDGET || scene_f[SCENE_F_STRIDE * k + SF_GRAV_Q] == 0.0 || refresh_at[k] == now.step;
}

// Whether this module's direct sum evaluates scene k now (a tree scene's is tree_walk.wgsl's).
fn evaluates(k: u32) -> bool {
    return due(k) && scene_f[SCENE_F_STRIDE * k + SF_TREE_INV_THETA2] == 0.0;
}

var<workgroup> tile_pos: array<vec4<f64>, WG>;
var<workgroup> tile_rel: array<vec4<f32>, WG>;
var<workgroup> tile_body: array<vec2<real>, WG>;
var<workgroup> range_lo: u32;
var<workgroup> range_hi: u32;
var<workgroup> range_evaluates: u32;

fn reference(k: u32) -> vec3<f64> {
    let b = SCENE_F_STRIDE * k;
    return vec3<f64>(scene_f[b + SF_REF_X], scene_f[b + SF_REF_Y], scene_f[b + SF_REF_Z]);
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32,
        @builtin(workgroup_id) wid: vec3<u32>) {
    let n = arrayLength(&body_scene);
    let i = gid.x;
    if (lid == 0u) {
        let first = wid.x * WG;
        let last = min(first + WG, n) - 1u;
        range_lo = scene_u[SCENE_U_STRIDE * body_scene[first] + SU_START];
        range_hi = scene_u[SCENE_U_STRIDE * body_scene[last] + SU_END];
        var any = false;
        for (var k = body_scene[first]; k <= body_scene[last]; k++) {
            any = any || evaluates(k);
        }
        range_evaluates = select(0u, 1u, any);
    }
    let lo = workgroupUniformLoad(&range_lo);
    let hi = workgroupUniformLoad(&range_hi);
    // A workgroup whose scenes all hold their gravity this step has nothing to do.
    if (workgroupUniformLoad(&range_evaluates) == 0u) {
        return;
    }

    var live = i < n;
    if (live) {
        live = evaluates(body_scene[i]);
    }
    var k = 0u;
    var my_lo = 0u;
    var my_hi = 0u;
    var ri = vec3<f64>(0.0);
    var ri_rel = vec3<f32>(0.0);
    var si = real(0.0);
    if (live) {
        k = body_scene[i];
        my_lo = scene_u[SCENE_U_STRIDE * k + SU_START];
        my_hi = scene_u[SCENE_U_STRIDE * k + SU_END];
        ri = pos[i].xyz;
        ri_rel = vec3<f32>(ri - reference(k));
        si = real(body[i].x);
    }
    var a = vr(0.0);
    var tidal = real(0.0);
    for (var base = lo; base < hi; base += WG) {
        let j = base + lid;
        if (j < hi) {
            if (RELATIVE) {
                tile_rel[lid] = vec4<f32>(vec3<f32>(pos[j].xyz - reference(body_scene[j])), 0.0);
            } else {
                tile_pos[lid] = pos[j];
            }
            tile_body[lid] = vec2<real>(real(body[j].x), real(body[j].w));
        }
        workgroupBarrier();
        let m = min(WG, hi - base);
        for (var t = 0u; t < m; t++) {
            let jj = base + t;
            if (jj >= my_lo && jj < my_hi && jj != i) {
                var rho: vr;
                if (RELATIVE) {
                    rho = vr(tile_rel[t].xyz - ri_rel);
                } else {
                    rho = vr(tile_pos[t].xyz - ri);
                }
                let d = max(length(rho), si + tile_body[t].x);
                let w = tile_body[t].y / (d * d * d);
                a += rho * w;
                if (BUDGET) {
                    tidal += w;
                }
            }
        }
        workgroupBarrier();
    }
    if (live) {
        let g = real(scene_f[SCENE_F_STRIDE * k + SF_G]);
        store(i, vec4<real>(a * g, tidal * g));
    }
}

// Write body i's new gravity; with a budget, first measure how far the applied one had drifted
// (and with a linear hold keep the last evaluation as the one before).
fn store(i: u32, fresh: vec4<real>) {
    let k = body_scene[i];
    if (BUDGET && scene_f[SCENE_F_STRIDE * k + SF_GRAV_Q] != 0.0) {
        let da = vec3<f64>(fresh.xyz) - held_gravity(i, k, now.step);
        let dx = pos[i].xyz - grav_origin[i].xyz;
        grav_change[i] = vec2<f64>(da.x * da.x + da.y * da.y + da.z * da.z,
                                   dx.x * dx.x + dx.y * dx.y + dx.z * dx.z);
        if (scene_f[SCENE_F_STRIDE * k + SF_GRAV_LINEAR] != 0.0) {
            grav_prev[i] = grav[i];
            grav_origin_prev[i] = grav_origin[i];
        }
        grav_origin[i] = pos[i];
    }
    grav[i] = fresh;
}

// Split mode (gravity.split = SPLIT > 1): SPLIT threads per body, to fill a GPU that one thread
// per body leaves mostly idle. Thread t = c N + i sums body i's chunk c of its scene (j in
// increasing order, the pair term as in `main`) into partial[t]; the threads of a warp share c and
// so read the same j together. `combine` adds the chunk sums in chunk order. CPU twin:
// acceleration_block's chunks in src/engine/cpu/gravity.rs.
override SPLIT: u32 = 1u;

// Particles [x, y) of chunk c of scene k (SPLIT contiguous chunks of equal length, the last short).
fn chunk_of(k: u32, c: u32) -> vec2<u32> {
    let lo = scene_u[SCENE_U_STRIDE * k + SU_START];
    let hi = scene_u[SCENE_U_STRIDE * k + SU_END];
    let len = (hi - lo + SPLIT - 1u) / SPLIT;
    let a = min(lo + c * len, hi);
    return vec2<u32>(a, min(a + len, hi));
}

@compute @workgroup_size(WG)
fn partial_sums(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = arrayLength(&body_scene);
    let t = gid.x;
    if (t >= n * SPLIT) {
        return;
    }
    let i = t % n;
    let k = body_scene[i];
    if (!evaluates(k)) {
        return;
    }
    let ri = pos[i].xyz;
    let ri_rel = vec3<f32>(ri - reference(k));
    let si = real(body[i].x);
    let r = chunk_of(k, t / n);
    var a = vr(0.0);
    var tidal = real(0.0);
    for (var j = r.x; j < r.y; j++) {
        if (j == i) {
            continue;
        }
        var rho: vr;
        if (RELATIVE) {
            rho = vr(vec3<f32>(pos[j].xyz - reference(k)) - ri_rel);
        } else {
            rho = vr(pos[j].xyz - ri);
        }
        let bj = body[j];
        let d = max(length(rho), si + real(bj.x));
        let w = real(bj.w) / (d * d * d);
        a += rho * w;
        if (BUDGET) {
            tidal += w;
        }
    }
    partial[t] = vec4<real>(a, tidal);
}

@compute @workgroup_size(WG)
fn combine(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = arrayLength(&body_scene);
    let i = gid.x;
    if (i >= n || !evaluates(body_scene[i])) {
        return;
    }
    var a = partial[i];
    for (var c = 1u; c < SPLIT; c++) {
        a += partial[c * n + i];
    }
    let g = real(scene_f[SCENE_F_STRIDE * body_scene[i] + SF_G]);
    store(i, a * g);
}

// After an evaluation, one thread per scene with a budget: in particle order sum |a|^2 and take
// the largest tidal coefficient, drift and displacement, then set the next displacement limit:
// the same operations as BudgetConstants::after_evaluation. CPU twin: CpuEngine::gravity_budget.
@compute @workgroup_size(WG)
fn budget(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= arrayLength(&scene_u) / SCENE_U_STRIDE) {
        return;
    }
    let fb = SCENE_F_STRIDE * k;
    let q = scene_f[fb + SF_GRAV_Q];
    if (q == 0.0 || refresh_at[k] != now.step) {
        return;
    }
    let lo = scene_u[SCENE_U_STRIDE * k + SU_START];
    let hi = scene_u[SCENE_U_STRIDE * k + SU_END];
    var a2 = 0.0lf;
    var c_max = 0.0lf;
    var e2_max = 0.0lf;
    var d2_max = 0.0lf;
    for (var i = lo; i < hi; i++) {
        let g = vec4<f64>(grav[i]);
        a2 += g.x * g.x + g.y * g.y + g.z * g.z;
        c_max = max(c_max, g.w);
        let ch = grav_change[i];
        e2_max = max(e2_max, ch.x);
        d2_max = max(d2_max, ch.y);
    }
    let mean = a2 / f64(hi - lo);
    let cap2 = scene_f[fb + SF_GRAV_CAP2];
    var floor2 = cap2;
    if (c_max > 0.0) {
        floor2 = min(q * mean / (c_max * c_max), cap2);
    }
    let b = BUDGET_STRIDE * k;
    var limit2 = floor2;
    var worst2 = grav_budget[b + B_WORST2];
    let evaluations = grav_budget[b + B_EVALUATIONS];
    if (evaluations > 0.0) {
        var next2 = 4.0 * grav_budget[b + B_LIMIT2];
        if (e2_max > 0.0) {
            let target2 = scene_f[fb + SF_GRAV_TARGET2];
            if (sloped(k)) {
                next2 = min(faster_than_linear(scene_f[fb + SF_GRAV_LINEAR] * mean / e2_max, d2_max), next2);
            } else {
                next2 = min(target2 * mean * d2_max / e2_max, next2);
            }
            if (mean > 0.0) {
                worst2 = max(worst2, e2_max / (scene_f[fb + SF_GRAV_TOL2] * mean));
            }
        }
        limit2 = max(next2, floor2);
    }
    let last_before = grav_budget[b + B_LAST];
    grav_budget[b + B_LIMIT2] = limit2;
    grav_budget[b + B_DUE] = f64(now.step) + scene_f[fb + SF_GRAV_MAX_INTERVAL];
    grav_budget[b + B_LAST] = f64(now.step);
    grav_budget[b + B_EVALUATIONS] = evaluations + 1.0;
    grav_budget[b + B_FLOOR2] = floor2;
    grav_budget[b + B_WORST2] = worst2;
    if (scene_f[fb + SF_GRAV_LINEAR] != 0.0) {
        grav_budget[b + B_PREV] = last_before;
        grav_budget[b + B_SINCE_VOID] = grav_budget[b + B_SINCE_VOID] + 1.0;
    }
}

// The next squared limit after an extrapolated hold (gravity_budget::faster_than_linear).
fn faster_than_linear(r2: f64, d2: f64) -> f64 {
    if (r2 < 1.0) {
        return d2 * r2;
    }
    // g^2 for g = 1.25, 1.5, 2, largest last.
    var g2 = 1.0lf;
    if (1.5625lf * 1.5625lf <= r2) {
        g2 = 1.5625lf;
    }
    if (2.25lf * 2.25lf <= r2) {
        g2 = 2.25lf;
    }
    if (4.0lf * 4.0lf <= r2) {
        g2 = 4.0lf;
    }
    return d2 * g2;
}

// After a velocity change from outside (a shake): each scene's limit back to its floor, since
// the measured error rate belongs to the motion before. CPU twin: CpuEngine::set_velocities.
@compute @workgroup_size(WG)
fn budget_reset(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k < arrayLength(&scene_u) / SCENE_U_STRIDE) {
        let b = BUDGET_STRIDE * k;
        grav_budget[b + B_LIMIT2] = grav_budget[b + B_FLOOR2];
        grav_budget[b + B_SINCE_VOID] = 0.0;
    }
}
