// scene_loop.wgsl: the other GPU design, one workgroup per scene looping many whole steps inside
// one dispatch (kick-drift, gravity, kick, with barriers between the phases), for gravity-only
// ensembles whose scenes fit one workgroup. No per-step dispatch at all: a chunk of steps costs
// one. Same operations in the same order as integrate.wgsl + gravity.wgsl (absolute mode), so
// the bits equal the dispatch design's and the CPU's.

@group(0) @binding(0) var<storage, read_write> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read_write> vel: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read_write> acc: array<vec4<f64>>;      // (acc, spin_acc) per particle
@group(0) @binding(3) var<storage, read> body: array<vec4<f64>>;          // (radius, inv_mass, inv_inertia, mass)
@group(0) @binding(4) var<storage, read> scene_u: array<u32>;
@group(0) @binding(5) var<storage, read> scene_f: array<f64>;
@group(0) @binding(6) var<storage, read_write> grav: array<vec4<real>>;
@group(0) @binding(7) var<storage, read_write> status: array<atomic<u32>>;

// The first step this dispatch completes and how many it runs.
struct Chunk {
    first: u32,
    steps: u32,
}
var<immediate> chunk: Chunk;

// Threads per workgroup: the most particles a scene may have in this design.
override WG: u32 = 1024u;
// Positions are read in tiles of this many from storage into workgroup memory.
const TILE: u32 = 256u;

var<workgroup> tile_pos: array<vec4<f64>, TILE>;
var<workgroup> tile_body: array<vec2<real>, TILE>;

fn is_finite3(v: vec3<f64>) -> bool {
    let m: f64 = 1.0e300;
    return all(abs(v) < vec3<f64>(m));
}

// Gravitational acceleration of particle i (if live) from its scene [lo, hi): j in increasing
// order, exactly gravity.wgsl's absolute-mode sum. Every thread of the workgroup must call it.
fn gravity_of(i: u32, live: bool, lo: u32, hi: u32, lid: u32, ri: vec3<f64>, si: real) -> vr {
    var a = vr(0.0);
    for (var base = lo; base < hi; base += TILE) {
        let j = base + lid;
        if (lid < TILE && j < hi) {
            tile_pos[lid] = pos[j];
            tile_body[lid] = vec2<real>(real(body[j].x), real(body[j].w));
        }
        workgroupBarrier();
        let m = min(TILE, hi - base);
        if (live) {
            for (var t = 0u; t < m; t++) {
                if (base + t != i) {
                    let rho = vr(tile_pos[t].xyz - ri);
                    let d = max(length(rho), si + tile_body[t].x);
                    a += rho * (tile_body[t].y / (d * d * d));
                }
            }
        }
        workgroupBarrier();
    }
    return a;
}

@compute @workgroup_size(WG)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    let lo = scene_u[SCENE_U_STRIDE * k + SU_START];
    let hi = scene_u[SCENE_U_STRIDE * k + SU_END];
    let i = lo + lid;
    let live = i < hi;
    let base = SCENE_F_STRIDE * k;
    let dt = scene_f[base + SF_DT];
    let h = 0.5 * dt;
    let g = real(scene_f[base + SF_G]);
    let ext = vec3<f64>(scene_f[base + SF_EXT_X], scene_f[base + SF_EXT_Y], scene_f[base + SF_EXT_Z]);

    // Each thread keeps its particle's state in registers between steps.
    var x = vec3<f64>(0.0);
    var v = vec3<f64>(0.0);
    var a = vec3<f64>(0.0);
    var free = false;
    var si = real(0.0);
    if (live) {
        x = pos[i].xyz;
        v = vel[i].xyz;
        a = acc[2u * i].xyz;
        free = body[i].y != 0.0;
        si = real(body[i].x);
    }
    var bad = false;
    let steps = chunk.steps;
    for (var s = 0u; s < steps; s++) {
        var vh = v;
        if (live && free) {
            vh = v + h * a;
            x = x + dt * vh;
            pos[i] = vec4<f64>(x, 0.0);
        }
        // Every new position is in storage before any thread reads a tile.
        storageBarrier();
        workgroupBarrier();
        let ga = gravity_of(i, live, lo, hi, lid, x, si);
        if (live) {
            if (free) {
                // integrate.wgsl's accelerations with zero contact force: (0 + g) + ext.
                let gr = ga * g;
                a = vec3<f64>(0.0) + vec3<f64>(gr) + ext;
                v = vh + h * a;
                if (!bad && !(is_finite3(x) && is_finite3(v))) {
                    bad = true;
                    let f = 4u * FAULT_NON_FINITE;
                    atomicAdd(&status[f], 1u);
                    atomicMin(&status[f + 1u], i);
                    atomicMin(&status[f + 2u], chunk.first + s);
                }
                if (s + 1u == steps) {
                    grav[i] = vec4<real>(gr, 0.0);
                }
            } else {
                a = vec3<f64>(0.0);
            }
        }
        // Tiles of this step are read before the next step's positions are written.
        workgroupBarrier();
    }
    if (live) {
        vel[i] = vec4<f64>(v, 0.0);
        acc[2u * i] = vec4<f64>(a, 0.0);
    }
}
