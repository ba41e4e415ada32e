// scene_loop.wgsl: the other GPU design, one workgroup per scene looping whole steps inside one
// dispatch, with barriers between the phases: kick-drift, gravity and contact search in one
// pass over the scene (the j-loop visits every pair anyway, so no grid), contact_sum.wgsl, kick.
// No per-step dispatch at all. The same operations in the same order as integrate.wgsl,
// gravity.wgsl (absolute mode) and contacts.wgsl, so the bits equal the dispatch design's and the
// CPU's: the integration arithmetic is leapfrog.wgsl's, shared with integrate.wgsl. Composed
// after leapfrog.wgsl, contact_law.wgsl and contact_sum.wgsl. Scenes of at most WG particles;
// gravity every step or as impulses every INTERVAL steps.

@group(0) @binding(0) var<storage, read_write> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read_write> vel: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read_write> spin: array<vec4<f64>>;
@group(0) @binding(3) var<storage, read_write> acc: array<vec4<f64>>;      // (acc, spin_acc) per particle
@group(0) @binding(4) var<storage, read_write> pred: array<vec4<real>>;    // (vel_pred, spin_pred, spin_half)
@group(0) @binding(5) var<storage, read> body: array<vec4<f64>>;          // (radius, inv_mass, inv_inertia, mass)
@group(0) @binding(6) var<storage, read> scene_u: array<u32>;
@group(0) @binding(7) var<storage, read> scene_f: array<f64>;
@group(0) @binding(8) var<storage, read_write> grav: array<vec4<real>>;
@group(0) @binding(9) var<storage, read_write> slots_a: array<vec4<real>>;
@group(0) @binding(10) var<storage, read_write> slots_b: array<vec4<real>>;
@group(0) @binding(11) var<storage, read_write> contact_out: array<vec4<real>>;
@group(0) @binding(12) var<storage, read_write> dissipated: array<f64>;
@group(0) @binding(13) var<storage, read_write> peak: array<f32>;
@group(0) @binding(14) var<storage, read_write> overflow: array<u32>;
@group(0) @binding(15) var<storage, read_write> status: array<atomic<u32>>;

// The first step this dispatch completes and how many it runs.
struct Chunk {
    first: u32,
    steps: u32,
}
var<immediate> chunk: Chunk;

// Threads per workgroup: the most particles a scene may have in this design.
override WG: u32 = 1024u;
// Gravity as r-RESPA impulses every INTERVAL steps (integrate.wgsl has the same switches).
override IMPULSES: bool = false;
override INTERVAL: u32 = 1u;
// Contact slots of every particle (the host refuses species with their own count here).
override MAX_SLOTS: u32 = 24u;
// Positions are read in tiles of this many from storage into workgroup memory (16 KiB).
const TILE: u32 = 256u;

var<workgroup> tile_pos: array<vec4<f64>, TILE>;
var<workgroup> tile_body: array<vec4<f64>, TILE>;

// Step s + 1 reads the slots of step s (slots_a when s is even) and writes the other buffer, as
// the dispatch design's two bind groups do; `step_now` is the step being completed.
var<private> even: bool;
var<private> step_now: u32;

// Every particle has MAX_SLOTS slots here (the host refuses species with their own count).
fn slot_first(i: u32) -> u32 {
    return MAX_SLOTS * i;
}

fn slot_count(i: u32) -> u32 {
    return MAX_SLOTS;
}

fn old_slot(b: u32) -> vec4<real> {
    if (even) {
        return slots_a[b];
    }
    return slots_b[b];
}

fn set_new_slot(b: u32, v: vec4<real>) {
    if (even) {
        slots_b[b] = v;
    } else {
        slots_a[b] = v;
    }
}

// contact_sum.wgsl raises its faults through this (leapfrog.wgsl's raise_fault at this step).
fn fault(code: u32, i: u32, j: u32) {
    raise_fault(code, i, j, step_now);
}

struct Sweep {
    gravity: vr,
    kept: u32,
}

// One pass over the scene [lo, hi) in tiles: particle i's gravity (j in increasing order, as
// gravity.wgsl sums it) and its contact partners (as contacts.wgsl's grid search finds them:
// every j with d < s_i + s_j, not both fixed, in increasing order, at most MAX_SLOTS kept).
// Every thread of the workgroup must call it.
fn sweep(i: u32, live: bool, lo: u32, hi: u32, lid: u32, xi: vec3<f64>, bi: vec4<f64>, gravity: bool,
         search: bool) -> Sweep {
    var out = Sweep(vr(0.0), 0u);
    var total = 0u;
    let si = real(bi.x);
    for (var base = lo; base < hi; base += TILE) {
        let j = base + lid;
        if (lid < TILE && j < hi) {
            tile_pos[lid] = pos[j];
            tile_body[lid] = body[j];
        }
        workgroupBarrier();
        let m = min(TILE, hi - base);
        if (live) {
            for (var t = 0u; t < m; t++) {
                let jj = base + t;
                if (jj == i) {
                    continue;
                }
                let bj = tile_body[t];
                let rho64 = tile_pos[t].xyz - xi;
                if (gravity) {
                    let rho = vr(rho64);
                    let d = max(length(rho), si + real(bj.x));
                    out.gravity += rho * (real(bj.w) / (d * d * d));
                }
                if (search && bi.y + bj.y != 0.0) {
                    let d2 = dot(rho64, rho64);
                    let s = bi.x + bj.x;
                    if (d2 == 0.0) {
                        fault(FAULT_COINCIDENT, min(i, jj), max(i, jj));
                    } else if (d2 < s * s) {
                        total += 1u;
                        if (out.kept < MAX_SLOTS) {
                            found[out.kept] = jj;
                            out.kept += 1u;
                        }
                    }
                }
            }
        }
        workgroupBarrier();
    }
    if (live && total > out.kept) {
        overflow[i] += 1u;
        fault(FAULT_OVERFLOW, i, total);
    }
    return out;
}

@compute @workgroup_size(WG)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    let lo = scene_u[SCENE_U_STRIDE * k + SU_START];
    let hi = scene_u[SCENE_U_STRIDE * k + SU_END];
    let m = load_material(k);
    let search = (m.flags & FLAG_CONTACTS) != 0u;
    let i = lo + lid;
    let live = i < hi;
    let base = SCENE_F_STRIDE * k;
    let dt = scene_f[base + SF_DT];
    let h = 0.5 * dt;
    let g = real(scene_f[base + SF_G]);
    let ext = vec3<f64>(scene_f[base + SF_EXT_X], scene_f[base + SF_EXT_Y], scene_f[base + SF_EXT_Z]);

    // Each thread keeps its particle's state in registers between steps.
    var bi = vec4<f64>(0.0);
    var x = vec3<f64>(0.0);
    var v = vec3<f64>(0.0);
    var w = vec3<f64>(0.0);
    var a = vec3<f64>(0.0);
    var wdot = vec3<f64>(0.0);
    if (live) {
        bi = body[i];
        x = pos[i].xyz;
        v = vel[i].xyz;
        w = spin[i].xyz;
        a = acc[2u * i].xyz;
        wdot = acc[2u * i + 1u].xyz;
    }
    let free = live && bi.y != 0.0;
    var bad = false;
    // Gravity (times G) as last evaluated: every step, or at the last block end with impulses.
    var gr = vr(0.0);
    if (live) {
        gr = grav[i].xyz;
    }
    let impulse = 0.5 * (f64(INTERVAL) * dt);
    let steps = chunk.steps;
    for (var s = 0u; s < steps; s++) {
        step_now = chunk.first + s;
        // Step s + 1 of the run reads the slots written by step s: slots_a when s is even.
        even = (step_now - 1u) % 2u == 0u;

        // A gravity block opens with a half-impulse (integrate.wgsl's impulse_one).
        if (IMPULSES && free && (step_now - 1u) % INTERVAL == 0u) {
            v = half_kick(v, impulse, vec3<f64>(gr));
        }
        // Kick-drift (integrate.wgsl's kick_drift).
        var vh = v;
        var wh = w;
        if (free) {
            vh = half_kick(v, h, a);
            wh = half_kick(w, h, wdot);
            x = x + dt * vh;
            pos[i] = vec4<f64>(x, 0.0);
            pred[3u * i] = vec4<real>(vr(half_kick(vh, h, a)), 0.0);
            pred[3u * i + 1u] = vec4<real>(vr(half_kick(wh, h, wdot)), 0.0);
            pred[3u * i + 2u] = vec4<real>(vr(wh), 0.0);
        }
        // Every new position and prediction is in storage before any thread reads them.
        storageBarrier();
        workgroupBarrier();

        let block_end = step_now % INTERVAL == 0u;
        let sw = sweep(i, live, lo, hi, lid, x, bi, !IMPULSES || block_end, search);
        if (!IMPULSES || block_end) {
            gr = sw.gravity * g;
        }
        // A scene without contacts keeps zero contact forces and empty slots, as the dispatch
        // design's contacts kernel would leave them.
        if (live && search) {
            contact_sum(i, m, sw.kept);
        }
        // Partners have read this step's positions before the next step moves them.
        storageBarrier();
        workgroupBarrier();

        // Accelerations and kick (integrate.wgsl's accelerations and kick_one).
        if (free) {
            let o = CONTACT_VEC4 * i;
            let f = vec3<f64>(contact_out[o].xyz);
            let t = vec3<f64>(contact_out[o + 1u].xyz);
            a = linear_acceleration(f, bi.y, vec3<f64>(gr), ext, !IMPULSES);
            wdot = t * bi.z;
            v = half_kick(vh, h, a);
            w = half_kick(wh, h, wdot);
            let f_nc = f - vec3<f64>(contact_out[o + 2u].xyz);
            dissipated[i] += dissipation(f64(contact_out[o].w), f_nc, t, v, w, dt);
            if (!bad && !(is_finite3(x) && is_finite3(v) && is_finite3(w))) {
                bad = true;
                raise_fault(FAULT_NON_FINITE, i, 0u, step_now);
            }
            // ... and closes with one.
            if (IMPULSES && block_end) {
                v = half_kick(v, impulse, vec3<f64>(gr));
            }
        } else if (live) {
            a = vec3<f64>(0.0);
            wdot = vec3<f64>(0.0);
        }
    }
    if (live) {
        grav[i] = vec4<real>(gr, 0.0);
        vel[i] = vec4<f64>(v, 0.0);
        spin[i] = vec4<f64>(w, 0.0);
        acc[2u * i] = vec4<f64>(a, 0.0);
        acc[2u * i + 1u] = vec4<f64>(wdot, 0.0);
    }
}
