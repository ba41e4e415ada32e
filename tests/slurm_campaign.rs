//! A campaign on a real SLURM: a one-node cluster from Debian's packages (tests/slurm/one_node.sh),
//! the array and the merge submitted by `campaign --slurm --submit`, one task stopped with
//! `scancel --signal=TERM` and one requeued with `scontrol requeue` mid-run; every scene's
//! series, snapshots and report must equal those of the same campaign run as one process.
//!
//! Needs root and SLURM's daemons; without them it says it was skipped, unless
//! RUBBLEPILE_REQUIRE_SLURM is set (CI sets it), when it fails.
mod common;

use common::files;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn rubblepile(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The cluster of tests/slurm/one_node.sh; stopped (by pid) when dropped, a failed test too.
struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn start_or_skip() -> Option<Cluster> {
        let required = std::env::var_os("RUBBLEPILE_REQUIRE_SLURM").is_some();
        let root = Command::new("id")
            .arg("-u")
            .output()
            .is_ok_and(|o| text(&o.stdout).trim() == "0");
        let tools = ["munged", "slurmctld", "slurmd", "sbatch"].iter().all(|t| {
            Command::new("sh")
                .args(["-c", &format!("command -v {t}")])
                .output()
                .is_ok_and(|o| o.status.success())
        });
        if !root || !tools {
            let why = if root {
                "SLURM is not installed (apt-get install -y slurmctld slurmd slurm-client munge)"
            } else {
                "it needs root (slurmd runs the jobs)"
            };
            assert!(!required, "RUBBLEPILE_REQUIRE_SLURM is set but {why}");
            eprintln!("skipped: {why}");
            return None;
        }
        let dir = std::env::temp_dir().join(format!("rubblepile-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let o = Command::new(format!("{ROOT}/tests/slurm/one_node.sh"))
            .arg("start")
            .arg(&dir)
            .output()
            .expect("one_node.sh runs");
        assert!(
            o.status.success(),
            "the one-node SLURM did not start: {}{}",
            text(&o.stdout),
            text(&o.stderr)
        );
        Some(Cluster { dir })
    }

    /// A SLURM client command against this cluster.
    fn client(&self, tool: &str, args: &[&str]) -> Output {
        Command::new(tool)
            .args(args)
            .env("SLURM_CONF", self.dir.join("slurm.conf"))
            .output()
            .unwrap_or_else(|e| panic!("{tool} does not run: {e}"))
    }

    /// The daemons' logs, for a failure message.
    fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["slurmctld.log", "slurmd.log"] {
            let t = std::fs::read_to_string(self.dir.join("log").join(f)).unwrap_or_default();
            let tail: Vec<&str> = t.lines().rev().take(15).collect();
            s += &format!("--- {f} (last lines)\n");
            for l in tail.iter().rev() {
                s += l;
                s.push('\n');
            }
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(format!("{ROOT}/tests/slurm/one_node.sh"))
            .arg("stop")
            .arg(&self.dir)
            .output();
    }
}

/// Poll `done` every half second; on timeout, fail saying what was awaited.
fn wait_for(what: &str, limit: Duration, context: impl Fn() -> String, done: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(
            t0.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}\n{}",
            context()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn manifest(dir: &Path) -> Option<serde_json::Value> {
    let t = std::fs::read_to_string(dir.join("manifest.json")).ok()?;
    serde_json::from_str(&t).ok()
}

/// Running, with a checkpoint after step 0: a stop now loses work unless the resume is right.
fn checkpointed_mid_run(task: &Path) -> bool {
    manifest(task).is_some_and(|m| m["status"] == "running" && m["step"].as_u64() > Some(0))
}

/// Four amplitudes of a P16-aggregate shake, two replicas each.
fn write_campaign(d: &Path) -> PathBuf {
    let base = std::fs::read_to_string(format!("{ROOT}/configs/quick/shake.json")).unwrap();
    let aggregate = format!("{ROOT}/configs/perera2016/aggregate.csv");
    for (k, v_max) in ["0.1", "0.2", "0.3", "0.343461"].iter().enumerate() {
        let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
        v["name"] = format!("amp{k}").into();
        v["particles"]["file"] = aggregate.clone().into();
        v["output"] = serde_json::json!({
            "sample_every": 100, "snapshot_every": 1000, "checkpoint_every": 200
        });
        v["protocol"] = serde_json::json!([{ "shake": {
            "v_max": v_max.parse::<f64>().unwrap(), "cycles": 3, "settle_steps": 1000, "seed": 6 + k
        } }]);
        std::fs::write(d.join(format!("amp{k}.json")), v.to_string()).unwrap();
    }
    let c = d.join("campaign.json");
    std::fs::write(
        &c,
        r#"{ "name": "amps", "scenes": ["amp0.json", "amp1.json", "amp2.json", "amp3.json"], "replicas": 2 }"#,
    )
    .unwrap();
    c
}

#[test]
fn a_campaign_runs_as_a_slurm_array_through_a_cancel_and_a_requeue() {
    let Some(cluster) = Cluster::start_or_skip() else {
        return;
    };
    let d = cluster.dir.join("work");
    std::fs::create_dir_all(&d).unwrap();
    let c = write_campaign(&d);
    let cs = c.to_str().unwrap();

    // The reference: the whole campaign as one process.
    let single = d.join("single");
    let o = rubblepile(&[
        "campaign",
        cs,
        "--out",
        single.to_str().unwrap(),
        "--engine",
        "cpu",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = rubblepile(&["report", single.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));

    let out = d.join("array");
    let os = out.to_str().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args([
            "campaign", cs, "--out", os, "--engine", "cpu", "--slurm", "--submit",
        ])
        .env("SLURM_CONF", cluster.dir.join("slurm.conf"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}{}", text(&o.stderr), cluster.logs());
    let said = text(&o.stdout);
    let job = said
        .split("submitted the array as job ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("no job id in: {said}"))
        .to_string();

    let queue = || {
        let q = cluster.client("squeue", &["-h", "-o", "%i %t %r"]);
        text(&q.stdout)
    };
    let context = || {
        let st = rubblepile(&["status", os]);
        let mut logs = String::new();
        for k in 0..4 {
            let l =
                std::fs::read_to_string(out.join(format!("logs/task-{k}.log"))).unwrap_or_default();
            logs += &format!("--- task-{k}.log\n{l}");
        }
        format!(
            "queue:\n{}status:\n{}{logs}{}",
            queue(),
            text(&st.stdout),
            cluster.logs()
        )
    };
    let minutes = |m: u64| Duration::from_secs(60 * m);

    // Task 1 told to stop (what SLURM does before the time limit): it checkpoints, requeues itself.
    let t1 = out.join("task-1");
    wait_for(
        "task 1 to pass its first checkpoint",
        minutes(4),
        context,
        || checkpointed_mid_run(&t1),
    );
    // Not waited for: scancel retries every few seconds while the task is being requeued.
    let mut scancel = Command::new("scancel")
        .args(["--signal=TERM", &format!("{job}_1")])
        .env("SLURM_CONF", cluster.dir.join("slurm.conf"))
        .spawn()
        .expect("scancel runs");
    // Task 2 requeued by the operator.
    let t2 = out.join("task-2");
    wait_for(
        "task 2 to pass its first checkpoint",
        minutes(4),
        context,
        || checkpointed_mid_run(&t2),
    );
    let s = cluster.client("scontrol", &["requeue", &format!("{job}_2")]);
    assert!(s.status.success(), "scontrol requeue: {}", text(&s.stderr));

    // While the array runs, status answers.
    let st = rubblepile(&["status", os]);
    assert!(st.status.success(), "{}", text(&st.stderr));
    assert!(
        text(&st.stdout).contains("4 tasks of campaign amps"),
        "{}",
        text(&st.stdout)
    );

    wait_for(
        "the array and the merge to leave the queue",
        minutes(8),
        context,
        || {
            let q = queue();
            assert!(
                !q.contains("DependencyNeverSatisfied"),
                "the merge will never run: {q}\n{}",
                context()
            );
            q.trim().is_empty()
        },
    );

    let _ = scancel.kill();
    let _ = scancel.wait();
    for (k, words) in [
        (1, ["interrupt:", "resuming"]),
        (2, ["interrupt:", "resuming"]),
    ] {
        let log = std::fs::read_to_string(out.join(format!("logs/task-{k}.log"))).unwrap();
        for w in words {
            assert!(log.contains(w), "task-{k}.log lacks {w:?}:\n{log}");
        }
    }
    let st = rubblepile(&["status", os]);
    assert!(
        text(&st.stdout).contains("4 tasks of campaign amps: 4 complete; 12000 of 12000 steps"),
        "{}",
        text(&st.stdout)
    );
    let merge_log = std::fs::read_to_string(out.join("logs/report.log")).unwrap_or_default();
    assert!(
        merge_log.contains("merged 4 tasks"),
        "report.log:\n{merge_log}\n{}",
        context()
    );

    assert_eq!(
        std::fs::read(out.join("series.csv")).unwrap(),
        std::fs::read(single.join("series.csv")).unwrap(),
        "the merged series differs from the single process's"
    );
    let (a, b) = (
        files(&single.join("snapshots")),
        files(&out.join("snapshots")),
    );
    assert_eq!(a.len(), 8 * 4, "four snapshots of each of eight scenes");
    for (name, bytes) in &a {
        assert!(
            b.get(name) == Some(bytes),
            "snapshot {} differs",
            name.display()
        );
    }
    let (a, b) = (files(&single.join("report")), files(&out.join("report")));
    assert_eq!(a.len(), b.len(), "report file count");
    for (name, bytes) in &a {
        assert!(
            b.get(name) == Some(bytes),
            "report file {} differs",
            name.display()
        );
    }
}
