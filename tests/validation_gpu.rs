//! physics.md sec. 10 on the GPU engine (f64 forces), with the CPU's tolerances.
mod common;

use rubblepile::engine::EngineChoice;
use rubblepile::validation::run_case;

macro_rules! case {
    ($name:ident) => {
        #[test]
        fn $name() {
            if !common::gpu_available() {
                return;
            }
            let checks = run_case(stringify!($name), EngineChoice::Gpu).expect("case runs");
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
    let here = include_str!("validation_gpu.rs");
    for (n, _) in rubblepile::validation::all_cases() {
        assert!(
            here.contains(&format!("case!({n});")),
            "validation case {n} has no GPU test"
        );
    }
}
