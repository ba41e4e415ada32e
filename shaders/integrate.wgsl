// integrate.wgsl: leapfrog kick-drift-kick with predicted velocities (CPU twin:
// src/engine/cpu/integrate.rs; composed after leapfrog.wgsl, whose arithmetic it applies to
// storage). State is f64; what the force kernels read is converted to `real`.

@group(0) @binding(0) var<storage, read_write> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read_write> vel: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read_write> spin: array<vec4<f64>>;
@group(0) @binding(3) var<storage, read_write> acc: array<vec4<f64>>;      // (acc, spin_acc) per particle
@group(0) @binding(4) var<storage, read_write> half_step: array<vec4<f64>>; // (vel_half, spin_half)
@group(0) @binding(5) var<storage, read_write> pred: array<vec4<real>>;     // (vel_pred, spin_pred, spin_half)
@group(0) @binding(6) var<storage, read> body: array<vec4<f64>>;
@group(0) @binding(7) var<storage, read> body_scene: array<u32>;
@group(0) @binding(8) var<storage, read> scene_f: array<f64>;
@group(0) @binding(9) var<storage, read> grav: array<vec4<real>>;
@group(0) @binding(10) var<storage, read> contact_out: array<vec4<real>>;
@group(0) @binding(11) var<storage, read_write> dissipated: array<f64>;
@group(0) @binding(12) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(13) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(14) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(15) var<storage, read> built_at: array<vec4<f64>>;
@group(0) @binding(16) var<storage, read_write> rebuild_at: array<atomic<u32>>;
// Gravity budget (gravity.wgsl): where the last evaluation saw each particle, each scene's
// budget state, and the step whose evaluation each scene asks for.
@group(0) @binding(17) var<storage, read> grav_origin: array<vec4<f64>>;
@group(0) @binding(18) var<storage, read> grav_budget: array<f64>;
@group(0) @binding(19) var<storage, read_write> refresh_at: array<atomic<u32>>;
// A linear hold's evaluation before the last (held_gravity.wgsl).
@group(0) @binding(20) var<storage, read> grav_prev: array<vec4<real>>;

var<immediate> now: Now;

override WG: u32 = 64u;
// kick_drift also bins the new positions (the first grid stage, fused to save a dispatch).
override BIN: bool = true;
// With Verlet lists kick_drift instead asks for a rebuild of the scene's lists when the particle
// has moved further than SF_REBUILD_DIST since they were built (CPU twin: NeighbourLists::mark_stale).
override LISTS: bool = false;
// Some scene holds gravity within a tolerance: kick_drift asks for its evaluation when a
// particle has moved further than the scene's limit since the last one, or its longest interval
// is up (CPU twin: CpuEngine::flag_gravity_refresh).
override BUDGET: bool = false;
// Gravity as r-RESPA impulses: acc holds the fast forces only, and gravity_impulse kicks the
// velocities by (INTERVAL dt / 2) g at both ends of each block of INTERVAL steps.
override IMPULSES: bool = false;
override INTERVAL: u32 = 1u;
// kick_kick_drift at the end of a gravity block: the closing and opening half-impulses sit
// between the kick and the next kick-drift.
override IMPULSE_BETWEEN: bool = false;

fn dt_of(k: u32) -> f64 {
    return scene_f[SCENE_F_STRIDE * k + SF_DT];
}

// `step`: the step this drift opens (the one whose forces come next).
fn kick_drift_one(i: u32, step: u32) {
    let k = body_scene[i];
    var x = pos[i].xyz;
    if (body[i].y != 0.0) {
        let dt = dt_of(k);
        let h = 0.5 * dt;
        let a = acc[2u * i].xyz;
        let wdot = acc[2u * i + 1u].xyz;
        let vh = half_kick(vel[i].xyz, h, a);
        let wh = half_kick(spin[i].xyz, h, wdot);
        x = x + dt * vh;
        pos[i] = vec4<f64>(x, 0.0);
        half_step[2u * i] = vec4<f64>(vh, 0.0);
        half_step[2u * i + 1u] = vec4<f64>(wh, 0.0);
        pred[3u * i] = vec4<real>(vr(half_kick(vh, h, a)), 0.0);
        pred[3u * i + 1u] = vec4<real>(vr(half_kick(wh, h, wdot)), 0.0);
        pred[3u * i + 2u] = vec4<real>(vr(wh), 0.0);
    }
    if (BIN) {
        // The cell grid.wgsl's cell_ids gives.
        let f = SCENE_F_STRIDE * k;
        let c = level_cell_of(k, body[i].x, x, scene_f[f + SF_GRID_SPLIT], scene_f[f + SF_INV_FINE], scene_f[f + SF_INV_CELL]);
        cell_of[i] = c;
        atomicAdd(&counts[c], 1u);
    }
    if (LISTS) {
        let limit = scene_f[SCENE_F_STRIDE * k + SF_REBUILD_DIST];
        let d = x - built_at[i].xyz;
        if (limit < 0.0 || dot(d, d) > limit * limit) {
            atomicMax(&rebuild_at[k], step);
        }
    }
    if (BUDGET && scene_f[SCENE_F_STRIDE * k + SF_GRAV_Q] != 0.0) {
        let d = x - grav_origin[i].xyz;
        let b = BUDGET_STRIDE * k;
        if (d.x * d.x + d.y * d.y + d.z * d.z > grav_budget[b + B_LIMIT2]
            || f64(step) >= grav_budget[b + B_DUE]) {
            atomicMax(&refresh_at[k], step);
        }
    }
}

@compute @workgroup_size(WG)
fn kick_drift(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x < arrayLength(&body_scene)) {
        kick_drift_one(gid.x, now.step);
    }
}

// Accelerations from this step's forces; fixed particles get none.
fn accelerations(i: u32) -> bool {
    let b = body[i];
    if (b.y == 0.0) {
        acc[2u * i] = vec4<f64>(0.0);
        acc[2u * i + 1u] = vec4<f64>(0.0);
        return false;
    }
    let k = body_scene[i];
    let base = SCENE_F_STRIDE * k;
    let ext = vec3<f64>(scene_f[base + SF_EXT_X], scene_f[base + SF_EXT_Y], scene_f[base + SF_EXT_Z]);
    let f = vec3<f64>(contact_out[CONTACT_VEC4 * i].xyz);
    let t = vec3<f64>(contact_out[CONTACT_VEC4 * i + 1u].xyz);
    acc[2u * i] = vec4<f64>(linear_acceleration(f, b.y, held_gravity(i, k, now.step), ext, !IMPULSES), 0.0);
    acc[2u * i + 1u] = vec4<f64>(t * b.z, 0.0);
    return true;
}

// The initial force evaluation: accelerations only.
@compute @workgroup_size(WG)
fn initial_accelerations(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i < arrayLength(&body_scene)) {
        accelerations(i);
    }
}

// One gravity half-impulse (CPU twin: integrate::gravity_impulse).
fn impulse_one(i: u32) {
    if (body[i].y != 0.0) {
        let t = 0.5 * (f64(INTERVAL) * dt_of(body_scene[i]));
        vel[i] = vec4<f64>(half_kick(vel[i].xyz, t, vec3<f64>(grav[i].xyz)), 0.0);
    }
}

@compute @workgroup_size(WG)
fn gravity_impulse(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x < arrayLength(&body_scene)) {
        impulse_one(gid.x);
    }
}

fn kick_one(i: u32) {
    if (accelerations(i)) {
        let dt = dt_of(body_scene[i]);
        let h = 0.5 * dt;
        let v = half_kick(half_step[2u * i].xyz, h, acc[2u * i].xyz);
        let w = half_kick(half_step[2u * i + 1u].xyz, h, acc[2u * i + 1u].xyz);
        vel[i] = vec4<f64>(v, 0.0);
        spin[i] = vec4<f64>(w, 0.0);
        // Charge the non-conservative work on v_{n+1}: see charge_dissipation in the CPU twin.
        let c = contact_out[CONTACT_VEC4 * i];
        let f_nc = vec3<f64>(c.xyz) - vec3<f64>(contact_out[CONTACT_VEC4 * i + 2u].xyz);
        let t = vec3<f64>(contact_out[CONTACT_VEC4 * i + 1u].xyz);
        dissipated[i] += dissipation(f64(c.w), f_nc, t, v, w, dt);
        if (!(is_finite3(pos[i].xyz) && is_finite3(v) && is_finite3(w))) {
            raise_fault(FAULT_NON_FINITE, i, 0u, now.step);
        }
    }
}

@compute @workgroup_size(WG)
fn kick(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x < arrayLength(&body_scene)) {
        kick_one(gid.x);
    }
}

// The kick that completes one step and the kick-drift that opens the next, in one dispatch: the
// same operations per particle in the same order as the two kernels, one dispatch fewer a step.
@compute @workgroup_size(WG)
fn kick_kick_drift(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i < arrayLength(&body_scene)) {
        kick_one(i);
        if (IMPULSE_BETWEEN) {
            impulse_one(i);
            impulse_one(i);
        }
        kick_drift_one(i, now.step + 1u);
    }
}
