//! Contacts: the CPU twin of `shaders/contacts.wgsl`, in two passes over sorted candidate lists.
//!
//! The GPU evaluates every pair twice, once from each side, in canonical orientation (p = lower
//! id) so both sides get the same bits and the higher id negates. The CPU evaluates each pair once:
//! `pair_pass` runs the pair law for every overlapping pair from its lower id and keeps the result
//! there, `link_lower` tells each particle which lower partners hold a contact with it, and
//! `gather_pass` sums each particle's contacts in partner-id order. The sums, slots and errors are
//! those of the per-particle gather, bit for bit; past the candidate test in `pair_pass`, the work
//! is proportional to the contacts that exist.

use super::neighbours::NeighbourLists;
use super::workers::Workers;
use crate::engine::ensemble::DEEP_OVERLAP;
use crate::engine::{EngineError, Ensemble, Slot, NO_PARTNER};
use crate::physics::lanes::{each, F, LANES, V};
use crate::physics::pair::{history_energy, History, PairConstants};
use crate::physics::pair_lanes::{self, Side};
use glam::DVec3;

/// Inputs to the contact stage, all at the new positions.
pub struct ContactInputs<'a> {
    pub e: &'a Ensemble,
    pub step: u64,
    pub pos: &'a [DVec3],
    pub vel_pred: &'a [DVec3],
    pub spin_pred: &'a [DVec3],
    pub spin_half: &'a [DVec3],
    /// Candidate lists, sorted by id, valid at `pos`.
    pub lists: &'a NeighbourLists,
    pub old_slots: &'a [Slot],
    /// Slots in use per particle in `old_slots` (they are packed from the front).
    pub old_len: &'a [u32],
}

/// A pair evaluated by its lower id p (`owner`), kept with p for the partner's gather: what
/// every contact has (a frictionless one has nothing else, and 64 bytes are one cache line).
#[derive(Debug, Clone, Copy, Default)]
pub struct HalfContact {
    pub owner: u32,
    pub partner: u32,
    pub force_p: DVec3,
    pub spring_force_p: DVec3,
    /// The overlap over the smaller radius (the peak-overlap measure), one division per pair
    /// (four to an instruction) instead of one per side in the gather.
    pub overlap_fraction: f64,
}

/// The rest of a pair's result, kept (at the same index as its `HalfContact`) only for scenes
/// with friction.
#[derive(Debug, Clone, Copy, Default)]
pub struct HalfFriction {
    pub torque_p: DVec3,
    pub torque_n: DVec3,
    pub released: f64,
    pub history: History,
}

/// How many contacts with higher partners a particle has, and how many of them it kept.
#[derive(Debug, Clone, Copy, Default)]
pub struct HalfCount {
    pub kept: u32,
    pub total: u32,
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
    /// Slots written (the contacts kept).
    pub slots_used: u32,
}

impl ParticleContacts {
    /// Whether every field holds the default's bits (all zero).
    #[inline]
    fn is_clear(&self) -> bool {
        let v = |a: DVec3| a.x.to_bits() | a.y.to_bits() | a.z.to_bits();
        (v(self.force) | v(self.torque) | v(self.spring_force))
            | (self.released.to_bits() | self.peak_overlap.to_bits())
            | (self.overflow as u64 | u64::from(self.slots_used))
            == 0
    }
}

/// The slots particle i used last step.
fn old_of<'a>(c: &ContactInputs<'a>, i: usize) -> &'a [Slot] {
    let start = c.e.slot_start[i];
    &c.old_slots[start..start + c.old_len[i] as usize]
}

/// Pass 1 for particles `first..first + counts.len()`: the pair law for each overlapping pair
/// (p, n > p), in (p, n) order, into p's part of `half` (up to the slot count; p's part is as
/// long as its list of candidate pairs, so the results lie dense and in order); `counts` are per
/// particle. Stops at the first coincident pair and returns its p with the error.
///
/// The pairs go to the pair law LANES at a time (`pair_lanes`, the scalar law's bits), compiled
/// for AVX2 where the processor has it.
pub fn pair_pass(
    c: &ContactInputs,
    first: usize,
    half: Halves,
    counts: &mut [HalfCount],
) -> Option<(usize, EngineError)> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has the feature the function is compiled for.
        return unsafe { pair_pass_avx2(c, first, half, counts) };
    }
    pair_pass_lanes(c, first, half, counts)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_pass_avx2(
    c: &ContactInputs,
    first: usize,
    half: Halves,
    counts: &mut [HalfCount],
) -> Option<(usize, EngineError)> {
    pair_pass_lanes(c, first, half, counts)
}

#[inline(always)]
fn pair_pass_lanes(
    c: &ContactInputs,
    first: usize,
    (half, friction): Halves,
    counts: &mut [HalfCount],
) -> Option<(usize, EngineError)> {
    let e = c.e;
    let mut out = (half, friction);
    let base = c.lists.pair_start(first);
    counts.fill(HalfCount::default());
    let mut batch = Batch::default();
    let mut old = OldCursor::default();
    // One flat loop over the candidates: no per-particle loop whose exit the processor must guess.
    for pair in c.lists.pairs_of(first, counts.len()) {
        let (p, n) = (pair.p as usize, pair.n as usize);
        let rho = c.pos[n] - c.pos[p];
        let d2 = rho.length_squared();
        if d2 >= pair.reach2 {
            continue;
        }
        if d2 == 0.0 {
            let k = e.scene_of[p] as usize;
            let (_, lp) = e.locate(p);
            let err = EngineError::Coincident {
                scene: e.scenes[k].name.clone(),
                step: c.step,
                i: lp,
                j: lp + n - p,
            };
            return Some((p, err));
        }
        let count = &mut counts[p - first];
        count.total += 1;
        if (count.kept as usize) < e.slot_count(p) {
            let Some(pc) = &e.pair[e.scene_of[p] as usize] else {
                continue;
            };
            // A frictionless pair's history changes none of its results.
            let prev = if e.frictionless(e.scene_of[p] as usize) {
                None
            } else {
                old.find(c, p, n)
            };
            let at = c.lists.pair_start(p) - base + count.kept as usize;
            count.kept += 1;
            if !batch.takes(pc) {
                batch.flush(c, &mut out);
            }
            batch.push(pc, at, p, n, rho, prev);
        }
    }
    batch.flush(c, &mut out);
    None
}

/// A block of pair results: the contacts with their partners apart (`link_lower` reads only
/// those), and their friction parts (empty when no scene has friction).
pub type Halves<'a> = (
    (&'a mut [HalfContact], &'a mut [u32]),
    &'a mut [HalfFriction],
);

/// Finds a pair's history in p's old slots. The slots are sorted by partner and p's pairs come
/// in partner order, so one walk along them serves all of p's pairs.
#[derive(Default)]
struct OldCursor {
    p: Option<usize>,
    at: usize,
}

impl OldCursor {
    #[inline(always)]
    fn find<'a>(&mut self, c: &ContactInputs<'a>, p: usize, n: usize) -> Option<&'a History> {
        if self.p != Some(p) {
            (self.p, self.at) = (Some(p), 0);
        }
        let old = old_of(c, p);
        while self.at < old.len() && old[self.at].partner < n as u32 {
            self.at += 1;
        }
        old.get(self.at)
            .filter(|s| s.partner == n as u32)
            .map(|s| &s.history)
    }
}

/// Pairs waiting for the lane law: all of one scene (the one whose constants `pc` are), with
/// where their results go in `half`.
#[derive(Default)]
struct Batch<'a> {
    len: usize,
    pc: Option<&'a PairConstants>,
    at: [usize; LANES],
    p: [usize; LANES],
    n: [usize; LANES],
    rho: [DVec3; LANES],
    old: [Option<&'a History>; LANES],
}

impl<'a> Batch<'a> {
    /// Whether a pair of the scene with constants `pc` can join: there is room, and the waiting
    /// pairs (if any) are of that scene.
    #[inline(always)]
    fn takes(&self, pc: &PairConstants) -> bool {
        self.len == 0 || (self.len < LANES && self.pc.is_some_and(|q| std::ptr::eq(q, pc)))
    }

    #[inline(always)]
    fn push(
        &mut self,
        pc: &'a PairConstants,
        at: usize,
        p: usize,
        n: usize,
        rho: DVec3,
        old: Option<&'a History>,
    ) {
        let l = self.len;
        self.pc = Some(pc);
        (self.at[l], self.p[l], self.n[l], self.rho[l], self.old[l]) = (at, p, n, rho, old);
        self.len += 1;
    }

    /// Evaluate the waiting pairs (a short batch repeats its first pair in the empty lanes, whose
    /// results are dropped) and store their results.
    #[inline(always)]
    fn flush(&mut self, c: &ContactInputs, ((half, partner), friction): &mut Halves) {
        let Some(pc) = self.pc.filter(|_| self.len > 0) else {
            return;
        };
        for l in 0..self.len {
            partner[self.at[l]] = self.n[l] as u32;
        }
        let len = self.len;
        let lane = |l: usize| if l < len { l } else { 0 };
        let (p, n) = (each!(l => self.p[lane(l)]), each!(l => self.n[lane(l)]));
        let rho = V::from_fn(|l| self.rho[lane(l)]);
        let (sp, sn) = (side(c, p), side(c, n));
        if friction.is_empty() {
            // Every scene is frictionless: the lean law, and only the contact part to store.
            let r = pair_lanes::normal_pairs(pc, rho, &sp, &sn);
            let fraction = r.overlap / sp.radius.min(sn.radius);
            for l in 0..len {
                half[self.at[l]] = HalfContact {
                    owner: self.p[l] as u32,
                    partner: self.n[l] as u32,
                    force_p: r.force_p.lane(l),
                    spring_force_p: r.spring_force_p.lane(l),
                    overlap_fraction: fraction.0[l],
                };
            }
            self.len = 0;
            return;
        }
        let old = each!(l => self.old[lane(l)]);
        let results = pair_lanes::contact_pairs(pc, rho, &sp, &sn, &old);
        let fraction = F::from_fn(|l| results[l].overlap) / sp.radius.min(sn.radius);
        // Field by field from the results in place: a whole struct built first and copied
        // stalled on reading back its just-stored parts as wider words.
        for (l, r) in results.iter().take(len).enumerate() {
            let h = &mut half[self.at[l]];
            h.owner = self.p[l] as u32;
            h.partner = self.n[l] as u32;
            h.force_p = r.force_p;
            h.spring_force_p = r.spring_force_p;
            h.overlap_fraction = fraction.0[l];
            let f = &mut friction[self.at[l]];
            f.torque_p = r.torque_p;
            f.torque_n = r.torque_n;
            f.released = r.released;
            f.history = r.history;
        }
        self.len = 0;
    }
}

/// Particles `i` as one side of a batch.
#[inline(always)]
fn side(c: &ContactInputs, i: [usize; LANES]) -> Side {
    Side {
        radius: F::from_fn(|l| c.e.radius[i[l]]),
        inv_mass: F::from_fn(|l| c.e.inv_mass[i[l]]),
        inv_inertia: F::from_fn(|l| c.e.inv_inertia[i[l]]),
        vel: V::from_fn(|l| c.vel_pred[i[l]]),
        spin: V::from_fn(|l| c.spin_pred[i[l]]),
        spin_half: V::from_fn(|l| c.spin_half[i[l]]),
    }
}

/// Contacts each particle has with lower partners: where their results lie in `half`.
#[derive(Debug, Clone, Default)]
pub struct LowerLinks {
    /// As many entries per particle as it has slots (at `Ensemble::slots_of`): indices into
    /// `half`, in partner order.
    at: Vec<u32>,
    /// How many there are (more than the slots means overflow; those are not stored).
    total: Vec<u32>,
}

impl LowerLinks {
    pub fn new(e: &Ensemble) -> Self {
        LowerLinks {
            at: vec![0; e.total_slots()],
            total: vec![0; e.len()],
        }
    }
}

/// Between the passes: link every kept pair to its higher particle, from the partners the
/// first pass kept (`partner`, at the same places as its results). The higher particles go in
/// blocks over the workers; each block scans the lower particles in order, which makes each
/// particle's links sorted by partner id, and passes over those whose last partner lies below
/// the block.
pub fn link_lower(
    c: &ContactInputs,
    partner: &[u32],
    counts: &[HalfCount],
    links: &mut LowerLinks,
    workers: &Workers,
    parallel: bool,
) {
    let e = c.e;
    let (at, total) = (&mut links.at[..], &mut links.total[..]);
    workers.for_ragged_blocks(
        parallel,
        at,
        |n| e.slot_start[n],
        total,
        |lo, at, total| {
            let hi = lo + total.len();
            let base = e.slot_start[lo];
            total.fill(0);
            for p in 0..hi.saturating_sub(1) {
                let start = c.lists.pair_start(p);
                let own = &partner[start..start + counts[p].kept as usize];
                if own.last().is_none_or(|&n| (n as usize) < lo) {
                    continue;
                }
                for (s, &n) in (start..).zip(own) {
                    let n = n as usize;
                    if n < lo || n >= hi {
                        continue;
                    }
                    let t = total[n - lo] as usize;
                    if t < e.slot_count(n) {
                        at[e.slot_start[n] - base + t] = s as u32;
                    }
                    total[n - lo] += 1;
                }
            }
            None
        },
    );
}

/// What the first pass and the links hold, for the second.
#[derive(Clone, Copy)]
pub struct Evaluated<'a> {
    pub half: &'a [HalfContact],
    /// Empty when no scene has friction.
    pub friction: &'a [HalfFriction],
    pub counts: &'a [HalfCount],
    pub links: &'a LowerLinks,
}

/// Pass 2 for particles `first..first + out.len()`: each one's contacts in partner-id order
/// (lower partners' results through `links`, then its own), summed into forces and torques and
/// written to its new slots (`slots` is the block's, from `slot_start[first]`). Slots from the
/// new count up to `stale_len` (what the buffer held before) are cleared. Returns the lowest
/// particle that failed, with its error.
pub fn gather_pass(
    c: &ContactInputs,
    pairs: &Evaluated,
    stale_len: &[u32],
    first: usize,
    slots: &mut [Slot],
    out: &mut [ParticleContacts],
) -> Option<(usize, EngineError)> {
    let e = c.e;
    let Evaluated {
        half,
        friction,
        counts,
        links,
    } = *pairs;
    let mut failed = None;
    // This block's per-particle counts as slices of its length (no bounds check per particle).
    let m = out.len();
    let (lower_totals, own_counts) = (&links.total[first..first + m], &counts[first..first + m]);
    let (old_lens, stale_lens) = (&c.old_len[first..first + m], &stale_len[first..first + m]);
    let block_start = e.slot_start[first];
    for (l, out) in out.iter_mut().enumerate() {
        let i = first + l;
        let ms = e.slot_count(i);
        let own_start = e.slot_start[i];
        let slots = &mut slots[own_start - block_start..own_start - block_start + ms];
        let (lower_total, own_total) = (lower_totals[l] as usize, own_counts[l].total as usize);
        let stale = stale_lens[l] as usize;
        if lower_total + own_total + old_lens[l] as usize + stale == 0 {
            // No contact now, none last step, no stale slots: nothing to sum or clear. Most
            // such particles had none the step before either: rewriting their zeros costs more
            // than reading them.
            if !out.is_clear() {
                *out = ParticleContacts::default();
            }
            continue;
        }
        // Summed in a local and stored once (reading back a just-stored vector stalls).
        let mut sum = ParticleContacts::default();
        let mut used = 0;
        let lower = &links.at[own_start..own_start + lower_total.min(ms)];
        let own = c.lists.pair_start(i);
        let contacts = (lower.iter().map(|&s| (false, s as usize)))
            .chain((own..own + own_counts[l].kept as usize).map(|s| (true, s)));
        let frictionless = e.frictionless(e.scene_of[i] as usize);
        let results = (half, friction);
        if let Err(err) = sum_contacts(c, i, results, contacts, slots, &mut used, &mut sum) {
            failed.get_or_insert((i, err));
        }
        sum.overflow = (lower_total + own_total).saturating_sub(ms);
        if !frictionless && used < stale {
            slots[used..stale].fill(Slot::EMPTY);
        }
        sum.slots_used = used as u32;
        *out = sum;
    }
    failed
}

/// The sums over particle i's contacts (`(i is p, index in the results)`, in partner order);
/// with friction also its new slots and the energy of the history springs of contacts that
/// ended. `used` counts the contacts summed (the slots written, with friction).
fn sum_contacts(
    c: &ContactInputs,
    i: usize,
    (half, friction): (&[HalfContact], &[HalfFriction]),
    contacts: impl Iterator<Item = (bool, usize)>,
    slots: &mut [Slot],
    used: &mut usize,
    out: &mut ParticleContacts,
) -> Result<(), EngineError> {
    let e = c.e;
    let k = e.scene_of[i] as usize;
    let Some(pc) = &e.pair[k] else { return Ok(()) };
    // Frictionless: torques and released energies are +0, and adding them would change no bit.
    let frictionless = e.frictionless(k);
    for (i_is_p, s) in contacts.take(e.slot_count(i)) {
        let h = &half[s];
        let j = if i_is_p { h.partner } else { h.owner } as usize;
        if i_is_p {
            out.force += h.force_p;
            out.spring_force += h.spring_force_p;
        } else {
            out.force -= h.force_p;
            out.spring_force -= h.spring_force_p;
        }
        if !frictionless {
            let f = &friction[s];
            out.torque += if i_is_p { f.torque_p } else { f.torque_n };
            slots[*used] = Slot {
                partner: j as u32,
                history: f.history,
            };
            out.released += 0.5 * f.released;
        }
        *used += 1;
        let frac = h.overlap_fraction;
        out.peak_overlap = out.peak_overlap.max(frac);
        if frac > DEEP_OVERLAP {
            let (p, n) = (i.min(j), i.max(j));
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
    if frictionless {
        return Ok(());
    }
    // Contacts that ended take their history springs' energy with them. Old and new slots are
    // both sorted by partner (both engines write them so): one walk finds the old ones missing.
    let mut new = slots[..*used].iter().map(|s| s.partner).peekable();
    for s in old_of(c, i) {
        while new.next_if(|&n| n < s.partner).is_some() {}
        if new.peek() != Some(&s.partner) {
            out.released +=
                0.5 * history_energy(&pc.m, e.radius[i], e.radius[s.partner as usize], &s.history);
        }
    }
    Ok(())
}

/// Slots in use in each particle's block of `slots` (they are packed from the front).
pub fn slots_in_use(e: &Ensemble, slots: &[Slot]) -> Vec<u32> {
    (0..e.len())
        .map(|i| {
            let own = &slots[e.slots_of(i)];
            own.iter()
                .position(|s| s.partner == NO_PARTNER)
                .unwrap_or(own.len()) as u32
        })
        .collect()
}
