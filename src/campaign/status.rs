//! `rubblepile status DIR`: where a run, or each task of a campaign split into tasks, stands,
//! read from the manifests the runs keep up to date (at every checkpoint and every few seconds
//! in between), so it works while a SLURM array runs.

use super::tasks::{self, task_dir};
use crate::io::run_dir::RunDir;
use crate::progress::clock;
use anyhow::{bail, Result};
use std::fmt::Write;
use std::path::Path;

/// A running run whose manifest has not moved for this long is said to be silent: killed,
/// suspended or on a node that went away (a requeued task resumes from its checkpoint).
const SILENT_SECONDS: f64 = 300.0;

/// What one run directory's manifest says.
struct Standing {
    status: String,
    step: u64,
    total: u64,
    steps_per_second: f64,
}

impl Standing {
    fn of(dir: &Path) -> std::result::Result<Option<Standing>, String> {
        if !dir.join("manifest.json").exists() {
            return Ok(None);
        }
        let m = RunDir::open(dir)
            .and_then(|d| d.read_manifest())
            .map_err(|e| e.to_string())?;
        let Some(status) = m["status"].as_str() else {
            return Err("its manifest.json has no status".into());
        };
        let progress = &m["progress"];
        let step = progress["step"]
            .as_u64()
            .or(m["step"].as_u64())
            .unwrap_or(0);
        let mut status = status.to_string();
        if status == "failed" {
            status = format!(
                "failed: {}",
                m["error"].as_str().unwrap_or("no reason recorded")
            );
        }
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        if status == "running" {
            if let Some(updated) = progress["updated_unix"].as_f64() {
                let quiet = now - updated;
                if quiet > SILENT_SECONDS {
                    status = format!(
                        "running? silent for {} (killed or suspended; resume it)",
                        clock(quiet)
                    );
                }
            }
        }
        Ok(Some(Standing {
            status,
            step,
            total: m["total_steps"].as_u64().unwrap_or(step),
            steps_per_second: progress["steps_per_second"].as_f64().unwrap_or(0.0),
        }))
    }

    fn line(&self) -> String {
        let pct = 100.0 * self.step as f64 / self.total.max(1) as f64;
        let left = if self.status == "complete" {
            String::new()
        } else if self.status == "running" && self.steps_per_second > 0.0 {
            format!(
                ", about {} left",
                clock(self.total.saturating_sub(self.step) as f64 / self.steps_per_second)
            )
        } else {
            String::new()
        };
        let rate = if self.steps_per_second > 0.0 {
            format!(", {:.1} steps/s", self.steps_per_second)
        } else {
            String::new()
        };
        format!(
            "{}: step {} of {} ({pct:.1}%){rate}{left}",
            self.status, self.step, self.total
        )
    }
}

/// The status text of `dir`: a run directory, or a campaign split into tasks.
pub fn report(dir: &Path) -> Result<String> {
    if !tasks::is_split(dir) {
        return match Standing::of(dir) {
            Ok(Some(s)) => Ok(format!("{}: {}\n", dir.display(), s.line())),
            Ok(None) => bail!(
                "{} is neither a run directory (no manifest.json) nor a campaign split into tasks (no {}); give the --out folder of a run or a campaign",
                dir.display(),
                tasks::PLAN_FILE
            ),
            Err(e) => bail!("{}: {e}", dir.display()),
        };
    }
    let plan = tasks::read_plan(dir)?;
    let task_scenes = plan["task_scenes"]
        .as_array()
        .expect("checked by read_plan");
    let mut out = String::new();
    let mut counts: std::collections::BTreeMap<&str, usize> = Default::default();
    let (mut done, mut total) = (0u64, 0u64);
    let mut longest_left: f64 = 0.0;
    for (k, scenes) in task_scenes.iter().enumerate() {
        let names: Vec<&str> = scenes
            .as_array()
            .map(|a| a.iter().filter_map(|s| s.as_str()).collect())
            .unwrap_or_default();
        let dir_k = task_dir(dir, k);
        let planned = plan["task_steps"]
            .get(k)
            .and_then(|v| v.as_u64())
            .unwrap_or(0);
        let (kind, line) = match Standing::of(&dir_k) {
            Ok(None) => {
                total += planned;
                ("not started", format!("not started: step 0 of {planned}"))
            }
            Ok(Some(s)) => {
                done += s.step;
                total += s.total;
                if s.status == "running" && s.steps_per_second > 0.0 {
                    longest_left = longest_left
                        .max(s.total.saturating_sub(s.step) as f64 / s.steps_per_second);
                }
                let kind = match s.status.split(':').next().unwrap_or("") {
                    "complete" => "complete",
                    "running" => "running",
                    "interrupted" => "interrupted",
                    "failed" => "failed",
                    _ => "running?",
                };
                (kind, s.line())
            }
            Err(e) => {
                total += planned;
                let why = format!(
                    "damaged: {e}; remove {} and run the task again",
                    dir_k.display()
                );
                ("damaged", why)
            }
        };
        *counts.entry(kind).or_default() += 1;
        let _ = writeln!(out, "task {k:>3}  {line}  [{}]", names.join(", "));
    }
    let summary: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
    let left = if longest_left > 0.0 {
        format!(
            "; the running tasks finish in about {}",
            clock(longest_left)
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "{} tasks of campaign {}: {}; {done} of {total} steps ({:.1}%){left}",
        task_scenes.len(),
        plan["campaign"].as_str().unwrap_or("?"),
        summary.join(", "),
        100.0 * done as f64 / total.max(1) as f64
    );
    Ok(out)
}
