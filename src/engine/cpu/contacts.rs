//! Contact search, history matching and the pair law for one particle: the CPU twin of
//! `shaders/contacts.wgsl`. Each particle gathers its own contacts, sorted by partner id, so the
//! force sum has a fixed order; both sides of a pair evaluate it in canonical orientation
//! (p = lower id) and the higher id negates, so Newton's third law holds bit for bit.

use super::grid::{neighbour_cells, Grid};
use super::neighbours::NeighbourLists;
use crate::engine::ensemble::DEEP_OVERLAP;
use crate::engine::{EngineError, Ensemble, Slot, NO_PARTNER};
use crate::physics::pair::{contact_pair, history_energy, PairBody};
use glam::DVec3;

/// Candidates kept before declaring overflow; the slot count is at most this.
pub const MAX_CANDIDATES: usize = 64;

/// Inputs to the contact stage, all at the new positions.
pub struct ContactInputs<'a> {
    pub e: &'a Ensemble,
    pub step: u64,
    pub pos: &'a [DVec3],
    pub vel_pred: &'a [DVec3],
    pub spin_pred: &'a [DVec3],
    pub spin_half: &'a [DVec3],
    pub grid: &'a Grid,
    /// Verlet lists, valid at `pos`, for the scenes that keep them.
    pub lists: &'a NeighbourLists,
    pub old_slots: &'a [Slot],
}

/// What one particle's contact stage produces.
#[derive(Debug, Clone, Default)]
pub struct ParticleContacts {
    pub force: DVec3,
    pub torque: DVec3,
    /// The normal springs' part of `force`; the rest of the force and all of the torque are
    /// charged as dissipation by `integrate::charge_dissipation`.
    pub spring_force: DVec3,
    /// This particle's half of the history-spring energy lost this step (resets, ended contacts).
    pub released: f64,
    pub peak_overlap: f64,
    /// Contacts found beyond the slot count (0 normally).
    pub overflow: usize,
}

fn body(c: &ContactInputs, i: usize) -> PairBody {
    PairBody {
        radius: c.e.radius[i],
        inv_mass: c.e.inv_mass[i],
        inv_inertia: c.e.inv_inertia[i],
        vel: c.vel_pred[i],
        spin: c.spin_pred[i],
        spin_half: c.spin_half[i],
    }
}

/// Partners of i that overlap it, sorted by id, kept up to the slot count; and how many there were.
/// Candidates come from i's Verlet list where its scene keeps one, else from the 27 grid cells.
fn find_partners(
    c: &ContactInputs,
    i: usize,
    found: &mut [u32; MAX_CANDIDATES],
) -> Result<(usize, usize), EngineError> {
    let e = c.e;
    let k = e.scene_of[i] as usize;
    let mut kept = 0;
    let mut total = 0;
    let mut consider = |j: usize| -> Result<(), EngineError> {
        if !e.may_touch(i, j) {
            return Ok(());
        }
        let rho = c.pos[j] - c.pos[i];
        let d2 = rho.length_squared();
        let s = e.radius[i] + e.radius[j];
        if d2 == 0.0 {
            let (a, b) = (i.min(j), i.max(j));
            let (_, la) = e.locate(a);
            return Err(EngineError::Coincident {
                scene: e.scenes[k].name.clone(),
                step: c.step,
                i: la,
                j: la + b - a,
            });
        }
        if d2 < s * s {
            total += 1;
            if kept < e.max_slots {
                found[kept] = j as u32;
                kept += 1;
            }
        }
        Ok(())
    };
    if c.lists.covers(e, i) {
        for &j in c.lists.of(i) {
            consider(j as usize)?;
        }
    } else {
        for cell in neighbour_cells(e, k, c.pos[i]) {
            for &j in c.grid.cell(cell) {
                consider(j as usize)?;
            }
        }
    }
    found[..kept].sort_unstable();
    Ok((kept, total))
}

/// Contacts of particle i: returns its force and torque sums and writes its new slots.
pub fn particle_contacts(
    c: &ContactInputs,
    i: usize,
    slots: &mut [Slot],
) -> Result<ParticleContacts, EngineError> {
    let e = c.e;
    let k = e.scene_of[i] as usize;
    let ms = e.max_slots;
    slots.fill(Slot::EMPTY);
    let mut out = ParticleContacts {
        force: DVec3::ZERO,
        torque: DVec3::ZERO,
        spring_force: DVec3::ZERO,
        released: 0.0,
        peak_overlap: 0.0,
        overflow: 0,
    };
    let Some(pc) = &e.pair[k] else { return Ok(out) };
    let mut found = [0u32; MAX_CANDIDATES];
    let (kept, total) = find_partners(c, i, &mut found)?;
    out.overflow = total - kept;
    let partners = &found[..kept];
    // Slots are packed from the front, so the old contacts end at the first empty slot.
    let all_old = &c.old_slots[i * ms..(i + 1) * ms];
    let old = &all_old[..all_old
        .iter()
        .position(|s| s.partner == NO_PARTNER)
        .unwrap_or(ms)];
    for (slot, &j) in partners.iter().enumerate() {
        let j = j as usize;
        let (p, n) = if i < j { (i, j) } else { (j, i) };
        let prev = old
            .iter()
            .find(|s| s.partner == j as u32)
            .map(|s| &s.history);
        let r = contact_pair(pc, c.pos[n] - c.pos[p], &body(c, p), &body(c, n), prev);
        if i == p {
            out.force += r.force_p;
            out.torque += r.torque_p;
            out.spring_force += r.spring_force_p;
        } else {
            out.force -= r.force_p;
            out.torque += r.torque_n;
            out.spring_force -= r.spring_force_p;
        }
        slots[slot] = Slot {
            partner: j as u32,
            history: r.history,
        };
        out.released += 0.5 * r.released;
        let frac = r.overlap / e.radius[i].min(e.radius[j]);
        out.peak_overlap = out.peak_overlap.max(frac);
        if frac > DEEP_OVERLAP {
            let (_, lp) = e.locate(p);
            return Err(EngineError::DeepOverlap {
                scene: e.scenes[k].name.clone(),
                step: c.step,
                i: lp,
                j: lp + n - p,
                fraction: frac,
            });
        }
    }
    // Contacts that ended take their history springs' energy with them.
    for s in old.iter().filter(|s| !partners.contains(&s.partner)) {
        out.released +=
            0.5 * history_energy(&pc.m, e.radius[i], e.radius[s.partner as usize], &s.history);
    }
    Ok(out)
}
