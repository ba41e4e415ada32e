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

override WG: u32 = 64u;
// Relative mode (f32 forces): positions enter the tile once as f32 offsets from their scene's
// reference point (its centre of mass when the state was set), so the pair loop is pure f32
// (6e-5 m rounding 1 km from the reference, 1e-6 of an 80 m separation; the target is 1e-5). Absolute mode (f64 forces) differences the
// f64 positions per pair, as the CPU does, and matches it bit for bit.
override RELATIVE: bool = false;

var<workgroup> tile_pos: array<vec4<f64>, WG>;
var<workgroup> tile_rel: array<vec4<f32>, WG>;
var<workgroup> tile_body: array<vec2<real>, WG>;
var<workgroup> range_lo: u32;
var<workgroup> range_hi: u32;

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
    }
    let lo = workgroupUniformLoad(&range_lo);
    let hi = workgroupUniformLoad(&range_hi);

    let live = i < n;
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
                a += rho * (tile_body[t].y / (d * d * d));
            }
        }
        workgroupBarrier();
    }
    if (live) {
        let g = real(scene_f[SCENE_F_STRIDE * k + SF_G]);
        grav[i] = vec4<real>(a * g, 0.0);
    }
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
    let ri = pos[i].xyz;
    let ri_rel = vec3<f32>(ri - reference(k));
    let si = real(body[i].x);
    let r = chunk_of(k, t / n);
    var a = vr(0.0);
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
        a += rho * (real(bj.w) / (d * d * d));
    }
    partial[t] = vec4<real>(a, 0.0);
}

@compute @workgroup_size(WG)
fn combine(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = arrayLength(&body_scene);
    let i = gid.x;
    if (i >= n) {
        return;
    }
    var a = partial[i].xyz;
    for (var c = 1u; c < SPLIT; c++) {
        a += partial[c * n + i].xyz;
    }
    let g = real(scene_f[SCENE_F_STRIDE * body_scene[i] + SF_G]);
    grav[i] = vec4<real>(a * g, 0.0);
}
