//! Validation cases with known answers (docs/MODEL.md sec. 10), run on either engine. Each case
//! starts from a config in configs/validation/ (compiled in, so the binary runs anywhere) and
//! reports checks: expected, measured, tolerance, pass.

mod cases;
mod impulses;

use crate::config::{parse_scene, ListEntry, SceneConfig};
use crate::engine::{self, Engine, EngineChoice, Ensemble};
use crate::scene::{self, Scene};
use anyhow::{anyhow, Result};

#[derive(Debug, Clone, serde::Serialize)]
pub struct Check {
    pub case: String,
    pub quantity: String,
    pub expected: f64,
    pub measured: f64,
    /// Pass when |measured - expected| <= tolerance.
    pub tolerance: f64,
    pub pass: bool,
}

impl Check {
    pub fn new(case: &str, quantity: &str, expected: f64, measured: f64, tolerance: f64) -> Check {
        let pass = (measured - expected).abs() <= tolerance;
        Check {
            case: case.into(),
            quantity: quantity.into(),
            expected,
            measured,
            tolerance,
            pass,
        }
    }
    /// A floor: pass when measured >= limit (reported with the limit as expected, tolerance 0).
    pub fn at_least(case: &str, quantity: &str, measured: f64, limit: f64) -> Check {
        Check {
            case: case.into(),
            quantity: quantity.into(),
            expected: limit,
            measured,
            tolerance: 0.0,
            pass: measured >= limit,
        }
    }
    /// A bound: pass when measured <= limit (reported with expected 0).
    pub fn at_most(case: &str, quantity: &str, measured: f64, limit: f64) -> Check {
        Check {
            case: case.into(),
            quantity: quantity.into(),
            expected: 0.0,
            measured,
            tolerance: limit,
            pass: measured.is_finite() && measured <= limit,
        }
    }
}

pub type CaseFn = fn(EngineChoice) -> Result<Vec<Check>>;

/// The cases in the order `rubblepile validate` runs them.
pub fn all_cases() -> Vec<(&'static str, CaseFn)> {
    vec![
        ("head_on", cases::head_on),
        ("oblique", cases::oblique),
        ("wall_angular_momentum", cases::wall_angular_momentum),
        ("slide_to_roll", cases::slide_to_roll),
        ("rolling_friction", cases::rolling_friction),
        ("incline", cases::incline),
        ("objectivity", cases::objectivity),
        ("kepler", cases::kepler),
        ("cold_collapse", cases::cold_collapse),
        ("energy_audit", cases::energy_audit),
        ("cohesive_spin", cases::cohesive_spin),
        ("impulse_kepler", impulses::impulse_kepler),
        ("impulse_energy_audit", impulses::impulse_energy_audit),
    ]
}

pub fn run_case(name: &str, engine: EngineChoice) -> Result<Vec<Check>> {
    let (_, f) = all_cases()
        .into_iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| anyhow!("no validation case named \"{name}\""))?;
    f(engine)
}

/// The compiled-in config of a case.
pub(crate) fn base_config(name: &str) -> SceneConfig {
    let text = match name {
        "pair" => include_str!("../../configs/validation/pair.json"),
        "floor" => include_str!("../../configs/validation/floor.json"),
        "kepler" => include_str!("../../configs/validation/kepler.json"),
        "cold_collapse" => include_str!("../../configs/validation/cold_collapse.json"),
        "energy_audit" => include_str!("../../configs/validation/energy_audit.json"),
        "cohesion" => include_str!("../../configs/validation/cohesion.json"),
        other => panic!("no compiled-in validation config {other}"),
    };
    parse_scene(text, &format!("configs/validation/{name}.json"))
        .expect("shipped validation configs parse")
}

pub(crate) fn resolve(cfg: &SceneConfig) -> Result<Scene> {
    Ok(scene::resolve(
        cfg,
        std::path::Path::new("configs/validation"),
        "validation",
    )?)
}

pub(crate) fn engine_for(choice: EngineChoice, scene: Scene) -> Result<Box<dyn Engine>> {
    let e = Ensemble::new(vec![scene])?;
    Ok(engine::create_quiet(choice, e)?)
}

pub(crate) fn entry(
    species: &str,
    pos: [f64; 3],
    vel: [f64; 3],
    spin: [f64; 3],
    fixed: bool,
) -> ListEntry {
    ListEntry {
        species: species.into(),
        pos,
        vel,
        spin,
        fixed,
    }
}

/// The validation table as Markdown.
pub fn markdown_table(checks: &[Check]) -> String {
    let mut s = String::from("| case | quantity | expected | measured | tolerance | result |\n|---|---|---|---|---|---|\n");
    for c in checks {
        s += &format!(
            "| {} | {} | {:.6e} | {:.6e} | {:.1e} | {} |\n",
            c.case,
            c.quantity,
            c.expected,
            c.measured,
            c.tolerance,
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    s
}
