//! Campaigns: many scene files, each run as one or more replicas, stepped as one ensemble or split
//! into tasks (a SLURM job array, one task per array index) whose run directories are merged
//! back into one.
//!
//! - this file: reading a campaign into its members, (scene file, replica) pairs in a fixed order;
//! - tasks.rs: which members each of M tasks runs, and the task plan written beside them;
//! - merge.rs: the tasks' run directories put back together as one run directory;
//! - status.rs: one line per task while the array runs;
//! - slurm.rs: the array job and the merge job as sbatch scripts.

pub mod merge;
pub mod slurm;
pub mod status;
pub mod tasks;

use crate::config::ProtocolStep;
use crate::scene::{self, Scene};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Replica r's shake seeds are the scene file's plus r times this (a prime, so that replicas of
/// scenes whose seeds differ by small numbers never share a stream).
pub const REPLICA_SEED_STRIDE: u64 = 1_000_003;

/// One (scene file, replica) pair of a campaign.
pub struct Member {
    pub scene: Scene,
    /// The scene file as parsed JSON with `"replica"` added: recorded in the manifest.
    pub config: serde_json::Value,
    /// Index of the scene file in the campaign's `scenes` list.
    pub file: usize,
    pub replica: u32,
}

pub struct Campaign {
    pub name: String,
    /// The campaign file, made absolute (the batch scripts name it).
    pub path: PathBuf,
    pub files: usize,
    pub replicas: u32,
    /// Scene file by scene file, replicas in order: the order of a single-process ensemble.
    pub members: Vec<Member>,
    /// Warnings of the scene files, each prefixed by its file.
    pub warnings: Vec<String>,
}

/// Read a campaign and every scene file it names. With more than one replica, scene names get
/// `-rK` and every shake seed moves by K * REPLICA_SEED_STRIDE.
pub fn load(path: &Path) -> Result<Campaign> {
    let c = crate::config::load_campaign_file(path)?;
    let path = std::path::absolute(path)
        .with_context(|| format!("cannot resolve the path {}", path.display()))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut members: Vec<Member> = Vec::new();
    let mut warnings = Vec::new();
    for (file, name) in c.scenes.iter().enumerate() {
        let p = dir.join(name);
        let base = scene::load(&p)?;
        warnings.extend(
            base.warnings
                .iter()
                .map(|w| format!("{}: {w}", p.display())),
        );
        let config = scene_config_value(&p)?;
        for r in 0..c.replicas {
            let mut s = base.clone();
            if c.replicas > 1 {
                s.name = format!("{}-r{r}", base.name);
                for step in &mut s.protocol {
                    if let ProtocolStep::Shake(sh) = step {
                        sh.seed = sh.seed.wrapping_add(r as u64 * REPLICA_SEED_STRIDE);
                    }
                }
            }
            if let Some(twin) = members.iter().find(|m| m.scene.name == s.name) {
                bail!(
                    "{}: scene files {} and {name} both name their scene \"{}\"; scenes of a campaign need distinct names (their snapshots are filed by name)",
                    path.display(),
                    c.scenes[twin.file],
                    s.name
                );
            }
            let mut v = config.clone();
            v["replica"] = r.into();
            members.push(Member {
                scene: s,
                config: v,
                file,
                replica: r,
            });
        }
    }
    Ok(Campaign {
        name: c.name,
        path,
        files: c.scenes.len(),
        replicas: c.replicas,
        members,
        warnings,
    })
}

/// A scene file as parsed JSON, for the manifest (and the resume check).
pub fn scene_config_value(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}
