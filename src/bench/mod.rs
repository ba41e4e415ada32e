//! `rubblepile bench`: throughput per engine and adapter, and speed against error for each
//! accuracy lever, measured in one run so ratios compare like with like.

mod cycles;
pub mod large_pile;
mod levers;
mod markdown;
pub mod per_core;
pub mod size_range;
mod spin_up;
mod throughput;
pub mod tree;

pub use markdown::{
    cycles_markdown, large_pile_markdown, markdown, per_core_markdown, size_range_markdown,
    tree_markdown,
};

use crate::config::parse_scene;
use crate::engine::gpu::{AdapterPolicy, Design, GpuEngine, Precision};
use crate::engine::{Engine, Ensemble};

use crate::scene::{self, Scene};
use anyhow::Result;
use std::time::Instant;

/// P16 steps per run (516 shakes x 200,000 steps) and runs in the campaign.
pub const P16_STEPS: f64 = 516.0 * 200_000.0;
pub const P16_RUNS: usize = 12;

#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub engine: String,
    pub case: String,
    pub particles: usize,
    pub scenes: usize,
    /// Median seconds per step over the repeats.
    pub seconds_per_step: f64,
    pub steps_per_second: f64,
    pub particle_steps_per_second: f64,
    /// Gravity pair interactions per second (N_scene (N_scene - 1) per scene per step).
    pub pair_interactions_per_second: f64,
    pub dispatches_per_step: Option<f64>,
    /// Verlet-list rebuilds per scene-step while timed (None: the engine does not count them).
    pub list_rebuilds_per_scene_step: Option<f64>,
    /// Host time to encode one step's dispatches (GPU only).
    pub host_record_seconds_per_step: Option<f64>,
    /// GPU seconds per step of each kernel, from timestamp queries (each kernel in its own pass).
    pub kernel_seconds_per_step: Option<Vec<(String, f64)>>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct LeverRow {
    pub lever: String,
    pub engine: String,
    pub steps_per_second: f64,
    /// Largest position difference from the f64 CPU reference at the end (m).
    pub max_position_error: f64,
    /// |E_total(end) - E_total(0)| / |E_grav(0)|.
    pub energy_audit_error: f64,
    /// Sum over the 10 radial shells of |small count - reference small count|.
    pub shell_count_change: u64,
    /// Steps per Verlet-list rebuild during the scenario (None: no lists, or not counted).
    pub steps_per_list_rebuild: Option<f64>,
    /// With a gravity tolerance: full evaluations per step, and the largest realised error of
    /// the held gravity against a fresh exact sum, sampled every 10 steps, over the tolerance.
    pub gravity_evaluations_per_step: Option<f64>,
    pub gravity_error_over_tolerance: Option<f64>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    pub machine: String,
    pub adapters: Vec<String>,
    pub throughput: Vec<Row>,
    pub speed_vs_error: Vec<LeverRow>,
    /// Projected wall time for the 12 P16 runs as one 12-scene ensemble, per engine (hours).
    pub p16_projection_hours: Vec<(String, f64)>,
    /// P16 cycles with a gravity tolerance at a low and a high amplitude, and the projection for
    /// the twelve runs they give per engine: (engine, hours with the tolerance, hours exact).
    pub p16_cycles: Vec<cycles::CycleRow>,
    pub p16_cycle_projection_hours: Vec<(String, f64, f64)>,
    /// The CPU engine on one thread and on all, wall and CPU time per step.
    pub cpu_per_core: Vec<per_core::PerCoreRow>,
    /// Tree gravity: force error and cost against the direct sum (CPU engine; GPU at theta 0.5).
    pub tree: Vec<tree::TreeRow>,
    /// The uniform grid's contact search across a range of radii (CPU engine).
    pub size_range: Vec<size_range::SizeRangeRow>,
    /// The shipped 10^5-particle pile: a step amortised over a settle beside the direct sum's
    /// (full bench only).
    pub large_pile: Option<large_pile::LargePileRow>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median seconds per step over `repeats` runs of `steps` steps of any engine (`advance`
/// returns when the steps are done, GPU included), with no state read in the timing (a large
/// scene's state copy would be timed with it).
fn median_seconds_per_step(eng: &mut dyn Engine, steps: u64, repeats: usize) -> Result<f64> {
    let mut t = Vec::new();
    for _ in 0..repeats {
        let t0 = Instant::now();
        eng.advance(steps)?;
        t.push(t0.elapsed().as_secs_f64() / steps as f64);
    }
    Ok(median(t))
}

/// The scene a JSON config describes, with paths relative to the working directory.
pub(crate) fn scene_from(json: &str) -> Result<Scene> {
    let cfg = parse_scene(json, "bench")?;
    Ok(scene::resolve(&cfg, std::path::Path::new("."), "bench")?)
}

/// Chunks per body the bench measures split gravity with (16 threads a body: 12 P16 scenes
/// then give 192,000 gravity threads).
const GRAVITY_SPLIT: u32 = 16;

/// A gravity-only random cloud of n particles (P16 species and density).
fn gravity_cloud(n: usize) -> Result<Scene> {
    let side = 4000.0 * (n as f64 / 1000.0).cbrt();
    scene_from(&format!(
        r#"{{ "name": "cloud{n}", "dt": 0.08523, "contact": {{ "enabled": false }},
          "species": [ {{ "name": "small", "count": {h}, "radius": 40.0, "density": 3000.0 }},
                       {{ "name": "large", "count": {h}, "radius": 80.0, "density": 3000.0 }} ],
          "particles": {{ "generator": "random_cube", "side": {side}, "seed": 5 }} }}"#,
        h = n / 2
    ))
}

/// The bench's stand-in for the P16 aggregate until the formed one ships: 1000 P16 spheres
/// (500 + 500, 40/80 m) settled into a frictionless pile (configs/bench/pile1000.json, a G x 100
/// collapse; its final snapshot is pile1000.csv), with the friction the caller asks for.
pub fn p16_pile(mu_s: f64, mu_r: f64) -> Result<Scene> {
    let mut v: serde_json::Value =
        serde_json::from_str(include_str!("../../configs/bench/pile1000.json"))?;
    v["contact"]["mu_s"] = mu_s.into();
    v["contact"]["mu_r"] = mu_r.into();
    scene_with_particles(&v, include_str!("../../configs/bench/pile1000.csv"))
}

/// A bench scene resolved from its JSON (with whatever particles that names), then given the
/// particles of a snapshot CSV the binary carries: the bench reads no files.
fn scene_with_particles(v: &serde_json::Value, csv: &str) -> Result<Scene> {
    let mut s = scene_from(&v.to_string())?;
    s.particles = crate::io::snapshot::parse_particles(csv, &s.species)?;
    Ok(s)
}

/// The gravity interval the bench measures as a lever (the largest P16's dt allows is 7).
const IMPULSE_INTERVAL: u64 = 4;
/// The gravity tolerance the bench measures: a theta = 0.5 tree code's typical force error.
const GRAVITY_TOLERANCE: f64 = 1e-3;

/// One pile throughput case: copies, gravity interval and split, and whether Verlet lists are kept.
#[derive(Clone, Copy)]
struct PileCase {
    copies: usize,
    interval: u64,
    split: u32,
    lists: bool,
}

impl PileCase {
    fn name(&self) -> String {
        let mut case = format!("P16 pile x {}", self.copies);
        if self.interval > 1 {
            case += &format!(", gravity every {} steps", self.interval);
        }
        if self.split > 1 {
            case += &format!(", split {}", self.split);
        }
        if !self.lists {
            case += ", grid every step";
        }
        case
    }
}

/// Which engines to measure: the CPU reference, and the GPU in both precisions (and designs)
/// if an adapter exists.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Which {
    Cpu,
    Gpu(Precision, Design),
}

const GPU: Which = Which::Gpu(Precision::F64, Design::Dispatches);
const GPU_F32: Which = Which::Gpu(Precision::F32, Design::Dispatches);
const GPU_SCENE_LOOP: Which = Which::Gpu(Precision::F64, Design::SceneLoop);

fn build(w: Which, e: Ensemble) -> Result<Box<dyn Engine>> {
    Ok(match w {
        // What a run gets: an ensemble of several piles is stepped pile by pile.
        Which::Cpu => crate::engine::create_quiet(crate::engine::EngineChoice::Cpu, e)?,
        Which::Gpu(p, d) => Box::new(GpuEngine::with_design(e, AdapterPolicy::Any, p, d)?),
    })
}

fn name(w: Which) -> &'static str {
    match w {
        Which::Cpu => "cpu",
        Which::Gpu(Precision::F64, Design::Dispatches) => "gpu",
        Which::Gpu(Precision::F32, Design::Dispatches) => "gpu-f32",
        Which::Gpu(Precision::F64, Design::SceneLoop) => "gpu scene-loop",
        Which::Gpu(Precision::F32, Design::SceneLoop) => "gpu-f32 scene-loop",
    }
}

/// How long each throughput row is timed.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Timed repeats of a row's steps, after one warm-up chunk (the row takes their median).
    repeats: usize,
    /// With `--quick`: no further repeat once a row's repeats took this many seconds, so that a
    /// slow adapter (a software GPU) times each row once instead of filling minutes.
    budget_seconds: Option<f64>,
    /// Steps the GPU rows' per-kernel timestamps are taken over (at most the row's steps).
    profile_steps: u64,
}

impl Timing {
    pub fn new(quick: bool) -> Self {
        if quick {
            Timing {
                repeats: 3,
                budget_seconds: Some(QUICK_ROW_SECONDS),
                profile_steps: 8,
            }
        } else {
            Timing {
                repeats: 5,
                budget_seconds: None,
                profile_steps: 32,
            }
        }
    }

    /// Steps run before the timed repeats (the engine's buffers and pipelines are made before):
    /// one with a budget.
    fn warm_up_steps(&self, steps: u64) -> u64 {
        match self.budget_seconds {
            Some(_) => steps.min(1),
            None => steps.min(4),
        }
    }

    /// Steps to profile a row whose steps take `seconds_per_step`: `profile_steps` at most, and
    /// with a budget no more than a second's worth (at least one).
    fn profile_steps(&self, steps: u64, seconds_per_step: f64) -> u64 {
        let most = steps.min(self.profile_steps);
        match self.budget_seconds {
            Some(_) => most.min((1.0 / seconds_per_step) as u64).max(1),
            None => most,
        }
    }
}

/// A quick row's time budget: three repeats of the CPU rows fit, a software GPU's rows get one.
const QUICK_ROW_SECONDS: f64 = 2.0;

/// Time `steps` steps up to `timing.repeats` times (after one warm-up chunk); the median seconds
/// per step and the repeats made.
fn time_steps(eng: &mut dyn Engine, steps: u64, timing: Timing) -> Result<(f64, usize)> {
    eng.advance(timing.warm_up_steps(steps))?;
    eng.state()?; // waits for the GPU
    let (mut t, mut spent) = (Vec::new(), 0.0);
    for _ in 0..timing.repeats {
        let t0 = Instant::now();
        eng.advance(steps)?;
        eng.state()?;
        let dt = t0.elapsed().as_secs_f64();
        t.push(dt / steps as f64);
        spent += dt;
        if timing.budget_seconds.is_some_and(|b| spent >= b) {
            break;
        }
    }
    let done = t.len();
    Ok((median(t), done))
}

/// The timed part of a row; `measure` adds the GPU's dispatch counts and kernel times.
fn row(
    w: Which,
    eng: &mut dyn Engine,
    case: &str,
    scenes: usize,
    steps: u64,
    timing: Timing,
) -> Result<Row> {
    let e = eng.ensemble();
    let n = e.len();
    // Pairs actually evaluated: gravity every gravity_interval steps evaluates 1/interval of them.
    let pairs: f64 = (0..e.scenes.len())
        .filter(|&k| e.scenes[k].gravity.is_some())
        .map(|k| e.scene_range(k).len() as f64)
        .map(|m| m * (m - 1.0))
        .sum::<f64>()
        / e.gravity_interval as f64;
    let rebuilds0 = eng.list_rebuilds();
    let (s, repeats) = time_steps(eng, steps, timing)?;
    let timed_steps = (timing.warm_up_steps(steps) + steps * repeats as u64) as f64;
    let list_rebuilds_per_scene_step = eng
        .list_rebuilds()
        .zip(rebuilds0)
        .map(|(b, a)| (b - a) as f64 / (timed_steps * scenes as f64));
    Ok(Row {
        engine: name(w).into(),
        case: case.into(),
        particles: n,
        scenes,
        seconds_per_step: s,
        steps_per_second: 1.0 / s,
        particle_steps_per_second: n as f64 / s,
        pair_interactions_per_second: pairs / s,
        dispatches_per_step: None,
        list_rebuilds_per_scene_step,
        host_record_seconds_per_step: None,
        kernel_seconds_per_step: None,
    })
}

fn measure(w: Which, e: Ensemble, case: &str, steps: u64, timing: Timing) -> Result<Row> {
    let scenes = e.scenes.len();
    match w {
        Which::Cpu => row(w, build(w, e)?.as_mut(), case, scenes, steps, timing),
        Which::Gpu(p, d) => {
            // Timed first; profiling then advances the same engine further.
            let mut g = GpuEngine::with_design(e, AdapterPolicy::Any, p, d)?;
            let mut r = row(w, &mut g, case, scenes, steps, timing)?;
            r.dispatches_per_step = Some(g.dispatches_per_step());
            r.host_record_seconds_per_step = Some(g.host_record_seconds_per_step(200));
            r.kernel_seconds_per_step = g
                .profile_kernels(timing.profile_steps(steps, r.seconds_per_step) as u32)?
                .map(|v| v.into_iter().map(|(n, t)| (n.to_string(), t)).collect());
            Ok(r)
        }
    }
}

/// Radial shell counts of small particles (the paper's analysis, analysis::radial's shells), for
/// one scene's positions.
pub fn small_per_shell(scene: &Scene, pos: &[glam::DVec3]) -> Vec<u64> {
    use crate::analysis::radial;
    let masses: Vec<f64> = (0..pos.len()).map(|i| scene.mass(i)).collect();
    let small = scene
        .species
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.radius.total_cmp(&b.1.radius))
        .map(|(k, _)| k as u32)
        .unwrap_or(0);
    let shells = radial::shell_of(&radial::distances(&masses, pos));
    radial::count_per_shell(&shells, &scene.particles.species, small).to_vec()
}

/// The engines the bench measures: the CPU's, and the GPU's where an adapter is found.
fn engines() -> Vec<Which> {
    let mut engines = vec![Which::Cpu];
    if crate::engine::gpu::context::choose_adapter(AdapterPolicy::Any).is_ok() {
        engines.push(GPU_F32);
        engines.push(GPU);
    }
    engines
}

/// The P16 cycles alone (`bench --cycles`): the rows and their markdown with the projection.
pub fn cycles_report(
    quick: bool,
    tolerance: Option<f64>,
    log: impl FnMut(&str),
) -> Result<(Vec<cycles::CycleRow>, String)> {
    let tolerance = tolerance.unwrap_or(GRAVITY_TOLERANCE);
    if !(tolerance > 0.0 && tolerance < 1.0) {
        anyhow::bail!("--tolerance {tolerance}: a gravity tolerance is a fraction of the rms acceleration, above 0 and below 1 (e.g. 1e-3)");
    }
    let rows = cycles::measure(quick, tolerance, &engines(), log)?;
    let text = cycles_markdown(&rows, &cycles::projection(&rows));
    Ok((rows, text))
}

/// The tree table alone (`bench --tree`): the rows and their markdown.
pub fn tree_report(quick: bool, mut log: impl FnMut(&str)) -> Result<(Vec<tree::TreeRow>, String)> {
    let rows = tree::measure(quick, &engines(), &mut log)?;
    let text = tree_markdown(&rows);
    Ok((rows, text))
}

pub fn run(quick: bool, mut log: impl FnMut(&str)) -> Result<Report> {
    let adapters: Vec<String> = crate::engine::gpu::context::adapters()
        .iter()
        .map(|a| crate::engine::gpu::context::describe(&a.get_info()))
        .collect();
    let engines = engines();
    let timing = Timing::new(quick);
    let mut rows = throughput::gravity_rows(&engines, quick, timing, &mut log)?;
    rows.extend(throughput::design_rows(&engines, quick, timing, &mut log)?);
    rows.extend(throughput::pile_rows(&engines, quick, timing, &mut log)?);
    rows.extend(spin_up::spin_rows(&engines, quick, timing, &mut log)?);

    let p16_projection_hours: Vec<(String, f64)> = rows
        .iter()
        .filter(|r| r.case.starts_with("P16 pile x 12"))
        .map(|r| {
            let lever = r.case.trim_start_matches("P16 pile x 12");
            (
                format!("{}{lever}", r.engine),
                r.seconds_per_step * P16_STEPS / 3600.0,
            )
        })
        .collect();

    let levers = levers::measure(quick, &engines, &mut log)?;

    let cpu_per_core = per_core::measure(quick, None, &mut log)?;
    let p16_cycles = cycles::measure(quick, GRAVITY_TOLERANCE, &engines, &mut log)?;
    let p16_cycle_projection_hours = cycles::projection(&p16_cycles);
    let tree = tree::measure(quick, &engines, &mut log)?;
    let size_range = size_range::measure(quick, engines.contains(&GPU), &mut log)?;
    let large_pile = if quick {
        None
    } else {
        Some(large_pile::measure(
            std::path::Path::new(large_pile::SCENE),
            &mut log,
        )?)
    };
    Ok(Report {
        machine: machine(),
        adapters,
        throughput: rows,
        speed_vs_error: levers,
        p16_projection_hours,
        p16_cycles,
        p16_cycle_projection_hours,
        cpu_per_core,
        tree,
        size_range,
        large_pile,
    })
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{cpu}, {cores} cores")
}
