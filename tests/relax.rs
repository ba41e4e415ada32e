//! The `relax` protocol step: a settle that stops a scene whenever its kinetic energy has
//! passed a peak. It must drain a shaken pile's motion far faster than a plain settle, resume to
//! the same bits from a checkpoint between two looks, give the CPU's bits on the GPU, and
//! refuse a bad `check_every` with its field named.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The bench's settled 1000-particle pile (G x 100), shaken at `v_max`, then `then` for 1000
/// steps (a `relax` or `settle` step's JSON body).
fn shaken_pile(then: &str, checkpoint_every: u64) -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let json = std::fs::read_to_string(format!("{dir}/configs/bench/pile1000.json"))
        .unwrap()
        .replace(
            r#""generator": "random_cube", "side": 2000.0, "seed": 1"#,
            &format!(r#""file": "{dir}/configs/bench/pile1000.csv""#),
        )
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
        json.contains("pile1000.csv") && json.contains("\"shake\"") && json.contains("1010"),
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
    let relaxed = kinetic(&ran(&shaken_pile(RELAX, 100_000), &d.join("relax"), "cpu"));
    let settled = kinetic(&ran(
        &shaken_pile(r#"{ "settle": { "steps": 1000 } }"#, 100_000),
        &d.join("settle"),
        "cpu",
    ));
    // The same shake: identical up to the relax's first look (a row shows the state before the
    // protocol acts at its step).
    assert_eq!(relaxed[..2], settled[..2]);
    let shaken = relaxed[1].1;
    assert!(shaken > 0.0);
    let (end_relaxed, end_settled) = (relaxed.last().unwrap().1, settled.last().unwrap().1);
    assert!(
        end_relaxed < 0.01 * end_settled,
        "after 1000 steps the relaxed pile keeps {end_relaxed:.3e} J, the settled one {end_settled:.3e} J"
    );
    // Between two looks the energy can only have built up from rest since the last quench, or
    // gone on falling from where the look left it: never above the shake's, after the first look.
    let peak_after = relaxed[2..].iter().map(|r| r.1).fold(0.0, f64::max);
    assert!(
        peak_after < shaken,
        "the relax's largest kinetic energy after its first look, {peak_after:.3e} J, is below the shake's {shaken:.3e} J"
    );
}

#[test]
fn a_relax_resumes_between_two_looks_to_the_same_bits() {
    let d = common::scratch("relax", "resume");
    // Checkpoints at 255, 510, 765 and 1010: 765 lies halfway between two looks.
    let scene = shaken_pile(RELAX, 255);
    let out = ran(&scene, &d, "cpu");
    let snapshot = out.join("snapshots/pile1000-0000001010.csv");
    let (final_snapshot, final_series) = (
        std::fs::read(&snapshot).unwrap(),
        std::fs::read(out.join("series.csv")).unwrap(),
    );
    std::fs::remove_file(out.join("checkpoint/step-000000001010.ckpt")).unwrap();
    std::fs::remove_file(&snapshot).unwrap();
    let r = run(&scene, &d, "cpu", &["--resume", "--quiet"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("resuming") && err.contains("765"), "{err}");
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
}
