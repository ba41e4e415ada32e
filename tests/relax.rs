//! The `relax` protocol step: a settle that stops a scene whenever its kinetic energy has
//! passed a peak. It must drain a shaken pile's motion far faster than a plain settle, resume to
//! the same bits from a checkpoint between two looks, give the CPU's bits on the GPU, and
//! refuse a bad `check_every` with its field named, and scenes that would look at other cadences.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The bench's settled 1000-particle pile (G x 100), shaken at `v_max`, then `then` for 1000
/// steps (a `relax` or `settle` step's JSON body).
fn shaken_pile(then: &str, checkpoint_every: u64) -> String {
    let json = common::bench_pile_json()
        .replace(
            r#"[ { "settle": { "steps": 60000 } } ]"#,
            &format!(
                r#"[ {{ "shake": {{ "v_max": 0.5, "cycles": 1, "settle_steps": 10, "seed": 3 }} }}, {then} ]"#
            ),
        )
        .replace(
            r#"{ "sample_every": 1000, "snapshot_every": 60000 }"#,
            &format!(
                r#"{{ "sample_every": 10, "snapshot_every": 1010, "checkpoint_every": {checkpoint_every} }}"#
            ),
        );
    assert!(
        json.contains("\"shake\"") && json.contains("1010"),
        "the bench pile's config has the lines this test replaces"
    );
    json
}

fn run(scene: &str, dir: &Path, engine: &str, extra: &[&str]) -> std::process::Output {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("scene.json");
    std::fs::write(&path, scene).unwrap();
    Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(dir.join("out"))
        .args(["--engine", engine])
        .args(extra)
        .output()
        .unwrap()
}

fn ran(scene: &str, dir: &Path, engine: &str) -> PathBuf {
    let o = run(scene, dir, engine, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("out")
}

/// (step, kinetic energy) of every series row.
fn kinetic(out: &Path) -> Vec<(u64, f64)> {
    let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (step, kt, kr) = (
        col("step"),
        col("kinetic_translational"),
        col("kinetic_rotational"),
    );
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |c: usize| f[c].parse::<f64>().unwrap();
            (f[step].parse().unwrap(), num(kt) + num(kr))
        })
        .collect()
}

const RELAX: &str = r#"{ "relax": { "steps": 1000, "check_every": 10 } }"#;

#[test]
fn a_relax_drains_a_shaken_piles_motion_that_a_settle_keeps() {
    let d = common::scratch("relax", "drains");
    // Not quiet: the run says where it stopped the scene.
    let o = run(&shaken_pile(RELAX, 100_000), &d.join("relax"), "cpu", &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let relaxed = kinetic(&d.join("relax/out"));
    let settled = kinetic(&ran(
        &shaken_pile(r#"{ "settle": { "steps": 1000 } }"#, 100_000),
        &d.join("settle"),
        "cpu",
    ));
    // The same shake: identical up to the relax's first look (a row shows the state before the
    // protocol acts at its step).
    assert_eq!(relaxed[..2], settled[..2]);
    let (end_relaxed, end_settled) = (relaxed.last().unwrap().1, settled.last().unwrap().1);
    assert!(
        end_relaxed < 0.01 * end_settled,
        "after 1000 steps the relaxed pile keeps {end_relaxed:.3e} J, the settled one {end_settled:.3e} J"
    );
    // Only the looks that find the energy falling stop the scene: some do, not all 100.
    let stops = err
        .matches("relax, scene \"pile1000\": stopped at step")
        .count();
    assert!(
        stops > 0 && stops < 100,
        "{stops} of 100 looks stopped the pile: {err}"
    );
}

#[test]
fn a_relax_resumes_between_two_looks_to_the_same_bits() {
    let d = common::scratch("relax", "resume");
    // Checkpoints at 255, 510, 765 and 1010: 765 lies halfway between two looks.
    let scene = shaken_pile(RELAX, 255);
    resumes_to_the_same_bits(&d, &scene, 765);
}

#[test]
fn a_relax_resumes_at_a_look_to_the_same_bits() {
    // Checkpoints at 250, ..., 1000 and 1010: 1000 is a look, and its checkpoint holds the
    // state before the look acts.
    let d = common::scratch("relax", "resume-look");
    resumes_to_the_same_bits(&d, &shaken_pile(RELAX, 250), 1000);
}

/// Run `scene` through, drop its last checkpoint and final snapshot, resume (from `from`), and
/// get the same final snapshot and series.
fn resumes_to_the_same_bits(d: &Path, scene: &str, from: u64) {
    let out = ran(scene, d, "cpu");
    let snapshot = out.join("snapshots/pile1000-0000001010.csv");
    let (final_snapshot, final_series) = (
        std::fs::read(&snapshot).unwrap(),
        std::fs::read(out.join("series.csv")).unwrap(),
    );
    std::fs::remove_file(out.join("checkpoint/step-000000001010.ckpt")).unwrap();
    std::fs::remove_file(&snapshot).unwrap();
    let r = run(scene, d, "cpu", &["--resume", "--quiet"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.contains(&format!("resuming {} at step {from} ", out.display())),
        "{err}"
    );
    assert_eq!(std::fs::read(&snapshot).unwrap(), final_snapshot);
    assert_eq!(std::fs::read(out.join("series.csv")).unwrap(), final_series);
}

#[test]
fn a_relax_gives_the_cpus_bits_on_the_gpu() {
    if !common::gpu_available() {
        return;
    }
    let d = common::scratch("relax", "engines");
    // A shorter relax: the GPU engine on a software adapter steps slowly.
    let scene = shaken_pile(
        r#"{ "relax": { "steps": 300, "check_every": 10 } }"#,
        100_000,
    )
    .replace(r#""snapshot_every": 1010"#, r#""snapshot_every": 310"#);
    let cpu = ran(&scene, &d.join("cpu"), "cpu");
    let gpu = ran(&scene, &d.join("gpu"), "gpu");
    assert!(kinetic(&cpu).len() > 30, "the series has a row per look");
    let f = "snapshots/pile1000-0000000310.csv";
    assert!(
        std::fs::read(cpu.join(f)).unwrap() == std::fs::read(gpu.join(f)).unwrap(),
        "{f} differs between the engines"
    );
    // The series too, but for the peak overlap, which the GPU keeps in f32.
    let series = |out: &Path| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let peak = header
            .iter()
            .position(|h| *h == "max_overlap_fraction")
            .unwrap();
        text.lines()
            .map(|l| {
                let mut f: Vec<String> = l.split(',').map(String::from).collect();
                f.remove(peak);
                f
            })
            .collect()
    };
    assert!(
        series(&cpu) == series(&gpu),
        "the series differ between the engines"
    );
}

#[test]
fn a_bad_check_every_is_refused_with_its_field_named() {
    let d = common::scratch("relax", "bad");
    for (body, why) in [
        (
            r#"{ "relax": { "steps": 1000, "check_every": 0 } }"#,
            "must be between 1 and relax.steps",
        ),
        (
            r#"{ "relax": { "steps": 1000, "check_every": 2000 } }"#,
            "must be between 1 and relax.steps",
        ),
    ] {
        let r = run(
            &shaken_pile(body, 100_000),
            &d,
            "cpu",
            &["--force", "--quiet"],
        );
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success());
        assert!(
            err.contains("protocol[1].relax.check_every") && err.contains(why),
            "{err}"
        );
    }
    // With impulse gravity the accelerations hold no gravity: refused, naming the step.
    let impulses = shaken_pile(RELAX, 100_000)
        .replace(r#""G": 6.674e-9 }"#, r#""G": 6.674e-9, "interval": 2 }"#);
    assert!(impulses.contains("\"interval\": 2"));
    let r = run(&impulses, &d, "cpu", &["--force", "--quiet"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        err.contains("protocol[1].relax") && err.contains("gravity.interval = 2"),
        "{err}"
    );
    // A relax shorter than the default look interval looks at every step instead.
    let short = shaken_pile(r#"{ "relax": { "steps": 5 } }"#, 100_000);
    let r = run(&short, &d, "cpu", &["--force", "--quiet"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

/// Stopping one scene of an ensemble stops exactly its particles, on both engines alike: the
/// other scene moves on untouched (its bits are those of a run without the stop).
#[test]
fn stopping_one_scene_leaves_the_others_on_both_engines() {
    use rubblepile::engine::cpu::CpuEngine;
    use rubblepile::engine::gpu::Precision;
    use rubblepile::engine::{Engine, Ensemble};
    let scene = |seed: u64| common::scene_from(&common::small_cloud(200, 2000.0, seed)).unwrap();
    let e = Ensemble::new(vec![scene(1), scene(2)]).unwrap();
    let mut cpu = CpuEngine::new(e.clone()).unwrap();
    cpu.advance(20).unwrap();
    cpu.stop_scenes(&[1]).unwrap();
    let stopped = cpu.motion().unwrap();
    let (r0, r1) = (e.scene_range(0), e.scene_range(1));
    assert!(stopped.vel[r1.clone()]
        .iter()
        .all(|v| *v == glam::DVec3::ZERO));
    assert!(stopped.spin[r1].iter().all(|w| *w == glam::DVec3::ZERO));
    assert!(stopped.vel[r0.clone()]
        .iter()
        .any(|v| *v != glam::DVec3::ZERO));
    cpu.advance(20).unwrap();
    let want = cpu.state().unwrap();

    // Scene 0 goes on as if nothing had happened to scene 1.
    let mut alone = CpuEngine::new(Ensemble::new(vec![scene(1)]).unwrap()).unwrap();
    alone.advance(40).unwrap();
    assert_eq!(alone.state().unwrap().pos[..], want.pos[r0]);

    let Some(mut gpu) = common::gpu(e, Precision::F64) else {
        return;
    };
    gpu.advance(20).unwrap();
    gpu.stop_scenes(&[1]).unwrap();
    assert_eq!(gpu.motion().unwrap(), stopped);
    gpu.advance(20).unwrap();
    common::assert_same_state(&gpu.state().unwrap(), &want, "GPU against CPU");
}

/// Scenes stepped together share their looks: two relaxes at different cadences are refused
/// before any step, naming both cadences and the field to set alike.
#[test]
fn scenes_with_different_looks_are_refused_together() {
    let d = common::scratch("relax", "cadences");
    for (name, every) in [("every10", 10), ("every20", 20)] {
        let body = format!(r#"{{ "relax": {{ "steps": 1000, "check_every": {every} }} }}"#);
        let scene = shaken_pile(&body, 100_000).replacen(
            r#""name": "pile1000""#,
            &format!(r#""name": "{name}""#),
            1,
        );
        assert!(
            scene.contains(name),
            "the bench pile's name is the one replaced"
        );
        std::fs::write(d.join(format!("{name}.json")), scene).unwrap();
    }
    let campaign = d.join("campaign.json");
    std::fs::write(
        &campaign,
        r#"{ "name": "cadences", "scenes": ["every10.json", "every20.json"], "replicas": 1 }"#,
    )
    .unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .arg("campaign")
        .arg(&campaign)
        .arg("--out")
        .arg(d.join("out"))
        .args(["--engine", "cpu", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        err.contains("relax.check_every")
            && err.contains("every 20 steps")
            && err.contains("every 10"),
        "{err}"
    );
}
