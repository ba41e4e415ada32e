//! Every shipped config resolves, and the P16 runs carry the paper's ladder of the formed
//! aggregate's escape speed.
use rubblepile::config::{load_campaign_file, ProtocolStep};
use rubblepile::scene;
use std::path::Path;

fn scene_files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_scene_resolves() {
    let mut n = 0;
    for dir in [
        "configs/perera2016",
        "configs/perera2016/short",
        "configs/perera2016/high",
        "configs/perera2016/high/replicas",
        "configs/perera2016/threshold",
        "configs/perera2016/tolerance",
        "configs/quick",
        "configs/spinup",
        "configs/large",
        "configs/validation",
        "configs/bench",
        "tests/data",
    ] {
        for p in scene_files(dir) {
            let name = p.file_name().unwrap().to_string_lossy();
            if name.starts_with("campaign") {
                load_campaign_file(&p).unwrap_or_else(|e| panic!("{e}"));
                continue;
            }
            scene::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 20, "only {n} scene files found");
}

#[test]
fn p16_runs_use_the_ladder_of_the_formed_aggregate() {
    let c = load_campaign_file(Path::new("configs/perera2016/campaign.json")).unwrap();
    assert_eq!(c.scenes.len(), 12);
    let ladder = [0.92, 9.24, 23.10, 27.73, 36.97, 46.21];
    for (k, file) in c.scenes.iter().enumerate() {
        let s = scene::load(&Path::new("configs/perera2016").join(file)).unwrap();
        assert_eq!(s.particles.len(), 1000);
        let v_esc = rubblepile::params::scene_bulk(&s, s.gravity.unwrap()).escape_speed;
        let ProtocolStep::Shake(sh) = &s.protocol[0] else {
            panic!("{file}: a shake protocol")
        };
        assert_eq!((sh.cycles, sh.settle_steps), (516, 200_000), "{file}");
        assert!(
            (sh.v_max / v_esc * 100.0 - ladder[k % 6]).abs() < 1e-3,
            "{file}: {} of v_esc",
            sh.v_max / v_esc
        );
        let note = rubblepile::params::shake_note(&s).unwrap();
        assert!(
            note.contains(&format!(
                "= {:.2} % of the escape speed (0.7433 m/s)",
                ladder[k % 6]
            )),
            "{file}: {note}"
        );
        let friction = s.material.unwrap().mu_s > 0.0;
        assert_eq!(friction, k >= 6, "{file}: runs 7-12 have friction");
    }
}

/// The shipped 10^5-particle pile is formed (bound, packed well above the cloud it came from) and
/// at rest, and its shake is stated as P16's 23.10 % of that pile's escape speed.
#[test]
fn the_large_shake_starts_from_a_formed_pile_at_rest() {
    let s = scene::load(Path::new("configs/large/shake_bidisperse.json")).unwrap();
    assert_eq!(s.particles.len(), 100_000);
    assert!(s.particles.vel.iter().all(|v| *v == glam::DVec3::ZERO));
    let bulk = rubblepile::params::scene_bulk(&s, s.gravity.unwrap());
    // The cloud it collapsed from had 0.86 g/cm^3 inside its outer radius.
    assert!(
        bulk.density > 1200.0 && bulk.density < 2000.0,
        "bulk density {}",
        bulk.density
    );
    let ProtocolStep::Shake(sh) = &s.protocol[0] else {
        panic!("a shake protocol")
    };
    assert_eq!(sh.settle_steps, 200_000);
    assert!(
        (sh.v_max / bulk.escape_speed * 100.0 - 23.10).abs() < 1e-3,
        "{} of v_esc",
        sh.v_max / bulk.escape_speed
    );
}

/// The relaxed 10^5-particle pile loads in place of the first (no overlap beyond the loader's
/// limit, at rest) and is the same 100,000 spheres, packed more densely.
#[test]
fn the_relaxed_large_pile_loads_and_is_denser() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{dir}/configs/large/shake_bidisperse.json"))
        .unwrap()
        .replace(
            r#""file": "pile_bidisperse.csv.gz""#,
            &format!(r#""file": "{dir}/configs/large/pile_bidisperse_relaxed.csv.gz""#),
        );
    assert!(
        text.contains("relaxed"),
        "the shake scene names its pile file"
    );
    let cfg = rubblepile::config::parse_scene(&text, "relaxed").unwrap();
    let relaxed = scene::resolve(&cfg, Path::new(dir), "relaxed").unwrap();
    let first = scene::load(Path::new("configs/large/shake_bidisperse.json")).unwrap();
    assert_eq!(relaxed.particles.len(), 100_000);
    assert!(relaxed
        .particles
        .vel
        .iter()
        .all(|v| *v == glam::DVec3::ZERO));
    let count = |s: &scene::Scene, k: usize| {
        s.particles
            .species
            .iter()
            .filter(|&&x| x as usize == k)
            .count()
    };
    assert_eq!(
        (count(&relaxed, 0), count(&relaxed, 1)),
        (count(&first, 0), count(&first, 1))
    );
    let density = |s: &scene::Scene| rubblepile::params::scene_bulk(s, s.gravity.unwrap()).density;
    assert!(
        density(&relaxed) > density(&first),
        "bulk density {} against {}",
        density(&relaxed),
        density(&first)
    );
}
