// reduce.wgsl: per-scene diagnostics on the GPU (CPU twin: src/engine/diagnostics.rs), so a
// sample reads back a few numbers per scene instead of the contact histories. One workgroup per
// scene; each invocation sums a fixed stride of particles in f64, then a fixed-shape tree combines
// the partial sums: the result does not depend on scheduling.

@group(0) @binding(0) var<storage, read> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read> vel: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read> spin: array<vec4<f64>>;
@group(0) @binding(3) var<storage, read> body: array<vec4<f64>>;
@group(0) @binding(4) var<storage, read> scene_u: array<u32>;
@group(0) @binding(5) var<storage, read> scene_f: array<f64>;
@group(0) @binding(6) var<storage, read> slots: array<vec4<real>>;
@group(0) @binding(7) var<storage, read> dissipated: array<f64>;
@group(0) @binding(8) var<storage, read> peak: array<f32>;
@group(0) @binding(9) var<storage, read> overflow: array<u32>;
@group(0) @binding(10) var<storage, read_write> diag: array<f64>;
// Where each particle's slots start (n + 1; a species has its own count).
@group(0) @binding(11) var<storage, read> slot_start: array<u32>;

const RWG: u32 = 256u;

// Per-scene output layout: diag[DIAG_STRIDE * k + q].
const D_KE_T: u32 = 0u;
const D_KE_R: u32 = 1u;
const D_GRAV: u32 = 2u;
const D_SPRING: u32 = 3u;
const D_DISS: u32 = 4u;
const D_PX: u32 = 5u;
const D_LX: u32 = 8u;
const D_CONTACTS: u32 = 11u;
const D_PEAK: u32 = 12u;
const D_OVERFLOW: u32 = 13u;
const DIAG_STRIDE: u32 = 16u;

var<workgroup> part: array<f64, RWG>;

fn partner_of(i: u32, s: u32) -> u32 {
    return slot_partner_id(slots[SLOT_VEC4 * (slot_start[i] + s)].w);
}

// Sum (or, with `is_max`, maximise) one quantity over the workgroup and store it for scene k.
fn combine(t: u32, v: f64, is_max: bool, k: u32, q: u32) {
    part[t] = v;
    workgroupBarrier();
    for (var s = RWG / 2u; s > 0u; s = s / 2u) {
        if (t < s) {
            if (is_max) {
                part[t] = max(part[t], part[t + s]);
            } else {
                part[t] = part[t] + part[t + s];
            }
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        diag[DIAG_STRIDE * k + q] = part[0];
    }
    workgroupBarrier();
}

@compute @workgroup_size(RWG)
fn main(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    let lo = scene_u[SCENE_U_STRIDE * k + SU_START];
    let hi = scene_u[SCENE_U_STRIDE * k + SU_END];
    let fb = SCENE_F_STRIDE * k;
    let g = scene_f[fb + SF_G];
    let ext = vec3<f64>(scene_f[fb + SF_EXT_X], scene_f[fb + SF_EXT_Y], scene_f[fb + SF_EXT_Z]);
    let contacts_on = (scene_u[SCENE_U_STRIDE * k + SU_FLAGS] & FLAG_CONTACTS) != 0u;
    let spring_rolling = (scene_u[SCENE_U_STRIDE * k + SU_FLAGS] & FLAG_ROLLING_SPRING) != 0u;
    let k_n = scene_f[fb + SF_KN];
    let k_t = scene_f[fb + SF_KT];
    let beta = scene_f[fb + SF_BETA];
    let cohesion = scene_f[fb + SF_COHESION];

    var ke_t: f64 = 0.0;
    var ke_r: f64 = 0.0;
    var pot: f64 = 0.0;
    var spring: f64 = 0.0;
    var diss: f64 = 0.0;
    var p = vec3<f64>(0.0);
    var l = vec3<f64>(0.0);
    var contacts: f64 = 0.0;
    var pk: f64 = 0.0;
    var ov: f64 = 0.0;
    for (var i = lo + t; i < hi; i += RWG) {
        let b = body[i];
        let x = pos[i].xyz;
        if (b.y > 0.0) {
            let m = b.w;
            let inertia = 1.0 / b.z;
            let v = vel[i].xyz;
            let w = spin[i].xyz;
            ke_t += 0.5 * m * dot(v, v);
            ke_r += 0.5 * inertia * dot(w, w);
            p += m * v;
            l += m * cross(x, v) + inertia * w;
            pot -= m * dot(ext, x);
        }
        diss += dissipated[i];
        pk = max(pk, f64(peak[i]));
        ov += f64(overflow[i]);
        if (g > 0.0) {
            for (var j = i + 1u; j < hi; j++) {
                let d = distance(x, pos[j].xyz);
                let s = b.x + body[j].x;
                let mm = g * b.w * body[j].w;
                if (d >= s) {
                    pot -= mm / d;
                } else {
                    pot -= mm * (3.0 * s * s - d * d) / (2.0 * s * s * s);
                }
            }
        }
        if (contacts_on) {
            for (var sl = 0u; sl < slot_start[i + 1u] - slot_start[i]; sl++) {
                let j = partner_of(i, sl);
                if (j == NO_PARTNER) {
                    break;
                }
                if (j < i) {
                    continue;
                }
                contacts += 1.0;
                let ov_x = max(b.x + body[j].x - distance(x, pos[j].xyz), 0.0);
                let base = SLOT_VEC4 * (slot_start[i] + sl);
                let sv = vec3<f64>(slots[base].xyz);
                var normal = 0.5 * k_n * ov_x * ov_x;
                if (cohesion > 0.0) {
                    let rs = b.x * body[j].x / (b.x + body[j].x);
                    normal -= cohesion * rs * rs * ov_x;
                }
                spring += normal + 0.5 * k_t * dot(sv, sv);
                if (spring_rolling) {
                    let r_star = b.x * body[j].x / (b.x + body[j].x);
                    let br2 = (beta * r_star) * (beta * r_star);
                    let th = vec3<f64>(slots[base + 2u].xyz);
                    let tt = f64(slots[base + 1u].w);
                    spring += 0.5 * k_n * br2 * dot(th, th) + k_t * br2 * tt * tt;
                }
            }
        }
    }
    combine(t, ke_t, false, k, D_KE_T);
    combine(t, ke_r, false, k, D_KE_R);
    combine(t, pot, false, k, D_GRAV);
    combine(t, spring, false, k, D_SPRING);
    combine(t, diss, false, k, D_DISS);
    combine(t, p.x, false, k, D_PX);
    combine(t, p.y, false, k, D_PX + 1u);
    combine(t, p.z, false, k, D_PX + 2u);
    combine(t, l.x, false, k, D_LX);
    combine(t, l.y, false, k, D_LX + 1u);
    combine(t, l.z, false, k, D_LX + 2u);
    combine(t, contacts, false, k, D_CONTACTS);
    combine(t, pk, true, k, D_PEAK);
    combine(t, ov, false, k, D_OVERFLOW);
}
