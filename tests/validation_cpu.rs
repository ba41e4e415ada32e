//! physics.md sec. 10 on the f64 CPU engine: every check of every case must pass.
mod common;

use rubblepile::engine::EngineChoice;
use rubblepile::validation::run_case;

macro_rules! case {
    ($name:ident) => {
        #[test]
        fn $name() {
            let checks = run_case(stringify!($name), EngineChoice::Cpu).expect("case runs");
            common::assert_checks(&checks);
        }
    };
}

case!(head_on);
case!(oblique);
case!(wall_angular_momentum);
case!(slide_to_roll);
case!(rolling_friction);
case!(incline);
case!(objectivity);
case!(kepler);
case!(cold_collapse);
case!(energy_audit);

#[test]
fn every_case_is_tested_here() {
    let names: Vec<&str> = rubblepile::validation::all_cases()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    let here = include_str!("validation_cpu.rs");
    for n in names {
        assert!(
            here.contains(&format!("case!({n});")),
            "validation case {n} has no test"
        );
    }
}
