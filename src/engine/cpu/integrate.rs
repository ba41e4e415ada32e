//! Leapfrog kick-drift-kick with predicted velocities (docs/MODEL.md sec. 7), the CPU twin of
//! `shaders/integrate.wgsl`. Fixed particles never move.

use super::contacts::ParticleContacts;
use super::workers::{Blocks, Workers};
use crate::engine::{EngineState, Ensemble};
use glam::DVec3;

/// Half-step and predicted velocities made by the first kick, read by the force evaluation.
#[derive(Debug, Clone, Default)]
pub struct Predicted {
    pub vel_half: Vec<DVec3>,
    pub spin_half: Vec<DVec3>,
    pub vel_pred: Vec<DVec3>,
    pub spin_pred: Vec<DVec3>,
}

impl Predicted {
    pub fn new(n: usize) -> Self {
        let z = vec![DVec3::ZERO; n];
        Predicted {
            vel_half: z.clone(),
            spin_half: z.clone(),
            vel_pred: z.clone(),
            spin_pred: z,
        }
    }
    /// Before the first force evaluation the "predicted" state is the initial one.
    pub fn at_rest_of(&mut self, st: &EngineState) {
        self.vel_half.copy_from_slice(&st.vel);
        self.vel_pred.copy_from_slice(&st.vel);
        self.spin_half.copy_from_slice(&st.spin);
        self.spin_pred.copy_from_slice(&st.spin);
    }
}

/// v_{n+1/2} = v_n + dt/2 a_n, r_{n+1} = r_n + dt v_{n+1/2}, v_pred = v_n + dt a_n.
pub fn kick_drift(e: &Ensemble, st: &mut EngineState, p: &mut Predicted) {
    let (h, dt, n) = (0.5 * e.dt, e.dt, e.len());
    let (vel, spin, acc, spin_acc) = (&st.vel[..n], &st.spin[..n], &st.acc[..n], &st.spin_acc[..n]);
    let (pos, inv_mass) = (&mut st.pos[..n], &e.inv_mass[..n]);
    let (vel_half, spin_half) = (&mut p.vel_half[..n], &mut p.spin_half[..n]);
    let (vel_pred, spin_pred) = (&mut p.vel_pred[..n], &mut p.spin_pred[..n]);
    for i in 0..n {
        if inv_mass[i] == 0.0 {
            continue;
        }
        // Locals, stored once (see `finish_step`).
        let (a, alpha) = (acc[i], spin_acc[i]);
        let (vh, wh) = (vel[i] + h * a, spin[i] + h * alpha);
        (vel_half[i], spin_half[i]) = (vh, wh);
        pos[i] += dt * vh;
        (vel_pred[i], spin_pred[i]) = (vh + h * a, wh + h * alpha);
    }
}

/// Particles from this many on end their steps over the threads (a block's work outweighs its
/// hand-over: some 28 ns a particle on one thread).
const PARALLEL_FINISH_MIN: usize = 4096;

/// The end of a step for every particle, in one pass: the new accelerations from the contact
/// sums (and gravity), then `kick`, `charge_dissipation` and, at a block end, the closing gravity
/// impulse, each the twin of its GPU kernel; per particle the operations and their order are
/// those of the separate passes, so are the bits. With `next_pos`, the next step's `kick_drift`
/// follows in the same pass (the GPU's `kick_kick_drift`): the predicted velocities are
/// overwritten and the drifted positions go to `next_pos`, so that the state stays this step's
/// until the caller, finding no error, takes them. Each particle's end is its own, so blocks of
/// particles go over the workers. Returns the lowest particle with a slot overflow and the
/// lowest with a non-finite state.
#[allow(clippy::too_many_arguments)]
pub fn finish_step(
    e: &Ensemble,
    st: &mut EngineState,
    p: &mut Predicted,
    sums: &[ParticleContacts],
    grav: &[DVec3],
    closing_impulse: bool,
    next_pos: Option<&mut [DVec3]>,
    workers: &Workers,
) -> (Option<usize>, Option<usize>) {
    let n = e.len();
    let kind = StepKind {
        impulses: e.gravity_impulses(),
        closing: closing_impulse,
    };
    debug_assert!(
        kind.impulses || !kind.closing,
        "a closing impulse without r-RESPA"
    );
    let input = StepIn {
        pos: &st.pos[..n],
        sums: &sums[..n],
        grav: &grav[..n],
    };
    let out = StepOut {
        acc: &mut st.acc[..n],
        spin_acc: &mut st.spin_acc[..n],
        vel: &mut st.vel[..n],
        spin: &mut st.spin[..n],
        dissipated: &mut st.dissipated[..n],
        peak: &mut st.peak_overlap[..n],
        overflows: &mut st.overflow[..n],
        vel_half: &mut p.vel_half[..n],
        spin_half: &mut p.spin_half[..n],
        vel_pred: &mut p.vel_pred[..n],
        spin_pred: &mut p.spin_pred[..n],
        next: next_pos.map_or(&mut [][..], |next| &mut next[..n]),
    };
    let found = workers.map_blocks(n >= PARALLEL_FINISH_MIN, out, n, |first, out| {
        finish_block(e, &input, kind, first, out)
    });
    found
        .into_iter()
        .fold((None, None), |(o, f), (bo, bf)| (o.or(bo), f.or(bf)))
}

/// What kind of step ends: gravity kicked apart (r-RESPA), and a block's closing impulse.
#[derive(Clone, Copy)]
struct StepKind {
    impulses: bool,
    closing: bool,
}

/// What the end of a step reads, by particle.
struct StepIn<'a> {
    pos: &'a [DVec3],
    sums: &'a [ParticleContacts],
    grav: &'a [DVec3],
}

/// What the end of a step writes, by particle, for a run of particles: the slices split alike
/// for the workers. `next` (the next step's drifted positions) is empty where the step's end
/// does not drift.
struct StepOut<'a> {
    acc: &'a mut [DVec3],
    spin_acc: &'a mut [DVec3],
    vel: &'a mut [DVec3],
    spin: &'a mut [DVec3],
    dissipated: &'a mut [f64],
    peak: &'a mut [f64],
    overflows: &'a mut [u32],
    vel_half: &'a mut [DVec3],
    spin_half: &'a mut [DVec3],
    vel_pred: &'a mut [DVec3],
    spin_pred: &'a mut [DVec3],
    next: &'a mut [DVec3],
}

impl Blocks for StepOut<'_> {
    fn is_empty(&self) -> bool {
        self.acc.is_empty()
    }
    fn range(self, start: usize, end: usize) -> Self {
        self.split_at(end).0.split_at(start).1
    }
    fn split_at(self, mid: usize) -> (Self, Self) {
        let (acc, acc_) = self.acc.split_at_mut(mid);
        let (spin_acc, spin_acc_) = self.spin_acc.split_at_mut(mid);
        let (vel, vel_) = self.vel.split_at_mut(mid);
        let (spin, spin_) = self.spin.split_at_mut(mid);
        let (dissipated, dissipated_) = self.dissipated.split_at_mut(mid);
        let (peak, peak_) = self.peak.split_at_mut(mid);
        let (overflows, overflows_) = self.overflows.split_at_mut(mid);
        let (vel_half, vel_half_) = self.vel_half.split_at_mut(mid);
        let (spin_half, spin_half_) = self.spin_half.split_at_mut(mid);
        let (vel_pred, vel_pred_) = self.vel_pred.split_at_mut(mid);
        let (spin_pred, spin_pred_) = self.spin_pred.split_at_mut(mid);
        let drifts = !self.next.is_empty();
        let (next, next_) = self.next.split_at_mut(if drifts { mid } else { 0 });
        (
            StepOut {
                acc,
                spin_acc,
                vel,
                spin,
                dissipated,
                peak,
                overflows,
                vel_half,
                spin_half,
                vel_pred,
                spin_pred,
                next,
            },
            StepOut {
                acc: acc_,
                spin_acc: spin_acc_,
                vel: vel_,
                spin: spin_,
                dissipated: dissipated_,
                peak: peak_,
                overflows: overflows_,
                vel_half: vel_half_,
                spin_half: spin_half_,
                vel_pred: vel_pred_,
                spin_pred: spin_pred_,
                next: next_,
            },
        )
    }
}

/// The end of the step for particles `first..` (as many as `out` holds).
fn finish_block(
    e: &Ensemble,
    input: &StepIn,
    kind: StepKind,
    first: usize,
    out: StepOut,
) -> (Option<usize>, Option<usize>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has the feature the function is compiled for.
        return unsafe { finish_block_avx2(e, input, kind, first, out) };
    }
    finish_block_any(e, input, kind, first, out)
}

/// `finish_block` compiled for AVX2 (no FMA: the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn finish_block_avx2(
    e: &Ensemble,
    input: &StepIn,
    kind: StepKind,
    first: usize,
    out: StepOut,
) -> (Option<usize>, Option<usize>) {
    finish_block_any(e, input, kind, first, out)
}

/// The block's particles scene by scene, through a loop made for the step's kind (gravity
/// kicked apart or not, a closing impulse or not, the next drift or not) so that it has no
/// branch on them.
#[inline(always)]
fn finish_block_any(
    e: &Ensemble,
    input: &StepIn,
    kind: StepKind,
    first: usize,
    mut out: StepOut,
) -> (Option<usize>, Option<usize>) {
    let end = first + out.acc.len();
    if end == first {
        return (None, None);
    }
    let drifts = !out.next.is_empty();
    let (mut overflow, mut non_finite) = (None, None);
    // The scenes' parts of the block follow one another: each taken off the front in turn.
    for k in e.scene_of[first] as usize..=e.scene_of[end - 1] as usize {
        let r = e.scene_range(k);
        let (lo, hi) = (r.start.max(first), r.end.min(end));
        if lo >= hi {
            continue;
        }
        let part;
        (part, out) = out.split_at(hi - lo);
        let found = match (kind.impulses, kind.closing, drifts) {
            (false, _, true) => finish_run::<false, false, true>(e, input, k, lo, part),
            (false, _, false) => finish_run::<false, false, false>(e, input, k, lo, part),
            (true, false, true) => finish_run::<true, false, true>(e, input, k, lo, part),
            (true, false, false) => finish_run::<true, false, false>(e, input, k, lo, part),
            (true, true, true) => finish_run::<true, true, true>(e, input, k, lo, part),
            (true, true, false) => finish_run::<true, true, false>(e, input, k, lo, part),
        };
        overflow = overflow.or(found.0);
        non_finite = non_finite.or(found.1);
    }
    (overflow, non_finite)
}

/// The end of the step for the particles `lo..` of scene k that `out` holds: IMPULSES, gravity
/// is kicked apart (r-RESPA); CLOSING, this step ends a block with a gravity half-impulse; NEXT,
/// the next step's drift goes to `out.next`.
#[inline(always)]
fn finish_run<const IMPULSES: bool, const CLOSING: bool, const NEXT: bool>(
    e: &Ensemble,
    input: &StepIn,
    k: usize,
    lo: usize,
    out: StepOut,
) -> (Option<usize>, Option<usize>) {
    let (h, dt, t) = (0.5 * e.dt, e.dt, e.impulse_time());
    let (mut overflow, mut non_finite) = (None, None);
    let ext = e.scenes[k].external_acceleration;
    // Slices of one length: the loop indexes them without bounds checks.
    let m = out.acc.len();
    let r = lo..lo + m;
    let (c, grav, pos) = (
        &input.sums[r.clone()],
        &input.grav[r.clone()],
        &input.pos[r.clone()],
    );
    let (inv_mass, inv_inertia) = (&e.inv_mass[r.clone()], &e.inv_inertia[r.clone()]);
    let StepOut {
        acc,
        spin_acc,
        vel,
        spin,
        dissipated,
        peak,
        overflows,
        vel_half,
        spin_half,
        vel_pred,
        spin_pred,
        next,
    } = out;
    let (acc, spin_acc, vel, spin) = (
        &mut acc[..m],
        &mut spin_acc[..m],
        &mut vel[..m],
        &mut spin[..m],
    );
    let (dissipated, peak, overflows) = (&mut dissipated[..m], &mut peak[..m], &mut overflows[..m]);
    let (vel_half, spin_half) = (&mut vel_half[..m], &mut spin_half[..m]);
    let (vel_pred, spin_pred) = (&mut vel_pred[..m], &mut spin_pred[..m]);
    let next = if NEXT { &mut next[..m] } else { next };
    // Each value is computed into a local and stored once: reading back what was just
    // stored as three scalars stalls the processor's store forwarding.
    for l in 0..m {
        let (c, free) = (&c[l], inv_mass[l] != 0.0);
        if inv_mass[l] > 0.0 && c.slots_used == 0 && c.released == 0.0 {
            // A free particle without contacts: its sums are all +0, and the formulas below
            // lose their zero terms with the same bits (x + h * +0 = x + +0, which only turns
            // a -0 into +0, kept here; the dissipation adds a signed zero to a sum that is
            // never -0). A branch per particle: a random half-and-half mix measured about the
            // mean of the two paths' costs.
            debug_assert!(c.force == DVec3::ZERO && c.torque == DVec3::ZERO && c.overflow == 0);
            let a = if IMPULSES {
                DVec3::ZERO + ext
            } else {
                DVec3::ZERO + grav[l] + ext
            };
            (acc[l], spin_acc[l]) = (a, DVec3::ZERO);
            peak[l] = peak[l].max(0.0);
            let (mut v, w) = (vel_half[l] + h * a, spin_half[l] + DVec3::ZERO);
            if CLOSING {
                v += t * grav[l];
            }
            (vel[l], spin[l]) = (v, w);
            if !all_finite([pos[l], v, w]) {
                non_finite.get_or_insert(lo + l);
            }
            if NEXT {
                // w + h * +0 is w: w, a sum with +0, holds no -0.
                let vh = v + h * a;
                (vel_half[l], spin_half[l]) = (vh, w);
                next[l] = pos[l] + dt * vh;
                (vel_pred[l], spin_pred[l]) = (vh + h * a, w);
            }
            continue;
        }
        // The forces of the evaluation at step n+1 (`take_forces`).
        let a = forces_acceleration(c, inv_mass[l], grav[l], ext, IMPULSES);
        let alpha = c.torque * inv_inertia[l];
        (acc[l], spin_acc[l]) = (a, alpha);
        peak[l] = peak[l].max(c.peak_overlap);
        if c.overflow > 0 {
            overflows[l] += 1;
            overflow.get_or_insert(lo + l);
        }
        // kick: v_{n+1} = v_{n+1/2} + dt/2 a_{n+1}.
        let (mut v, w) = if free {
            (vel_half[l] + h * a, spin_half[l] + h * alpha)
        } else {
            (vel[l], spin[l])
        };
        // charge_dissipation. The force evaluated at step n+1 acts in the second half-kick
        // of this step and the first of the next; together they change the kinetic energy by
        // exactly F . v_{n+1} dt. So the non-conservative forces' work charged on v_{n+1},
        // less what the history springs stored, closes the energy audit up to the
        // integrator's bounded error.
        let work = (c.force - c.spring_force).dot(v) + c.torque.dot(w);
        dissipated[l] += c.released - dt * work;
        if CLOSING && free {
            v += t * grav[l];
        }
        (vel[l], spin[l]) = (v, w);
        if !all_finite([pos[l], v, w]) {
            non_finite.get_or_insert(lo + l);
        }
        // The next step's kick_drift, on the values just made.
        if NEXT {
            if free {
                let (vh, wh) = (v + h * a, w + h * alpha);
                (vel_half[l], spin_half[l]) = (vh, wh);
                next[l] = pos[l] + dt * vh;
                (vel_pred[l], spin_pred[l]) = (vh + h * a, wh + h * alpha);
            } else {
                next[l] = pos[l];
            }
        }
    }
    (overflow, non_finite)
}
/// Whether every component is finite, without a branch per component: x - x is 0 for a finite x
/// and NaN for an infinite or NaN one, and a sum holding a NaN is NaN.
#[inline]
#[allow(clippy::eq_op)] // x - x is the test
fn all_finite(v: [DVec3; 3]) -> bool {
    let z = |a: DVec3| (a.x - a.x) + (a.y - a.y) + (a.z - a.z);
    z(v[0]) + z(v[1]) + z(v[2]) == 0.0
}

/// A particle's acceleration from its contact force, gravity and the scene's external
/// acceleration. With gravity impulses it holds the fast forces only; gravity is kicked
/// separately every gravity_interval steps. Fixed particles do not accelerate.
#[inline]
fn forces_acceleration(
    c: &ParticleContacts,
    inv_mass: f64,
    grav: DVec3,
    ext: DVec3,
    impulses: bool,
) -> DVec3 {
    if inv_mass > 0.0 && impulses {
        c.force * inv_mass + ext
    } else if inv_mass > 0.0 {
        c.force * inv_mass + grav + ext
    } else {
        DVec3::ZERO
    }
}

/// Particle i's accelerations from its contact sums (after the initial force evaluation), its
/// peak overlap and overflow count.
pub fn take_forces(
    e: &Ensemble,
    st: &mut EngineState,
    c: &ParticleContacts,
    grav: &[DVec3],
    impulses: bool,
    i: usize,
) {
    let ext = e.scenes[e.scene_of[i] as usize].external_acceleration;
    st.acc[i] = forces_acceleration(c, e.inv_mass[i], grav[i], ext, impulses);
    st.spin_acc[i] = c.torque * e.inv_inertia[i];
    st.peak_overlap[i] = st.peak_overlap[i].max(c.peak_overlap);
    if c.overflow > 0 {
        st.overflow[i] += 1;
    }
}

/// r-RESPA gravity half-impulse: v += (gravity_interval dt / 2) g, at both ends of a block.
pub fn gravity_impulse(e: &Ensemble, st: &mut EngineState, grav: &[DVec3]) {
    let t = e.impulse_time();
    for ((v, g), inv_mass) in st.vel.iter_mut().zip(grav).zip(&e.inv_mass) {
        if *inv_mass != 0.0 {
            *v += t * *g;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
        v.iter().map(|a| a.to_array().map(f64::to_bits)).collect()
    }

    /// A free particle without contacts takes the short path through the step's end; it must
    /// give the full formulas' bits with the same (zero) sums, signed zeros included, for every
    /// kind of step.
    #[test]
    fn the_contactless_path_gives_the_full_paths_bits() {
        let json = r#"{ "name": "q", "dt": 0.1, "gravity": { "enabled": true },
            "contact": { "k_n": 1e9, "eps_n": 0.5, "mu_s": 0.5 },
            "species": [ { "name": "a", "count": 40, "radius": 40.0, "density": 3000.0 },
                         { "name": "b", "count": 21, "radius": 80.0, "density": 3000.0 } ],
            "particles": { "generator": "random_cube", "side": 3000.0, "seed": 2 } }"#;
        let mut scene = crate::bench::scene_from(json).unwrap();
        scene.external_acceleration = DVec3::new(0.0, -0.0, 1e-7);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        // Components that are often a signed zero.
        let mut x = |scale: f64| match rng.random_range(0..4) {
            0 => 0.0,
            1 => -0.0,
            _ => scale * rng.random_range(-1.0..1.0),
        };
        let workers = Workers::new(1);
        for interval in [1, 4] {
            let mut s = scene.clone();
            s.gravity_interval = interval;
            let e = Ensemble::new(vec![s]).unwrap();
            let n = e.len();
            let mut st = e.initial_state();
            let mut p = Predicted::new(n);
            let mut v3 = |scale: f64| DVec3::new(x(scale), x(scale), x(scale));
            for i in 0..n {
                (st.vel[i], st.spin[i]) = (v3(1.0), v3(1e-3));
                (p.vel_half[i], p.spin_half[i]) = (v3(1.0), v3(1e-3));
                st.dissipated[i] = if i % 3 == 0 { 0.0 } else { 1e6 * (i as f64) };
                st.peak_overlap[i] = if i % 2 == 0 { 0.0 } else { 1e-3 };
            }
            let grav: Vec<DVec3> = (0..n).map(|_| v3(1e-5)).collect();
            let quiet = vec![ParticleContacts::default(); n];
            // The same zero sums, marked as holding a slot: the full path.
            let mut full = quiet.clone();
            full.iter_mut().for_each(|c| c.slots_used = 1);
            for closing in [false, interval > 1] {
                for with_next in [false, true] {
                    let mut out = Vec::new();
                    for sums in [&quiet, &full] {
                        let (mut st, mut p) = (st.clone(), p.clone());
                        let mut next = vec![DVec3::ZERO; n];
                        let next_pos = with_next.then_some(&mut next[..]);
                        let found = finish_step(
                            &e, &mut st, &mut p, sums, &grav, closing, next_pos, &workers,
                        );
                        let d: Vec<u64> = st.dissipated.iter().map(|d| d.to_bits()).collect();
                        let peak: Vec<u64> = st.peak_overlap.iter().map(|d| d.to_bits()).collect();
                        let vectors = [
                            &st.acc,
                            &st.spin_acc,
                            &st.vel,
                            &st.spin,
                            &p.vel_half,
                            &p.spin_half,
                            &p.vel_pred,
                            &p.spin_pred,
                            &next,
                        ]
                        .map(|v| bits(v));
                        out.push((found, d, peak, vectors));
                    }
                    assert!(
                        out[0] == out[1],
                        "interval {interval}, closing {closing}, next {with_next}"
                    );
                }
            }
        }
    }
}
