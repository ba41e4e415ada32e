//! A campaign split into tasks, without a scheduler: each task run by hand gives its scenes the
//! bits of the single-process campaign, the merge gives its report, a complete task is left
//! alone, a killed one resumes, and a damaged one is named while the others go on.
mod common;

use common::files;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rubblepile(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("tasks", name)
}

/// Three small gravitating clusters (other seeds and amplitudes), two replicas each.
fn write_campaign(d: &Path) -> PathBuf {
    for (k, (seed, v_max)) in [(2, 3.0), (5, 1.5), (7, 2.0)].iter().enumerate() {
        let scene = format!(
            r#"{{ "name": "c{k}", "dt": 0.05, "gravity": {{ "G": 6.674e-8 }},
      "contact": {{ "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": 0.7, "mu_r": 0.1 }},
      "species": [ {{ "name": "small", "count": 20, "radius": 40.0, "density": 3000.0 }},
                   {{ "name": "large", "count": 10, "radius": 80.0, "density": 3000.0 }} ],
      "particles": {{ "generator": "random_cube", "side": 520.0, "seed": {seed} }},
      "protocol": [ {{ "settle": {{ "steps": 300 }} }},
                    {{ "shake": {{ "v_max": {v_max}, "cycles": 2, "settle_steps": 150, "seed": 9 }} }} ],
      "output": {{ "sample_every": 50, "snapshot_every": 300, "checkpoint_every": 100 }} }}"#
        );
        std::fs::write(d.join(format!("c{k}.json")), scene).unwrap();
    }
    let c = d.join("campaign.json");
    std::fs::write(
        &c,
        r#"{ "name": "three", "scenes": ["c0.json", "c1.json", "c2.json"], "replicas": 2 }"#,
    )
    .unwrap();
    c
}

fn campaign(c: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "campaign",
        c.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "cpu",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    rubblepile(&args)
}

#[test]
fn tasks_run_apart_merge_to_the_single_process_campaign() {
    let d = scratch("merge");
    let c = write_campaign(&d);
    let single = d.join("single");
    let o = campaign(&c, &single, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = rubblepile(&["report", single.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));

    // 3 files on 2 tasks: task 0 runs c0 (both replicas), task 1 c1 and c2.
    let split = d.join("split");
    for k in ["1", "0"] {
        let o = campaign(&c, &split, &["--tasks", "2", "--task", k]);
        assert!(o.status.success(), "task {k}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("task {k} of 2")),
            "{}",
            stderr(&o)
        );
    }
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(split.join("tasks.json")).unwrap()).unwrap();
    assert_eq!(
        plan["task_scenes"],
        serde_json::json!([["c0-r0", "c0-r1"], ["c1-r0", "c1-r1", "c2-r0", "c2-r1"]])
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(split.join("task-1/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["task"], serde_json::json!({ "index": 1, "count": 2 }));

    let st = rubblepile(&["status", split.to_str().unwrap()]);
    assert!(st.status.success(), "{}", stderr(&st));
    let text = stdout(&st);
    assert!(
        text.contains("task   0  complete: step 600 of 600"),
        "{text}"
    );
    assert!(text.contains("[c1-r0, c1-r1, c2-r0, c2-r1]"), "{text}");
    assert!(
        text.contains("2 tasks of campaign three: 2 complete; 1200 of 1200 steps"),
        "{text}"
    );

    let r = rubblepile(&["report", split.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("merged 2 tasks"), "{}", stderr(&r));
    assert_eq!(
        std::fs::read(split.join("series.csv")).unwrap(),
        std::fs::read(single.join("series.csv")).unwrap(),
        "merged series"
    );
    let (a, b) = (
        files(&single.join("snapshots")),
        files(&split.join("snapshots")),
    );
    assert_eq!(a.len(), 6 * 3, "three snapshots per scene");
    assert!(a == b, "merged snapshots differ from the single process's");
    let (a, b) = (files(&single.join("report")), files(&split.join("report")));
    assert!(a.len() > 40, "{} report files", a.len());
    for (name, bytes) in &a {
        assert!(
            b.get(name) == Some(bytes),
            "report file {} differs or is missing",
            name.display()
        );
    }
    assert_eq!(a.len(), b.len());
    // A second report merges again, to the same files.
    let r = rubblepile(&["report", split.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(files(&split.join("report")) == b);
}

#[test]
fn a_complete_task_is_left_alone_and_a_killed_one_resumes() {
    let d = scratch("idempotent");
    let c = write_campaign(&d);
    let out = d.join("out");
    let o = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "2", "--resume-or-start"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let before = files(&out.join("task-2"));

    let again = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "2", "--resume-or-start"],
    );
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stdout(&again).contains("is complete (600 steps"),
        "{}",
        stdout(&again)
    );
    assert!(
        files(&out.join("task-2")) == before,
        "a complete task was touched"
    );

    // Killed after its checkpoint at step 500: the newest checkpoint and final snapshots are gone
    // and the manifest still says running.
    let t = out.join("task-2");
    std::fs::remove_file(t.join("checkpoint/step-000000000600.ckpt")).unwrap();
    for n in ["c2-r0", "c2-r1"] {
        std::fs::remove_file(t.join(format!("snapshots/{n}-0000000600.csv"))).unwrap();
    }
    let m = std::fs::read_to_string(t.join("manifest.json"))
        .unwrap()
        .replace("\"complete\"", "\"running\"");
    std::fs::write(t.join("manifest.json"), m).unwrap();
    let r = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "2", "--resume-or-start"],
    );
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("at step 500 of 600"), "{}", stderr(&r));
    let after = files(&t);
    for (name, bytes) in &before {
        if name.starts_with("snapshots") || name.ends_with("series.csv") {
            assert!(
                after.get(name) == Some(bytes),
                "{} after the resume",
                name.display()
            );
        }
    }

    // Killed before its first checkpoint: started again from step 0.
    let t1 = out.join("task-1");
    let o = campaign(&c, &out, &["--tasks", "3", "--task", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let done = files(&t1);
    std::fs::remove_dir_all(t1.join("checkpoint")).unwrap();
    std::fs::create_dir_all(t1.join("checkpoint")).unwrap();
    let m = std::fs::read_to_string(t1.join("manifest.json"))
        .unwrap()
        .replace("\"complete\"", "\"running\"");
    std::fs::write(t1.join("manifest.json"), m).unwrap();
    let s = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "1", "--resume-or-start"],
    );
    assert!(s.status.success(), "{}", stderr(&s));
    assert!(!stderr(&s).contains("resuming"), "{}", stderr(&s));
    let again = files(&t1);
    for (name, bytes) in &done {
        if name.starts_with("snapshots") || name.ends_with("series.csv") {
            assert!(
                again.get(name) == Some(bytes),
                "{} after the restart",
                name.display()
            );
        }
    }

    // The directory is not a run directory to overwrite.
    let whole = campaign(&c, &out, &["--force"]);
    assert!(!whole.status.success());
    assert!(
        stderr(&whole).contains("holds a campaign split into tasks"),
        "{}",
        stderr(&whole)
    );
    assert!(out.join("task-2/manifest.json").exists());

    // Another split of the same directory is refused.
    let other = campaign(&c, &out, &["--tasks", "2", "--task", "0"]);
    assert!(!other.status.success());
    assert!(
        stderr(&other).contains("was split into 3 tasks"),
        "{}",
        stderr(&other)
    );
}

#[test]
fn a_damaged_task_is_named_and_the_others_go_on() {
    let d = scratch("damaged");
    let c = write_campaign(&d);
    let out = d.join("out");
    let o = campaign(&c, &out, &["--tasks", "3", "--task", "0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir_all(out.join("task-1")).unwrap();
    std::fs::write(out.join("task-1/manifest.json"), "{ \"status\": \"runn").unwrap();

    let bad = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "1", "--resume-or-start"],
    );
    assert!(!bad.status.success());
    let e = stderr(&bad);
    assert!(e.contains("task 1 of 3") && e.contains("damaged"), "{e}");
    assert!(e.contains("task-1"), "{e}");

    let good = campaign(
        &c,
        &out,
        &["--tasks", "3", "--task", "2", "--resume-or-start"],
    );
    assert!(good.status.success(), "{}", stderr(&good));

    let st = rubblepile(&["status", out.to_str().unwrap()]);
    assert!(st.status.success(), "{}", stderr(&st));
    let text = stdout(&st);
    assert!(text.contains("task   1  damaged:"), "{text}");
    assert!(text.contains("task   2  complete"), "{text}");
    assert!(
        text.contains("2 complete, 1 damaged; 1200 of 1800 steps"),
        "{text}"
    );

    let rep = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(!rep.status.success());
    assert!(stderr(&rep).contains("task 1 ("), "{}", stderr(&rep));

    // A task that has not started yet is named too.
    std::fs::remove_dir_all(out.join("task-1")).unwrap();
    let st = rubblepile(&["status", out.to_str().unwrap()]);
    assert!(
        stdout(&st).contains("task   1  not started: step 0 of 600"),
        "{}",
        stdout(&st)
    );
    let rep = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(
        stderr(&rep).contains("task 1 has not started"),
        "{}",
        stderr(&rep)
    );
}

#[test]
fn slurm_scripts_say_what_the_flags_say_and_nothing_more() {
    let d = scratch("scripts");
    let c = write_campaign(&d);
    let out = d.join("out");
    let o = campaign(
        &c,
        &out,
        &[
            "--slurm",
            "--gpus-per-task",
            "1",
            "--time",
            "1-00:00:00",
            "--partition",
            "gpu",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("sbatch --dependency=afterok:"),
        "{}",
        stdout(&o)
    );
    let array = std::fs::read_to_string(out.join("campaign.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-2",
        "#SBATCH --requeue",
        "#SBATCH --signal=TERM@120",
        "#SBATCH --gpus-per-task=1",
        "#SBATCH --time=1-00:00:00",
        "#SBATCH --partition=gpu",
        "--tasks 3 --task \"$SLURM_ARRAY_TASK_ID\" --engine cpu --resume-or-start",
        "scontrol requeue",
    ] {
        assert!(
            array.contains(line),
            "campaign.sbatch lacks {line:?}:\n{array}"
        );
    }
    assert!(!array.contains("--account"), "{array}");
    let merge = std::fs::read_to_string(out.join("report.sbatch")).unwrap();
    assert!(merge.contains("report '"), "{merge}");
    assert!(merge.contains("#SBATCH --partition=gpu"), "{merge}");
    let st = rubblepile(&["status", out.to_str().unwrap()]);
    assert!(stdout(&st).contains("3 not started"), "{}", stdout(&st));

    let too_many = campaign(&c, &d.join("o2"), &["--slurm", "--tasks", "7"]);
    assert!(!too_many.status.success());
    assert!(
        stderr(&too_many).contains("more than the campaign's 6 scenes"),
        "{}",
        stderr(&too_many)
    );
    let bad_time = campaign(&c, &d.join("o3"), &["--slurm", "--time", "two days"]);
    assert!(!bad_time.status.success());
    assert!(
        stderr(&bad_time).contains("not a SLURM time limit"),
        "{}",
        stderr(&bad_time)
    );
}

#[test]
fn a_split_checks_all_scenes_together_and_never_takes_over_a_run() {
    let d = scratch("together");
    let c = write_campaign(&d);
    // Another dt in one scene file: the single process refuses the campaign, so does a split.
    let c2 = std::fs::read_to_string(d.join("c2.json"))
        .unwrap()
        .replace("\"dt\": 0.05", "\"dt\": 0.04");
    std::fs::write(d.join("c2.json"), c2).unwrap();
    let o = campaign(&c, &d.join("split"), &["--tasks", "3", "--task", "0"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("an ensemble shares one dt"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("split/task-0").exists());

    // A directory that holds a single-process run is not split into.
    let d = scratch("takeover");
    let c = write_campaign(&d);
    let out = d.join("out");
    let o = campaign(&c, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = campaign(&c, &out, &["--tasks", "3", "--task", "0"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("holds a run"), "{}", stderr(&o));
    assert!(!out.join("tasks.json").exists());

    // Killed before its first manifest (only the empty folders): --resume-or-start starts it.
    let t = d.join("split2/task-1");
    std::fs::create_dir_all(t.join("snapshots")).unwrap();
    std::fs::create_dir_all(t.join("checkpoint")).unwrap();
    let o = campaign(
        &c,
        &d.join("split2"),
        &["--tasks", "3", "--task", "1", "--resume-or-start"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(t.join("manifest.json").exists());
}

/// A campaign whose tasks write different series columns (a tree scene held to a tolerance adds
/// its measured error; a direct-sum scene has none) merges to the single process's series, the
/// direct scene's tree-error fields left empty as one run leaves them.
#[test]
fn tasks_with_tree_and_direct_scenes_merge_to_the_single_process_series() {
    let d = scratch("tree-direct");
    for (k, gravity) in [
        (0, r#"{ "G": 6.674e-8 }"#),
        (
            1,
            r#"{ "G": 6.674e-8, "method": "tree", "tolerance": 1e-2 }"#,
        ),
    ] {
        let scene = format!(
            r#"{{ "name": "g{k}", "dt": 0.05, "gravity": {gravity},
      "contact": {{ "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": 0.0, "mu_r": 0.0 }},
      "species": [ {{ "name": "small", "count": 20, "radius": 40.0, "density": 3000.0 }},
                   {{ "name": "large", "count": 10, "radius": 80.0, "density": 3000.0 }} ],
      "particles": {{ "generator": "random_cube", "side": 520.0, "seed": {} }},
      "protocol": [ {{ "settle": {{ "steps": 200 }} }} ],
      "output": {{ "sample_every": 50, "snapshot_every": 200, "checkpoint_every": 100 }} }}"#,
            3 + k
        );
        std::fs::write(d.join(format!("g{k}.json")), scene).unwrap();
    }
    let c = d.join("campaign.json");
    std::fs::write(
        &c,
        r#"{ "name": "mixed", "scenes": ["g0.json", "g1.json"] }"#,
    )
    .unwrap();
    let single = d.join("single");
    let o = campaign(&c, &single, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let split = d.join("split");
    for k in ["0", "1"] {
        let o = campaign(&c, &split, &["--tasks", "2", "--task", k]);
        assert!(o.status.success(), "task {k}: {}", stderr(&o));
    }
    let header = |p: PathBuf| {
        let text = std::fs::read_to_string(p).unwrap();
        text.lines().next().unwrap().to_string()
    };
    let (h0, h1) = (
        header(split.join("task-0/series.csv")),
        header(split.join("task-1/series.csv")),
    );
    assert!(
        !h0.contains("tree_error") && h1.ends_with(",tree_error"),
        "the tasks write different columns: {h0} / {h1}"
    );
    let r = rubblepile(&["report", split.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    let merged = std::fs::read_to_string(split.join("series.csv")).unwrap();
    assert_eq!(
        merged,
        std::fs::read_to_string(single.join("series.csv")).unwrap(),
        "merged series"
    );
    let tree_rows = merged
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("1,") && !l.ends_with(','))
        .count();
    assert!(tree_rows >= 5, "the tree scene's errors are kept: {merged}");
}
