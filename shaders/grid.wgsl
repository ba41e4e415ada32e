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
// Per scene: the step whose contacts need the scene's Verlet lists rebuilt (integrate.wgsl).
@group(0) @binding(9) var<storage, read> rebuild_at: array<u32>;
// Scene-list rebuilds so far (the bench reports how often lists are rebuilt).
@group(0) @binding(10) var<storage, read_write> rebuilds: array<atomic<u32>>;
@group(0) @binding(11) var<storage, read> body: array<vec4<f64>>;    // (radius, inv_mass, inv_inertia, mass)

var<immediate> now: Now;

override WG: u32 = 64u;
const SCAN_WG: u32 = 256u;

fn particle_cell(i: u32, k: u32) -> u32 {
    let f = SCENE_F_STRIDE * k;
    return level_cell_of(k, body[i].x, pos[i].xyz, scene_f[f + SF_GRID_SPLIT], scene_f[f + SF_INV_FINE], scene_f[f + SF_INV_CELL]);
}

@compute @workgroup_size(WG)
fn cell_ids(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&body_scene)) {
        return;
    }
    let c = particle_cell(i, body_scene[i]);
    cell_of[i] = c;
    atomicAdd(&counts[c], 1u);
}

var<workgroup> partial: array<u32, SCAN_WG>;

// Scan scene k's cell counts into starts (one workgroup, thread t). A scene's particles all bin
// into its own CELLS_PER_SCENE cells, so its cells start at its first particle id and the scenes
// scan independently (the same starts as one scan over the whole grid). Each thread scans a
// contiguous chunk of the scene's cells. Also zeroes the counts for the next binning (so no
// clear is needed between steps inside one compute pass) and seeds the cursors.
fn scan_scene(t: u32, k: u32) {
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

// One workgroup per scene.
@compute @workgroup_size(SCAN_WG)
fn prefix_sum(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    scan_scene(t, wid.x);
}

var<workgroup> rebuild: u32;

// With Verlet lists: the whole binning of one scene (cell ids, counts, scan, scatter) in one
// workgroup, and only at the steps whose lists are rebuilt, so most steps cost one empty dispatch
// instead of three grid stages. Storage barriers order the stages inside the workgroup.
@compute @workgroup_size(SCAN_WG)
fn build_grid(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    if (t == 0u) {
        rebuild = select(0u, 1u, rebuild_at[k] == now.step);
    }
    if (workgroupUniformLoad(&rebuild) == 0u) {
        return;
    }
    if (t == 0u) {
        atomicAdd(&rebuilds[0], 1u);
    }
    let start = scene_u[SCENE_U_STRIDE * k + SU_START];
    let end = scene_u[SCENE_U_STRIDE * k + SU_END];
    for (var i = start + t; i < end; i += SCAN_WG) {
        let c = particle_cell(i, k);
        cell_of[i] = c;
        atomicAdd(&counts[c], 1u);
    }
    storageBarrier();
    scan_scene(t, k);
    storageBarrier();
    for (var i = start + t; i < end; i += SCAN_WG) {
        let at = atomicAdd(&cursor[cell_of[i]], 1u);
        sorted[at] = i;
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
