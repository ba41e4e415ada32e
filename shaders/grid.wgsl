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

// One workgroup: each thread scans a contiguous chunk of cells. Also zeroes the counts for the
// next step (so no clear is needed between steps inside one compute pass) and seeds the cursors.
@compute @workgroup_size(SCAN_WG)
fn prefix_sum(@builtin(local_invocation_index) t: u32) {
    let cells = arrayLength(&starts) - 1u;
    let chunk = (cells + SCAN_WG - 1u) / SCAN_WG;
    let lo = min(t * chunk, cells);
    let hi = min(lo + chunk, cells);
    var sum = 0u;
    for (var c = lo; c < hi; c++) {
        sum += atomicLoad(&counts[c]);
    }
    partial[t] = sum;
    workgroupBarrier();
    if (t == 0u) {
        var acc = 0u;
        for (var k = 0u; k < SCAN_WG; k++) {
            let v = partial[k];
            partial[k] = acc;
            acc += v;
        }
        starts[cells] = acc;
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
