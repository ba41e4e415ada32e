// contact_sum.wgsl: the contacts of one particle with the partners its kernel found (`found`,
// sorted by id, `kept` of them): history matched against its own old slots, the pair law, new
// slots, released history energy, contact_out and peak overlap (CPU twin:
// src/engine/cpu/contacts.rs). The including kernel declares pos, body, contact_out and peak and
// provides slot_first(i), slot_count(i), old_slot(b), set_new_slot(b, v) and fault(code, i, j):
// each particle reads only its own old slots and writes only its own new ones, so where they
// live is the kernel's business.

// Partners of this invocation's particle, sorted by id.
var<private> found: array<u32, MAX_CANDIDATES>;

fn slot_partner(base: u32) -> u32 {
    return slot_partner_id(old_slot(base).w);
}

fn read_hist(base: u32) -> Hist {
    let a = old_slot(base);
    let b = old_slot(base + 1u);
    return Hist(a.xyz, b.xyz, old_slot(base + 2u).xyz, b.w);
}

fn contact_sum(i: u32, m: Material, kept: u32) {
    let slot_base = SLOT_VEC4 * slot_first(i);
    let slots_i = slot_count(i);
    let bi = body[i];
    var force = vr(0.0);
    var torque = vr(0.0);
    var spring = vr(0.0);
    var released = real(0.0);
    var frac_max: f64 = 0.0;
    if ((m.flags & FLAG_CONTACTS) != 0u) {
        for (var q = 0u; q < kept; q++) {
            let j = found[q];
            let p = min(i, j);
            let n = max(i, j);
            let rho = pos[n].xyz - pos[p].xyz;
            let d = sqrt(dot(rho, rho));
            let x = body[p].x + body[n].x - d;
            let nhat = vr(rho / d);
            var has_past = false;
            var prev = Hist(vr(0.0), vr(0.0), vr(0.0), 0.0);
            // Slots are packed from the front: the old contacts end at the first empty one.
            for (var o = 0u; o < slots_i; o++) {
                let b = slot_base + SLOT_VEC4 * o;
                let old = slot_partner(b);
                if (old == NO_PARTNER) {
                    break;
                }
                if (old == j) {
                    has_past = true;
                    prev = read_hist(b);
                    break;
                }
            }
            let r = contact_pair(m, nhat, real(d), real(x), load_body(p), load_body(n), has_past, prev);
            if (i == p) {
                force += r.force;
                spring += r.spring;
                torque += r.torque_p;
            } else {
                force -= r.force;
                spring -= r.spring;
                torque += r.torque_n;
            }
            released += 0.5 * r.released;
            let b = slot_base + SLOT_VEC4 * q;
            set_new_slot(b, vec4<real>(r.hist.s, real(j)));
            set_new_slot(b + 1u, vec4<real>(r.hist.n_old, r.hist.theta_t));
            set_new_slot(b + 2u, vec4<real>(r.hist.theta_r, 0.0));
            let frac = x / min(bi.x, body[j].x);
            frac_max = max(frac_max, frac);
            if (frac > DEEP_OVERLAP) {
                fault(FAULT_DEEP_OVERLAP, p, n);
            }
        }
        // Contacts that ended take their history springs' energy with them.
        for (var o = 0u; o < slots_i; o++) {
            let b = slot_base + SLOT_VEC4 * o;
            let j = slot_partner(b);
            if (j == NO_PARTNER) {
                break;
            }
            var still = false;
            for (var q = 0u; q < kept; q++) {
                still = still || found[q] == j;
            }
            if (!still) {
                released += 0.5 * history_energy(m, real(bi.x), real(body[j].x), read_hist(b));
            }
        }
    }
    for (var q = kept; q < slots_i; q++) {
        set_new_slot(slot_base + SLOT_VEC4 * q, vec4<real>(vr(0.0), -1.0));
    }
    let o = CONTACT_VEC4 * i;
    contact_out[o] = vec4<real>(force, released);
    contact_out[o + 1u] = vec4<real>(torque, 0.0);
    contact_out[o + 2u] = vec4<real>(spring, 0.0);
    peak[i] = max(peak[i], f32(frac_max));
}
