//! Helpers shared by the integration tests (included with `mod common;`).
#![allow(dead_code)]

use rubblepile::config::parse_scene;
use rubblepile::engine::gpu::{AdapterPolicy, GpuEngine, Precision};
use rubblepile::engine::{self, Engine, EngineChoice, EngineState, Ensemble};
use rubblepile::scene::{self, Scene};
use rubblepile::validation::Check;

/// Fail with the whole table when any check fails, so the failure says what and by how much.
pub fn assert_checks(checks: &[Check]) {
    assert!(!checks.is_empty(), "a validation case produced no checks");
    let failed: Vec<&Check> = checks.iter().filter(|c| !c.pass).collect();
    assert!(
        failed.is_empty(),
        "failed checks:\n{}",
        rubblepile::validation::markdown_table(checks)
    );
}

/// Resolve a scene from JSON text.
pub fn scene_from(json: &str) -> Result<Scene, String> {
    let cfg = parse_scene(json, "test.json").map_err(|e| e.to_string())?;
    scene::resolve(&cfg, std::path::Path::new("."), "test.json").map_err(|e| e.to_string())
}

pub fn engine(choice: EngineChoice, scenes: Vec<Scene>) -> Box<dyn Engine> {
    engine::create_quiet(choice, Ensemble::new(scenes).expect("ensemble")).expect("engine")
}

/// A 1000-particle P16-like cloud, compact and with G x 100 so contacts start within ~1000 steps.
pub fn dense_cloud(seed: u64, mu_s: f64) -> String {
    format!(
        r#"{{ "name": "cloud", "dt": 0.08523, "gravity": {{ "G": 6.674e-9 }},
  "contact": {{ "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": {mu_s}, "mu_r": 0.1 }},
  "species": [ {{ "name": "small", "count": 500, "radius": 40.0, "density": 3000.0 }},
               {{ "name": "large", "count": 500, "radius": 80.0, "density": 3000.0 }} ],
  "particles": {{ "generator": "random_cube", "side": 2000.0, "seed": {seed} }} }}"#
    )
}

pub fn ensemble(json: &str) -> Ensemble {
    Ensemble::new(vec![scene_from(json).unwrap()]).unwrap()
}

/// A GPU engine, or None (with a note) where no adapter exists and CI did not demand one.
pub fn gpu(e: Ensemble, p: Precision) -> Option<GpuEngine> {
    match GpuEngine::with_precision(e, AdapterPolicy::Any, p) {
        Ok(g) => Some(g),
        Err(err)
            if std::env::var_os("RUBBLEPILE_REQUIRE_GPU").is_none()
                && err.to_string().contains("no GPU adapter") =>
        {
            eprintln!("GPU tests skipped: {err}");
            None
        }
        Err(err) => panic!("GPU engine failed: {err}"),
    }
}

/// Is a GPU adapter present (or demanded by CI)? Prints that GPU tests are skipped otherwise.
pub fn gpu_available() -> bool {
    let present = !rubblepile::engine::gpu::context::adapters().is_empty();
    if !present && std::env::var_os("RUBBLEPILE_REQUIRE_GPU").is_none() {
        eprintln!("GPU tests skipped: no GPU adapter found");
        return false;
    }
    true
}

/// A cloud of `n` particles (half small, half large) with G x 100, contact-rich within ~500 steps.
pub fn small_cloud(n: u32, side: f64, seed: u64) -> String {
    format!(
        r#"{{ "name": "cloud{seed}", "dt": 0.08523, "gravity": {{ "G": 6.674e-9 }},
  "contact": {{ "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": 0.7, "mu_r": 0.1, "rolling_model": "spring" }},
  "species": [ {{ "name": "small", "count": {h}, "radius": 40.0, "density": 3000.0 }},
               {{ "name": "large", "count": {h}, "radius": 80.0, "density": 3000.0 }} ],
  "particles": {{ "generator": "random_cube", "side": {side}, "seed": {seed} }} }}"#,
        h = n / 2
    )
}

/// Can tests run on this engine here? (the CPU always; a GPU engine where an adapter exists)
pub fn engine_available(choice: EngineChoice) -> bool {
    choice == EngineChoice::Cpu || gpu_available()
}

/// One test per validation case on `$engine`, each failing on any failed check, plus a test that
/// the list names every case the library has.
#[macro_export]
macro_rules! validation_tests {
    ($engine:expr; $($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                if !common::engine_available($engine) {
                    return;
                }
                let checks = rubblepile::validation::run_case(stringify!($name), $engine).expect("case runs");
                common::assert_checks(&checks);
            }
        )*

        #[test]
        fn every_case_is_tested_here() {
            let listed = [$(stringify!($name)),*];
            for (n, _) in rubblepile::validation::all_cases() {
                assert!(listed.contains(&n), "validation case {n} has no test");
            }
        }
    };
}

/// Two states equal bit for bit in everything a run carries forward, or the field that differs.
pub fn assert_same_state(a: &EngineState, b: &EngineState, what: &str) {
    assert_eq!(a.step, b.step, "{what}: step");
    assert_eq!(a.pos, b.pos, "{what}: positions");
    assert_eq!(a.vel, b.vel, "{what}: velocities");
    assert_eq!(a.spin, b.spin, "{what}: spins");
    assert_eq!(a.slots, b.slots, "{what}: contact histories");
    assert_eq!(a.dissipated, b.dissipated, "{what}: dissipation");
    assert_eq!(a.overflow, b.overflow, "{what}: slot overflows");
}

/// Every file under `dir`, relative path -> bytes.
pub fn files(dir: &std::path::Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

/// A fresh empty folder for test `name` of the test file `tag`, unique to this process.
pub fn scratch(tag: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("rubblepile-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The bench's settled 1000-particle pile (configs/bench/pile1000.json, frictionless, G x 100)
/// read from its particle file, in contact from the start: the config's JSON text.
pub fn bench_pile_json() -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let json = std::fs::read_to_string(format!("{dir}/configs/bench/pile1000.json"))
        .unwrap()
        .replace(
            r#""generator": "random_cube", "side": 2000.0, "seed": 1"#,
            &format!(r#""file": "{dir}/configs/bench/pile1000.csv""#),
        );
    assert!(json.contains("pile1000.csv"), "the pile's file is named");
    json
}
