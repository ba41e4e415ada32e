//! `rubblepile params`: the numbers a scene implies (S12 sec. 2, docs/MODEL.md sec. 8-9), so a user
//! can see before a long run how well dt resolves each contact and what the aggregate weighs.

use crate::physics::{contact_duration, damping_coefficient, reduced_mass, undamped_half_period};
use crate::scene::Scene;
use glam::DVec3;
use std::fmt::Write as _;

/// Bulk properties of a particle set taken as one body.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Bulk {
    pub mass: f64,
    /// Outer radius: the largest distance from the centre of mass plus that particle's radius.
    /// Escape speed and bulk density use it: a shaken surface particle must escape from there.
    pub radius: f64,
    /// Radius of the uniform sphere with the same mean-square radius, sqrt(5/3 <r^2>).
    pub rms_radius: f64,
    /// Mass over the volume of the outer sphere (voids included).
    pub density: f64,
    /// sqrt(2 G M / R) at the outer radius.
    pub escape_speed: f64,
}

pub fn bulk(g: f64, masses: &[f64], radii: &[f64], pos: &[DVec3]) -> Bulk {
    let mass: f64 = masses.iter().sum();
    let com = crate::analysis::radial::centre_of_mass(masses, pos);
    let r2 = masses
        .iter()
        .zip(pos)
        .map(|(m, p)| m * p.distance_squared(com))
        .sum::<f64>()
        / mass;
    let radius = pos
        .iter()
        .zip(radii)
        .map(|(p, s)| p.distance(com) + s)
        .fold(0.0, f64::max);
    Bulk {
        mass,
        radius,
        rms_radius: (5.0 / 3.0 * r2).sqrt(),
        density: mass / (4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)),
        escape_speed: (2.0 * g * mass / radius).sqrt(),
    }
}

/// The scene's shake amplitudes against the escape speed of its starting particles, e.g.
/// "shakes at v_max 0.3435 m/s = 46.21 % of the escape speed (0.7433 m/s) of its starting
/// particles"; None without shakes or gravity. P16's ladder is in these fractions, so a run says
/// what it is doing in the paper's terms before it starts.
/// `bulk` of a scene's particles as given (its starting state), with gravitational constant `g`.
pub fn scene_bulk(s: &Scene, g: f64) -> Bulk {
    let n = s.particles.len();
    let masses: Vec<f64> = (0..n).map(|i| s.mass(i)).collect();
    let radii: Vec<f64> = (0..n).map(|i| s.radius(i)).collect();
    bulk(g, &masses, &radii, &s.particles.pos)
}

pub fn shake_note(s: &Scene) -> Option<String> {
    let g = s.gravity?;
    let v: Vec<f64> = crate::config::shake_speeds(&s.protocol).collect();
    if v.is_empty() {
        return None;
    }
    let v_esc = scene_bulk(s, g).escape_speed;
    let each: Vec<String> = v
        .iter()
        .map(|v| format!("{v:.4} m/s = {:.2} %", 100.0 * v / v_esc))
        .collect();
    Some(format!(
        "shakes at v_max {} of the escape speed ({v_esc:.4} m/s) of its starting particles",
        each.join(", ")
    ))
}

pub fn report(s: &Scene) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "scene \"{}\": {} particles, dt = {} s",
        s.name,
        s.particles.len(),
        s.dt
    );
    for sp in &s.species {
        let n = s
            .particles
            .species
            .iter()
            .filter(|&&k| s.species[k as usize].name == sp.name)
            .count();
        let _ = writeln!(
            o,
            "  species {:<8} radius {} m, density {} kg/m^3, mass {:.4e} kg, count {n}",
            sp.name, sp.radius, sp.density, sp.mass
        );
    }
    let total: f64 = (0..s.particles.len()).map(|i| s.mass(i)).sum();
    let _ = writeln!(o, "  total mass {total:.4e} kg");
    let (n, slots) = (s.particles.len() as u64, s.total_slots());
    let slot_words = if s.species.iter().all(|sp| sp.slots == s.max_slots) {
        format!("{} contact slots each", s.max_slots)
    } else {
        let each: Vec<String> = s.species.iter().map(|sp| sp.slots.to_string()).collect();
        format!("contact slots {} by species", each.join(" / "))
    };
    let _ = writeln!(
        o,
        "  memory: about {} on the host ({:.1} kB a particle, {}), {} of GPU buffers with f64 forces",
        crate::scene::memory::readable(crate::scene::memory::host_bytes(n, slots)),
        crate::scene::memory::host_bytes(n, slots) / n.max(1) as f64 / 1000.0,
        slot_words,
        crate::scene::memory::readable(crate::scene::memory::gpu_bytes(
            n,
            slots,
            matches!(s.gravity_method, crate::scene::GravityMethod::Tree(_))
        )),
    );
    if let Some(g) = s.gravity {
        let b = scene_bulk(s, g);
        let _ = writeln!(
            o,
            "  as one body: outer radius {:.1} m (max r + s), bulk density {:.3} g/cm^3, escape speed {:.6} m/s at the outer radius; rms-equivalent radius {:.1} m (sqrt(5/3 <r^2>), escape speed {:.6} m/s there)",
            b.radius,
            b.density / 1000.0,
            b.escape_speed,
            b.rms_radius,
            (2.0 * g * b.mass / b.rms_radius).sqrt()
        );
        let _ = match s.gravity_method {
            crate::scene::GravityMethod::Direct => writeln!(
                o,
                "  gravity: the exact direct sum (gravity.method \"direct\"; \"auto\" takes the tree from {} particles)",
                crate::scene::TREE_CROSSOVER
            ),
            crate::scene::GravityMethod::Tree(t) => writeln!(
                o,
                "  gravity: a Barnes-Hut tree, theta = {}, {} cells ({})",
                t.theta,
                if t.quadrupole { "quadrupole" } else { "monopole" },
                tree_accuracy_words(s)
            ),
        };
        if let Some(budget) = s.gravity_budget {
            gravity_budget_lines(&mut o, s, budget);
        }
    }
    match &s.material {
        None => {
            let _ = writeln!(o, "  contacts are off");
        }
        Some(m) => {
            let _ = writeln!(o, "  k_n = {:.4e} kg/s^2, k_t = {:.4e} kg/s^2, eps_n = {}, eps_t = {}, mu_s = {}, mu_r = {}, mu_t = {}, rolling {:?}", m.k_n, m.k_t, m.eps_n, m.eps_t, m.mu_s, m.mu_r, m.mu_t, m.rolling);
            let _ = writeln!(
                o,
                "  {:<14} {:>12} {:>12} {:>12} {:>12} {:>10} {:>12}",
                "pair", "mu (kg)", "C_n (kg/s)", "C_t (kg/s)", "tau (s)", "steps", "undamped"
            );
            for (i, a) in s.species.iter().enumerate() {
                for b in &s.species[i..] {
                    let mu = reduced_mass(a.mass, b.mass);
                    let tau = contact_duration(m.k_n, mu, m.eps_n);
                    let half = undamped_half_period(m.k_n, mu);
                    let _ = writeln!(
                        o,
                        "  {:<14} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4} {:>10.1} {:>12.1}",
                        format!("{}-{}", a.name, b.name),
                        mu,
                        damping_coefficient(m.k_n, mu, m.eps_n),
                        damping_coefficient(m.k_t, mu, m.eps_t),
                        tau,
                        tau / s.dt,
                        half / s.dt
                    );
                }
            }
            let _ = writeln!(o, "  (steps = damped contact duration / dt; undamped = pi sqrt(mu/k_n) / dt; S12 advises >= 12, ideally ~50)");
            if m.has_cohesion() {
                cohesion_lines(&mut o, s, m);
            }
            if let (Some(_), Some(most)) = (s.gravity, crate::scene::max_gravity_interval(s)) {
                let _ = writeln!(
                    o,
                    "  gravity every {} step(s) (gravity.interval); these contacts allow at most {most}",
                    s.gravity_interval
                );
            }
            let _ = writeln!(
                o,
                "  contact.skin {} m: {}",
                s.skin,
                if s.skin > 0.0 {
                    "Verlet lists, rebuilt after half a skin of travel (exact)"
                } else {
                    "no lists, the grid is searched every step"
                }
            );
        }
    }
    for w in &s.warnings {
        let _ = writeln!(o, "  warning: {w}");
    }
    o
}

/// How accurate a tree scene's gravity is: measured at load where the scene has a tolerance.
fn tree_accuracy_words(s: &Scene) -> String {
    let (Some(a), Some(b)) = (s.tree_accuracy, s.gravity_budget) else {
        return "rms error about 1e-3 of the rms acceleration at theta 0.5, 2e-4 at 0.3; docs/MODEL.md sec. 6.4".into();
    };
    format!(
        "{}: its largest error on {} of the {} particles is {:.2e} of their rms acceleration against the exact sum; with a margin of {} for the sample the tree takes {:.2e} of gravity.tolerance {:e} (at most {}), held gravity the rest",
        if a.theta_chosen { "chosen by gravity.tolerance" } else { "gravity.theta" },
        a.sampled,
        s.particles.len(),
        a.max_error,
        crate::scene::SAMPLE_MARGIN,
        s.tree_tolerance().unwrap_or(0.0),
        b.tolerance,
        crate::scene::TREE_SHARE
    )
}

/// Each particle's gravitational acceleration and tidal coefficient at the scene's starting
/// positions, by the scene's own method (the tree's field for a tree scene).
fn starting_field(e: &crate::engine::Ensemble, s: &Scene, g: f64) -> Vec<(DVec3, f64)> {
    use crate::engine::cpu::gravity::{acceleration_block, Columns, LANES};
    if let crate::scene::GravityMethod::Tree(t) = s.gravity_method {
        let b = crate::engine::tree::Bodies::of_scene(e, &s.particles.pos, 0);
        let mut tree = crate::engine::tree::Tree::default();
        tree.build(&b);
        return tree
            .field(&b, &t)
            .into_iter()
            .map(|(a, tidal)| (a * g, tidal * g))
            .collect();
    }
    let mut cols = Columns::default();
    cols.fill(e, &s.particles.pos);
    let mut out = Vec::with_capacity(e.len());
    for i0 in (0..e.len()).step_by(LANES) {
        let (a, tidal) = acceleration_block(e, &cols, i0, true);
        out.extend((0..LANES.min(e.len() - i0)).map(|l| (a[l], tidal[l])));
    }
    out
}

/// What `gravity.tolerance` implies for this scene's starting positions: the rigorous
/// displacement floor, and the evaluations it allows a resting and a shaken pile.
fn gravity_budget_lines(o: &mut String, s: &Scene, b: crate::scene::GravityBudget) {
    use crate::engine::gravity_budget::{BudgetConstants, Measured, SceneBudget};
    let Ok(e) = crate::engine::Ensemble::new(vec![s.clone()]) else {
        return;
    };
    let (Some(c), Some(g), Some(held)) =
        (BudgetConstants::of(&e, 0), s.gravity, s.held_tolerance())
    else {
        return;
    };
    let mut m = Measured::default();
    for (a, tidal) in starting_field(&e, s, g) {
        m.a2 += a.length_squared();
        m.c_max = m.c_max.max(tidal);
    }
    let floor = c
        .after_evaluation(&SceneBudget::default(), &m, e.len(), 0)
        .floor2
        .sqrt();
    let rms = (m.a2 / e.len() as f64).sqrt();
    let _ = writeln!(
        o,
        "  gravity.tolerance {:e}: every particle's gravitational acceleration held within {held:e} x the rms |a| of the last full evaluation ({rms:.4e} m/s^2 here){}; rigorous displacement floor {floor:.4e} m here (the limit grows from it as far as the errors measured at each evaluation allow, and a shake resets it)",
        b.tolerance,
        if held < b.tolerance { ", the part the tree leaves" } else { "" }
    );
    let _ = writeln!(
        o,
        "  evaluations: a pile at rest at most one per {} steps (gravity.max_interval); right after a shake {}",
        b.max_interval,
        shaken_interval(s, floor)
    );
    let _ = writeln!(
        o,
        "  gravity.hold \"{}\": {}",
        match b.hold {
            crate::scene::GravityHold::Constant => "constant",
            crate::scene::GravityHold::Linear => "linear",
        },
        match b.hold {
            crate::scene::GravityHold::Constant => "the last evaluation is applied until the next",
            crate::scene::GravityHold::Linear => "the applied gravity is extrapolated in time from the last two evaluations, once two have followed a shake or quench (the rigorous floor bounds a constant hold; this one is held to the error measured at each evaluation)",
        }
    );
    if b.near > 0.0 {
        let _ = writeln!(
            o,
            "  gravity.near {}: pairs closer than {} x (r_i + r_j) at an evaluation are summed afresh every step and only the rest of the field is held (CPU engine)",
            b.near, b.near
        );
    }
}

/// Steps the fastest particle of the first shake takes to move `floor` (at least 1), in words.
fn shaken_interval(s: &Scene, floor: f64) -> String {
    let v_max = s.protocol.iter().find_map(|p| match p {
        crate::config::ProtocolStep::Shake(k) => Some(k.v_max),
        _ => None,
    });
    match v_max {
        Some(v) if v > 0.0 => format!(
            "(v_max {v} m/s) one per {:.0} step(s) while the limit is at its floor, fewer as the measured errors let it grow (docs/MODEL.md sec. 6.3)",
            (floor / (v * s.dt)).floor().max(1.0)
        ),
        _ => "- (the protocol has no shake)".into(),
    }
}

/// What a cohesive material means per pair of species: the bond's pull, the overlap at which
/// it balances the spring, and its pull over the lighter grain's mass.
fn cohesion_lines(o: &mut String, s: &Scene, m: &crate::physics::Material) {
    let _ = writeln!(
        o,
        "  cohesion {} Pa: a touching pair pulls with F_c = cohesion pi (beta r*)^2 (docs/MODEL.md sec. 5c)",
        m.cohesion
    );
    let _ = writeln!(
        o,
        "  {:<14} {:>12} {:>14} {:>16}",
        "pair", "F_c (N)", "F_c/k_n (m)", "F_c/m_light (m/s^2)"
    );
    for (i, a) in s.species.iter().enumerate() {
        for b in &s.species[i..] {
            let f = m.cohesive_force(a.radius, b.radius);
            let _ = writeln!(
                o,
                "  {:<14} {:>12.4e} {:>14.4e} {:>16.4e}",
                format!("{}-{}", a.name, b.name),
                f,
                f / m.k_n,
                f / a.mass.min(b.mass)
            );
        }
    }
}
