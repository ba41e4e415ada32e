//! The thin host driver: walks the protocol (settle, shake cycles), decides when to step, when to
//! shake and when to read back (samples, snapshots, checkpoints), and writes the run directory.
//! protocol.rs holds the segments and shakes, series.rs the series rows, manifest.rs the manifest.

mod manifest;
mod protocol;
pub mod series;

pub use protocol::{schedule, shake_velocities, Segment, Shake};
pub use series::SERIES_HEADER;

use crate::analysis::sorting;
use crate::config::SnapshotFormat;
use crate::engine::{self, Diagnostics, Engine, EngineChoice, Ensemble};
use crate::io::{checkpoint, run_dir::RunDir, snapshot};
use crate::progress::Progress;
use crate::scene::{GravityMethod, Particles, Scene};
use anyhow::{bail, Context, Result};
use manifest::{Found, ManifestWriter};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// How a run treats the directory it is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// A new run; an existing non-empty directory is refused.
    New,
    /// A new run; an existing run directory is emptied first.
    Force,
    /// Continue the run in the directory from its newest good checkpoint.
    Resume,
    /// For batch scripts run again after a requeue: nothing if the run is complete, resume if it
    /// has a checkpoint, start anew if it has none (it was killed before its first).
    ResumeOrStart,
}

pub struct RunRequest {
    pub scenes: Vec<Scene>,
    /// The parsed config of each scene, recorded in the manifest and compared on resume.
    pub configs: Vec<serde_json::Value>,
    pub engine: EngineChoice,
    pub out: PathBuf,
    pub start: Start,
    pub progress: bool,
    /// Recorded in the manifest as `"task"` (which task of a split campaign this run is).
    pub task: Option<serde_json::Value>,
    /// Set (by a Ctrl-C or SIGTERM handler) to end the run at the next step boundary with a
    /// checkpoint there; `--resume` then continues bit-identically.
    pub stop: Option<Arc<AtomicBool>>,
}

/// The run ended because `RunRequest::stop` was set; a checkpoint at `step` holds its state.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted at step {step} of {total}; a checkpoint was written there, continue with --resume"
)]
pub struct Interrupted {
    pub step: u64,
    pub total: u64,
}

/// The driver polls the stop flag between engine advances; it aims for advances of about this
/// long so that a stop is answered promptly while the GPU still gets long submits.
const ADVANCE_SECONDS: f64 = 1.0;
/// Bounds on the steps per advance (the first one, before a rate is known, is the lower).
const ADVANCE_STEPS: (u64, u64) = (64, 1 << 16);

pub struct RunOutcome {
    /// The run directory was complete already (`Start::ResumeOrStart`): nothing was run.
    pub already_complete: bool,
    pub engine: String,
    pub steps: u64,
    pub final_diagnostics: Vec<Diagnostics>,
    pub wall_seconds: f64,
}

/// Newest checkpoint that reads back cleanly; a corrupted newest falls back to the one before.
fn load_latest_checkpoint(dir: &RunDir) -> Result<engine::EngineState> {
    let mut why = Vec::new();
    for path in dir.list_checkpoints() {
        match checkpoint::load(&path) {
            Ok(st) => {
                if !why.is_empty() {
                    eprintln!(
                        "warning: skipped unreadable checkpoints: {}",
                        why.join("; ")
                    );
                }
                return Ok(st);
            }
            Err(e) => why.push(e.to_string()),
        }
    }
    if why.is_empty() {
        bail!(
            "{} has no checkpoint to resume from; start it again with --force",
            dir.root.display()
        );
    }
    bail!(
        "no readable checkpoint in {}: {}",
        dir.checkpoints().display(),
        why.join("; ")
    )
}

fn is_due(step: u64, every: u64) -> bool {
    every > 0 && step.is_multiple_of(every)
}

/// Whether `scenes` could run as one ensemble (same dt, gravity interval and split, protocol
/// shape and output cadence): what a campaign split into tasks checks over all its scenes, so a
/// split never runs what the single process would refuse.
pub fn check_together(scenes: Vec<Scene>) -> Result<()> {
    protocol::common_schedule(&scenes)?;
    Ensemble::new(scenes)?;
    Ok(())
}

pub fn run(req: RunRequest) -> Result<RunOutcome> {
    let segments = protocol::common_schedule(&req.scenes)?;
    let total: u64 = segments.iter().map(|s| s.steps).sum();
    let out = req.scenes[0].output.clone();
    let ensemble = Ensemble::new(req.scenes.clone())?;

    let (resume, force) = match req.start {
        Start::New => (false, false),
        Start::Force => (false, true),
        Start::Resume => (true, false),
        Start::ResumeOrStart => match manifest::look_at(&req)? {
            Found::Complete(old) => {
                return Ok(RunOutcome {
                    already_complete: true,
                    engine: old["engine"].as_str().unwrap_or("").to_string(),
                    steps: old["step"].as_u64().unwrap_or(total),
                    final_diagnostics: Vec::new(),
                    wall_seconds: 0.0,
                })
            }
            Found::Resumable => (true, false),
            Found::Fresh => (false, true),
        },
    };
    if resume {
        let old = RunDir::open(&req.out)?.read_manifest()?;
        if old["configs"] != serde_json::Value::Array(req.configs.clone()) {
            bail!("the config differs from the one {} was started with; resume with the same config, or start anew with --force", req.out.display());
        }
    }
    // The engine first: one that cannot start leaves no directory behind without a manifest.
    let mut eng = engine::create(req.engine, ensemble.clone())?;
    let label = eng.label();
    let dir = if resume {
        RunDir::reopen(&req.out)?
    } else {
        RunDir::create(&req.out, force)?
    };
    let mut series;
    let mut skip_sample_at = None;
    if resume {
        let st = load_latest_checkpoint(&dir)?.upgraded(&ensemble);
        eng.set_state(&st)?;
        series::truncate_series(&dir.series(), st.step)?;
        series = std::fs::OpenOptions::new()
            .append(true)
            .open(dir.series())?;
        skip_sample_at = Some(st.step);
        eprintln!(
            "resuming {} at step {} of {total}",
            req.out.display(),
            st.step
        );
    } else {
        series = std::fs::File::create(dir.series())?;
        let with_spin = req.scenes.iter().any(|s| series::spin_columns(s).is_some());
        let with_tree = series::has_tree_error(&req.scenes);
        writeln!(series, "{}", series::series_header(with_spin, with_tree))?;
    }
    let now = std::time::Instant::now();
    let mut manifest = ManifestWriter {
        req: &req,
        dir: &dir,
        engine: label.clone(),
        total,
        started: now,
        first_step: eng.step_count(),
        checkpoint_step: eng.step_count(),
        last_write: now,
    };
    manifest.checkpointed(eng.step_count())?;

    let mut progress = Progress::new(req.progress, total, eng.step_count());
    let t0 = std::time::Instant::now();
    let result = run_loop(
        &mut *eng,
        &ensemble,
        &segments,
        &out,
        &dir,
        &mut series,
        total,
        skip_sample_at,
        &mut progress,
        req.stop.as_deref(),
        &mut manifest,
    );
    let step = eng.step_count();
    progress.finish(step);
    match result {
        Ok(diag) => {
            let mut m = manifest.value("complete", step, step);
            m["gravity_evaluations"] = report_gravity_evaluations(&mut *eng, &dir.series())?;
            manifest.write(&m)?;
            Ok(RunOutcome {
                already_complete: false,
                engine: label,
                steps: step,
                final_diagnostics: diag,
                wall_seconds: t0.elapsed().as_secs_f64(),
            })
        }
        Err(e) if e.is::<Interrupted>() => {
            let m = manifest.value("interrupted", step, step);
            manifest.write(&m)?;
            Err(e)
        }
        Err(e) => {
            let mut m = manifest.value("failed", manifest.checkpoint_step, step);
            m["error"] = serde_json::Value::String(format!("{e:#}"));
            let _ = manifest.write(&m);
            Err(e.context(format!(
                "the run stopped at step {step}; the last checkpoint in {} is still valid",
                dir.checkpoints().display()
            )))
        }
    }
}

/// Say per scene how many full gravity evaluations the run made (and, with a tolerance, the
/// largest error measured at one, and a tree's own error at load and at the samples); the same
/// as JSON for the manifest.
fn report_gravity_evaluations(
    eng: &mut dyn Engine,
    series: &std::path::Path,
) -> Result<serde_json::Value> {
    let evaluations = eng.gravity_evaluations()?;
    let st = eng.state()?;
    let e = eng.ensemble();
    let tree_errors = series::largest_tree_errors(series, e.scenes.len())?;
    let mut out = serde_json::Map::new();
    for (k, n) in evaluations.iter().enumerate() {
        let Some(n) = *n else { continue };
        let s = &e.scenes[k];
        let every = st.step as f64 / n.max(1) as f64;
        // The budget measures held gravity against its share of the tolerance; say it of the whole.
        let worst = s.gravity_budget.zip(s.held_tolerance()).map(|(b, held)| {
            (
                b,
                st.gravity_budget[k].worst_fraction() * held / b.tolerance,
            )
        });
        match worst {
            Some((b, w)) => {
                let tree = s.tree_accuracy.map_or(String::new(), |a| {
                    let later = tree_errors[k].map_or(String::new(), |t| {
                        format!(", largest at the run's samples: {:.2}", t / b.tolerance)
                    });
                    format!(
                        " (held gravity's; the tree's own on {} particles, measured at load: {:.2}{later})",
                        a.sampled,
                        a.max_error / b.tolerance
                    )
                });
                eprintln!(
                    "gravity, scene \"{}\": {n} full evaluations in {} steps (one per {every:.1} steps) at tolerance {:e}; largest error measured at an evaluation: {w:.2} of the tolerance{tree}",
                    s.name, st.step, b.tolerance
                )
            }
            None => eprintln!(
                "gravity, scene \"{}\": {n} full evaluations in {} steps (exact sum every {} step(s))",
                s.name, st.step, s.gravity_interval
            ),
        }
        let mut v = serde_json::json!({ "evaluations": n, "steps": st.step });
        if let Some((b, w)) = worst {
            v["largest_measured_error_over_tolerance"] = serde_json::json!(w);
            if let Some(t) = tree_errors[k] {
                v["largest_tree_error_over_tolerance"] = serde_json::json!(t / b.tolerance);
            }
        }
        out.insert(s.name.clone(), v);
    }
    Ok(serde_json::Value::Object(out))
}

/// Once per scene and run: the tree's error at a sample has left the share of the tolerance
/// the load measured theta for (a pile dispersed by a shake, or collapsed, is another state).
fn warn_tree_error(scene: &Scene, d: &Diagnostics, err: f64, warned: &mut bool) {
    let (Some(b), GravityMethod::Tree(t)) = (scene.gravity_budget, scene.gravity_method) else {
        return;
    };
    let Some(share) = scene.tree_tolerance() else {
        return;
    };
    if err <= share || *warned {
        return;
    }
    *warned = true;
    eprintln!(
        "warning: scene \"{}\", step {}: the tree's force error is {err:.2e} of the rms acceleration (measured against the exact sum), above its share {share:.1e} of gravity.tolerance {:e}; theta {} was measured on the starting positions and this state differs. The run goes on; to hold the tolerance here, start a scene from this step's snapshot (the tolerance chooses theta again) or set a smaller gravity.theta",
        scene.name, d.step, b.tolerance, t.theta
    );
}

#[allow(clippy::too_many_arguments)]
fn run_loop(
    eng: &mut dyn Engine,
    e: &Ensemble,
    segments: &[Segment],
    out: &crate::config::OutputConfig,
    dir: &RunDir,
    series: &mut std::fs::File,
    total: u64,
    skip_sample_at: Option<u64>,
    progress: &mut Progress,
    stop: Option<&AtomicBool>,
    manifest: &mut ManifestWriter,
) -> Result<Vec<Diagnostics>> {
    let mut last = Vec::new();
    let mut advance_steps = ADVANCE_STEPS.0;
    let baselines: Vec<Option<sorting::Baseline>> =
        e.scenes.iter().map(sorting::Baseline::of).collect();
    let spin_columns: Vec<_> = e.scenes.iter().map(series::spin_columns).collect();
    let with_spin = spin_columns.iter().any(Option::is_some);
    let with_tree = series::has_tree_error(&e.scenes);
    let mut tree_warned = vec![false; e.scenes.len()];
    loop {
        let step = eng.step_count();
        let resumed_here = skip_sample_at == Some(step);
        let end = step >= total;
        if !resumed_here && (is_due(step, out.sample_every) || end) {
            last = eng.diagnostics()?;
            // The spin columns need velocities and spins too: the whole state.
            let st = if with_spin { Some(eng.state()?) } else { None };
            let pos = match &st {
                Some(st) => st.pos.clone(),
                None => eng.positions()?,
            };
            for d in &last {
                let scene = &e.scenes[d.scene];
                let r = e.scene_range(d.scene);
                let sort = baselines[d.scene]
                    .as_ref()
                    .map(|b| sorting::sample(scene, b, &pos[r.clone()]));
                let spin = match (&st, spin_columns[d.scene]) {
                    (Some(st), Some((axis, shed))) => {
                        let (p, v, w) =
                            (&st.pos[r.clone()], &st.vel[r.clone()], &st.spin[r.clone()]);
                        let axis = axis.unwrap_or_else(|| {
                            crate::analysis::spin::largest_inertia_axis(scene, p, v, w)
                        });
                        let s = crate::analysis::spin::sample(scene, p, v, w, axis, shed);
                        format!(",{}", crate::analysis::spin::csv_fields(Some(&s)))
                    }
                    (Some(_), None) => format!(",{}", crate::analysis::spin::csv_fields(None)),
                    _ => String::new(),
                };
                let tree = match (with_tree, d.tree_error) {
                    (false, _) => String::new(),
                    (true, None) => ",".into(),
                    (true, Some(err)) => {
                        warn_tree_error(scene, d, err, &mut tree_warned[d.scene]);
                        format!(",{err}")
                    }
                };
                // One write per row: a reader (a merge of a running task) never sees half of one.
                let row = format!(
                    "{},{}{spin}{tree}\n",
                    series::series_row(d, &scene.name),
                    sorting::csv_fields(sort.as_ref())
                );
                series.write_all(row.as_bytes())?;
            }
            series.flush()?;
        }
        if !resumed_here && (is_due(step, out.snapshot_every) || step == 0 || end) {
            write_snapshots(eng, e, dir)?;
        }
        let save_checkpoint = |eng: &mut dyn Engine, manifest: &mut ManifestWriter| -> Result<()> {
            let st = eng.state()?;
            checkpoint::save(&dir.checkpoint_path(step), &st)
                .with_context(|| "cannot write a checkpoint")?;
            dir.prune_checkpoints();
            manifest.checkpointed(step)
        };
        if !resumed_here && step > 0 && (is_due(step, out.checkpoint_every) || end) {
            save_checkpoint(eng, manifest)?;
        }
        if end {
            return Ok(last);
        }
        // Before this step's shake, as a cadence checkpoint is: the resumed run then shakes.
        if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
            if step > 0 && !dir.checkpoint_path(step).exists() {
                save_checkpoint(eng, manifest)?;
            }
            return Err(Interrupted { step, total }.into());
        }
        let seg = segments
            .iter()
            .rev()
            .find(|s| s.start <= step)
            .expect("segments start at 0");
        if seg.start == step && seg.shake.is_some() {
            protocol::apply_shakes(eng, e, step)?;
        }
        if seg.start == step && seg.spin.is_some() {
            protocol::apply_spins(eng, e, step)?;
        }
        let mut next = seg.start + seg.steps;
        if let Some(every) = seg.relax_every {
            let into = step - seg.start;
            if into.is_multiple_of(every) {
                for (k, kinetic) in protocol::apply_quenches(eng, e)? {
                    progress.note(&format!(
                        "relax, scene \"{}\": stopped at step {step}, its kinetic energy {kinetic:.3e} J past a peak",
                        e.scenes[k].name
                    ));
                }
            }
            next = next.min(seg.start + (into / every + 1) * every);
        }
        for every in [out.sample_every, out.snapshot_every, out.checkpoint_every] {
            if let Some(done) = step.checked_div(every) {
                next = next.min((done + 1) * every);
            }
        }
        // Stops must fall between gravity impulses; every other stop above already does.
        let k = e.gravity_interval;
        let most = (advance_steps / k).max(1) * k;
        next = next.min(step + most);
        let t = std::time::Instant::now();
        eng.advance(next - step)?;
        let rate = (next - step) as f64 / t.elapsed().as_secs_f64().max(1e-6);
        advance_steps = ((rate * ADVANCE_SECONDS) as u64).clamp(ADVANCE_STEPS.0, ADVANCE_STEPS.1);
        progress.set_position(next);
        manifest.advanced(next)?;
    }
}

fn write_snapshots(eng: &mut dyn Engine, e: &Ensemble, dir: &RunDir) -> Result<()> {
    let st = eng.state()?;
    for (k, s) in e.scenes.iter().enumerate() {
        let r = e.scene_range(k);
        let p = Particles {
            species: s.particles.species.clone(),
            pos: st.pos[r.clone()].to_vec(),
            vel: st.vel[r.clone()].to_vec(),
            spin: st.spin[r].to_vec(),
            fixed: s.particles.fixed.clone(),
        };
        let format = s.output.snapshot_format;
        let path = dir.snapshot_path(&s.name, st.step, format);
        let bytes = match format {
            SnapshotFormat::Npy => crate::io::npy::to_npy(&s.species, &p),
            SnapshotFormat::Csv => snapshot::to_csv(&s.species, &p).into_bytes(),
        };
        std::fs::write(&path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
