//! The manifest while a run goes on, and what an existing run directory holds when a batch
//! script starts the run again.

use super::RunRequest;
use crate::io::run_dir::RunDir;
use anyhow::{bail, Result};

/// Writes the manifest: at the start, at every checkpoint (its `step` is then that of the newest
/// checkpoint, what a resume starts from), every PROGRESS_SECONDS in between (only `progress`
/// moves) and at the end. `progress` is what `rubblepile status` shows while the run goes on.
pub(super) struct ManifestWriter<'a> {
    pub(super) req: &'a RunRequest,
    pub(super) dir: &'a RunDir,
    pub(super) engine: String,
    pub(super) total: u64,
    pub(super) started: std::time::Instant,
    pub(super) first_step: u64,
    pub(super) checkpoint_step: u64,
    pub(super) last_write: std::time::Instant,
}

/// How often a running run's manifest records its progress.
const PROGRESS_SECONDS: f64 = 10.0;

impl ManifestWriter<'_> {
    pub(super) fn value(&self, status: &str, step: u64, now_step: u64) -> serde_json::Value {
        let secs = self.started.elapsed().as_secs_f64();
        let rate = now_step.saturating_sub(self.first_step) as f64 / secs.max(1e-9);
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        let mut m = serde_json::json!({
            "rubblepile_version": env!("CARGO_PKG_VERSION"),
            "status": status,
            "engine": self.engine,
            "step": step,
            "total_steps": self.total,
            "dt": self.req.scenes[0].dt,
            "scenes": self.req.scenes.iter().map(|s| serde_json::json!({"name": s.name, "particles": s.particles.len()})).collect::<Vec<_>>(),
            "configs": self.req.configs,
            "progress": {
                "step": now_step,
                "steps_per_second": if now_step > self.first_step { rate } else { 0.0 },
                "updated_unix": unix,
            },
        });
        if let Some(task) = &self.req.task {
            m["task"] = task.clone();
        }
        m
    }

    pub(super) fn write(&mut self, m: &serde_json::Value) -> Result<()> {
        self.last_write = std::time::Instant::now();
        Ok(self.dir.write_manifest(m)?)
    }

    pub(super) fn checkpointed(&mut self, step: u64) -> Result<()> {
        self.checkpoint_step = step;
        let m = self.value("running", step, step);
        self.write(&m)
    }

    pub(super) fn advanced(&mut self, now_step: u64) -> Result<()> {
        if self.last_write.elapsed().as_secs_f64() < PROGRESS_SECONDS {
            return Ok(());
        }
        let m = self.value("running", self.checkpoint_step, now_step);
        self.write(&m)
    }
}

/// Whether `out` holds nothing but the empty snapshot and checkpoint folders of a new run.
fn only_empty_folders(out: &std::path::Path, d: &RunDir) -> bool {
    let empty = |p: &std::path::Path| {
        std::fs::read_dir(p)
            .map(|mut r| r.next().is_none())
            .unwrap_or(false)
    };
    std::fs::read_dir(out).is_ok_and(|entries| {
        entries.filter_map(|e| e.ok()).all(|e| {
            let p = e.path();
            (p == d.snapshots() || p == d.checkpoints()) && empty(&p)
        })
    })
}

/// What `Start::ResumeOrStart` does with an existing directory.
pub(super) enum Found {
    Complete(serde_json::Value),
    Resumable,
    Fresh,
}

pub(super) fn look_at(req: &RunRequest) -> Result<Found> {
    let empty = std::fs::read_dir(&req.out)
        .map(|mut d| d.next().is_none())
        .unwrap_or(true);
    if empty {
        return Ok(Found::Fresh);
    }
    // Killed between creating the folders and writing the first manifest: nothing to keep.
    let skeleton = RunDir {
        root: req.out.clone(),
    };
    if !skeleton.manifest().exists() && only_empty_folders(&req.out, &skeleton) {
        for sub in [skeleton.snapshots(), skeleton.checkpoints()] {
            let _ = std::fs::remove_dir(sub);
        }
        return Ok(Found::Fresh);
    }
    let dir = RunDir::open(&req.out)?;
    let old = dir.read_manifest().map_err(|e| {
        anyhow::anyhow!(
            "{e}: the run directory is damaged; remove {} to start it again",
            req.out.display()
        )
    })?;
    if old["configs"] != serde_json::Value::Array(req.configs.clone()) {
        bail!("the config differs from the one {} was started with; run it with the same config, or start anew with --force", req.out.display());
    }
    if old["status"] == "complete" {
        return Ok(Found::Complete(old));
    }
    Ok(if dir.list_checkpoints().is_empty() {
        Found::Fresh
    } else {
        Found::Resumable
    })
}
