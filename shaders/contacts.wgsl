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
// Verlet lists (CPU twin: src/engine/cpu/neighbours.rs): MAX_LISTED candidates per particle.
@group(0) @binding(14) var<storage, read> rebuild_at: array<u32>;
@group(0) @binding(15) var<storage, read_write> listed: array<u32>;
@group(0) @binding(16) var<storage, read_write> listed_len: array<u32>;
@group(0) @binding(17) var<storage, read_write> built_at: array<vec4<f64>>;

var<immediate> now: Now;

override WG: u32 = 64u;
// Search each particle's Verlet list (rebuilt from the grid when its scene asks) instead of the
// 27 grid cells.
override LISTS: bool = false;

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

// Whether j overlaps i; overlapping partners are kept sorted by id, up to MAX_SLOTS of them.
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
        if (*kept < MAX_SLOTS) {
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

// The grid cell of particle i's neighbourhood number q (0..27), in a fixed order.
fn neighbour_cell(k: u32, c: vec3<u32>, q: u32) -> u32 {
    let d = vec3<u32>(q / 9u, (q / 3u) % 3u, q % 3u);
    return cell_id(k, (c + d + vec3<u32>(GRID_DIM - 1u)) % GRID_DIM);
}

// Rebuild particle i's Verlet list from the grid: partners within contact distance + skin.
fn build_list(i: u32, k: u32, xi: vec3<f64>, bi: vec4<f64>) {
    let inv = scene_f[SCENE_F_STRIDE * k + SF_INV_CELL];
    let skin = scene_f[SCENE_F_STRIDE * k + SF_SKIN];
    let c = cell_coords(xi, inv);
    var n = 0u;
    for (var q = 0u; q < 27u; q++) {
        let cell = neighbour_cell(k, c, q);
        for (var e = starts[cell]; e < starts[cell + 1u]; e++) {
            let j = sorted[e];
            let bj = body[j];
            if (!may_touch(i, j, bi, bj)) {
                continue;
            }
            let rho = pos[j].xyz - xi;
            let reach = bi.x + bj.x + skin;
            if (dot(rho, rho) < reach * reach) {
                if (n < MAX_LISTED) {
                    listed[MAX_LISTED * i + n] = j;
                }
                n += 1u;
            }
        }
    }
    if (n > MAX_LISTED) {
        fault(FAULT_LIST_OVERFLOW, i, n);
    }
    listed_len[i] = min(n, MAX_LISTED);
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

    if ((m.flags & FLAG_CONTACTS) != 0u) {
        let xi = pos[i].xyz;
        let bi = body[i];
        var total = 0u;
        if (LISTS) {
            if (rebuild_at[k] == now.step) {
                build_list(i, k, xi, bi);
            }
            let n = listed_len[i];
            for (var q = 0u; q < n; q++) {
                consider(i, listed[MAX_LISTED * i + q], xi, bi, &kept, &total);
            }
        } else {
            let inv = scene_f[SCENE_F_STRIDE * k + SF_INV_CELL];
            let c = cell_coords(xi, inv);
            for (var q = 0u; q < 27u; q++) {
                let cell = neighbour_cell(k, c, q);
                for (var e = starts[cell]; e < starts[cell + 1u]; e++) {
                    consider(i, sorted[e], xi, bi, &kept, &total);
                }
            }
        }
        if (total > kept) {
            overflow[i] += 1u;
            fault(FAULT_OVERFLOW, i, total);
        }
    }
    contact_sum(i, m, kept);
}
