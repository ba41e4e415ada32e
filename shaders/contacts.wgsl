// contacts.wgsl: contact search in the grid, then contact_sum.wgsl, one invocation per particle
// (composed after contact_law.wgsl and contact_sum.wgsl; CPU twin: src/engine/cpu/contacts.rs). Each particle
// gathers its partners sorted by id, so its force sum has a fixed order; both sides of a pair
// evaluate it in canonical orientation (p = lower id) and the higher id negates, so Newton's third
// law holds bit for bit. Each particle reads only its own old slots and writes its own new ones.

@group(0) @binding(0) var<storage, read> pos: array<vec4<f64>>;
@group(0) @binding(1) var<storage, read> pred: array<vec4<real>>;   // (vel_pred, spin_pred, spin_half)
@group(0) @binding(2) var<storage, read> body: array<vec4<f64>>;    // (radius, inv_mass, inv_inertia, mass)
@group(0) @binding(3) var<storage, read> body_scene: array<u32>;
@group(0) @binding(4) var<storage, read> scene_u: array<u32>;
@group(0) @binding(5) var<storage, read> scene_f: array<f64>;
@group(0) @binding(6) var<storage, read> starts: array<u32>;
@group(0) @binding(7) var<storage, read> sorted: array<u32>;
@group(0) @binding(8) var<storage, read> slots_in: array<vec4<real>>;
@group(0) @binding(9) var<storage, read_write> slots_out: array<vec4<real>>;
@group(0) @binding(10) var<storage, read_write> contact_out: array<vec4<real>>;
@group(0) @binding(11) var<storage, read_write> peak: array<f32>;
@group(0) @binding(12) var<storage, read_write> overflow: array<u32>;
@group(0) @binding(13) var<storage, read_write> status: array<atomic<u32>>;
// Verlet lists (CPU twin: src/engine/cpu/neighbours.rs), sized by each particle's slots.
@group(0) @binding(14) var<storage, read> rebuild_at: array<u32>;
@group(0) @binding(15) var<storage, read_write> listed: array<u32>;
@group(0) @binding(16) var<storage, read_write> listed_len: array<u32>;
@group(0) @binding(17) var<storage, read_write> built_at: array<vec4<f64>>;
// Where each particle's slots start (n + 1; a species has its own count).
@group(0) @binding(18) var<storage, read> slot_start: array<u32>;

var<immediate> now: Now;

override WG: u32 = 64u;
// Search each particle's Verlet list (rebuilt from the grid when its scene asks) instead of the
// grid cells.
override LISTS: bool = false;

// This invocation's particle's slots: where they start and how many (set by main).
var<private> slot_cap: u32;

fn slot_first(i: u32) -> u32 {
    return slot_start[i];
}

fn slot_count(i: u32) -> u32 {
    return slot_start[i + 1u] - slot_start[i];
}

// Where particle i's Verlet list starts, and how many it holds (CPU twin: Ensemble::list_start).
fn list_first(i: u32) -> u32 {
    return LIST_PER_SLOT * slot_start[i] + LIST_EXTRA * i;
}

fn list_cap(i: u32) -> u32 {
    return LIST_PER_SLOT * slot_count(i) + LIST_EXTRA;
}

// Old slots are those of the previous step, new ones go to the other buffer (ping-pong).
fn old_slot(b: u32) -> vec4<real> {
    return slots_in[b];
}

fn set_new_slot(b: u32, v: vec4<real>) {
    slots_out[b] = v;
}

// contact_sum.wgsl raises its faults through this (leapfrog.wgsl's raise_fault at this step).
fn fault(code: u32, i: u32, j: u32) {
    raise_fault(code, i, j, now.step);
}

// Whether j can touch i at all: not itself, and not both fixed (CPU twin: may_touch).
fn may_touch(i: u32, j: u32, bi: vec4<f64>, bj: vec4<f64>) -> bool {
    return j != i && bi.y + bj.y != 0.0;
}

// Whether j overlaps i; overlapping partners are kept sorted by id, up to i's slot count.
fn consider(i: u32, j: u32, xi: vec3<f64>, bi: vec4<f64>, kept: ptr<function, u32>, total: ptr<function, u32>) {
    let bj = body[j];
    if (!may_touch(i, j, bi, bj)) {
        return;
    }
    let rho = pos[j].xyz - xi;
    let d2 = dot(rho, rho);
    let s = bi.x + bj.x;
    if (d2 == 0.0) {
        fault(FAULT_COINCIDENT, min(i, j), max(i, j));
        return;
    }
    if (d2 < s * s) {
        *total += 1u;
        if (*kept < slot_cap) {
            var at = *kept;
            while (at > 0u && found[at - 1u] > j) {
                found[at] = found[at - 1u];
                at -= 1u;
            }
            found[at] = j;
            *kept += 1u;
        }
    }
}

// Whether j lies within contact distance + skin of i; such partners go to i's Verlet list
// (in visiting order; a list's order does not matter, consider() sorts).
fn list_candidate(i: u32, j: u32, xi: vec3<f64>, bi: vec4<f64>, skin: f64, n: ptr<function, u32>) {
    let bj = body[j];
    if (!may_touch(i, j, bi, bj)) {
        return;
    }
    let rho = pos[j].xyz - xi;
    let reach = bi.x + bj.x + skin;
    if (dot(rho, rho) < reach * reach) {
        if (*n < list_cap(i)) {
            listed[list_first(i) + *n] = j;
        }
        *n += 1u;
    }
}

// What a grid search does with each particle of a cell: with Verlet lists the grid is searched
// only to rebuild them, so it lists the particle; without, it considers it as a contact.
fn visit_cell(i: u32, cell: u32, xi: vec3<f64>, bi: vec4<f64>, skin: f64, kept: ptr<function, u32>, total: ptr<function, u32>, n: ptr<function, u32>) {
    for (var e = starts[cell]; e < starts[cell + 1u]; e++) {
        let j = sorted[e];
        if (LISTS) {
            list_candidate(i, j, xi, bi, skin, n);
        } else {
            consider(i, j, xi, bi, kept, total);
        }
    }
}

// The cells of one level within `half` of xi's cell along each axis, in increasing offset (CPU
// twin: Grid::block); a block as wide as the grid takes each cell once. The 27 cells of
// `half` 1 (every search of a one-level grid) run with constant bounds.
fn search_block(i: u32, k: u32, coarse: bool, inv: f64, half: u32, xi: vec3<f64>, bi: vec4<f64>, skin: f64, kept: ptr<function, u32>, total: ptr<function, u32>, n: ptr<function, u32>) {
    let c = cell_coords(xi, inv);
    if (half == 1u) {
        for (var q = 0u; q < 27u; q++) {
            let d = vec3<u32>(q / 9u, (q / 3u) % 3u, q % 3u);
            let cell = level_cell_id(k, coarse, (c + d + vec3<u32>(GRID_DIM - 1u)) % GRID_DIM);
            visit_cell(i, cell, xi, bi, skin, kept, total, n);
        }
        return;
    }
    var width = GRID_DIM;
    var s = vec3<u32>(0u);
    if (2u * half + 1u < GRID_DIM) {
        width = 2u * half + 1u;
        s = c + vec3<u32>(GRID_DIM - half);
    }
    let mask = GRID_DIM - 1u;
    for (var ox = 0u; ox < width; ox++) {
        for (var oy = 0u; oy < width; oy++) {
            for (var oz = 0u; oz < width; oz++) {
                let cell = level_cell_id(k, coarse, (s + vec3<u32>(ox, oy, oz)) & vec3<u32>(mask));
                visit_cell(i, cell, xi, bi, skin, kept, total, n);
            }
        }
    }
}

// Every cell particle i must search, each once (CPU twin: Grid::search_cells): 27 of its
// scene's one level; with two, a small particle's 27 fine and 27 coarse cells, a large one's 27
// coarse cells and the block of fine cells its reach covers.
fn search_grid(i: u32, k: u32, xi: vec3<f64>, bi: vec4<f64>, skin: f64, kept: ptr<function, u32>, total: ptr<function, u32>, n: ptr<function, u32>) {
    let f = SCENE_F_STRIDE * k;
    let split = scene_f[f + SF_GRID_SPLIT];
    let inv_fine = scene_f[f + SF_INV_FINE];
    let inv_coarse = scene_f[f + SF_INV_CELL];
    if (split >= MAX_F64) {
        search_block(i, k, false, inv_fine, 1u, xi, bi, skin, kept, total, n);
    } else if (bi.x > split) {
        search_block(i, k, true, inv_coarse, 1u, xi, bi, skin, kept, total, n);
        let half = u32((bi.x + scene_f[f + SF_FINE_REACH]) * inv_fine) + 1u;
        search_block(i, k, false, inv_fine, half, xi, bi, skin, kept, total, n);
    } else {
        search_block(i, k, false, inv_fine, 1u, xi, bi, skin, kept, total, n);
        search_block(i, k, true, inv_coarse, 1u, xi, bi, skin, kept, total, n);
    }
}

// Rebuild particle i's Verlet list from the grid: partners within contact distance + skin.
fn build_list(i: u32, k: u32, xi: vec3<f64>, bi: vec4<f64>) {
    let skin = scene_f[SCENE_F_STRIDE * k + SF_SKIN];
    var n = 0u;
    var unused = 0u;
    var unused_total = 0u;
    search_grid(i, k, xi, bi, skin, &unused, &unused_total, &n);
    let cap = list_cap(i);
    if (n > cap) {
        fault(FAULT_LIST_OVERFLOW, i, n);
    }
    listed_len[i] = min(n, cap);
    built_at[i] = vec4<f64>(xi, 0.0);
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&body_scene)) {
        return;
    }
    let k = body_scene[i];
    let m = load_material(k);
    var kept = 0u;
    slot_cap = slot_count(i);

    if ((m.flags & FLAG_CONTACTS) != 0u) {
        let xi = pos[i].xyz;
        let bi = body[i];
        var total = 0u;
        if (LISTS) {
            if (rebuild_at[k] == now.step) {
                build_list(i, k, xi, bi);
            }
            let n = listed_len[i];
            let first = list_first(i);
            for (var q = 0u; q < n; q++) {
                consider(i, listed[first + q], xi, bi, &kept, &total);
            }
        } else {
            var unused = 0u;
            search_grid(i, k, xi, bi, 0.0, &kept, &total, &unused);
        }
        if (total > kept) {
            overflow[i] += 1u;
            fault(FAULT_OVERFLOW, i, total);
        }
    }
    contact_sum(i, m, kept);
}
