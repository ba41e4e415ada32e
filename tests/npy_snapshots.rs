//! `output.snapshot_format: "npy"`: the same snapshots as CSV, bit for bit, a report made from
//! them, and a scene that starts from one.
mod common;

use rubblepile::io::snapshot::read_rows;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    common::scratch("npy", name)
}

fn rubblepile(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A 200-particle collapse of 600 steps, snapshots every 200, in `format`.
fn run(dir: &Path, format: &str) -> PathBuf {
    let mut v: serde_json::Value =
        serde_json::from_str(&common::small_cloud(200, 1500.0, 3)).unwrap();
    v["protocol"] = serde_json::json!([{ "settle": { "steps": 600 } }]);
    v["output"] = serde_json::json!({ "sample_every": 100, "snapshot_every": 200, "snapshot_format": format });
    let scene = dir.join(format!("{format}.json"));
    std::fs::write(&scene, v.to_string()).unwrap();
    let out = dir.join(format!("run-{format}"));
    rubblepile(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "cpu",
        "--quiet",
    ]);
    out
}

#[test]
fn npy_snapshots_hold_the_csv_numbers_and_feed_the_report_and_new_scenes() {
    let d = scratch("formats");
    let (csv, npy) = (run(&d, "csv"), run(&d, "npy"));
    for step in [0u64, 200, 400, 600] {
        let name = |ext: &str| format!("snapshots/cloud3-{step:010}.{ext}");
        let a = read_rows(&csv.join(name("csv"))).unwrap();
        let b = read_rows(&npy.join(name("npy"))).unwrap();
        assert_eq!(a.len(), 200);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(
                (&x.species, x.radius, x.mass),
                (&y.species, y.radius, y.mass)
            );
            assert_eq!(
                (x.pos, x.vel, x.spin),
                (y.pos, y.vel, y.spin),
                "step {step}"
            );
        }
    }
    // The series does not depend on the snapshot format.
    assert_eq!(
        std::fs::read(csv.join("series.csv")).unwrap(),
        std::fs::read(npy.join("series.csv")).unwrap()
    );
    rubblepile(&["report", npy.to_str().unwrap()]);
    assert!(npy.join("report/shells.csv").exists());
    // A scene that starts from the last .npy snapshot.
    let mut v: serde_json::Value =
        serde_json::from_str(&common::small_cloud(200, 1500.0, 3)).unwrap();
    v["particles"] = serde_json::json!({ "file": npy.join("snapshots/cloud3-0000000600.npy") });
    let s = common::scene_from(&v.to_string()).unwrap();
    assert_eq!(s.particles.len(), 200);
}

#[test]
fn an_unknown_snapshot_format_names_the_field() {
    let mut v: serde_json::Value =
        serde_json::from_str(&common::small_cloud(20, 1500.0, 3)).unwrap();
    v["output"] = serde_json::json!({ "snapshot_format": "hdf5" });
    let err = common::scene_from(&v.to_string()).unwrap_err();
    assert!(
        err.contains("output.snapshot_format") && err.contains("npy"),
        "{err}"
    );
}

/// A particle file gzip-compressed (`.csv.gz`, `.npy.gz`) reads as the file itself does, and one
/// that is not gzip says so.
#[test]
fn gzip_compressed_particle_files_read_as_the_plain_ones() {
    use std::io::Write;
    let d = scratch("gzip");
    let csv = run(&d, "csv");
    let plain = csv.join("snapshots/cloud3-0000000600.csv");
    let bytes = std::fs::read(&plain).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&bytes).unwrap();
    let packed = d.join("pile.csv.gz");
    std::fs::write(&packed, gz.finish().unwrap()).unwrap();
    assert_eq!(read_rows(&packed).unwrap(), read_rows(&plain).unwrap());
    // The same as a scene's particle file, and a damaged one names the problem.
    let mut v: serde_json::Value =
        serde_json::from_str(&common::small_cloud(200, 1500.0, 3)).unwrap();
    v["particles"] = serde_json::json!({ "file": packed });
    assert_eq!(
        common::scene_from(&v.to_string()).unwrap().particles.len(),
        200
    );
    let broken = d.join("broken.csv.gz");
    std::fs::write(&broken, &bytes).unwrap();
    v["particles"] = serde_json::json!({ "file": broken });
    let err = common::scene_from(&v.to_string()).unwrap_err();
    assert!(
        err.contains("particles.file") && err.contains("gzip"),
        "{err}"
    );
}
