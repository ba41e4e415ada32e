//! Every malformed or unphysical scene gets one clear error that names the JSON path.
mod common;

use serde_json::{json, Value};

fn base() -> Value {
    json!({
        "name": "t", "dt": 0.08523,
        "contact": { "k_n": 4.856e9, "eps_n": 0.2, "eps_t": 0.5 },
        "species": [ { "name": "small", "count": 3, "radius": 40.0, "density": 3000.0 },
                     { "name": "large", "count": 3, "radius": 80.0, "density": 3000.0 } ],
        "particles": { "generator": "random_cube", "side": 2000.0, "seed": 1 }
    })
}

fn list_scene(entries: Value) -> Value {
    let mut v = base();
    v["particles"] = json!({ "list": entries });
    v
}

/// The error for `v`, which must mention every fragment.
fn expect_error(v: &Value, fragments: &[&str]) {
    let err = common::scene_from(&v.to_string()).expect_err("this scene must be refused");
    for f in fragments {
        assert!(err.contains(f), "error `{err}` does not mention `{f}`");
    }
}

fn with(path: &[&str], value: Value) -> Value {
    let mut v = base();
    let mut at = &mut v;
    for p in &path[..path.len() - 1] {
        at = match p.parse::<usize>() {
            Ok(i) => &mut at[i],
            Err(_) => &mut at[*p],
        };
    }
    at[path[path.len() - 1]] = value;
    v
}

#[test]
fn the_base_scene_is_valid() {
    common::scene_from(&base().to_string()).unwrap();
}

#[test]
fn radius_and_density_must_be_positive() {
    expect_error(
        &with(&["species", "0", "radius"], json!(0.0)),
        &["species[0].radius", "> 0"],
    );
    expect_error(
        &with(&["species", "1", "radius"], json!(-5.0)),
        &["species[1].radius"],
    );
    expect_error(
        &with(&["species", "0", "density"], json!(0.0)),
        &["species[0].density"],
    );
}

#[test]
fn restitution_must_lie_in_zero_one() {
    expect_error(
        &with(&["contact", "eps_n"], json!(0.0)),
        &["contact.eps_n", "(0, 1]"],
    );
    expect_error(&with(&["contact", "eps_n"], json!(1.2)), &["contact.eps_n"]);
    expect_error(
        &with(&["contact", "eps_t"], json!(-0.1)),
        &["contact.eps_t"],
    );
}

#[test]
fn friction_must_not_be_negative() {
    for f in ["mu_s", "mu_r", "mu_t"] {
        expect_error(
            &with(&["contact", f], json!(-0.1)),
            &[&format!("contact.{f}"), ">= 0"],
        );
    }
}

#[test]
fn dt_must_be_positive() {
    expect_error(&with(&["dt"], json!(0.0)), &["`dt`", "> 0"]);
    expect_error(&with(&["dt"], json!(-1.0)), &["`dt`"]);
}

#[test]
fn unknown_rolling_model_is_named() {
    expect_error(
        &with(&["contact", "rolling_model"], json!("sticky")),
        &["contact.rolling_model", "sticky", "constant_torque"],
    );
}

#[test]
fn overlapping_list_particles_are_refused() {
    let v = list_scene(
        json!([ { "species": "small", "pos": [0, 0, 0] }, { "species": "small", "pos": [70, 0, 0] } ]),
    );
    expect_error(&v, &["particles.list[1].pos", "overlap"]);
    let same = list_scene(
        json!([ { "species": "small", "pos": [0, 0, 0] }, { "species": "large", "pos": [0, 0, 0] } ]),
    );
    expect_error(&same, &["particles.list[1].pos", "same position"]);
}

/// Of several offending pairs the first in particle order is named, as a scan of all pairs
/// would: (0, 3) before (1, 2), though 1 and 2 overlap more.
#[test]
fn the_first_overlapping_pair_is_named() {
    let v = list_scene(json!([
        { "species": "small", "pos": [0, 0, 0] },
        { "species": "large", "pos": [1000, 0, 0] },
        { "species": "large", "pos": [1010, 0, 0] },
        { "species": "small", "pos": [79, 0, 0] }
    ]));
    expect_error(&v, &["particles.list[3].pos", "particles 0 and 3 overlap"]);
}

/// A generator asked for more than random placement can fit is refused before the first try
/// (a count of 3e9 used to run for minutes without a word).
#[test]
fn a_region_too_small_for_its_counts_is_refused_at_once() {
    let t0 = std::time::Instant::now();
    expect_error(
        &with(&["species", "0", "count"], json!(1_000_000)),
        &["particles.side", "fill", "jams near 45 %"],
    );
    // Sparse enough to place but too many for any machine's memory: refused with the estimate.
    if std::path::Path::new("/proc/meminfo").exists() {
        let mut huge = with(&["species", "0", "count"], json!(3_000_000_000u32));
        huge["particles"]["side"] = json!(1.0e8);
        expect_error(
            &huge,
            &[
                "`species`",
                "3000000003 particles need about",
                "this machine has",
            ],
        );
    }
    let mut ball = with(&["species", "0", "count"], json!(4000));
    ball["particles"] = json!({ "generator": "random_ball", "radius": 800.0, "seed": 1 });
    expect_error(&ball, &["particles.radius", "fill 50 %"]);
    assert!(t0.elapsed().as_secs_f64() < 1.0, "{:?}", t0.elapsed());
}

#[test]
fn spin_up_fields_are_checked() {
    let spin = |f: &str, value: Value| {
        let mut step =
            json!({ "axis": [0, 0, 1], "periods": [21600], "hold_steps": 10, "shed_radius": 1000 });
        step[f] = value;
        let mut v = base();
        v["protocol"] = json!([{ "spin_up": step }]);
        v
    };
    expect_error(
        &spin("axis", json!([0, 0, 0])),
        &["protocol[0].spin_up.axis", "zero vector"],
    );
    expect_error(
        &spin("periods", json!([])),
        &["protocol[0].spin_up.periods", "at least one"],
    );
    expect_error(
        &spin("periods", json!([3600, -1])),
        &["protocol[0].spin_up.periods[1]"],
    );
    expect_error(
        &spin("hold_steps", json!(0)),
        &["protocol[0].spin_up.hold_steps"],
    );
    expect_error(
        &spin("shed_radius", json!(0)),
        &["protocol[0].spin_up.shed_radius"],
    );
    expect_error(
        &spin("axis", json!("sideways")),
        &["protocol[0].spin_up.axis", "largest_inertia"],
    );
    common::scene_from(&spin("axis", json!([1, 1, 0])).to_string()).expect("a tilted axis is fine");
    common::scene_from(&spin("axis", json!("largest_inertia")).to_string())
        .expect("the principal axis");
}

#[test]
fn unknown_species_is_named() {
    let v = list_scene(json!([ { "species": "medium", "pos": [0, 0, 0] } ]));
    expect_error(&v, &["particles.list[0].species", "medium", "small"]);
}

#[test]
fn generator_counts_must_be_positive() {
    expect_error(
        &with(&["species", "1", "count"], json!(0)),
        &["species[1].count", "0"],
    );
}

#[test]
fn coarse_dt_is_refused_unless_allowed() {
    // S-S contact lasts 1.016 s: 8 steps need dt <= 0.127 s.
    expect_error(&with(&["dt"], json!(0.2)), &["`dt`", "allow_coarse_dt"]);
    let mut ok = with(&["dt"], json!(0.2));
    ok["allow_coarse_dt"] = json!(true);
    let s = common::scene_from(&ok.to_string()).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("steps")),
        "a coarse dt still warns"
    );
}

/// A size range whose largest spheres could have more contacts than their slots hold warns
/// before the run, naming the species and its fix (slots are per species); P16's 1:2 and a
/// fixed floor sphere do not.
#[test]
fn a_wide_size_range_warns_about_the_slots() {
    let slot_warning = |v: &Value| {
        let s = common::scene_from(&v.to_string()).unwrap();
        s.warnings
            .into_iter()
            .find(|w| w.contains("contact slots:"))
    };
    let fine = with(&["dt"], json!(0.05));
    assert_eq!(slot_warning(&fine), None, "1:2 with 24 slots");
    let mut wide = fine.clone();
    wide["species"][0]["radius"] = json!(20.0);
    wide["dt"] = json!(0.02);
    let w = slot_warning(&wide).expect("1:4 with 24 slots warns");
    assert!(
        w.contains("species \"large\"")
            && w.contains("species[1] \"max_contacts\": 50")
            && w.contains("20 m"),
        "{w}"
    );
    // The large species alone takes the slots it needs, or every particle does.
    wide["species"][1]["max_contacts"] = json!(50);
    assert_eq!(slot_warning(&wide), None, "1:4 with 50 slots for the large");
    wide["species"][1]["max_contacts"] = Value::Null;
    wide["max_contacts_per_particle"] = json!(50);
    assert_eq!(slot_warning(&wide), None, "1:4 with 50 slots each");
    // 1:10 needs some 242 for the large spheres, which they may have; 1:12 cannot be held.
    wide["species"][0]["radius"] = json!(8.0);
    wide["dt"] = json!(0.005);
    wide["max_contacts_per_particle"] = json!(24);
    let w = slot_warning(&wide).expect("1:10 with 24 slots warns");
    assert!(w.contains("\"max_contacts\": 242"), "{w}");
    wide["species"][1]["max_contacts"] = json!(242);
    assert_eq!(
        slot_warning(&wide),
        None,
        "1:10 with 242 slots for the large"
    );
    wide["species"][0]["radius"] = json!(80.0 / 12.0);
    wide["dt"] = json!(0.003);
    let w = slot_warning(&wide).expect("1:12 cannot be held");
    assert!(w.contains("narrow the size range"), "{w}");
    let mut floor = fine;
    floor["species"][1]["radius"] = json!(1.0e6);
    floor["species"][1]["count"] = json!(0);
    floor["particles"] = json!({ "list": [
        { "species": "large", "pos": [0.0, 0.0, -1.0e6], "fixed": true },
        { "species": "small", "pos": [0.0, 0.0, 40.0] } ] });
    assert_eq!(slot_warning(&floor), None, "a fixed floor is no packing");
}

/// Slot counts out of range name their field.
#[test]
fn slot_counts_out_of_range_name_their_field() {
    let mut v = with(&["dt"], json!(0.05));
    v["species"][1]["max_contacts"] = json!(0);
    expect_error(&v, &["species[1].max_contacts", "between 1 and 256"]);
    v["species"][1]["max_contacts"] = json!(300);
    expect_error(&v, &["species[1].max_contacts"]);
    v["species"][1]["max_contacts"] = Value::Null;
    v["max_contacts_per_particle"] = json!(257);
    expect_error(&v, &["max_contacts_per_particle", "between 1 and 256"]);
}

#[test]
fn dt_between_8_and_12_steps_warns() {
    let s = common::scene_from(&base().to_string()).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("11.9 steps")),
        "{:?}",
        s.warnings
    );
    let fine = common::scene_from(&with(&["dt"], json!(0.05)).to_string()).unwrap();
    assert!(fine.warnings.is_empty());
}

#[test]
fn unknown_fields_and_wrong_types_name_the_path() {
    expect_error(
        &with(&["contact", "k_nn"], json!(1.0)),
        &["contact", "k_nn"],
    );
    expect_error(
        &with(&["species", "0", "radius"], json!("forty")),
        &["species[0].radius"],
    );
    expect_error(
        &with(&["particles", "generator"], json!("random_sphere")),
        &["particles.generator", "random_cube"],
    );
}

#[test]
fn particle_sources_are_exclusive_and_required() {
    let mut v = base();
    v["particles"]["file"] = json!("x.csv");
    expect_error(&v, &["particles", "exactly one"]);
    let mut none = base();
    none["particles"] = json!({});
    expect_error(&none, &["particles", "exactly one"]);
}

#[test]
fn missing_particle_file_is_named() {
    let mut v = base();
    v["particles"] = json!({ "file": "no_such_file.csv" });
    expect_error(&v, &["particles.file", "no_such_file.csv"]);
}

#[test]
fn duplicate_species_names_and_empty_species_are_refused() {
    expect_error(
        &with(&["species", "1", "name"], json!("small")),
        &["species[1].name", "twice"],
    );
    expect_error(&with(&["species"], json!([])), &["`species`"]);
}

#[test]
fn protocol_and_output_are_checked() {
    expect_error(
        &with(&["protocol"], json!([ { "settle": { "steps": 0 } } ])),
        &["protocol[0].settle.steps"],
    );
    expect_error(
        &with(
            &["protocol"],
            json!([ { "shake": { "v_max": -1.0, "cycles": 2, "settle_steps": 10, "seed": 1 } } ]),
        ),
        &["protocol[0].shake.v_max"],
    );
    expect_error(
        &with(&["protocol"], json!([ { "wobble": {} } ])),
        &["protocol[0]", "wobble"],
    );
    expect_error(
        &with(&["output"], json!({ "sample_every": 0 })),
        &["output.sample_every"],
    );
}

#[test]
fn slot_count_is_bounded() {
    expect_error(
        &with(&["max_contacts_per_particle"], json!(0)),
        &["max_contacts_per_particle"],
    );
}

#[test]
fn a_cube_too_small_to_hold_the_particles_is_refused() {
    expect_error(
        &with(&["particles", "side"], json!(100.0)),
        &["particles.side", "larger"],
    );
}

#[test]
fn fixed_particles_cannot_move() {
    let v = list_scene(
        json!([ { "species": "large", "pos": [0, 0, 0], "vel": [1, 0, 0], "fixed": true } ]),
    );
    expect_error(&v, &["particles.list[0].vel", "fixed"]);
}

#[test]
fn gravity_interval_is_checked() {
    let every = |k: u64| with(&["gravity"], json!({ "interval": k }));
    common::scene_from(&every(4).to_string()).unwrap();
    expect_error(&every(0), &["gravity.interval", "at least 1"]);
    // P16's dt resolves the shortest contact with 11.9 steps: a third of its period is 7.9.
    expect_error(&every(8), &["gravity.interval", "at most 7"]);
    expect_error(
        &with(&["gravity"], json!({ "enabled": false, "interval": 4 })),
        &["gravity.interval", "gravity is off"],
    );
    let mut v = every(4);
    v["output"] = json!({ "sample_every": 1002 });
    expect_error(
        &v,
        &["output.sample_every", "multiple of gravity.interval = 4"],
    );
    let mut v = every(4);
    v["protocol"] = json!([ { "settle": { "steps": 4000 } }, { "settle": { "steps": 10 } } ]);
    expect_error(&v, &["protocol[1].settle.steps", "multiple"]);
    let mut v = every(4);
    v["output"] = json!({ "sample_every": 1000, "checkpoint_every": 998 });
    expect_error(&v, &["output.checkpoint_every"]);
}

#[test]
fn contact_skin_is_checked() {
    let skin = |s: f64| with(&["contact", "skin"], json!(s));
    let smallest = common::scene_from(&base().to_string())
        .unwrap()
        .species
        .iter()
        .map(|s| s.radius)
        .fold(f64::INFINITY, f64::min);
    // Default: a tenth of the smallest radius; 0 and the smallest radius itself are allowed.
    let default = common::scene_from(&base().to_string()).unwrap();
    assert_eq!(default.skin, 0.1 * smallest);
    assert_eq!(
        common::scene_from(&skin(0.0).to_string()).unwrap().skin,
        0.0
    );
    common::scene_from(&skin(smallest).to_string()).unwrap();
    expect_error(
        &skin(-1.0),
        &["contact.skin", "between 0 and the smallest radius"],
    );
    expect_error(&skin(1.5 * smallest), &["contact.skin", "between 0"]);
}

#[test]
fn gravity_split_is_checked() {
    let split = |k: u32| with(&["gravity"], json!({ "split": k }));
    assert_eq!(
        common::scene_from(&split(16).to_string())
            .unwrap()
            .gravity_split,
        16
    );
    expect_error(&split(0), &["gravity.split", "between 1 and 64"]);
    expect_error(&split(65), &["gravity.split", "between 1 and 64"]);
}

#[test]
fn gravity_tolerance_is_checked() {
    for bad in [json!(-1e-3), json!(0.5)] {
        expect_error(
            &with(&["gravity"], json!({ "tolerance": bad })),
            &["gravity.tolerance", "between 0 and 0.1"],
        );
    }
    expect_error(
        &with(&["gravity"], json!({ "tolerance": 1e-3, "interval": 4 })),
        &["gravity.tolerance", "gravity.interval = 4", "use one"],
    );
    expect_error(
        &with(&["gravity"], json!({ "tolerance": 1e-3, "enabled": false })),
        &["gravity.tolerance", "gravity is off"],
    );
    expect_error(
        &with(
            &["gravity"],
            json!({ "tolerance": 1e-3, "max_interval": 0 }),
        ),
        &["gravity.max_interval", "at least 1"],
    );
    expect_error(
        &with(
            &["gravity"],
            json!({ "tolerance": 1e-3, "hold": "quadratic" }),
        ),
        &["gravity.hold", "\"constant\" or \"linear\"", "quadratic"],
    );
    expect_error(
        &with(&["gravity"], json!({ "hold": "linear" })),
        &["gravity.hold", "gravity.tolerance is 0", "set a tolerance"],
    );
    for bad in [json!(0.5), json!(-2.0), json!(9.0)] {
        expect_error(
            &with(&["gravity"], json!({ "tolerance": 1e-3, "near": bad })),
            &["gravity.near", "between 1 and 8", "r_i + r_j"],
        );
    }
    expect_error(
        &with(&["gravity"], json!({ "near": 2.0 })),
        &["gravity.near", "gravity.tolerance is 0", "set a tolerance"],
    );
    expect_error(
        &with(
            &["gravity"],
            json!({ "tolerance": 1e-3, "near": 1.5, "hold": "linear" }),
        ),
        &["gravity.near", "\"linear\"", "remove"],
    );
    let near = with(&["gravity"], json!({ "tolerance": 1e-3, "near": 2.0 }));
    let near = common::scene_from(&near.to_string()).unwrap();
    assert_eq!(near.gravity_budget.map(|b| b.near), Some(2.0));
    let ok =
        common::scene_from(&with(&["gravity"], json!({ "tolerance": 1e-3 })).to_string()).unwrap();
    assert_eq!(ok.gravity_budget.map(|b| b.near), Some(0.0));
    assert_eq!(ok.gravity_budget.map(|b| b.max_interval), Some(1000));
    assert_eq!(
        ok.gravity_budget.map(|b| b.hold),
        Some(rubblepile::scene::GravityHold::Constant)
    );
    let linear = with(&["gravity"], json!({ "tolerance": 1e-3, "hold": "linear" }));
    assert_eq!(
        common::scene_from(&linear.to_string())
            .unwrap()
            .gravity_budget
            .map(|b| b.hold),
        Some(rubblepile::scene::GravityHold::Linear)
    );
}

/// The cycles bench's tolerance is a fraction: 0, a negative or 1 and more are refused before
/// anything is measured, naming the flag.
#[test]
fn a_bad_cycles_tolerance_is_refused() {
    for bad in ["0", "-1e-3", "1", "nan"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_rubblepile"))
            .args(["bench", "--cycles", &format!("--tolerance={bad}")])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "--tolerance {bad} was accepted");
        assert!(
            err.contains("--tolerance") && err.contains("above 0 and below 1"),
            "{err}"
        );
    }
}
