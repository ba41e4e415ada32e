// tree_build.wgsl: the Barnes-Hut octree of every tree scene (gravity.method "tree"), built on
// the device at each of its gravity evaluations. CPU twin: src/engine/tree/mod.rs; the cells,
// their depth-first order and every moment's arithmetic are the CPU's, so the walk
// (tree_walk.wgsl) gives the CPU's bits. The stages, each a dispatch (tree_plan.wgsl's plan
// first sets how many workgroups each one gets: none when no tree scene evaluates this step):
//   bounds   one workgroup per scene: the bounding cube the keys are taken in.
//   keys     per particle: (Morton key, scene-local id), unsorted, into tree_out.
//   merge    per position, once for each run width 1, 2, 4, ...: adjacent sorted runs merged
//            (keys and ids together are unique, so the sorted order is unique).
//   levels   per sorted position p: the levels of the cells that start at p (cells are runs of
//            a common key prefix; a cell is a leaf at <= LEAF_SIZE particles or the last level).
//   scan     one workgroup per scene: how many cells start before each position. Depth-first
//            order is (first particle, level), so that count is a cell's index.
//   cells    per position: the cells that start there, and each particle's leaf.
//   moments  per position, once per level from the deepest up: each cell's moments from its
//            members (a leaf) or its children in octant order.
// A scene that keeps its cells (FLAG_KEEPS_CELLS: a tree held within a tolerance) runs the stages
// before moments only at every TREE_REBUILD_EVERY-th of its evaluations; at the others its
// cells, their order and their sorted ids stay as the last build left them (no other stage
// writes a scene's part of these buffers) and only the moments are taken again (Tree::refit).

@group(0) @binding(0) var<storage, read> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read> body: array<vec4<f64>>;
@group(0) @binding(2) var<storage, read> body_scene: array<u32>;
@group(0) @binding(3) var<storage, read> scene_u: array<u32>;
@group(0) @binding(4) var<storage, read> scene_f: array<f64>;
@group(0) @binding(5) var<storage, read> refresh_at: array<u32>;
// Per scene: the cube's low corner and side.
@group(0) @binding(6) var<storage, read_write> tree_box: array<vec4<f64>>;
// Sort entries (key bits 32..62, key bits 0..31, scene-local id, 0), ping-pong by parity.
@group(0) @binding(7) var<storage, read> tree_in: array<vec4<u32>>;
@group(0) @binding(8) var<storage, read_write> tree_out: array<vec4<u32>>;
// Per sorted position: (first level starting here, its leaf's level, its leaf's first
// position, 0), and the number of cells that start here, then (after scan) before here.
@group(0) @binding(9) var<storage, read_write> tree_level: array<vec4<u32>>;
@group(0) @binding(10) var<storage, read_write> tree_before: array<u32>;
@group(0) @binding(11) var<storage, read_write> scene_cells: array<u32>;
@group(0) @binding(12) var<storage, read_write> tree_cell_u: array<vec4<u32>>;
@group(0) @binding(13) var<storage, read_write> tree_cell_f: array<f64>;
@group(0) @binding(14) var<storage, read_write> tree_leaf_of: array<u32>;
// The scenes' budgets (their evaluation counts), and where a scene that keeps its cells had its
// particles when they were last built (one element when no scene keeps them).
@group(0) @binding(15) var<storage, read> grav_budget: array<f64>;
@group(0) @binding(16) var<storage, read_write> tree_origin: array<vec4<f64>>;

// The step this dispatch completes, and the stage's argument (merge: run width; moments: level).
struct TreePass {
    step: u32,
    arg: u32,
}
var<immediate> tp: TreePass;

override WG: u32 = 64u;
override BUDGET: bool = false;
const SCAN_WG: u32 = 256u;

// Whether scene k's tree cells are built at this step: at each of its evaluations
// (tree_due.wgsl), or where it keeps its cells at every TREE_REBUILD_EVERY-th, counted before
// this one (tree::rebuilds_at).
fn builds(k: u32) -> bool {
    if (!tree_evaluates(k, tp.step)) {
        return false;
    }
    if ((scene_u[SCENE_U_STRIDE * k + SU_FLAGS] & FLAG_KEEPS_CELLS) == 0u) {
        return true;
    }
    return u32(grav_budget[BUDGET_STRIDE * k + B_EVALUATIONS]) % TREE_REBUILD_EVERY == 0u;
}

// Whether p is a particle (or sorted position) of a scene whose tree cells are built at this step.
fn builds_at(p: u32) -> bool {
    return p < arrayLength(&body_scene) && builds(body_scene[p]);
}

// Whether p belongs to a scene whose tree evaluates at this step (its moments are taken).
fn evaluates_at(p: u32) -> bool {
    return p < arrayLength(&body_scene) && tree_evaluates(body_scene[p], tp.step);
}

fn scene_start(k: u32) -> u32 {
    return scene_u[SCENE_U_STRIDE * k + SU_START];
}

fn scene_len(k: u32) -> u32 {
    return scene_u[SCENE_U_STRIDE * k + SU_END] - scene_start(k);
}

var<workgroup> wg_lo: array<vec4<f64>, SCAN_WG>;
var<workgroup> wg_hi: array<vec4<f64>, SCAN_WG>;
var<workgroup> wg_sum: array<u32, SCAN_WG>;
var<workgroup> wg_builds: u32;

// `builds(k)` as a workgroup-uniform value, for the per-scene stages whose barriers need one.
fn scene_builds(t: u32, k: u32) -> bool {
    if (t == 0u) {
        wg_builds = select(0u, 1u, builds(k));
    }
    return workgroupUniformLoad(&wg_builds) != 0u;
}

@compute @workgroup_size(SCAN_WG)
fn bounds(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    if (!scene_builds(t, k)) {
        return;
    }
    let start = scene_start(k);
    let end = start + scene_len(k);
    var lo = vec3<f64>(1e308, 1e308, 1e308);
    var hi = -lo;
    for (var i = start + t; i < end; i += SCAN_WG) {
        lo = min(lo, pos[i].xyz);
        hi = max(hi, pos[i].xyz);
    }
    wg_lo[t] = vec4<f64>(lo, 0.0);
    wg_hi[t] = vec4<f64>(hi, 0.0);
    workgroupBarrier();
    if (t == 0u) {
        // min and max are exact: any order gives the CPU's box.
        for (var s = 1u; s < SCAN_WG; s++) {
            lo = min(lo, wg_lo[s].xyz);
            hi = max(hi, wg_hi[s].xyz);
        }
        let e = hi - lo;
        var side = max(e.x, max(e.y, e.z));
        // A cube a little larger than the box (1 + 1e-9), so the top particles get keys inside it.
        side = select(1.0, side * 1.000000001lf, side > 0.0);
        tree_box[k] = vec4<f64>(lo, side);
    }
}

// The key's cell along one axis: 21 bits, clamped to the cube.
fn axis_cell(x: f64, lo: f64, side: f64) -> u32 {
    let c = floor((x - lo) / side * 2097152.0lf);
    return u32(min(max(c, 0.0lf), 2097151.0lf));
}

@compute @workgroup_size(WG)
fn keys(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (!builds_at(i)) {
        return;
    }
    let k = body_scene[i];
    let b = tree_box[k];
    let p = pos[i].xyz;
    let q = vec3<u32>(axis_cell(p.x, b.x, b.w), axis_cell(p.y, b.y, b.w), axis_cell(p.z, b.z, b.w));
    // Bit v of axis a goes to key bit 3 v + a.
    var hi = 0u;
    var lo = 0u;
    for (var v = 0u; v < 21u; v++) {
        for (var a = 0u; a < 3u; a++) {
            let bit = (q[a] >> v) & 1u;
            let at = 3u * v + a;
            if (at < 32u) {
                lo |= bit << at;
            } else {
                hi |= bit << (at - 32u);
            }
        }
    }
    tree_out[i] = vec4<u32>(hi, lo, i - scene_start(k), 0u);
    if ((scene_u[SCENE_U_STRIDE * k + SU_FLAGS] & FLAG_KEEPS_CELLS) != 0u) {
        tree_origin[i] = pos[i];
    }
}

fn precedes(a: vec4<u32>, b: vec4<u32>) -> bool {
    if (a.x != b.x) {
        return a.x < b.x;
    }
    if (a.y != b.y) {
        return a.y < b.y;
    }
    return a.z < b.z;
}

// How many entries of tree_in[lo..hi) (sorted) precede e.
fn rank_in(e: vec4<u32>, lo: u32, hi: u32) -> u32 {
    var a = lo;
    var b = hi;
    while (a < b) {
        let mid = (a + b) / 2u;
        if (precedes(tree_in[mid], e)) {
            a = mid + 1u;
        } else {
            b = mid;
        }
    }
    return a - lo;
}

@compute @workgroup_size(WG)
fn merge(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (!builds_at(p)) {
        return;
    }
    let k = body_scene[p];
    let start = scene_start(k);
    let n = scene_len(k);
    let w = tp.arg;
    let l = p - start;
    let pair = (l / (2u * w)) * 2u * w;
    let e = tree_in[p];
    var at: u32;
    if (l < pair + w) {
        let b_lo = min(pair + w, n);
        let b_hi = min(pair + 2u * w, n);
        at = l + rank_in(e, start + b_lo, start + b_hi);
    } else {
        at = pair + (l - pair - w) + rank_in(e, start + pair, start + pair + w);
    }
    tree_out[start + at] = e;
}

// A key as (bits 32..62, bits 0..31) shifted right by s (0..63).
fn shifted(k: vec2<u32>, s: u32) -> vec2<u32> {
    if (s == 0u) {
        return k;
    }
    if (s >= 32u) {
        return vec2<u32>(0u, k.x >> (s - 32u));
    }
    return vec2<u32>(k.x >> s, (k.y >> s) | (k.x << (32u - s)));
}

// Whether keys a and b share the cell at level L (their top 3 L bits).
fn same_cell(a: vec2<u32>, b: vec2<u32>, level: u32) -> bool {
    let s = 3u * (21u - level);
    return all(shifted(a, s) == shifted(b, s));
}

fn key_at(p: u32) -> vec2<u32> {
    return tree_in[p].xy;
}

// The run [first, end) of the scene's sorted positions (scene-local) in the level-L cell of
// local position l.
fn cell_run(start: u32, n: u32, l: u32, level: u32) -> vec2<u32> {
    let key = key_at(start + l);
    var a = 0u;
    var b = l;
    while (a < b) {
        let mid = (a + b) / 2u;
        if (same_cell(key_at(start + mid), key, level)) {
            b = mid;
        } else {
            a = mid + 1u;
        }
    }
    let first = a;
    a = l + 1u;
    b = n;
    while (a < b) {
        let mid = (a + b) / 2u;
        if (same_cell(key_at(start + mid), key, level)) {
            a = mid + 1u;
        } else {
            b = mid;
        }
    }
    return vec2<u32>(first, a);
}

const LEAF_SIZE: u32 = 16u;
const LAST_LEVEL: u32 = 21u;
// No cell starts at this position (its key equals the one before).
const NO_LEVEL: u32 = 22u;

@compute @workgroup_size(WG)
fn levels(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (!builds_at(p)) {
        return;
    }
    let k = body_scene[p];
    let start = scene_start(k);
    let n = scene_len(k);
    let l = p - start;
    // The first level at which this key's cell differs from the previous key's.
    var first = 0u;
    if (l > 0u) {
        let d = key_at(p) ^ key_at(p - 1u);
        if (d.x != 0u) {
            first = LAST_LEVEL - (32u + firstLeadingBit(d.x)) / 3u;
        } else if (d.y != 0u) {
            first = LAST_LEVEL - firstLeadingBit(d.y) / 3u;
        } else {
            first = NO_LEVEL;
        }
    }
    // The leaf: the first level whose cell holds at most LEAF_SIZE particles.
    var leaf = 0u;
    var run = vec2<u32>(0u, n);
    loop {
        if (run.y - run.x <= LEAF_SIZE || leaf == LAST_LEVEL) {
            break;
        }
        leaf++;
        run = cell_run(start, n, l, leaf);
    }
    tree_level[p] = vec4<u32>(first, leaf, run.x, 0u);
    tree_before[p] = select(0u, leaf - first + 1u, first <= leaf);
}

@compute @workgroup_size(SCAN_WG)
fn scan(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let k = wid.x;
    if (!scene_builds(t, k)) {
        return;
    }
    let start = scene_start(k);
    let n = scene_len(k);
    let len = (n + SCAN_WG - 1u) / SCAN_WG;
    let lo = min(t * len, n);
    let hi = min(lo + len, n);
    var s = 0u;
    for (var l = lo; l < hi; l++) {
        s += tree_before[start + l];
    }
    wg_sum[t] = s;
    workgroupBarrier();
    if (t == 0u) {
        var total = 0u;
        for (var c = 0u; c < SCAN_WG; c++) {
            let v = wg_sum[c];
            wg_sum[c] = total;
            total += v;
        }
        scene_cells[k] = total;
    }
    workgroupBarrier();
    var run = wg_sum[t];
    for (var l = lo; l < hi; l++) {
        let c = tree_before[start + l];
        tree_before[start + l] = run;
        run += c;
    }
}

fn cell_base(k: u32) -> u32 {
    return 4u * scene_start(k) + k;
}

@compute @workgroup_size(WG)
fn cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (!builds_at(p)) {
        return;
    }
    let k = body_scene[p];
    let start = scene_start(k);
    let n = scene_len(k);
    let l = p - start;
    let lv = tree_level[p];
    let base = cell_base(k);
    for (var level = lv.x; level <= lv.y; level++) {
        let run = cell_run(start, n, l, level);
        var next = scene_cells[k];
        if (run.y < n) {
            next = tree_before[start + run.y];
        }
        let flags = level | select(0u, LEAF_BIT, level == lv.y);
        tree_cell_u[base + tree_before[p] + level - lv.x] = vec4<u32>(l, run.y - l, next, flags);
    }
    let leaf_first = start + lv.z;
    tree_leaf_of[p] = tree_before[leaf_first] + lv.y - tree_level[leaf_first].x;
}

// Q of a point mass m at offset x (src/engine/tree/multipole.rs point_quadrupole).
fn point_quadrupole(m: f64, x: vec3<f64>, q: ptr<function, array<f64, 6>>) {
    let r2 = dot3(x, x);
    (*q)[0] += m * (3.0 * x.x * x.x - r2);
    (*q)[1] += m * (3.0 * x.y * x.y - r2);
    (*q)[2] += m * (3.0 * x.z * x.z - r2);
    (*q)[3] += m * 3.0 * x.x * x.y;
    (*q)[4] += m * 3.0 * x.x * x.z;
    (*q)[5] += m * 3.0 * x.y * x.z;
}

@compute @workgroup_size(WG)
fn moments(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (!evaluates_at(p)) {
        return;
    }
    let level = tp.arg;
    let lv = tree_level[p];
    if (level < lv.x || level > lv.y) {
        return;
    }
    let k = body_scene[p];
    let start = scene_start(k);
    let base = cell_base(k);
    let at = tree_before[p] + level - lv.x;
    let cu = tree_cell_u[base + at];
    var mass = 0.0lf;
    var weighted = vec3<f64>(0.0);
    var s_max = 0.0lf;
    var quad = array<f64, 6>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    var b_max = 0.0lf;
    var centre: vec3<f64>;
    if ((cu.w & LEAF_BIT) != 0u) {
        for (var q = cu.x; q < cu.x + cu.y; q++) {
            let j = start + tree_in[start + q].z;
            let m = body[j].w;
            mass += m;
            weighted += m * pos[j].xyz;
            s_max = max(s_max, body[j].x);
        }
        centre = weighted / mass;
        for (var q = cu.x; q < cu.x + cu.y; q++) {
            let j = start + tree_in[start + q].z;
            let x = pos[j].xyz - centre;
            point_quadrupole(body[j].w, x, &quad);
            b_max = max(b_max, sqrt(dot3(x, x)) + body[j].x);
        }
    } else {
        // Children: the cells after this one up to its subtree's end, each skipping its own.
        for (var c = at + 1u; c < cu.z; c = tree_cell_u[base + c].z) {
            let f = TREE_CELL_F * (base + c);
            mass += tree_cell_f[f + C_MASS];
            weighted += cell_vec(base + c, C_WEIGHTED);
            s_max = max(s_max, tree_cell_f[f + C_S_MAX]);
        }
        centre = weighted / mass;
        for (var c = at + 1u; c < cu.z; c = tree_cell_u[base + c].z) {
            let f = TREE_CELL_F * (base + c);
            let d = cell_vec(base + c, C_CENTRE) - centre;
            for (var e = 0u; e < 6u; e++) {
                quad[e] += tree_cell_f[f + C_QUAD + e];
            }
            point_quadrupole(tree_cell_f[f + C_MASS], d, &quad);
            b_max = max(b_max, sqrt(dot3(d, d)) + tree_cell_f[f + C_B_MAX]);
        }
    }
    let f = TREE_CELL_F * (base + at);
    tree_cell_f[f + C_MASS] = mass;
    tree_cell_f[f + C_WEIGHTED] = weighted.x;
    tree_cell_f[f + C_WEIGHTED + 1u] = weighted.y;
    tree_cell_f[f + C_WEIGHTED + 2u] = weighted.z;
    tree_cell_f[f + C_CENTRE] = centre.x;
    tree_cell_f[f + C_CENTRE + 1u] = centre.y;
    tree_cell_f[f + C_CENTRE + 2u] = centre.z;
    for (var e = 0u; e < 6u; e++) {
        tree_cell_f[f + C_QUAD + e] = quad[e];
    }
    tree_cell_f[f + C_B_MAX] = b_max;
    tree_cell_f[f + C_S_MAX] = s_max;
}
