//! The command line as a user meets it: exit codes, messages, run directories, resume.
mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rubblepile(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(args)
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
    common::scratch("cli", name)
}

/// `run SCENE --out OUT --engine cpu`
fn cpu_run_args<'a>(scene: &'a Path, out: &'a Path) -> Vec<&'a str> {
    let (scene, out) = (scene.to_str().unwrap(), out.to_str().unwrap());
    vec!["run", scene, "--out", out, "--engine", "cpu"]
}

/// `rubblepile run SCENE --out OUT --engine cpu --quiet EXTRA...`
fn run_cpu(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = cpu_run_args(scene, out);
    args.push("--quiet");
    args.extend_from_slice(extra);
    rubblepile(&args)
}

/// The fields of each row of a CSV text, header skipped.
fn csv_rows(text: &str) -> Vec<Vec<&str>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect()
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()))
}

/// A small gravitating cluster that collides within the run, with checkpoints every 100 steps.
fn write_scene(dir: &Path) -> PathBuf {
    let scene = r#"{ "name": "tiny", "dt": 0.05, "gravity": { "G": 6.674e-8 },
      "contact": { "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5, "mu_s": 0.7, "mu_r": 0.1 },
      "species": [ { "name": "small", "count": 20, "radius": 40.0, "density": 3000.0 },
                   { "name": "large", "count": 10, "radius": 80.0, "density": 3000.0 } ],
      "particles": { "generator": "random_cube", "side": 520.0, "seed": 2 },
      "protocol": [ { "settle": { "steps": 300 } },
                    { "shake": { "v_max": 3.0, "cycles": 2, "settle_steps": 150, "seed": 9 } } ],
      "output": { "sample_every": 50, "snapshot_every": 300, "checkpoint_every": 100 } }"#;
    let p = dir.join("tiny.json");
    std::fs::write(&p, scene).unwrap();
    p
}

#[test]
fn params_reproduce_the_p16_numbers() {
    let o = rubblepile(&["params", "../configs/perera2016/formation.json"]);
    let o = if o.status.success() {
        o
    } else {
        rubblepile(&["params", "configs/perera2016/formation.json"])
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let ll = out
        .lines()
        .find(|l| l.trim_start().starts_with("large-large"))
        .expect("an L-L row");
    let cols: Vec<&str> = ll.split_whitespace().collect();
    assert_eq!(cols[5], "33.7", "damped L-L steps per contact: {ll}");
    assert_eq!(cols[6], "30.0", "undamped L-L steps per contact: {ll}");
    let ss = out
        .lines()
        .find(|l| l.trim_start().starts_with("small-small"))
        .unwrap();
    assert_eq!(ss.split_whitespace().nth(5), Some("11.9"));
    assert!(out.contains("3.6191e12 kg"), "total mass: {out}");
    // A third of the small-small oscillation period (2 x 11.9 steps) is 7.9 steps.
    assert!(
        out.contains("these contacts allow at most 7"),
        "largest gravity interval: {out}"
    );
    // The default skin: a tenth of the 40 m small radius.
    assert!(
        out.contains("contact.skin 4 m: Verlet lists"),
        "skin line: {out}"
    );
}

#[test]
fn run_writes_a_complete_run_directory_and_refuses_to_overwrite() {
    let d = scratch("run");
    let scene = write_scene(&d);
    let out = d.join("out");
    let o = run_cpu(&scene, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: serde_json::Value =
        serde_json::from_str(&read(out.join("manifest.json"))).unwrap();
    assert_eq!(manifest["status"], "complete");
    assert_eq!(manifest["step"], 600);
    let series = read(out.join("series.csv"));
    assert_eq!(
        series.lines().count(),
        1 + 600 / 50 + 1,
        "header + one row per 50 steps from 0 to 600"
    );
    assert!(out.join("snapshots/tiny-0000000600.csv").is_file());

    let again = run_cpu(&scene, &out, &[]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    let forced = run_cpu(&scene, &out, &["--force"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
}

#[test]
fn a_run_without_a_terminal_logs_progress_lines() {
    // The test harness pipes stderr, as nohup or a batch queue would: a bar would draw nothing.
    let d = scratch("progress");
    let scene = write_scene(&d);
    let out = d.join("out");
    let o = rubblepile(&cpu_run_args(&scene, &out));
    assert!(o.status.success(), "{}", stderr(&o));
    let log = stderr(&o);
    assert!(log.contains("progress: step 0 of 600 (0.0%)"), "{log}");
    assert!(log.contains("done: step 600 of 600 (100.0%)"), "{log}");
    assert!(log.contains("steps/s"), "{log}");
    assert!(log.contains("tiny: shakes at v_max 3.0000 m/s = "), "{log}");

    let quiet = run_cpu(&scene, &out, &["--force"]);
    assert!(quiet.status.success(), "{}", stderr(&quiet));
    assert!(!stderr(&quiet).contains("progress:"), "{}", stderr(&quiet));
}

#[test]
fn an_interrupted_run_checkpoints_where_it_stopped_and_resumes_to_the_same_bits() {
    use std::io::{BufRead, BufReader};
    let d = scratch("interrupt");
    // The tiny scene, long enough (some seconds) to be interrupted mid-way; stops 10,000 steps
    // apart, so the driver's own rate-sized advances decide where the interrupt lands.
    let text = read(write_scene(&d))
        .replace(
            r#"{ "settle": { "steps": 300 } }"#,
            r#"{ "settle": { "steps": 40000 } }"#,
        )
        .replace(r#""settle_steps": 150"#, r#""settle_steps": 20000"#)
        .replace(
            r#""snapshot_every": 300, "checkpoint_every": 100"#,
            r#""snapshot_every": 80000, "checkpoint_every": 40000"#,
        )
        .replace(r#""sample_every": 50"#, r#""sample_every": 10000"#);
    let scene = d.join("long.json");
    std::fs::write(&scene, text).unwrap();
    let whole = d.join("whole");
    let o = run_cpu(&scene, &whole, &[]);
    assert!(o.status.success(), "{}", stderr(&o));

    let cut = d.join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(cpu_run_args(&scene, &cut))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut log = String::new();
    while !log.contains("progress: step 0") {
        assert!(
            err.read_line(&mut log).unwrap() > 0,
            "no progress line: {log}"
        );
    }
    // While it runs, the manifest names the newest checkpoint; interrupt once the first is there.
    let started = std::time::Instant::now();
    loop {
        let m: serde_json::Value =
            serde_json::from_str(&read(cut.join("manifest.json"))).unwrap_or_default();
        if m["step"] == 40000 {
            assert_eq!(m["status"], "running");
            break;
        }
        assert!(
            started.elapsed().as_secs() < 60,
            "no checkpoint in the manifest: {m}"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    std::io::Read::read_to_string(&mut err, &mut log).unwrap();
    assert_eq!(status.code(), Some(130), "{log}");
    let at: u64 = log
        .split("interrupted at step ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no interrupt message: {log}"));
    assert!((40000..80000).contains(&at), "stopped at {at}: {log}");
    assert!(cut.join(format!("checkpoint/step-{at:012}.ckpt")).is_file());
    let manifest: serde_json::Value =
        serde_json::from_str(&read(cut.join("manifest.json"))).unwrap();
    assert_eq!(manifest["status"], "interrupted");
    assert_eq!(manifest["step"], at);

    let r = run_cpu(&scene, &cut, &["--resume"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains(&format!("resuming {} at step {at}", cut.display())),
        "{}",
        stderr(&r)
    );
    for f in ["snapshots/tiny-0000080000.csv", "series.csv"] {
        assert_eq!(read(cut.join(f)), read(whole.join(f)), "{f}");
    }
}

#[test]
fn resume_from_an_older_checkpoint_ends_with_the_same_bits() {
    let d = scratch("resume");
    let scene = write_scene(&d);
    let out = d.join("out");
    let o = run_cpu(&scene, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let final_snapshot = read(out.join("snapshots/tiny-0000000600.csv"));
    let final_series = read(out.join("series.csv"));

    // Simulate a kill after step 500: drop the final checkpoint and corrupt nothing else.
    std::fs::remove_file(out.join("checkpoint/step-000000000600.ckpt")).unwrap();
    std::fs::remove_file(out.join("snapshots/tiny-0000000600.csv")).unwrap();
    let r = run_cpu(&scene, &out, &["--resume"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("resuming"), "{}", stderr(&r));
    assert_eq!(
        read(out.join("snapshots/tiny-0000000600.csv")),
        final_snapshot
    );
    assert_eq!(read(out.join("series.csv")), final_series);
}

#[test]
fn a_run_carried_as_manifest_series_and_checkpoint_resumes_to_the_same_bits() {
    // A run directory carried to another machine as README.md says: the manifest, the series
    // and one checkpoint in checkpoint/, no snapshot folder.
    let d = scratch("carried");
    let scene = write_scene(&d);
    let out = d.join("out");
    assert!(run_cpu(&scene, &out, &[]).status.success());
    let final_snapshot = read(out.join("snapshots/tiny-0000000600.csv"));
    let final_series = read(out.join("series.csv"));
    let carried = d.join("carried");
    std::fs::create_dir_all(&carried).unwrap();
    for f in ["manifest.json", "series.csv"] {
        std::fs::copy(out.join(f), carried.join(f)).unwrap();
    }
    let older = out.join("checkpoint/step-000000000500.ckpt");
    assert!(older.is_file(), "the scene checkpoints at step 500");
    std::fs::create_dir_all(carried.join("checkpoint")).unwrap();
    std::fs::copy(&older, carried.join("checkpoint/step-000000000500.ckpt")).unwrap();
    let r = run_cpu(&scene, &carried, &["--resume"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        read(carried.join("snapshots/tiny-0000000600.csv")),
        final_snapshot
    );
    assert_eq!(read(carried.join("series.csv")), final_series);
    // Its snapshots begin at step 600, after the series does: the report's shell table counts
    // from the series' start, as the whole run's report counts from its step-0 snapshot.
    for dir in [&out, &carried] {
        let r = rubblepile(&["report", dir.to_str().unwrap()]);
        assert!(r.status.success(), "{}", stderr(&r));
    }
    assert_eq!(
        read(carried.join("report/shells.csv")),
        read(out.join("report/shells.csv"))
    );
}

#[test]
fn report_without_snapshots_draws_from_the_series() {
    let d = scratch("report-series");
    let scene = write_scene(&d);
    let out = d.join("out");
    assert!(run_cpu(&scene, &out, &[]).status.success());
    let full = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(full.status.success(), "{}", stderr(&full));
    let shells = read(out.join("report/shells.csv"));
    // The same run carried without its snapshots: the series' first and last samples are the
    // steps of the first and last snapshots, so the shell table is the same.
    std::fs::remove_dir_all(out.join("snapshots")).unwrap();
    std::fs::remove_dir_all(out.join("report")).unwrap();
    let r = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("no snapshots"), "{}", stderr(&r));
    assert_eq!(read(out.join("report/shells.csv")), shells);
    for f in ["ks.svg", "shells-tiny.svg"] {
        assert!(read(out.join("report").join(f)).contains("<svg"), "{f}");
    }
    assert!(!out.join("report/histograms-tiny.svg").exists());
}

#[test]
fn a_corrupted_newest_checkpoint_falls_back_to_the_previous_one() {
    let d = scratch("corrupt");
    let scene = write_scene(&d);
    let out = d.join("out");
    assert!(run_cpu(&scene, &out, &[]).status.success());
    let final_snapshot = read(out.join("snapshots/tiny-0000000600.csv"));
    let newest = out.join("checkpoint/step-000000000600.ckpt");
    let bytes = std::fs::read(&newest).unwrap();
    std::fs::write(&newest, &bytes[..bytes.len() / 2]).unwrap();
    let r = run_cpu(&scene, &out, &["--resume"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("checksum"),
        "the skipped checkpoint is reported: {}",
        stderr(&r)
    );
    assert_eq!(
        read(out.join("snapshots/tiny-0000000600.csv")),
        final_snapshot
    );
}

#[test]
fn resume_with_a_different_config_is_refused() {
    let d = scratch("resume-other");
    let scene = write_scene(&d);
    let out = d.join("out");
    assert!(run_cpu(&scene, &out, &[]).status.success());
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("\"seed\": 9", "\"seed\": 10");
    std::fs::write(&scene, text).unwrap();
    let r = run_cpu(&scene, &out, &["--resume"]);
    assert!(!r.status.success());
    assert!(stderr(&r).contains("config differs"), "{}", stderr(&r));
}

#[test]
fn bad_paths_get_one_clear_sentence() {
    let r = rubblepile(&[
        "run",
        "/no/such/scene.json",
        "--out",
        "/tmp/x",
        "--engine",
        "cpu",
    ]);
    assert!(!r.status.success());
    assert!(
        stderr(&r).contains("cannot read the scene file"),
        "{}",
        stderr(&r)
    );
    let d = scratch("notrun");
    let r = rubblepile(&[
        "run",
        write_scene(&d).to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
        "--engine",
        "cpu",
        "--resume",
    ]);
    assert!(!r.status.success());
    assert!(
        stderr(&r).contains("not a rubblepile run directory"),
        "{}",
        stderr(&r)
    );
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{ \"name\": ").unwrap();
    let r = rubblepile(&["params", bad.to_str().unwrap()]);
    assert!(!r.status.success());
    assert!(stderr(&r).contains("bad.json"), "{}", stderr(&r));
}

#[test]
fn validate_prints_a_table_and_json() {
    let d = scratch("validate");
    let json = d.join("v.json");
    let o = rubblepile(&[
        "validate",
        "--engine",
        "cpu",
        "--case",
        "head_on",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("| head_on | L-L eps_n at dt |"));
    let checks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    assert_eq!(checks.as_array().unwrap().len(), 15);
    let r = rubblepile(&["validate", "--case", "nonsense"]);
    assert!(!r.status.success());
    assert!(stderr(&r).contains("no validation case named"));
}

/// End to end: a two-scene campaign through run, kill, resume and report.
#[test]
fn campaign_run_kill_resume_report() {
    let d = scratch("campaign");
    let a = write_scene(&d);
    let b_text = std::fs::read_to_string(&a)
        .unwrap()
        .replace("\"name\": \"tiny\"", "\"name\": \"tiny2\"")
        .replace("\"seed\": 2 }", "\"seed\": 3 }")
        .replace("\"v_max\": 3.0", "\"v_max\": 1.5")
        .replace(
            "\"mu_s\": 0.7, \"mu_r\": 0.1",
            "\"mu_s\": 0.0, \"mu_r\": 0.0",
        );
    assert!(b_text.contains("\"v_max\": 1.5") && b_text.contains("\"mu_s\": 0.0"));
    std::fs::write(d.join("tiny2.json"), b_text).unwrap();
    std::fs::write(
        d.join("campaign.json"),
        r#"{ "name": "two", "scenes": ["tiny.json", "tiny2.json"] }"#,
    )
    .unwrap();
    let camp = d.join("campaign.json");
    let out = d.join("out");
    let args = |extra: &[&str]| {
        let mut v = vec![
            "campaign",
            camp.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--engine",
            "cpu",
            "--quiet",
        ];
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        rubblepile(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let finals: Vec<String> = ["tiny", "tiny2"]
        .iter()
        .map(|n| read(out.join(format!("snapshots/{n}-0000000600.csv"))))
        .collect();
    assert_ne!(finals[0], finals[1]);

    // The kill: the final checkpoint and snapshots are gone; resume from step 500.
    std::fs::remove_file(out.join("checkpoint/step-000000000600.ckpt")).unwrap();
    for n in ["tiny", "tiny2"] {
        std::fs::remove_file(out.join(format!("snapshots/{n}-0000000600.csv"))).unwrap();
    }
    let r = run(&["--resume"]);
    assert!(r.status.success(), "{}", stderr(&r));
    for (k, n) in ["tiny", "tiny2"].iter().enumerate() {
        assert_eq!(
            read(out.join(format!("snapshots/{n}-0000000600.csv"))),
            finals[k],
            "scene {n} after resume"
        );
    }

    let rep = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(rep.status.success(), "{}", stderr(&rep));
    for f in [
        "shells.md",
        "shells.csv",
        "ks.svg",
        "shells-tiny.svg",
        "histograms-tiny2.svg",
        "tracks-tiny.svg",
        "tiny-end-cut.png",
        "tiny2-start-outside.png",
        "vtk/tiny.pvd",
        "amplitude.svg",
    ] {
        assert!(
            out.join("report").join(f).is_file(),
            "report/{f} is missing"
        );
    }
    // The shell table adds up: every shell of a 30-particle scene holds 3 particles.
    let csv = read(out.join("report/shells.csv"));
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 20);
    for r in &rows {
        assert_eq!(r[4], "3", "particles per shell: {r:?}");
        assert!(r[3].parse::<u64>().unwrap() <= 3);
    }
    let small_total: u64 = rows
        .iter()
        .filter(|r| r[0] == "tiny")
        .map(|r| r[3].parse::<u64>().unwrap())
        .sum();
    assert_eq!(small_total, 20, "all 20 small particles are in some shell");
    // Two amplitudes, one with friction: the campaign's sorting-against-amplitude summary.
    let amp = read(out.join("report/amplitude.csv"));
    let amp = csv_rows(&amp);
    assert_eq!(amp.len(), 2, "{amp:?}");
    assert_eq!((amp[0][0], amp[0][1], amp[0][4]), ("tiny", "3", "true"));
    assert_eq!((amp[1][0], amp[1][1], amp[1][4]), ("tiny2", "1.5", "false"));
    for r in &amp {
        let (v, v_esc, pct): (f64, f64, f64) = (
            r[1].parse().unwrap(),
            r[2].parse().unwrap(),
            r[3].parse().unwrap(),
        );
        assert!(
            v_esc > 0.0 && (pct - 100.0 * v / v_esc).abs() < 1e-3,
            "{r:?}"
        );
    }

    let bad = rubblepile(&["report", d.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(
        stderr(&bad).contains("not a rubblepile run directory"),
        "{}",
        stderr(&bad)
    );
    std::fs::write(
        d.join("bad_campaign.json"),
        r#"{ "name": "x", "scenes": [] }"#,
    )
    .unwrap();
    let bc = rubblepile(&[
        "campaign",
        d.join("bad_campaign.json").to_str().unwrap(),
        "--out",
        d.join("o2").to_str().unwrap(),
    ]);
    assert!(!bc.status.success());
    assert!(stderr(&bc).contains("`scenes`"), "{}", stderr(&bc));
}

#[test]
fn replicas_run_with_other_seeds_and_report_a_spread() {
    let d = scratch("replicas");
    write_scene(&d);
    std::fs::write(
        d.join("campaign.json"),
        r#"{ "name": "rep", "scenes": ["tiny.json"], "replicas": 3 }"#,
    )
    .unwrap();
    let out = d.join("out");
    let o = rubblepile(&[
        "campaign",
        d.join("campaign.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "cpu",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let snaps: Vec<String> = (0..3)
        .map(|r| {
            std::fs::read_to_string(out.join(format!("snapshots/tiny-r{r}-0000000600.csv")))
                .unwrap()
        })
        .collect();
    assert_ne!(snaps[0], snaps[1], "replicas draw other shakes");
    assert_ne!(snaps[1], snaps[2]);
    let rep = rubblepile(&["report", out.to_str().unwrap()]);
    assert!(rep.status.success(), "{}", stderr(&rep));
    let md = read(out.join("report/shells.md"));
    assert!(
        md.contains("tiny (3 replicas)") && md.contains("+-"),
        "{md}"
    );
}

/// Without a usable XDG_RUNTIME_DIR (servers, batch jobs) adapter queries print no Mesa "error".
#[test]
fn info_without_a_runtime_dir_prints_no_error() {
    for dir in [None, Some("/nonexistent-runtime-dir")] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_rubblepile"));
        cmd.arg("info");
        match dir {
            None => cmd.env_remove("XDG_RUNTIME_DIR"),
            Some(d) => cmd.env("XDG_RUNTIME_DIR", d),
        };
        let out = cmd.output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stderr).to_lowercase()
            + &String::from_utf8_lossy(&out.stdout).to_lowercase();
        assert!(!text.contains("xdg_runtime_dir"), "{text}");
    }
}
