//! The spin-up rows of `rubblepile bench`: the shipped aggregate spun to a 3 h period, with and
//! without cohesion, against the same aggregate shaken at P16's highest amplitude, per engine.
//! A protocol step sets the velocities once; what a step costs afterwards is its contacts.

use super::{measure, scene_with_particles, Row, Timing, Which};
use crate::analysis::spin;
use crate::driver::{shake_velocities, Shake};
use crate::engine::Ensemble;
use crate::scene::Scene;
use anyhow::Result;
use glam::DVec3;

/// P16's highest amplitude, 46.21 % of the aggregate's escape speed (m/s).
const SHAKE_V_MAX: f64 = 0.3435;
/// The spin-up rows' period (s): below the cohesionless pile's failure, so it keeps its contacts.
const SPIN_PERIOD: f64 = 10800.0;
/// The cohesive row's tensile strength (Pa), configs/spinup/cohesion_1000.json's.
const COHESION: f64 = 1000.0;

/// The aggregate of configs/spinup/ (friction, spring rolling) with `cohesion` Pa, at rest.
fn aggregate(cohesion: f64) -> Result<Scene> {
    let mut v: serde_json::Value =
        serde_json::from_str(include_str!("../../configs/spinup/cohesionless.json"))?;
    v["contact"]["cohesion"] = cohesion.into();
    // A placeholder particle: the bench reads no files; the snapshot replaces it.
    v["particles"] = serde_json::json!({ "list": [{ "species": "small", "pos": [0, 0, 0] }] });
    v["protocol"] = serde_json::json!([]);
    scene_with_particles(&v, include_str!("../../configs/perera2016/aggregate.csv"))
}

fn spun(mut s: Scene) -> Scene {
    let p = &s.particles;
    let omega = 2.0 * std::f64::consts::PI / SPIN_PERIOD;
    let (v, w) = spin::set_spin_rate(&s, &p.pos, &p.vel, &p.spin, DVec3::Z, omega);
    (s.particles.vel, s.particles.spin) = (v, w);
    s
}

fn shaken(mut s: Scene) -> Scene {
    let shake = Shake {
        cycle: 0,
        v_max: SHAKE_V_MAX,
        seed: 1,
    };
    s.particles.vel = shake_velocities(&s.particles, &shake);
    s
}

pub fn spin_rows(
    engines: &[Which],
    quick: bool,
    timing: Timing,
    log: &mut impl FnMut(&str),
) -> Result<Vec<Row>> {
    let cases = [
        ("aggregate shaken at 46 % v_esc", shaken(aggregate(0.0)?)),
        ("aggregate spun to 3 h", spun(aggregate(0.0)?)),
        (
            "aggregate spun to 3 h, cohesion 1000 Pa",
            spun(aggregate(COHESION)?),
        ),
    ];
    let mut rows = Vec::new();
    // --quick times these on the CPU engine only (a software GPU spends its time on gravity).
    let engines = if quick { &engines[..1] } else { engines };
    for (case, scene) in cases {
        let e = Ensemble::new(vec![scene])?;
        for &w in engines {
            let steps = match (w, quick) {
                (Which::Cpu, true) => 100,
                (Which::Cpu, false) => 400,
                (_, true) => 32,
                (_, false) => 96,
            };
            let r = measure(w, e.clone(), case, steps, timing)?;
            log(&format!(
                "{:<8} {:<40} {:>10.3} ms/step",
                r.engine,
                r.case,
                1e3 * r.seconds_per_step
            ));
            rows.push(r);
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows' scenes: 1000 particles, the spun one at its period, the shaken one moving.
    #[test]
    fn the_spin_rows_scenes_are_what_they_say() {
        let s = spun(aggregate(COHESION).unwrap());
        assert_eq!(s.particles.len(), 1000);
        assert_eq!(s.material.unwrap().cohesion, COHESION);
        let p = &s.particles;
        let (l, i) = spin::angular_momentum_and_inertia(&s, &p.pos, &p.vel, &p.spin, DVec3::Z);
        let period = 2.0 * std::f64::consts::PI * i / l;
        assert!(
            (period - SPIN_PERIOD).abs() < 1e-6 * SPIN_PERIOD,
            "{period}"
        );
        let k = shaken(aggregate(0.0).unwrap());
        let fastest = k
            .particles
            .vel
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max);
        assert!(fastest > 0.9 * SHAKE_V_MAX && fastest <= SHAKE_V_MAX);
    }
}
