// tree_walk.wgsl, composed after gravity.wgsl: each tree scene's gravity from the cells
// tree_build.wgsl made, one thread per sorted position (neighbours in a warp share a leaf and
// so walk alike). CPU twin: Tree::leaf_field in src/engine/tree/mod.rs: the same cells in the
// same order with the same arithmetic, so GPU (f64) = CPU bit for bit. The walk is f64 in both
// force precisions; the result is stored as gravity.wgsl's own.

@group(0) @binding(13) var<storage, read> tree_in: array<vec4<u32>>;
@group(0) @binding(14) var<storage, read> tree_cell_u: array<vec4<u32>>;
@group(0) @binding(15) var<storage, read> tree_cell_f: array<f64>;
@group(0) @binding(16) var<storage, read> tree_leaf_of: array<u32>;
@group(0) @binding(17) var<storage, read> scene_cells: array<u32>;

// (acceleration over G, tidal coefficient) at offset r from cell c (multipole::field).
fn cell_field(c: u32, r: vec3<f64>, quadrupole: bool) -> vec4<f64> {
    let f = TREE_CELL_F * c;
    let m = tree_cell_f[f + C_MASS];
    let r2 = dot3(r, r);
    let inv = 1.0 / sqrt(r2);
    let inv3 = inv * inv * inv;
    var a = r * (-m * inv3);
    if (quadrupole) {
        let q = f + C_QUAD;
        let qr = vec3<f64>(
            tree_cell_f[q] * r.x + tree_cell_f[q + 3u] * r.y + tree_cell_f[q + 4u] * r.z,
            tree_cell_f[q + 3u] * r.x + tree_cell_f[q + 1u] * r.y + tree_cell_f[q + 5u] * r.z,
            tree_cell_f[q + 4u] * r.x + tree_cell_f[q + 5u] * r.y + tree_cell_f[q + 2u] * r.z);
        let inv5 = inv3 * inv * inv;
        a = a + (qr * inv5 - r * (2.5 * dot3(r, qr) * inv5 * inv * inv));
    }
    return vec4<f64>(a, m * inv3);
}

@compute @workgroup_size(WG)
fn tree_walk(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (p >= arrayLength(&body_scene)) {
        return;
    }
    let k = body_scene[p];
    let fk = SCENE_F_STRIDE * k;
    if (!tree_evaluates(k, now.step)) {
        return;
    }
    let inv_theta2 = scene_f[fk + SF_TREE_INV_THETA2];
    let quadrupole = scene_f[fk + SF_TREE_QUAD] != 0.0;
    let start = scene_u[SCENE_U_STRIDE * k + SU_START];
    let base = 4u * start + k;
    let total = scene_cells[k];
    let i = start + tree_in[p].z;
    let ri = pos[i].xyz;
    let si = body[i].x;
    let group = base + tree_leaf_of[p];
    let g_centre = cell_vec(group, C_CENTRE);
    let g_b_max = tree_cell_f[TREE_CELL_F * group + C_B_MAX];
    let g_s_max = tree_cell_f[TREE_CELL_F * group + C_S_MAX];
    var a = vec3<f64>(0.0);
    var tidal = 0.0lf;
    var at = 0u;
    while (at < total) {
        let c = base + at;
        let cu = tree_cell_u[c];
        let f = TREE_CELL_F * c;
        let centre = cell_vec(c, C_CENTRE);
        let c_b_max = tree_cell_f[f + C_B_MAX];
        let gap = g_centre - centre;
        // The nearest any member of the leaf can be to the cell's centre.
        let reach = sqrt(dot3(gap, gap)) - g_b_max;
        let whole = reach > 0.0 && reach * reach > c_b_max * c_b_max * inv_theta2
            && reach - c_b_max > g_s_max + tree_cell_f[f + C_S_MAX];
        if (whole) {
            let d = cell_field(c, ri - centre, quadrupole);
            a = a + d.xyz;
            tidal = tidal + d.w;
            at = cu.z;
        } else if ((cu.w & LEAF_BIT) != 0u) {
            for (var q = cu.x; q < cu.x + cu.y; q++) {
                let j = start + tree_in[start + q].z;
                if (j == i) {
                    continue;
                }
                let rho = pos[j].xyz - ri;
                let d = max(sqrt(dot3(rho, rho)), si + body[j].x);
                let w = body[j].w / (d * d * d);
                a = a + rho * w;
                tidal = tidal + w;
            }
            at = cu.z;
        } else {
            at++;
        }
    }
    let g = scene_f[fk + SF_G];
    store(i, vec4<real>(vec3<real>(a * g), real(tidal * g)));
}
