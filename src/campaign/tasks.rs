//! Splitting a campaign into M tasks. Task K runs its members as one ensemble in `DIR/task-K/`;
//! the split depends only on the number of scene files S, of replicas R and of tasks M:
//! - M <= S: task K runs scene files floor(K S / M) .. floor((K+1) S / M), every replica of each,
//!   so the replicas of a run share a task (and fill one GPU);
//! - M > S: the S R members, scene file by scene file and replicas in order, are cut into M
//!   contiguous runs of floor(K S R / M) .. floor((K+1) S R / M).
//!
//! Every scene gets the same bits whichever task runs it (an ensemble gives each scene its solo
//! bits). `DIR/tasks.json` records the split, so that a task started with other numbers, `status`
//! and `report` all see the same one.

use super::Campaign;
use anyhow::{bail, Context, Result};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The plan file of a campaign split into tasks.
pub const PLAN_FILE: &str = "tasks.json";

/// Which members (indices into `Campaign::members`) task `task` of `tasks` runs.
pub fn members_of_task(files: usize, replicas: usize, tasks: usize, task: usize) -> Range<usize> {
    assert!(
        task < tasks && tasks <= files * replicas,
        "checked by choose"
    );
    if tasks <= files {
        let first = task * files / tasks;
        let end = (task + 1) * files / tasks;
        first * replicas..end * replicas
    } else {
        let n = files * replicas;
        task * n / tasks..(task + 1) * n / tasks
    }
}

/// This process's task and the number of tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskChoice {
    pub task: usize,
    pub tasks: usize,
}

/// The task from `--task`/`--tasks`, or inside a SLURM array job from `SLURM_ARRAY_TASK_ID`
/// (less `SLURM_ARRAY_TASK_MIN`) and `SLURM_ARRAY_TASK_COUNT`; None for a single-process
/// campaign. `env` looks up an environment variable (a parameter so tests need not set any).
pub fn choose(
    task: Option<usize>,
    tasks: Option<usize>,
    members: usize,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Option<TaskChoice>> {
    let slurm = |name: &str| -> Result<Option<usize>> {
        match env(name) {
            None => Ok(None),
            Some(v) => v.trim().parse::<usize>().map(Some).with_context(|| {
                format!("the environment variable {name}={v} is not a task number")
            }),
        }
    };
    let array_id = slurm("SLURM_ARRAY_TASK_ID")?;
    // Where each number came from, so an error names what the user can change.
    let (mut task_from, mut tasks_from) = ("--task", "--tasks");
    let (task, tasks) = match (task, tasks, array_id) {
        (None, None, None) => return Ok(None),
        (Some(k), Some(m), _) => (k, m),
        (task, tasks, Some(id)) => {
            let min = slurm("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let k = match task {
                Some(k) => k,
                None => {
                    task_from = "SLURM_ARRAY_TASK_ID (less SLURM_ARRAY_TASK_MIN)";
                    id.checked_sub(min).with_context(|| {
                        format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}")
                    })?
                }
            };
            let m = match tasks {
                Some(m) => m,
                None => {
                    tasks_from = "SLURM_ARRAY_TASK_COUNT";
                    slurm("SLURM_ARRAY_TASK_COUNT")?.context(
                        "inside a SLURM array job without SLURM_ARRAY_TASK_COUNT; pass --tasks M",
                    )?
                }
            };
            (k, m)
        }
        (Some(k), None, None) => {
            bail!("--task {k} needs --tasks M (the number of tasks the campaign is split into)")
        }
        (None, Some(m), None) => bail!(
            "--tasks {m} needs --task K (0 to {}), or run inside a SLURM array job, which sets SLURM_ARRAY_TASK_ID",
            m.saturating_sub(1)
        ),
    };
    check(tasks, members)
        .with_context(|| format!("the number of tasks comes from {tasks_from}"))?;
    if task >= tasks {
        bail!(
            "task {task} (from {task_from}) does not exist: the tasks of a campaign split into {tasks} are 0 to {}",
            tasks - 1
        );
    }
    Ok(Some(TaskChoice { task, tasks }))
}

/// A split into `tasks` tasks must give every task at least one member.
pub fn check(tasks: usize, members: usize) -> Result<()> {
    if tasks == 0 {
        bail!("--tasks must be at least 1");
    }
    if tasks > members {
        bail!("--tasks {tasks} is more than the campaign's {members} scenes (replicas included); every task needs at least one, so use --tasks {members} or fewer");
    }
    Ok(())
}

pub fn task_dir(out: &Path, task: usize) -> PathBuf {
    out.join(format!("task-{task}"))
}

/// The split as `DIR/tasks.json` records it: the campaign, the number of tasks and each task's
/// scene names.
pub fn plan(c: &Campaign, tasks: usize) -> serde_json::Value {
    let members = |k| &c.members[members_of_task(c.files, c.replicas as usize, tasks, k)];
    let task_scenes: Vec<Vec<&str>> = (0..tasks)
        .map(|k| members(k).iter().map(|m| m.scene.name.as_str()).collect())
        .collect();
    // A task's scenes step together, so its first scene's protocol gives its length.
    let task_steps: Vec<u64> = (0..tasks)
        .map(|k| {
            crate::driver::schedule(&members(k)[0].scene)
                .iter()
                .map(|s| s.steps)
                .sum()
        })
        .collect();
    serde_json::json!({
        "campaign": c.name,
        "campaign_file": c.path.display().to_string(),
        "tasks": tasks,
        "scenes": c.members.iter().map(|m| m.scene.name.as_str()).collect::<Vec<_>>(),
        "task_scenes": task_scenes,
        "task_steps": task_steps,
    })
}

/// Write the plan into `out`, or check that the one there is the same: a directory split one way
/// is never continued another way.
pub fn write_or_check_plan(out: &Path, plan: &serde_json::Value) -> Result<()> {
    let path = out.join(PLAN_FILE);
    if path.exists() {
        let old = read_plan(out)?;
        if old["tasks"] != plan["tasks"] || old["scenes"] != plan["scenes"] {
            bail!(
                "{} was split into {} tasks of the scenes {}; this campaign asks for {} tasks of {}. Continue it with the same campaign and --tasks, or choose another --out",
                out.display(),
                old["tasks"],
                old["scenes"],
                plan["tasks"],
                plan["scenes"]
            );
        }
        return Ok(());
    }
    if out.join("manifest.json").exists() && !out.join(PLAN_FILE).exists() {
        let merged = std::fs::read_to_string(out.join("manifest.json"))
            .is_ok_and(|t| t.contains("\"merged_from\""));
        if !merged {
            bail!(
                "{} holds a run (its manifest.json); split the campaign into another --out",
                out.display()
            );
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    // Tasks of one array start together, on several nodes: each writes its own temporary file
    // (named by host and process), the rename is atomic, and a lost race is checked again.
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let tmp = out.join(format!(
        "{PLAN_FILE}.{}.{}.tmp",
        host.trim(),
        std::process::id()
    ));
    let text = serde_json::to_string_pretty(plan).expect("json values serialize");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    if let Err(e) = std::fs::rename(&tmp, &path) {
        let _ = std::fs::remove_file(&tmp);
        if path.exists() {
            return write_or_check_plan(out, plan);
        }
        return Err(e).with_context(|| format!("cannot write {}", path.display()));
    }
    Ok(())
}

/// The plan of a campaign directory, or an error saying what is wrong with it.
pub fn read_plan(out: &Path) -> Result<serde_json::Value> {
    let path = out.join(PLAN_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not valid JSON; it is written by `campaign --tasks`, restore or remove it",
            path.display()
        )
    })?;
    if v["tasks"].as_u64().is_none() || v["task_scenes"].as_array().is_none() {
        bail!(
            "{} has no task list; it is not a rubblepile task plan",
            path.display()
        );
    }
    Ok(v)
}

/// Whether `dir` holds a campaign split into tasks.
pub fn is_split(dir: &Path) -> bool {
    dir.join(PLAN_FILE).is_file()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_runs_in_exactly_one_task_in_order() {
        for files in 1..=7 {
            for replicas in 1..=4 {
                for tasks in 1..=files * replicas {
                    let mut next = 0;
                    for k in 0..tasks {
                        let r = members_of_task(files, replicas, tasks, k);
                        assert_eq!(r.start, next, "S {files} R {replicas} M {tasks} task {k}");
                        assert!(!r.is_empty(), "S {files} R {replicas} M {tasks} task {k}");
                        next = r.end;
                    }
                    assert_eq!(next, files * replicas);
                }
            }
        }
    }

    #[test]
    fn with_fewer_tasks_than_files_replicas_stay_together() {
        // 12 runs x 10 replicas on 4 GPUs: three runs per task, all ten replicas of each.
        assert_eq!(members_of_task(12, 10, 4, 0), 0..30);
        assert_eq!(members_of_task(12, 10, 4, 3), 90..120);
        // 5 files on 2 tasks: 2 and 3 files.
        assert_eq!(members_of_task(5, 2, 2, 0), 0..4);
        assert_eq!(members_of_task(5, 2, 2, 1), 4..10);
        // More tasks than files: 2 files x 3 replicas on 4 tasks.
        let cuts: Vec<_> = (0..4).map(|k| members_of_task(2, 3, 4, k)).collect();
        assert_eq!(cuts, vec![0..1, 1..3, 3..4, 4..6]);
    }

    #[test]
    fn the_task_comes_from_flags_or_the_slurm_array() {
        let none = |_: &str| None;
        assert_eq!(choose(None, None, 8, none).unwrap(), None);
        assert_eq!(
            choose(Some(1), Some(4), 8, none).unwrap(),
            Some(TaskChoice { task: 1, tasks: 4 })
        );
        let array = |name: &str| match name {
            "SLURM_ARRAY_TASK_ID" => Some("12".to_string()),
            "SLURM_ARRAY_TASK_MIN" => Some("10".to_string()),
            "SLURM_ARRAY_TASK_COUNT" => Some("4".to_string()),
            _ => None,
        };
        assert_eq!(
            choose(None, None, 8, array).unwrap(),
            Some(TaskChoice { task: 2, tasks: 4 })
        );
        // Explicit flags win over the array's numbers (a rerun of one index of a bigger array).
        assert_eq!(
            choose(Some(3), Some(4), 8, array).unwrap(),
            Some(TaskChoice { task: 3, tasks: 4 })
        );
        let e = |t, m| format!("{:#}", choose(t, m, 8, none).unwrap_err());
        assert!(e(Some(1), None).contains("needs --tasks"));
        assert!(e(None, Some(4)).contains("needs --task K (0 to 3)"));
        assert!(e(Some(4), Some(4)).contains("task 4 (from --task) does not exist"));
        assert!(e(Some(0), Some(9)).contains("more than the campaign's 8 scenes"));
        // Numbers from the array are named as such.
        let big = |name: &str| match name {
            "SLURM_ARRAY_TASK_ID" => Some("3".to_string()),
            "SLURM_ARRAY_TASK_COUNT" => Some("12".to_string()),
            _ => None,
        };
        let why = format!("{:#}", choose(None, None, 8, big).unwrap_err());
        assert!(
            why.contains("SLURM_ARRAY_TASK_COUNT") && why.contains("8 scenes"),
            "{why}"
        );
        let bad = |name: &str| (name == "SLURM_ARRAY_TASK_ID").then(|| "x".to_string());
        assert!(format!("{:#}", choose(None, Some(2), 8, bad).unwrap_err())
            .contains("SLURM_ARRAY_TASK_ID=x"));
    }
}
