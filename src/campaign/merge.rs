//! A campaign split into tasks, put back together: `DIR/task-K/` (one run directory per task)
//! become one run directory in `DIR` itself, the one the same campaign run as one process would
//! have written: `series.csv` with every scene's rows in campaign order (scene index, then step
//! order as one ensemble writes them), `snapshots/` (hard links to the tasks' files) and a
//! `manifest.json` that lists the tasks it came from. `report` then reads `DIR` as any run.

use super::tasks::{self, task_dir};
use crate::io::run_dir::RunDir;
use anyhow::{anyhow, bail, Context, Result};
use std::path::Path;

/// One task's run directory, read and checked against the plan.
struct TaskRun {
    index: usize,
    dir: RunDir,
    manifest: serde_json::Value,
}

fn open_task(out: &Path, index: usize, scenes: &serde_json::Value) -> Result<TaskRun> {
    let path = task_dir(out, index);
    let named = |e: String| anyhow!("task {index} ({}): {e}", path.display());
    if !path.join("manifest.json").exists() {
        bail!(
            "task {index} has not started ({} has no manifest.json); every task must have run before the merge, `rubblepile status {}` shows which are left",
            path.display(),
            out.display()
        );
    }
    let dir = RunDir::open(&path).map_err(|e| named(e.to_string()))?;
    let manifest = dir.read_manifest().map_err(|e| {
        named(format!(
            "{e}; the task's directory is damaged: remove it and run the task again"
        ))
    })?;
    let names: Vec<&str> = manifest["scenes"]
        .as_array()
        .map(|a| a.iter().filter_map(|s| s["name"].as_str()).collect())
        .unwrap_or_default();
    let planned: Vec<&str> = scenes
        .as_array()
        .map(|a| a.iter().filter_map(|s| s.as_str()).collect())
        .unwrap_or_default();
    if names != planned {
        return Err(named(format!(
            "it holds the scenes {names:?} but the plan gives it {planned:?}; it belongs to another split"
        )));
    }
    Ok(TaskRun {
        index,
        dir,
        manifest,
    })
}

/// Merge the tasks of the split campaign in `out` into `out`; returns a line saying what was merged.
pub fn merge(out: &Path) -> Result<String> {
    let plan = tasks::read_plan(out)?;
    let task_scenes = plan["task_scenes"]
        .as_array()
        .expect("checked by read_plan");
    let runs: Vec<TaskRun> = task_scenes
        .iter()
        .enumerate()
        .map(|(k, scenes)| open_task(out, k, scenes))
        .collect::<Result<_>>()?;
    let merged = RunDir {
        root: out.to_path_buf(),
    };
    if merged.manifest().exists() {
        let old = merged.read_manifest().ok();
        if old.as_ref().is_none_or(|m| m.get("merged_from").is_none()) {
            bail!(
                "{} is not a merge of its tasks; move it away to merge the tasks there",
                merged.manifest().display()
            );
        }
    }
    let (series, rows) = merged_series(&runs)?;
    let snapshots = link_snapshots(&runs, &merged)?;
    crate::io::checkpoint::write_atomic(&merged.series(), series.as_bytes())
        .with_context(|| format!("cannot write {}", merged.series().display()))?;
    let manifest = merged_manifest(&plan, &runs);
    merged.write_manifest(&manifest)?;

    let unfinished = runs
        .iter()
        .filter(|r| r.manifest["status"] != "complete")
        .count();
    let note = if unfinished > 0 {
        format!("; {unfinished} task(s) not yet complete, their scenes end where they have got to")
    } else {
        String::new()
    };
    Ok(format!(
        "merged {} tasks into {}: {} scenes, {rows} series rows, {snapshots} snapshots{note}",
        runs.len(),
        out.display(),
        manifest["scenes"].as_array().map_or(0, Vec::len),
    ))
}

/// The tasks' series rows with their scene indices moved to the campaign's numbering, in the
/// order one ensemble writes them (at each sample step every scene, in scene order); and the
/// number of rows.
fn merged_series(runs: &[TaskRun]) -> Result<(String, usize)> {
    let mut texts = Vec::with_capacity(runs.len());
    for run in runs {
        let path = run.dir.series();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("task {}: cannot read {}", run.index, path.display()))?;
        texts.push(text);
    }
    let header = merged_header(runs, &texts)?;
    let merged: Vec<&str> = header.split(',').collect();
    let mut rows: Vec<(u64, usize, String)> = Vec::new();
    let mut offset = 0;
    for (run, text) in runs.iter().zip(&texts) {
        let path = run.dir.series();
        let mut lines = text.lines();
        let own: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        // Where each merged column is in this task's rows (None: a column it does not write,
        // left empty as a run with both kinds of scene leaves it for the other kind).
        let from: Vec<Option<usize>> = merged
            .iter()
            .map(|c| own.iter().position(|o| o == c))
            .collect();
        for line in lines {
            // A task still running may have a row half written at the end: leave it out.
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != own.len() {
                continue;
            }
            let bad = || {
                anyhow!(
                    "task {}: {} has a malformed row: {line}",
                    run.index,
                    path.display()
                )
            };
            let local: usize = fields[0].parse().map_err(|_| bad())?;
            let step: u64 = fields[2].parse().map_err(|_| bad())?;
            let scene = (offset + local).to_string();
            let row: Vec<&str> = from
                .iter()
                .enumerate()
                .map(|(c, at)| match (c, at) {
                    (0, _) => scene.as_str(),
                    (_, Some(at)) => fields[*at],
                    (_, None) => "",
                })
                .collect();
            rows.push((step, offset + local, row.join(",")));
        }
        offset += run.manifest["scenes"].as_array().map_or(0, Vec::len);
    }
    rows.sort_by_key(|&(step, scene, _)| (step, scene));
    let mut series = header;
    series.push('\n');
    for (_, _, row) in &rows {
        series.push_str(row);
        series.push('\n');
    }
    Ok((series, rows.len()))
}

/// The merged series' header: the one a single run of all the tasks' scenes writes (the spin
/// and tree-error columns where any task has them). A header of another layout means another
/// rubblepile version wrote that task.
fn merged_header(runs: &[TaskRun], texts: &[String]) -> Result<String> {
    let (mut spin, mut tree) = (false, false);
    for (run, text) in runs.iter().zip(texts) {
        let h = text.lines().next().unwrap_or_default();
        let Some((s, t)) = crate::driver::series::optional_columns(h) else {
            bail!(
                "task {}: {} has columns this rubblepile does not write; the task was run by another rubblepile version",
                run.index,
                run.dir.series().display()
            );
        };
        (spin, tree) = (spin | s, tree | t);
    }
    Ok(crate::driver::series::series_header(spin, tree))
}

/// The tasks' snapshots in `merged`'s snapshot folder, as hard links (copies where the file
/// system has none); how many.
fn link_snapshots(runs: &[TaskRun], merged: &RunDir) -> Result<usize> {
    let snapshots = merged.snapshots();
    if snapshots.exists() {
        std::fs::remove_dir_all(&snapshots)
            .with_context(|| format!("cannot clear {}", snapshots.display()))?;
    }
    std::fs::create_dir_all(&snapshots)
        .with_context(|| format!("cannot create {}", snapshots.display()))?;
    let mut count = 0;
    for run in runs {
        let from = run.dir.snapshots();
        let listing = std::fs::read_dir(&from)
            .with_context(|| format!("task {}: cannot list {}", run.index, from.display()))?;
        for entry in listing {
            let src = entry?.path();
            let dst = snapshots.join(src.file_name().expect("a listed file has a name"));
            if std::fs::hard_link(&src, &dst).is_err() {
                std::fs::copy(&src, &dst).with_context(|| {
                    format!("cannot copy {} to {}", src.display(), dst.display())
                })?;
            }
            count += 1;
        }
    }
    Ok(count)
}

/// The merged run's manifest: the tasks' scenes and configs in campaign order, complete when
/// every task is, and the tasks it came from.
fn merged_manifest(plan: &serde_json::Value, runs: &[TaskRun]) -> serde_json::Value {
    let complete = runs.iter().all(|r| r.manifest["status"] == "complete");
    let field = |name: &str| -> Vec<serde_json::Value> {
        runs.iter()
            .flat_map(|r| r.manifest[name].as_array().cloned().unwrap_or_default())
            .collect()
    };
    let mut gravity = serde_json::Map::new();
    for r in runs {
        if let Some(g) = r.manifest["gravity_evaluations"].as_object() {
            gravity.extend(g.clone());
        }
    }
    let engines: std::collections::BTreeSet<&str> = runs
        .iter()
        .filter_map(|r| r.manifest["engine"].as_str())
        .collect();
    serde_json::json!({
        "rubblepile_version": env!("CARGO_PKG_VERSION"),
        "status": if complete { "complete" } else { "running" },
        "engine": engines.into_iter().collect::<Vec<_>>().join(", "),
        "step": runs.iter().filter_map(|r| r.manifest["step"].as_u64()).min(),
        "dt": runs[0].manifest["dt"],
        "scenes": field("scenes"),
        "configs": field("configs"),
        "campaign": plan["campaign"],
        "merged_from": runs.iter().map(|r| r.dir.root.display().to_string()).collect::<Vec<_>>(),
        "gravity_evaluations": gravity,
    })
}
