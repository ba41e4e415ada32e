//! Held gravity within an error budget (`gravity.tolerance`), the arithmetic both engines share
//! (docs/MODEL.md sec. 6.3). After a full evaluation of scene k the engine holds each particle's
//! acceleration and applies it every step until some particle has moved further than the
//! scene's displacement limit delta since then (or `max_interval` steps have passed).
//!
//! The limit comes from two sources:
//! - A rigorous floor. With the tidal coefficient c_i = G sum_j m_j / max(d_ij, s_i + s_j)^3
//!   (summed beside the acceleration) and each softened pair term's Jacobian of norm at most
//!   2 G m_j / max(d, s)^3, a scene whose particles have all moved at most D <= d_cap has
//!   |a_i(now) - a_i(held)| <= 2 KAPPA C D (C = max_i c_i; KAPPA allows the pair to come 2 d_cap
//!   closer). So D <= min(tol a_rms / (2 KAPPA C), d_cap) keeps every error inside the tolerance.
//!   This worst case adds every neighbour's displacement in the same direction and is 10-30x
//!   more pessimistic than a real pile (measured), so it is only the floor.
//! - The measured error. Each evaluation compares the new accelerations with the held ones: E =
//!   max_i |a_new - a_held| is the error the held force had reached, after the largest
//!   displacement D = max_i |r_i - r_i(held)|. The error grows with displacement, so the next limit
//!   is the displacement that gives SAFETY x tol a_rms at the measured rate (E / D), at most twice
//!   the last limit (the rate is re-measured at every evaluation as the limit grows) and never
//!   below the floor. Every measured E is kept: the largest, over tol a_rms, is reported.
//!
//! A velocity change from outside (a shake) resets the limit to the floor, since the measured
//! rate belongs to the motion before it. A relax's quench (every velocity zero) does not: the
//! motion after it starts from rest under the same forces. The comparisons are on squares: no square roots.
//!
//! With `gravity.hold` "linear" the applied acceleration is extrapolated from the last two
//! evaluations, a(s) = a1 + (a1 - a0) min((s - t1) / (t1 - t0), 1), and E is measured against
//! it. Its error grows faster than the displacement (as D^2 where the motion is smooth), so the
//! limit grows by the largest g in {2, 1.5, 1.25, 1} with g^4 <= (target / E)^2, which is safe
//! for linear growth as well, and shrinks as before; its target is SAFETY_LINEAR. A shake or a quench voids the slope (its
//! evaluations belong to the motion before): the hold is constant until two evaluations have
//! followed. The rigorous floor bounds a constant hold; the extrapolated hold is held to its
//! measured error.

use super::Ensemble;
use crate::scene::GravityHold;

/// d_cap as a fraction of the scene's smallest radius: a pair (separation >= 2 r_min) comes at
/// most 2 d_cap = 2 % closer, which KAPPA allows for.
pub const D_CAP_FRACTION: f64 = 0.01;

/// Bound on |da| per unit of tidal coefficient and relative displacement.
pub const KAPPA: f64 =
    2.0 / ((1.0 - D_CAP_FRACTION) * (1.0 - D_CAP_FRACTION) * (1.0 - D_CAP_FRACTION));

/// The measured limit aims at this fraction of the tolerance.
pub const SAFETY: f64 = 0.25;

/// An extrapolated hold aims lower: its error can jump further between two evaluations (over
/// whole P16 cycles at 23 % and 46 % of the escape speed a target of 0.25 reached 1.25-1.48 of
/// the tolerance; 0.125 kept it at 0.76-0.94, docs/PERFORMANCE.md).
pub const SAFETY_LINEAR: f64 = 0.125;

/// A scene that sums its near pairs afresh (`gravity.near`) aims between the two: its held far
/// field errs less per displacement, so its limits grow longer, and at the constant hold's
/// target one of some 3000 evaluations over a whole P16 cycle at 23 % of the escape speed
/// reached 1.04 of the tolerance; this target kept every cycle within 0.50 (docs/PERFORMANCE.md).
pub const SAFETY_NEAR: f64 = 0.18;

/// Per-scene constants of the budget.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BudgetConstants {
    /// tol^2 / (2 KAPPA)^2: the floor is q (sum |a|^2 / n) / C^2.
    pub q: f64,
    /// d_cap^2.
    pub cap2: f64,
    /// tol^2, and (SAFETY tol)^2 (SAFETY_NEAR with a near field).
    pub tol2: f64,
    pub target2: f64,
    pub max_interval: u64,
    /// `gravity.hold` is "linear", and its (SAFETY_LINEAR tol)^2 (0 for a constant hold).
    pub linear: bool,
    pub linear_target2: f64,
}

/// What one evaluation of a scene measured, summed or maximised in particle order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measured {
    /// sum |a_new|^2, max c_i, max |a_new - a_held|^2, max squared displacement since the held
    /// evaluation.
    pub a2: f64,
    pub c_max: f64,
    pub e2_max: f64,
    pub d2_max: f64,
}

impl BudgetConstants {
    pub fn of(e: &Ensemble, k: usize) -> Option<BudgetConstants> {
        let s = &e.scenes[k];
        let b = s.gravity.and(s.gravity_budget)?;
        let tol = s.held_tolerance()?;
        let two_kappa = 2.0 * KAPPA;
        let cap = D_CAP_FRACTION * s.min_radius();
        let target = if b.near > 0.0 { SAFETY_NEAR } else { SAFETY } * tol;
        Some(BudgetConstants {
            q: tol * tol / (two_kappa * two_kappa),
            cap2: cap * cap,
            tol2: tol * tol,
            target2: target * target,
            max_interval: b.max_interval,
            linear: b.hold == GravityHold::Linear,
            linear_target2: if b.hold == GravityHold::Linear {
                (SAFETY_LINEAR * tol) * (SAFETY_LINEAR * tol)
            } else {
                0.0
            },
        })
    }

    /// The budget after an evaluation at `step` of a scene of `n` particles. The same operations
    /// in the same order as `budget` in shaders/gravity.wgsl.
    pub fn after_evaluation(
        &self,
        old: &SceneBudget,
        m: &Measured,
        n: usize,
        step: u64,
    ) -> SceneBudget {
        let mean = m.a2 / n as f64;
        let mut floor2 = self.cap2;
        if m.c_max > 0.0 {
            floor2 = (self.q * mean / (m.c_max * m.c_max)).min(self.cap2);
        }
        let mut limit2 = floor2;
        let mut worst2 = old.worst2;
        if old.evaluations > 0 {
            let mut next2 = 4.0 * old.limit2;
            if m.e2_max > 0.0 {
                next2 = if old.sloped(self) {
                    faster_than_linear(self.linear_target2 * mean / m.e2_max, m.d2_max)
                } else {
                    self.target2 * mean * m.d2_max / m.e2_max
                }
                .min(next2);
                if mean > 0.0 {
                    worst2 = worst2.max(m.e2_max / (self.tol2 * mean));
                }
            }
            limit2 = next2.max(floor2);
        }
        // Constant holds keep these zero (their checkpoints and states are as before).
        let (prev, since_void) = if self.linear {
            (old.last, old.since_void + 1)
        } else {
            (0, 0)
        };
        SceneBudget {
            limit2,
            floor2,
            worst2,
            last: step,
            evaluations: old.evaluations + 1,
            prev,
            since_void,
        }
    }
}

/// The next squared limit after an extrapolated hold whose error, at the squared displacement
/// `d2`, was 1 / sqrt(r2) of the target: below the target the limit shrinks by r2 (the error's
/// D^2 growth would allow less shrinking); otherwise it grows by g^2 for the largest g in
/// {2, 1.5, 1.25, 1} with g^4 <= r2 (shared with `budget` in shaders/gravity.wgsl).
pub fn faster_than_linear(r2: f64, d2: f64) -> f64 {
    if r2 < 1.0 {
        return d2 * r2;
    }
    // g^2 for g = 1.25, 1.5, 2, largest last.
    let mut g2 = 1.0;
    for candidate in [1.5625, 2.25, 4.0] {
        if candidate * candidate <= r2 {
            g2 = candidate;
        }
    }
    d2 * g2
}

/// Where a scene with a tolerance stands between two evaluations.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneBudget {
    /// Squared displacement that triggers the next evaluation, and its rigorous floor.
    pub limit2: f64,
    pub floor2: f64,
    /// Largest measured (error / (tol a_rms))^2 at any evaluation so far.
    pub worst2: f64,
    /// Step of the last full evaluation.
    pub last: u64,
    /// Full evaluations so far (the first, at the start, included).
    pub evaluations: u64,
    /// Linear hold only (zero otherwise): the step of the evaluation before `last`, and the
    /// evaluations since the motion was last changed from outside (a shake or a quench).
    #[serde(default)]
    pub prev: u64,
    #[serde(default)]
    pub since_void: u64,
}

impl SceneBudget {
    /// Whether a particle `d2` (squared) from where the last evaluation saw it forces a new
    /// one at `step` (the step whose forces come next).
    pub fn due(&self, c: &BudgetConstants, step: u64, d2: f64) -> bool {
        d2 > self.limit2 || step >= self.last + c.max_interval
    }

    /// With a linear hold whose last two evaluations both follow the last change from outside:
    /// the weight w of the slope at `step`, a(step) = a1 + (a1 - a0) w. It stops growing at 1,
    /// one baseline (t1 - t0) past t1: a slope taken over a short baseline carries the
    /// contacts' fast jitter, and extrapolated over a long hold that grows without bound
    /// (uncapped, whole P16 cycles at 23-46 % reached 4 times the tolerance).
    pub fn slope_weight(&self, c: &BudgetConstants, step: u64) -> Option<f64> {
        self.sloped(c)
            .then(|| ((step - self.last) as f64 / (self.last - self.prev) as f64).min(1.0))
    }

    /// Whether the hold since `last` is extrapolated.
    pub fn sloped(&self, c: &BudgetConstants) -> bool {
        c.linear && self.since_void >= 2
    }

    /// A shake or a quench: the slope belongs to the motion before.
    pub fn void_slope(&mut self) {
        self.since_void = 0;
    }

    /// The largest measured error at an evaluation, as a fraction of the tolerance.
    pub fn worst_fraction(&self) -> f64 {
        self.worst2.sqrt()
    }
}

/// Full gravity evaluations per scene so far: counted for scenes with a tolerance, and for the
/// others what their fixed schedule implies (one at the start, then one per step or per
/// `gravity.interval` block).
pub fn evaluations(e: &Ensemble, step: u64, counted: &[u64]) -> Vec<Option<u64>> {
    (0..e.scenes.len())
        .map(|k| {
            e.scenes[k].gravity?;
            Some(if BudgetConstants::of(e, k).is_some() {
                counted[k]
            } else {
                1 + step / e.gravity_interval
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::faster_than_linear;

    /// Below the target the limit shrinks by r2; above it grows by the largest g^2 whose square
    /// the measured margin covers, at most 4 (twice the displacement).
    #[test]
    fn an_extrapolated_hold_grows_by_the_square_root_of_its_margin() {
        assert_eq!(faster_than_linear(0.5, 8.0), 4.0);
        assert_eq!(faster_than_linear(1.0, 8.0), 8.0);
        assert_eq!(faster_than_linear(2.4, 8.0), 8.0);
        assert_eq!(faster_than_linear(2.25 * 2.25, 8.0), 8.0 * 2.25);
        assert_eq!(faster_than_linear(15.9, 8.0), 8.0 * 2.25);
        assert_eq!(faster_than_linear(16.0, 8.0), 32.0);
        assert_eq!(faster_than_linear(1e6, 8.0), 32.0);
    }
}
