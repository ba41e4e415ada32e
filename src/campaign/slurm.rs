//! `rubblepile campaign --slurm`: the campaign as a SLURM job array and the merge as a job that
//! waits for it. SLURM does the scheduling; each array task is one task of the split (tasks.rs)
//! and runs the same command line on its first start and on every requeue:
//! - `--resume-or-start`: a complete task does nothing, an interrupted one resumes from its
//!   newest good checkpoint, one killed before its first checkpoint starts again;
//! - `--signal=TERM@120`: two minutes before the time limit (or on `scancel --signal=TERM`) the
//!   run writes a checkpoint and exits with 130, and the script puts the task back in the queue;
//! - `--requeue`: a task whose node fails or is preempted is requeued by SLURM itself.
//!
//! Nothing about a cluster is written in beyond what the flags say; everything else is the
//! site's defaults.

use super::{tasks, Campaign};
use crate::engine::EngineChoice;
use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The two jobs, as the user asked for them.
pub struct Jobs {
    /// The rubblepile executable the jobs run (this one; the nodes must see the same path).
    pub binary: PathBuf,
    /// The campaign directory, absolute.
    pub out: PathBuf,
    pub tasks: usize,
    pub engine: EngineChoice,
    pub gpus_per_task: Option<u32>,
    pub cpus_per_task: Option<u32>,
    pub time: Option<String>,
    pub partition: Option<String>,
    pub account: Option<String>,
}

pub const ARRAY_SCRIPT: &str = "campaign.sbatch";
pub const MERGE_SCRIPT: &str = "report.sbatch";

/// A word for the shell, in single quotes.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn path_word(p: &Path) -> String {
    quote(&p.display().to_string())
}

/// The `#SBATCH` lines both jobs share: where to run and on whose account.
fn placement(jobs: &Jobs) -> String {
    let mut s = String::new();
    if let Some(p) = &jobs.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    if let Some(a) = &jobs.account {
        let _ = writeln!(s, "#SBATCH --account={a}");
    }
    s
}

pub fn array_script(c: &Campaign, jobs: &Jobs) -> String {
    let logs = jobs.out.join("logs");
    let engine = jobs
        .engine
        .to_possible_value()
        .expect("every engine has a name");
    let mut s = format!(
        "#!/bin/bash\n\
         # The campaign \"{name}\" as a SLURM job array: array task K runs task K of {m}\n\
         # (its scenes are listed in {plan}) into {out}/task-K.\n\
         # Written by `rubblepile campaign --slurm`; submit with `sbatch {script}`.\n\
         #SBATCH --job-name=rubblepile-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output={logs}/task-%a.log\n\
         #SBATCH --open-mode=append\n\
         # TERM two minutes before the time limit: the run checkpoints, the task is requeued.\n\
         #SBATCH --signal=TERM@120\n\
         #SBATCH --requeue\n",
        name = c.name,
        m = jobs.tasks,
        plan = jobs.out.join(tasks::PLAN_FILE).display(),
        out = jobs.out.display(),
        script = jobs.out.join(ARRAY_SCRIPT).display(),
        last = jobs.tasks - 1,
        logs = logs.display(),
    );
    if let Some(g) = jobs.gpus_per_task {
        let _ = writeln!(s, "#SBATCH --gpus-per-task={g}");
    }
    if let Some(n) = jobs.cpus_per_task {
        let _ = writeln!(s, "#SBATCH --cpus-per-task={n}");
    }
    if let Some(t) = &jobs.time {
        let _ = writeln!(s, "#SBATCH --time={t}");
    }
    s += &placement(jobs);
    let _ = write!(
        s,
        "\n\
         # The same line for the first start and every requeue.\n\
         srun --ntasks=1 {bin} campaign {campaign} --out {out} --tasks {m} --task \"$SLURM_ARRAY_TASK_ID\" --engine {engine} --resume-or-start\n\
         status=$?\n\
         # 130: stopped by a TERM (the time limit coming, scancel --signal=TERM, a requeue) after\n\
         # writing a checkpoint: back into the queue, to continue from it.\n\
         if [ \"$status\" -eq 130 ]; then\n\
         \x20 scontrol requeue \"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
         fi\n\
         exit \"$status\"\n",
        bin = path_word(&jobs.binary),
        campaign = path_word(&c.path),
        out = path_word(&jobs.out),
        m = jobs.tasks,
        engine = engine.get_name(),
    );
    s
}

pub fn merge_script(c: &Campaign, jobs: &Jobs) -> String {
    format!(
        "#!/bin/bash\n\
         # Merges the tasks of the campaign \"{name}\" and writes its report into {out}/report.\n\
         # Written by `rubblepile campaign --slurm`; submit after the array with\n\
         # `sbatch --dependency=afterok:ARRAY_JOB_ID {script}`.\n\
         #SBATCH --job-name=rubblepile-{name}-report\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output={logs}/report.log\n\
         {placement}\n\
         srun --ntasks=1 {bin} report {out_word}\n",
        name = c.name,
        out = jobs.out.display(),
        script = jobs.out.join(MERGE_SCRIPT).display(),
        logs = jobs.out.join("logs").display(),
        placement = placement(jobs).trim_end(),
        bin = path_word(&jobs.binary),
        out_word = path_word(&jobs.out),
    )
}

/// Write the plan and both scripts into the campaign directory; print how to submit them, or
/// with `submit` submit them.
pub fn write(c: &Campaign, jobs: &Jobs, submit: bool) -> Result<()> {
    tasks::check(jobs.tasks, c.members.len())?;
    // #SBATCH lines take no quotes, and SLURM reads % in a file name as a pattern.
    let plain = |s: &str| !s.chars().any(|ch| ch.is_whitespace() || ch == '%');
    if !plain(&c.name) {
        bail!("the campaign name {:?} has a space or a %, which #SBATCH --job-name cannot take; rename it in the campaign file", c.name);
    }
    if !plain(&jobs.out.display().to_string()) {
        bail!(
            "--out {} has a space or a %, which #SBATCH --output cannot take; choose a plain path",
            jobs.out.display()
        );
    }
    if let Some(t) = &jobs.time {
        if t.is_empty()
            || !t
                .chars()
                .all(|ch| ch.is_ascii_digit() || ch == ':' || ch == '-')
        {
            bail!("--time {t:?} is not a SLURM time limit; write minutes, HH:MM:SS or D-HH:MM:SS");
        }
    }
    tasks::write_or_check_plan(&jobs.out, &tasks::plan(c, jobs.tasks))?;
    std::fs::create_dir_all(jobs.out.join("logs"))
        .with_context(|| format!("cannot create {}", jobs.out.join("logs").display()))?;
    let array = jobs.out.join(ARRAY_SCRIPT);
    let merge = jobs.out.join(MERGE_SCRIPT);
    for (path, text) in [
        (&array, array_script(c, jobs)),
        (&merge, merge_script(c, jobs)),
    ] {
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    println!(
        "wrote {} ({} tasks) and {}",
        array.display(),
        jobs.tasks,
        merge.display()
    );
    if !submit {
        println!("submit them with:");
        println!("  job=$(sbatch --parsable {})", path_word(&array));
        println!(
            "  sbatch --dependency=afterok:${{job%%;*}} {}",
            path_word(&merge)
        );
        println!(
            "and follow the tasks with: rubblepile status {}",
            path_word(&jobs.out)
        );
        return Ok(());
    }
    let array_id = sbatch(&[array.as_os_str()])?;
    let dependency = format!("--dependency=afterok:{array_id}");
    let merge_id = sbatch(&[dependency.as_ref(), merge.as_os_str()])?;
    println!(
        "submitted the array as job {array_id} and the merge as job {merge_id} (it waits for every task to succeed)"
    );
    println!(
        "follow the tasks with: rubblepile status {}",
        path_word(&jobs.out)
    );
    Ok(())
}

/// `sbatch --parsable ARGS`; the job id it prints.
fn sbatch(args: &[&std::ffi::OsStr]) -> Result<String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .context("cannot run sbatch; submit from a machine with SLURM's client tools (a login node), or leave out --submit and submit the scripts yourself")?;
    if !out.status.success() {
        bail!(
            "sbatch refused the job: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    // --parsable prints "ID" or "ID;CLUSTER".
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed {:?}, not a job id", text.trim());
    }
    Ok(id)
}
