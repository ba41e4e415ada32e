// grid.wgsl: uniform-grid binning (CPU twin: src/engine/cpu/grid.rs). Counting uses integer
// atomics, whose result does not depend on order; the scatter order inside a cell does, but the
// contact kernel sorts each particle's partners by id, so nothing downstream sees it.

@group(0) @binding(0) var<storage, read> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read> body_scene: array<u32>;
@group(0) @binding(2) var<storage, read> scene_f: array<f64>;
@group(0) @binding(3) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(4) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> starts: array<u32>;
@group(0) @binding(6) var<storage, read_write> cursor: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(8) var<storage, read> scene_u: array<u32>;

override WG: u32 = 64u;
const SCAN_WG: u32 = 256u;

@compute @workgroup_size(WG)
fn cell_ids(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&body_scene)) {
        return;
    }
    let k = body_scene[i];
    let inv = scene_f[SCENE_F_STRIDE * k + SF_INV_CELL];
    let x = pos[i];
    let c = cell_id(k, vec3<u32>(cell_coord(x.x, inv), cell_coord(x.y, inv), cell_coord(x.z, inv)));
    cell_of[i] = c;
    atomicAdd(&counts[c], 1u);
}

var<workgroup> partial: array<u32, SCAN_WG>;

// One workgroup per scene: a scene's particles all bin into its own CELLS_PER_SCENE cells, so its
// cells start at its first particle id and the scenes scan independently (the same starts as one
// scan over the whole grid). Each thread scans a contiguous chunk of the scene's cells. Also
// zeroes the counts for the next step (so no clear is needed between steps inside one compute
// pass) and seeds the cursors.
@compute @workgroup_size(SCAN_WG)
fn prefix_sum(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    let first = k * CELLS_PER_SCENE;
    let chunk = CELLS_PER_SCENE / SCAN_WG;
    let lo = first + t * chunk;
    let hi = lo + chunk;
    var sum = 0u;
    for (var c = lo; c < hi; c++) {
        sum += atomicLoad(&counts[c]);
    }
    partial[t] = sum;
    workgroupBarrier();
    if (t == 0u) {
        var acc = scene_u[SCENE_U_STRIDE * k + SU_START];
        for (var q = 0u; q < SCAN_WG; q++) {
            let v = partial[q];
            partial[q] = acc;
            acc += v;
        }
        if (first + CELLS_PER_SCENE == arrayLength(&starts) - 1u) {
            starts[first + CELLS_PER_SCENE] = acc;
        }
    }
    workgroupBarrier();
    var run = partial[t];
    for (var c = lo; c < hi; c++) {
        let n = atomicLoad(&counts[c]);
        starts[c] = run;
        atomicStore(&cursor[c], run);
        atomicStore(&counts[c], 0u);
        run += n;
    }
}

@compute @workgroup_size(WG)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&cell_of)) {
        return;
    }
    let at = atomicAdd(&cursor[cell_of[i]], 1u);
    sorted[at] = i;
}
