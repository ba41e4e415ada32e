//! The spin-up protocol step on the P16 aggregate: the increment sets the pile's spin exactly,
//! a spin below failure keeps its angular momentum and its shape, both engines give the same
//! bits, and the spin columns of series.csv say what happened.
mod common;

use glam::DVec3;
use rubblepile::analysis::spin;
use rubblepile::engine::EngineChoice;
use std::path::PathBuf;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The shipped aggregate, spun up about z to each of `periods` (s), each held `hold` steps.
fn aggregate_spin_up(periods: &[f64], hold: u64) -> String {
    let base = std::fs::read_to_string(format!("{ROOT}/configs/quick/shake.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["name"] = "spin".into();
    // The exact sum: held gravity is not central about the particles' current positions, so
    // it would move the angular momentum these tests audit (by about 1e-5 per 1000 steps).
    v["gravity"]["tolerance"] = 0.0.into();
    v["particles"]["file"] = format!("{ROOT}/configs/perera2016/aggregate.csv").into();
    v["protocol"] = serde_json::json!([{ "spin_up": {
        "axis": [0.0, 0.0, 1.0], "periods": periods, "hold_steps": hold, "shed_radius": 1100.0
    } }]);
    v["output"] = serde_json::json!({ "sample_every": 500, "snapshot_every": 2000, "checkpoint_every": 2000 });
    v.to_string()
}

#[test]
fn the_increment_sets_the_spin_and_leaves_the_relative_motion() {
    let s = common::scene_from(&aggregate_spin_up(&[21600.0], 100)).unwrap();
    let p = &s.particles;
    let z = DVec3::Z;
    let omega = 2.0 * std::f64::consts::PI / 21600.0;
    let (v, w) = spin::set_spin_rate(&s, &p.pos, &p.vel, &p.spin, z, omega);
    let (l, inertia) = spin::angular_momentum_and_inertia(&s, &p.pos, &v, &w, z);
    assert!(
        ((l / inertia - omega) / omega).abs() < 1e-12,
        "{} vs {omega}",
        l / inertia
    );
    // Linear momentum is unchanged (the rotation is about the centre of mass).
    let momentum = |v: &[DVec3]| -> DVec3 { (0..v.len()).map(|i| s.mass(i) * v[i]).sum() };
    let scale: f64 = (0..v.len()).map(|i| s.mass(i) * v[i].length()).sum::<f64>();
    assert!((momentum(&v) - momentum(&p.vel)).length() < 1e-12 * scale);
    // Setting the same rate again changes nothing beyond round-off.
    let (v2, _) = spin::set_spin_rate(&s, &p.pos, &v, &w, z, omega);
    let most = v2
        .iter()
        .zip(&v)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    assert!(most < 1e-15 * 1000.0 * omega, "{most}");
}

/// 2000 steps at a 6 h period (a quarter of the centrifugal load at which the equator fails):
/// the total angular momentum holds to round-off, the spin period and the shape to a percent.
#[test]
fn a_spin_below_failure_keeps_its_angular_momentum_and_shape() {
    let s = common::scene_from(&aggregate_spin_up(&[21600.0], 2000)).unwrap();
    let mut eng = common::engine(EngineChoice::Cpu, vec![s.clone()]);
    // The driver's step: the increment at step 0.
    let st = eng.state().unwrap();
    let (v, w) = spin::set_spin_rate(
        &s,
        &st.pos,
        &st.vel,
        &st.spin,
        DVec3::Z,
        2.0 * std::f64::consts::PI / 21600.0,
    );
    eng.set_velocities(&v).unwrap();
    eng.set_spins(&w).unwrap();
    let d0 = eng.diagnostics().unwrap()[0].clone();
    let st = eng.state().unwrap();
    let s0 = spin::sample(&s, &st.pos, &st.vel, &st.spin, DVec3::Z, 1100.0);
    eng.advance(2000).unwrap();
    let d1 = eng.diagnostics().unwrap()[0].clone();
    let st = eng.state().unwrap();
    let s1 = spin::sample(&s, &st.pos, &st.vel, &st.spin, DVec3::Z, 1100.0);
    let (l0, l1) = (
        DVec3::from_array(d0.angular_momentum),
        DVec3::from_array(d1.angular_momentum),
    );
    let audit = (l1 - l0).length() / l0.length();
    assert!(audit < 1e-9, "angular momentum audit {audit:e}");
    assert!((s0.period - 21600.0).abs() < 1e-6, "{}", s0.period);
    assert!(
        ((s1.period - s0.period) / s0.period).abs() < 0.01,
        "{s0:?} -> {s1:?}"
    );
    assert!((s1.b_over_a - s0.b_over_a).abs() < 0.01, "{s0:?} -> {s1:?}");
    assert!((s1.c_over_a - s0.c_over_a).abs() < 0.01, "{s0:?} -> {s1:?}");
    assert_eq!(
        s1.mass_beyond, 0.0,
        "nothing shed at a quarter of the failure load"
    );
}

/// The angular momentum audit of 1000 steps of the aggregate spinning at P = 6 h with
/// mu_s = 0.7 and rolling friction mu_r = 0.1 in the given rolling model.
fn spin_audit(rolling_model: &str) -> f64 {
    let mut v: serde_json::Value =
        serde_json::from_str(&aggregate_spin_up(&[21600.0], 1000)).unwrap();
    v["contact"]["mu_s"] = 0.7.into();
    v["contact"]["mu_r"] = 0.1.into();
    v["contact"]["rolling_model"] = rolling_model.into();
    let s = common::scene_from(&v.to_string()).unwrap();
    let mut eng = common::engine(EngineChoice::Cpu, vec![s.clone()]);
    let st = eng.state().unwrap();
    let omega = 2.0 * std::f64::consts::PI / 21600.0;
    let (vel, w) = spin::set_spin_rate(&s, &st.pos, &st.vel, &st.spin, DVec3::Z, omega);
    eng.set_velocities(&vel).unwrap();
    eng.set_spins(&w).unwrap();
    let l0 = DVec3::from_array(eng.diagnostics().unwrap()[0].angular_momentum);
    eng.advance(1000).unwrap();
    let l1 = DVec3::from_array(eng.diagnostics().unwrap()[0].angular_momentum);
    (l1 - l0).length() / l0.length()
}

/// With friction the spring-dashpot-slider rolling model keeps a spinning pile's angular
/// momentum; the constant-torque model (a torque of fixed size whenever grains roll on each
/// other, with each grain's own lever arm) drains it: 0.16 % per 1000 steps at P = 6 h. Spin-up
/// studies use the spring model (docs/MODEL.md sec. 9).
#[test]
fn rolling_friction_and_angular_momentum_under_spin() {
    let spring = spin_audit("spring");
    assert!(spring < 1e-9, "spring rolling: audit {spring:e}");
    let constant = spin_audit("constant_torque");
    assert!(
        constant > 1e-4,
        "constant-torque rolling: audit {constant:e}"
    );
}

/// About its principal axis of largest inertia the aggregate takes each target as about z.
#[test]
fn spin_up_about_the_largest_inertia_axis() {
    let mut v: serde_json::Value =
        serde_json::from_str(&aggregate_spin_up(&[21600.0], 500)).unwrap();
    v["protocol"][0]["spin_up"]["axis"] = "largest_inertia".into();
    let d = run_dir("principal");
    let scene = d.join("principal.json");
    std::fs::write(&scene, v.to_string()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .args(["run", scene.to_str().unwrap(), "--out"])
        .arg(d.join("out"))
        .args(["--engine", "cpu", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let series = std::fs::read_to_string(d.join("out/series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "spin_period").unwrap();
    let last: f64 = series
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap();
    assert!(((last - 21600.0) / 21600.0).abs() < 0.01, "{last}");
}

fn run_dir(name: &str) -> PathBuf {
    common::scratch("spin", name)
}

/// Through the command line: a two-period spin-up (6 h, then 4 h) on the CPU and the GPU
/// engine gives the same series and snapshots, and the spin columns follow the targets.
#[test]
fn spin_up_runs_on_both_engines_to_the_same_bits() {
    let d = run_dir("engines");
    let scene = d.join("spin.json");
    std::fs::write(&scene, aggregate_spin_up(&[21600.0, 14400.0], 1000)).unwrap();
    let mut engines = vec!["cpu"];
    if common::gpu_available() {
        engines.push("gpu");
    }
    for eng in &engines {
        let o = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
            .args(["run", scene.to_str().unwrap(), "--out"])
            .arg(d.join(eng))
            .args(["--engine", eng, "--quiet"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let series = std::fs::read_to_string(d.join("cpu/series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = series
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let period_at = |step: &str| -> f64 {
        rows.iter().find(|r| r[2] == step).unwrap()[col("spin_period")]
            .parse()
            .unwrap()
    };
    // A row shows the state before the protocol acts at its step: at rest at step 0, the 6 h
    // spin up to step 1000, the 4 h one after.
    assert!(period_at("0") > 1e9, "{}", period_at("0"));
    for (step, target) in [
        ("500", 21600.0),
        ("1000", 21600.0),
        ("1500", 14400.0),
        ("2000", 14400.0),
    ] {
        let p = period_at(step);
        assert!(((p - target) / target).abs() < 0.01, "step {step}: {p}");
    }
    let rep = Command::new(env!("CARGO_BIN_EXE_rubblepile"))
        .arg("report")
        .arg(d.join("cpu"))
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stderr)
    );
    let fig = std::fs::read_to_string(d.join("cpu/report/spin-spin.svg")).unwrap();
    for words in [
        "spin: spin period",
        "b / a",
        "mass beyond the shedding radius",
    ] {
        assert!(fig.contains(words), "spin-spin.svg lacks {words:?}");
    }
    if engines.len() > 1 {
        // Every column but the peak overlap, which the GPU keeps in f32.
        let peak = col("max_overlap_fraction");
        let without_peak = |text: &str| -> Vec<String> {
            text.lines()
                .map(|l| {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f.remove(peak);
                    f.join(",")
                })
                .collect()
        };
        let gpu_series = std::fs::read_to_string(d.join("gpu/series.csv")).unwrap();
        assert_eq!(
            without_peak(&series),
            without_peak(&gpu_series),
            "GPU series differs from the CPU's"
        );
        let snap = "snapshots/spin-0000002000.csv";
        assert_eq!(
            std::fs::read(d.join("cpu").join(snap)).unwrap(),
            std::fs::read(d.join("gpu").join(snap)).unwrap()
        );
    }
}
