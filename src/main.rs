//! The `rubblepile` command line. Errors reach the user as one or two plain sentences on stderr
//! and a non-zero exit status.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use rubblepile::engine::EngineChoice;
use rubblepile::{campaign, driver, params, scene, validation};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "rubblepile",
    version,
    about = "Soft-sphere DEM for self-gravitating rubble piles (GPU via wgpu, f64 CPU reference)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// Where and how `run` and `campaign` run.
#[derive(clap::Args)]
struct RunArgs {
    /// The run directory to write (refused if it exists, unless --resume or --force).
    #[arg(long)]
    out: PathBuf,
    /// Which engine steps the scenes.
    #[arg(long, value_enum, default_value = "auto")]
    engine: EngineChoice,
    /// Continue a killed run from its newest good checkpoint.
    #[arg(long, conflicts_with_all = ["force", "resume_or_start"])]
    resume: bool,
    /// Overwrite an existing run directory.
    #[arg(long, conflicts_with = "resume_or_start")]
    force: bool,
    /// For batch scripts that may run again (a requeued job): do nothing if the run directory is
    /// complete, resume it if it has a checkpoint, otherwise start it.
    #[arg(long)]
    resume_or_start: bool,
    /// No progress bar (on a terminal) or progress lines (otherwise).
    #[arg(long)]
    quiet: bool,
}

impl RunArgs {
    fn start(&self) -> driver::Start {
        match (self.resume, self.force, self.resume_or_start) {
            (true, _, _) => driver::Start::Resume,
            (_, true, _) => driver::Start::Force,
            (_, _, true) => driver::Start::ResumeOrStart,
            _ => driver::Start::New,
        }
    }

    /// Run `scenes` as one ensemble into `out` (the --out folder, or a task's folder in it).
    fn run(
        &self,
        scenes: Vec<scene::Scene>,
        configs: Vec<serde_json::Value>,
        out: &std::path::Path,
        task: Option<serde_json::Value>,
    ) -> Result<()> {
        if campaign::tasks::is_split(out) {
            bail!(
                "{} holds a campaign split into tasks ({}); give its tasks with --tasks and --task, or choose another --out",
                out.display(),
                campaign::tasks::PLAN_FILE
            );
        }
        let request = driver::RunRequest {
            scenes,
            configs,
            engine: self.engine,
            out: out.to_path_buf(),
            start: self.start(),
            progress: !self.quiet,
            task,
            stop: Some(stop_on_interrupt()?),
        };
        finish(driver::run(request)?, out)
    }
}

/// How `campaign` splits the work into tasks, and the batch scripts that run them.
#[derive(clap::Args)]
struct TaskArgs {
    /// Split the campaign into this many tasks (see README "On a cluster"); default inside a
    /// SLURM array job: SLURM_ARRAY_TASK_COUNT; with --slurm: one task per scene file.
    #[arg(long)]
    tasks: Option<usize>,
    /// Run only this task (0 to tasks-1) into OUT/task-K; default inside a SLURM array job:
    /// SLURM_ARRAY_TASK_ID less SLURM_ARRAY_TASK_MIN.
    #[arg(long, conflicts_with = "slurm")]
    task: Option<usize>,
    /// Write OUT/campaign.sbatch (the array job) and OUT/report.sbatch (the merge) instead of
    /// running, and print the sbatch lines that submit them.
    #[arg(long)]
    slurm: bool,
    /// With --slurm: submit both jobs (the merge waits for the array with afterok).
    #[arg(long, requires = "slurm")]
    submit: bool,
    /// With --slurm: GPUs each task asks for (#SBATCH --gpus-per-task).
    #[arg(long, requires = "slurm")]
    gpus_per_task: Option<u32>,
    /// With --slurm: CPU cores each task asks for (#SBATCH --cpus-per-task).
    #[arg(long, requires = "slurm")]
    cpus_per_task: Option<u32>,
    /// With --slurm: wall-clock limit of each task, in SLURM's format (e.g. 2-00:00:00).
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// With --slurm: the partition to submit to.
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// With --slurm: the account to charge.
    #[arg(long, requires = "slurm")]
    account: Option<String>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scene's protocol and write a run directory.
    Run {
        /// The scene JSON (see README "Scene JSON").
        scene: PathBuf,
        #[command(flatten)]
        how: RunArgs,
    },
    /// Tables and figures of the paper for a run directory (finished or running); for a
    /// campaign split into tasks, first merges the tasks into that directory.
    Report { dir: PathBuf },
    /// Run many scenes (and replicas) as one ensemble; see README "Campaigns".
    Campaign {
        /// The campaign JSON: { "name", "scenes": [files], "replicas" }.
        campaign: PathBuf,
        #[command(flatten)]
        how: RunArgs,
        #[command(flatten)]
        split: TaskArgs,
    },
    /// Where a run or a campaign split into tasks stands: one line per task and a summary.
    Status { dir: PathBuf },
    /// Derived constants of a scene: masses, damping, contact durations, steps per contact.
    Params { scene: PathBuf },
    /// Run the physics validation cases (docs/MODEL.md sec. 10) and print a table.
    Validate {
        #[arg(long, value_enum, default_value = "cpu")]
        engine: EngineChoice,
        /// Also write the checks as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Run only these cases (default all).
        #[arg(long = "case")]
        cases: Vec<String>,
    },
    /// Throughput per engine and adapter, and speed against error for each accuracy lever.
    Bench {
        /// Smaller sizes, fewer repeats and shorter GPU rows (under 3 minutes on the 2-core
        /// development VM with lavapipe: 162 s on its AMD EPYC host, about 180 s when it runs slowly).
        #[arg(long)]
        quick: bool,
        /// Also write the report as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Only the CPU engine per core on the P16 aggregate (contact floor, direct sum, full
        /// step; one thread and all), the cases benches/side_by_side.sh holds against LAMMPS and
        /// REBOUND. Cases whose name contains the word given, if one is.
        #[arg(long, value_name = "WORD", num_args = 0..=1, default_missing_value = "")]
        per_core: Option<String>,
        /// Only the P16 shake-and-settle cycles with a gravity tolerance, on each engine beside
        /// the exact sum, and the twelve runs projected from them: one after another, and (CPU
        /// engine, timed on one thread) as one campaign with a run per thread.
        #[arg(long, conflicts_with = "per_core")]
        cycles: bool,
        /// The gravity tolerance the cycles run at (`--cycles` only; 1e-3 when absent): the
        /// projection for a tolerance a campaign would adopt.
        #[arg(long, requires = "cycles", value_name = "TOL")]
        tolerance: Option<f64>,
        /// Only the tree gravity table: the tree's force error against the direct sum at several
        /// N and opening angles, and its cost beside the direct sum on each engine.
        #[arg(long, conflicts_with_all = ["per_core", "cycles"])]
        tree: bool,
        /// Only the shipped 10^5-particle pile (configs/large/shake_bidisperse.json): a step of
        /// its settle with tree gravity and the tolerance, beside one with the exact direct sum
        /// (CPU engine; about a quarter of an hour on 2 cores).
        #[arg(long, conflicts_with_all = ["per_core", "cycles", "tree", "quick"])]
        large: bool,
        /// The pile `--large` settles instead: a scene file with tree gravity and a
        /// gravity.tolerance, e.g. configs/large/settle_relaxed.json (the relaxed pile, a few
        /// minutes on 2 cores).
        #[arg(long, requires = "large", value_name = "SCENE")]
        large_scene: Option<PathBuf>,
    },
    /// Adapters found, the one chosen and why.
    Info,
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("error: {e:#}");
        // 130: the shell's code for a run ended by Ctrl-C, so scripts can tell it from a failure.
        let interrupted = e.is::<driver::Interrupted>();
        std::process::exit(if interrupted { 130 } else { 2 });
    }
}

/// A flag that the first Ctrl-C or SIGTERM sets (the run then ends with a checkpoint at the next
/// step boundary); a second one quits at once.
fn stop_on_interrupt() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("second interrupt: quitting without a checkpoint");
            std::process::exit(130);
        }
        eprintln!(
            "interrupt: stopping after the current advance (about a second) with a checkpoint; \
             interrupt again to quit at once"
        );
    })
    .context("cannot install the Ctrl-C handler")?;
    Ok(stop)
}

fn real_main() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::Run { scene: path, how } => {
            let sc = scene::load(&path)?;
            for w in &sc.warnings {
                eprintln!("warning: {w}");
            }
            if let Some(note) = params::shake_note(&sc) {
                eprintln!("{}: {note}", sc.name);
            }
            let config = campaign::scene_config_value(&path)?;
            how.run(vec![sc], vec![config], &how.out, None)
        }
        Cmd::Campaign {
            campaign,
            how,
            split,
        } => run_campaign(&campaign, how, split),
        Cmd::Status { dir } => {
            print!("{}", campaign::status::report(&dir)?);
            Ok(())
        }
        Cmd::Report { dir } => {
            if campaign::tasks::is_split(&dir) {
                let merged = campaign::merge::merge(&dir)?;
                eprintln!("{merged}");
            }
            let out = rubblepile::report::report(&dir)?;
            print!("{}", rubblepile::report::shell_table_markdown(&out.shells));
            println!(
                "wrote {} files to {}",
                out.files.len(),
                dir.join("report").display()
            );
            Ok(())
        }
        Cmd::Params { scene: path } => {
            let sc = scene::load(&path)?;
            print!("{}", params::report(&sc));
            Ok(())
        }
        Cmd::Validate {
            engine,
            json,
            cases,
        } => validate(engine, json, cases),
        Cmd::Bench {
            json,
            large: true,
            large_scene,
            ..
        } => {
            let path = large_scene.unwrap_or_else(|| rubblepile::bench::large_pile::SCENE.into());
            let row = rubblepile::bench::large_pile::measure(&path, &mut |line: &str| {
                eprintln!("{line}")
            })?;
            print!("{}", rubblepile::bench::large_pile_markdown(&row));
            write_json(json, &row)
        }
        Cmd::Bench {
            quick,
            json,
            tree: true,
            ..
        } => {
            let (rows, text) = rubblepile::bench::tree_report(quick, |line| eprintln!("{line}"))?;
            print!("{text}");
            write_json(json, &rows)
        }
        Cmd::Bench {
            quick,
            json,
            per_core: None,
            cycles: true,
            tolerance,
            ..
        } => {
            let (rows, text) =
                rubblepile::bench::cycles_report(quick, tolerance, |line| eprintln!("{line}"))?;
            print!("{text}");
            write_json(json, &rows)
        }
        Cmd::Bench {
            quick,
            json,
            per_core: Some(word),
            ..
        } => {
            let only = (!word.is_empty()).then_some(word.as_str());
            let rows =
                rubblepile::bench::per_core::measure(quick, only, |line| eprintln!("{line}"))?;
            if rows.is_empty() {
                anyhow::bail!(
                    "--per-core {word}: no case's name contains it; try floor, direct or full"
                );
            }
            print!("{}", rubblepile::bench::per_core_markdown(&rows));
            write_json(json, &rows)
        }
        Cmd::Bench {
            quick,
            json,
            per_core: None,
            cycles: false,
            tree: false,
            large: false,
            large_scene: _,
            tolerance: _,
        } => {
            // Each line with the seconds since the start: where a long bench spends its time.
            let t0 = std::time::Instant::now();
            let report = rubblepile::bench::run(quick, |line| {
                eprintln!("[{:>6.1} s] {line}", t0.elapsed().as_secs_f64())
            })?;
            print!("{}", rubblepile::bench::markdown(&report));
            write_json(json, &report)
        }
        Cmd::Info => {
            print!("{}", rubblepile::engine::gpu::context::info_report());
            Ok(())
        }
    }
}

fn finish(outcome: driver::RunOutcome, out: &std::path::Path) -> Result<()> {
    if outcome.already_complete {
        println!(
            "{} is complete ({} steps on {}); nothing to do",
            out.display(),
            outcome.steps,
            outcome.engine
        );
        return Ok(());
    }
    println!(
        "done: {} steps on {} in {:.1} s ({:.0} steps/s); results in {}",
        outcome.steps,
        outcome.engine,
        outcome.wall_seconds,
        outcome.steps as f64 / outcome.wall_seconds.max(1e-9),
        out.display()
    );
    for x in &outcome.final_diagnostics {
        println!(
            "  scene {}: kinetic {:.4e} J, contacts {}, max overlap {:.2}%",
            x.scene,
            x.kinetic(),
            x.contacts,
            100.0 * x.max_overlap_fraction
        );
    }
    Ok(())
}

fn run_campaign(path: &std::path::Path, how: RunArgs, split: TaskArgs) -> Result<()> {
    let c = campaign::load(path)?;
    for w in &c.warnings {
        eprintln!("warning: {w}");
    }
    if split.slurm {
        let tasks = split.tasks.unwrap_or(c.files);
        let jobs = campaign::slurm::Jobs {
            binary: std::env::current_exe().context("cannot find the rubblepile executable")?,
            out: std::path::absolute(&how.out)
                .with_context(|| format!("cannot resolve {}", how.out.display()))?,
            tasks,
            engine: how.engine,
            gpus_per_task: split.gpus_per_task,
            cpus_per_task: split.cpus_per_task,
            time: split.time,
            partition: split.partition,
            account: split.account,
        };
        return campaign::slurm::write(&c, &jobs, split.submit);
    }
    driver::check_together(c.members.iter().map(|m| m.scene.clone()).collect())?;
    let env = |name: &str| std::env::var(name).ok();
    let choice = campaign::tasks::choose(split.task, split.tasks, c.members.len(), env)?;
    let Some(choice) = choice else {
        eprintln!("campaign: {} scenes in one ensemble", c.members.len());
        print_shake_notes(c.members.iter().map(|m| &m.scene));
        let (scenes, configs) = c.members.into_iter().map(|m| (m.scene, m.config)).unzip();
        return how.run(scenes, configs, &how.out, None);
    };
    let plan = campaign::tasks::plan(&c, choice.tasks);
    campaign::tasks::write_or_check_plan(&how.out, &plan)?;
    let range =
        campaign::tasks::members_of_task(c.files, c.replicas as usize, choice.tasks, choice.task);
    let dir = campaign::tasks::task_dir(&how.out, choice.task);
    eprintln!(
        "campaign: task {} of {} ({} scenes) into {}",
        choice.task,
        choice.tasks,
        range.len(),
        dir.display()
    );
    let members: Vec<_> = c
        .members
        .into_iter()
        .skip(range.start)
        .take(range.len())
        .collect();
    print_shake_notes(members.iter().map(|m| &m.scene));
    let task = serde_json::json!({ "index": choice.task, "count": choice.tasks });
    let (scenes, configs) = members.into_iter().map(|m| (m.scene, m.config)).unzip();
    how.run(scenes, configs, &dir, Some(task))
        .with_context(|| format!("task {} of {}", choice.task, choice.tasks))
}

fn print_shake_notes<'a>(scenes: impl Iterator<Item = &'a scene::Scene>) {
    for sc in scenes {
        if let Some(note) = params::shake_note(sc) {
            eprintln!("  {}: {note}", sc.name);
        }
    }
}

fn validate(engine: EngineChoice, json: Option<PathBuf>, only: Vec<String>) -> Result<()> {
    let all = validation::all_cases();
    for c in &only {
        if !all.iter().any(|(n, _)| n == c) {
            let names: Vec<&str> = all.iter().map(|(n, _)| *n).collect();
            bail!("no validation case named \"{c}\"; the cases are {names:?}");
        }
    }
    let mut checks = Vec::new();
    for (name, f) in all {
        if !only.is_empty() && !only.iter().any(|c| c == name) {
            continue;
        }
        let t0 = std::time::Instant::now();
        let mut c = f(engine).with_context(|| format!("validation case {name} could not run"))?;
        eprintln!(
            "{name}: {} checks in {:.1} s",
            c.len(),
            t0.elapsed().as_secs_f64()
        );
        checks.append(&mut c);
    }
    print!("{}", validation::markdown_table(&checks));
    write_json(json, &checks)?;
    let failed = checks.iter().filter(|c| !c.pass).count();
    println!("{} passed, {failed} failed", checks.len() - failed);
    if failed > 0 {
        std::process::exit(1);
    }
    Ok(())
}

/// Write `value` as pretty JSON to `path`, if one was given (the commands' `--json FILE`).
fn write_json(path: Option<PathBuf>, value: &impl serde::Serialize) -> anyhow::Result<()> {
    if let Some(path) = path {
        std::fs::write(&path, serde_json::to_string_pretty(value)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
