//! The `rubblepile` command line. Errors reach the user as one or two plain sentences on stderr
//! and a non-zero exit status.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use rubblepile::engine::EngineChoice;
use rubblepile::{driver, params, scene, validation};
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
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Overwrite an existing run directory.
    #[arg(long)]
    force: bool,
    /// No progress bar (on a terminal) or progress lines (otherwise).
    #[arg(long)]
    quiet: bool,
}

impl RunArgs {
    fn run(self, scenes: Vec<scene::Scene>, configs: Vec<serde_json::Value>) -> Result<()> {
        let request = driver::RunRequest {
            scenes,
            configs,
            engine: self.engine,
            out: self.out.clone(),
            resume: self.resume,
            force: self.force,
            progress: !self.quiet,
            stop: Some(stop_on_interrupt()?),
        };
        finish(driver::run(request)?, &self.out)
    }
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
    /// Tables and figures of the paper for a run directory (finished or running).
    Report { dir: PathBuf },
    /// Run many scenes (and replicas) as one ensemble; see README "Campaigns".
    Campaign {
        /// The campaign JSON: { "name", "scenes": [files], "replicas" }.
        campaign: PathBuf,
        #[command(flatten)]
        how: RunArgs,
    },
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
        /// Smaller sizes and fewer repeats (about 3 minutes on 2 cores with lavapipe).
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
            how.run(vec![sc], vec![scene_config_value(&path)?])
        }
        Cmd::Campaign { campaign, how } => {
            let (scenes, configs) = campaign_scenes(&campaign)?;
            eprintln!("campaign: {} scenes in one ensemble", scenes.len());
            for sc in &scenes {
                if let Some(note) = params::shake_note(sc) {
                    eprintln!("  {}: {note}", sc.name);
                }
            }
            how.run(scenes, configs)
        }
        Cmd::Report { dir } => {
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
            quick,
            json,
            per_core: Some(word),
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

/// The scenes of a campaign, replicas included (names get -rK, shake seeds move by K * 1_000_003).
fn campaign_scenes(path: &std::path::Path) -> Result<(Vec<scene::Scene>, Vec<serde_json::Value>)> {
    let c = rubblepile::config::load_campaign_file(path)?;
    let dir = path
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default();
    let mut scenes = Vec::new();
    let mut configs = Vec::new();
    for file in &c.scenes {
        let p = dir.join(file);
        let base = scene::load(&p)?;
        for w in &base.warnings {
            eprintln!("warning: {}: {w}", p.display());
        }
        for r in 0..c.replicas {
            let mut s = base.clone();
            if c.replicas > 1 {
                s.name = format!("{}-r{r}", base.name);
                for step in &mut s.protocol {
                    if let rubblepile::config::ProtocolStep::Shake(sh) = step {
                        sh.seed = sh.seed.wrapping_add(r as u64 * 1_000_003);
                    }
                }
            }
            let mut v = scene_config_value(&p)?;
            v["replica"] = r.into();
            scenes.push(s);
            configs.push(v);
        }
    }
    Ok((scenes, configs))
}

/// The scene file as parsed JSON, for the manifest (and the resume check).
fn scene_config_value(path: &std::path::Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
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
