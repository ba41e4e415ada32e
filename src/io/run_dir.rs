//! The run directory: `manifest.json`, `series.csv`, `snapshots/`, `checkpoint/`, `report/`.
//! An existing run is never overwritten without `--force`; the manifest's `status` says whether
//! the run finished, so a half-written run never looks like a result.

use std::path::{Path, PathBuf};

/// What can be wrong with a run directory, each with what to do.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{0} already exists and is not empty; pass --resume to continue that run, --force to overwrite it, or choose another --out")]
    NotEmpty(PathBuf),
    #[error("{0} is not a rubblepile run directory (no manifest.json); --force only overwrites runs, remove it yourself")]
    ForceOnlyOverwritesRuns(PathBuf),
    #[error(
        "{0} is not a rubblepile run directory (no manifest.json); give the --out folder of a run"
    )]
    NotARun(PathBuf),
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not valid JSON ({source})", path.display())]
    BadManifest {
        path: PathBuf,
        source: serde_json::Error,
    },
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError {
    let path = path.to_path_buf();
    move |source| RunDirError::Io {
        action,
        path,
        source,
    }
}

pub struct RunDir {
    pub root: PathBuf,
}

/// Checkpoints kept: the newest two, so a corrupted newest still leaves one to resume from.
const CHECKPOINTS_KEPT: usize = 2;

impl RunDir {
    /// A fresh run directory. Refuses a non-empty one unless `force`, which empties it first.
    pub fn create(root: &Path, force: bool) -> Result<RunDir, RunDirError> {
        if root.exists() {
            let non_empty = std::fs::read_dir(root)
                .map_err(io("read", root))?
                .next()
                .is_some();
            if non_empty && !force {
                return Err(RunDirError::NotEmpty(root.to_path_buf()));
            }
            if non_empty {
                if !root.join("manifest.json").exists() {
                    return Err(RunDirError::ForceOnlyOverwritesRuns(root.to_path_buf()));
                }
                std::fs::remove_dir_all(root).map_err(io("clear", root))?;
            }
        }
        let d = RunDir {
            root: root.to_path_buf(),
        };
        for sub in [d.snapshots(), d.checkpoints()] {
            std::fs::create_dir_all(&sub).map_err(io("create", &sub))?;
        }
        Ok(d)
    }

    /// An existing run directory (for --resume and report).
    pub fn open(root: &Path) -> Result<RunDir, RunDirError> {
        let d = RunDir {
            root: root.to_path_buf(),
        };
        if !d.manifest().is_file() {
            return Err(RunDirError::NotARun(root.to_path_buf()));
        }
        Ok(d)
    }

    /// An existing run directory to continue writing (--resume): its snapshot folder is made
    /// again if missing, as in a run carried to another machine with only its manifest, series
    /// and newest checkpoint (the checkpoint folder too, so that a resume without a checkpoint
    /// fails on the missing checkpoint, as it does anywhere).
    pub fn reopen(root: &Path) -> Result<RunDir, RunDirError> {
        let d = Self::open(root)?;
        for sub in [d.snapshots(), d.checkpoints()] {
            std::fs::create_dir_all(&sub).map_err(io("create", &sub))?;
        }
        Ok(d)
    }

    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.json")
    }
    pub fn series(&self) -> PathBuf {
        self.root.join("series.csv")
    }
    pub fn snapshots(&self) -> PathBuf {
        self.root.join("snapshots")
    }
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoint")
    }
    pub fn report(&self) -> PathBuf {
        self.root.join("report")
    }
    /// A scene's snapshot at `step`, with its format's extension.
    pub fn snapshot_path(
        &self,
        scene: &str,
        step: u64,
        format: crate::config::SnapshotFormat,
    ) -> PathBuf {
        let ext = format.extension();
        self.snapshots().join(format!("{scene}-{step:010}.{ext}"))
    }
    pub fn checkpoint_path(&self, step: u64) -> PathBuf {
        self.checkpoints().join(format!("step-{step:012}.ckpt"))
    }

    /// Checkpoint files, newest first.
    pub fn list_checkpoints(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(self.checkpoints())
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "ckpt"))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v.reverse();
        v
    }

    /// Remove all but the newest checkpoints.
    pub fn prune_checkpoints(&self) {
        for old in self.list_checkpoints().into_iter().skip(CHECKPOINTS_KEPT) {
            let _ = std::fs::remove_file(old);
        }
    }

    pub fn write_manifest(&self, v: &serde_json::Value) -> Result<(), RunDirError> {
        let text = serde_json::to_string_pretty(v).expect("json values serialize");
        crate::io::checkpoint::write_atomic(&self.manifest(), text.as_bytes())
            .map_err(io("write", &self.manifest()))
    }

    pub fn read_manifest(&self) -> Result<serde_json::Value, RunDirError> {
        let text =
            std::fs::read_to_string(self.manifest()).map_err(io("read", &self.manifest()))?;
        serde_json::from_str(&text).map_err(|source| RunDirError::BadManifest {
            path: self.manifest(),
            source,
        })
    }
}
