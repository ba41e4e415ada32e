//! `rubblepile report DIR`: the paper's tables and figures for a finished or running run:
//! the shell table (percent change of small particles per shell, final counts in parentheses),
//! K-S probability against time (three panels), small count per shell against time, 20 m radial
//! histograms, radial tracks, PNG pictures (outside and cut open) and a ParaView time series;
//! for a campaign of several amplitudes, sorting against amplitude (amplitude.rs).

pub mod amplitude;
pub mod render;
pub mod svg;

use crate::analysis::radial::{count_per_shell, distances, histogram, shell_of, SHELLS};
use crate::io::run_dir::RunDir;
use crate::io::vtk;
use anyhow::{anyhow, bail, Context, Result};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use svg::{Panel, Series};

/// One snapshot as read back from CSV.
pub struct Snap {
    pub step: u64,
    pub species: Vec<String>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
}

impl Snap {
    fn small_name(&self) -> String {
        let i = (0..self.radius.len())
            .min_by(|&a, &b| self.radius[a].total_cmp(&self.radius[b]))
            .unwrap_or(0);
        self.species.get(i).cloned().unwrap_or_default()
    }
    fn is_small(&self) -> Vec<bool> {
        let s = self.small_name();
        self.species.iter().map(|x| *x == s).collect()
    }
}

pub fn read_snapshot(path: &Path, step: u64) -> Result<Snap> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let rows =
        crate::io::snapshot::parse_rows(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(Snap {
        step,
        species: rows.iter().map(|r| r.species.clone()).collect(),
        radius: rows.iter().map(|r| r.radius).collect(),
        mass: rows.iter().map(|r| r.mass).collect(),
        pos: rows.iter().map(|r| r.pos).collect(),
        vel: rows.iter().map(|r| r.vel).collect(),
    })
}

/// Snapshot files of one scene, by step.
fn snapshots_of(dir: &RunDir, scene: &str) -> Result<Vec<(u64, PathBuf)>> {
    let mut v = Vec::new();
    for entry in std::fs::read_dir(dir.snapshots())
        .with_context(|| format!("cannot list {}", dir.snapshots().display()))?
    {
        let p = entry?.path();
        let Some(stem) = p.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if let Some(step) = stem
            .strip_prefix(&format!("{scene}-"))
            .and_then(|s| s.parse::<u64>().ok())
        {
            v.push((step, p));
        }
    }
    v.sort();
    Ok(v)
}

/// series.csv rows of one scene: column name -> values, in row order.
fn series_columns(dir: &RunDir, scene: usize) -> Result<BTreeMap<String, Vec<f64>>> {
    let text = std::fs::read_to_string(dir.series())
        .with_context(|| format!("cannot read {}", dir.series().display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| anyhow!("{} is empty", dir.series().display()))?
        .split(',')
        .map(String::from)
        .collect();
    let mut cols: BTreeMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.first().and_then(|s| s.parse::<usize>().ok()) != Some(scene) {
            continue;
        }
        for (h, v) in header.iter().zip(&f) {
            cols.get_mut(h)
                .expect("header column")
                .push(v.parse::<f64>().unwrap_or(f64::NAN));
        }
    }
    Ok(cols)
}

pub struct ShellRow {
    pub scene: String,
    pub initial: [u64; SHELLS],
    pub last: [u64; SHELLS],
    pub total: [u64; SHELLS],
}

fn shell_counts(s: &Snap) -> ([u64; SHELLS], [u64; SHELLS]) {
    let shells = shell_of(&distances(&s.mass, &s.pos));
    let small: Vec<u32> = s.is_small().iter().map(|b| u32::from(*b)).collect();
    let all = vec![1u32; small.len()];
    (
        count_per_shell(&shells, &small, 1),
        count_per_shell(&shells, &all, 1),
    )
}

impl ShellRow {
    fn percent_change(&self, k: usize) -> Option<f64> {
        (self.initial[k] > 0).then(|| {
            100.0 * (self.last[k] as f64 - self.initial[k] as f64) / self.initial[k] as f64
        })
    }
}

/// Replicas of one run (scenes named NAME-rK) side by side: the mean and sample standard deviation
/// of the percent change per shell, and the mean final count. Empty when no scene is a replica.
pub fn replica_table_markdown(rows: &[ShellRow]) -> String {
    let mut groups: BTreeMap<String, Vec<&ShellRow>> = BTreeMap::new();
    for r in rows {
        if let Some((base, rep)) = r.scene.rsplit_once("-r") {
            if rep.parse::<u32>().is_ok() {
                groups.entry(base.to_string()).or_default().push(r);
            }
        }
    }
    if groups.is_empty() {
        return String::new();
    }
    let mut s = String::from("| shell |");
    for (base, g) in &groups {
        s += &format!(" {base} ({} replicas) |", g.len());
    }
    s += "\n|---|";
    s += &"---|".repeat(groups.len());
    s += "\n";
    for k in 0..SHELLS {
        s += &format!("| {} |", k + 1);
        for g in groups.values() {
            let v: Vec<f64> = g.iter().filter_map(|r| r.percent_change(k)).collect();
            let mean_count = g.iter().map(|r| r.last[k] as f64).sum::<f64>() / g.len() as f64;
            if v.is_empty() {
                s += &format!(" n/a ({mean_count:.1}) |");
                continue;
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let sd = if v.len() > 1 {
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
            } else {
                0.0
            };
            s += &format!(" {mean:+.1}% +- {sd:.1} ({mean_count:.1}) |");
        }
        s += "\n";
    }
    s
}

/// The paper's table: shells from the centre (1) outwards; percent change of the small count
/// from the first snapshot to the last, the final count in parentheses.
pub fn shell_table_markdown(rows: &[ShellRow]) -> String {
    let mut s = String::from("| shell |");
    for r in rows {
        s += &format!(" {} |", r.scene);
    }
    s += "\n|---|";
    s += &"---|".repeat(rows.len());
    s += "\n";
    for k in 0..SHELLS {
        s += &format!("| {} |", k + 1);
        for r in rows {
            let pct = if r.initial[k] > 0 {
                format!(
                    "{:+.1}%",
                    100.0 * (r.last[k] as f64 - r.initial[k] as f64) / r.initial[k] as f64
                )
            } else {
                "n/a".into()
            };
            s += &format!(" {pct} ({}) |", r.last[k]);
        }
        s += "\n";
    }
    s
}

/// Scene `k`'s point of the amplitude figure; None for a scene without shakes, gravity or series.
fn run_point(
    manifest: &serde_json::Value,
    k: usize,
    name: &str,
    first: &Snap,
    (initial, last): (&[u64; SHELLS], &[u64; SHELLS]),
    cols: &BTreeMap<String, Vec<f64>>,
) -> Result<Option<amplitude::RunPoint>> {
    let Some(mut config) = manifest["configs"].get(k).cloned() else {
        return Ok(None);
    };
    // A campaign records which replica a scene is beside its config (main.rs, campaign_scenes).
    if let Some(c) = config.as_object_mut() {
        c.remove("replica");
    }
    let cfg = crate::config::parse_scene(
        &config.to_string(),
        &format!("the manifest's config of {name}"),
    )
    .map_err(|e| anyhow!("{e}"))?;
    let v_max = cfg
        .protocol
        .iter()
        .filter_map(|s| match s {
            crate::config::ProtocolStep::Shake(sh) => Some(sh.v_max),
            _ => None,
        })
        .fold(f64::NAN, f64::max);
    let ks_p_end = cols.get("ks_ls_p").and_then(|v| v.last().copied());
    let (Some(ks_p_end), true, true) = (ks_p_end, v_max.is_finite(), cfg.gravity.enabled) else {
        return Ok(None);
    };
    let outer = |c: &[u64; SHELLS]| c[SHELLS - 2] + c[SHELLS - 1];
    Ok(Some(amplitude::RunPoint {
        scene: name.to_string(),
        v_max,
        v_esc: crate::params::bulk(cfg.gravity.g, &first.mass, &first.radius, &first.pos)
            .escape_speed,
        friction: cfg.contact.mu_s > 0.0,
        outer_small: (outer(initial), outer(last)),
        ks_p_end,
    }))
}

fn write(path: PathBuf, text: &str, files: &mut Vec<PathBuf>) -> Result<()> {
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    files.push(path);
    Ok(())
}

/// Everything `report` wrote, and the shell table.
pub struct Outcome {
    pub files: Vec<PathBuf>,
    pub shells: Vec<ShellRow>,
}

pub fn report(root: &Path) -> Result<Outcome> {
    let dir = RunDir::open(root).map_err(|m| anyhow!(m))?;
    let manifest = dir.read_manifest().map_err(|m| anyhow!(m))?;
    let names: Vec<String> = manifest["scenes"]
        .as_array()
        .ok_or_else(|| {
            anyhow!(
                "{} has no scene list; it is not a rubblepile manifest",
                dir.manifest().display()
            )
        })?
        .iter()
        .map(|s| s["name"].as_str().unwrap_or("").to_string())
        .collect();
    let dt = manifest["dt"].as_f64().unwrap_or(1.0);
    let out = dir.report();
    std::fs::create_dir_all(out.join("vtk"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let mut files = Vec::new();
    let mut shells = Vec::new();
    let mut run_points = Vec::new();
    let mut ks_panels: Vec<Panel> = [
        "large vs small",
        "large vs initial large",
        "small vs initial small",
    ]
    .iter()
    .map(|t| Panel {
        title: format!("K-S p: {t}"),
        xlabel: "time (h)".into(),
        // p spans many decades once sorting sets in; a linear axis would show it as a flat zero.
        ylabel: "log10 p (moving average of 5)".into(),
        series: vec![],
        y_range: None,
        hlines: vec![(0.05f64.log10(), "p = 0.05".into())],
    })
    .collect();

    for (k, name) in names.iter().enumerate() {
        let snaps = snapshots_of(&dir, name)?;
        if snaps.is_empty() {
            bail!(
                "{} has no snapshots of scene \"{name}\" yet; wait for the first one",
                dir.snapshots().display()
            );
        }
        let first = read_snapshot(&snaps[0].1, snaps[0].0)?;
        let mid = read_snapshot(&snaps[snaps.len() / 2].1, snaps[snaps.len() / 2].0)?;
        let last = read_snapshot(&snaps[snaps.len() - 1].1, snaps[snaps.len() - 1].0)?;
        let (initial, _) = shell_counts(&first);
        let (final_small, total) = shell_counts(&last);
        shells.push(ShellRow {
            scene: name.clone(),
            initial,
            last: final_small,
            total,
        });

        // K-S and shell counts from the series (sample cadence).
        let cols = series_columns(&dir, k)?;
        if let Some(p) = run_point(&manifest, k, name, &first, (&initial, &final_small), &cols)? {
            run_points.push(p);
        }
        let hours: Vec<f64> = cols
            .get("time")
            .cloned()
            .unwrap_or_default()
            .iter()
            .map(|t| t / 3600.0)
            .collect();
        for (panel, key) in ks_panels.iter_mut().zip(["ks_ls_p", "ks_l0_p", "ks_s0_p"]) {
            if let Some(p) = cols.get(key) {
                let pts: Vec<(f64, f64)> = hours
                    .iter()
                    .copied()
                    .zip(p.iter().map(|v| v.max(1e-300).log10()))
                    .collect();
                panel.series.push(Series {
                    label: name.clone(),
                    color: svg::color(k),
                    points: svg::moving_average(&pts, 5),
                });
            }
        }
        let shell_series: Vec<Series> = (0..SHELLS)
            .filter_map(|s| cols.get(&format!("small_shell_{}", s + 1)).map(|c| (s, c)))
            .map(|(s, c)| Series {
                label: format!("shell {}", s + 1),
                color: svg::color(s),
                points: hours.iter().copied().zip(c.iter().copied()).collect(),
            })
            .collect();
        let shell_panel = Panel {
            title: format!("{name}: small particles per shell"),
            xlabel: "time (h)".into(),
            ylabel: "count".into(),
            series: shell_series,
            y_range: None,
            hlines: vec![],
        };
        write(
            out.join(format!("shells-{name}.svg")),
            &svg::render(&[shell_panel], 640.0, 420.0),
            &mut files,
        )?;

        // 20 m radial histograms at start, middle and end.
        let hist_panel = |s: &Snap, label: &str| {
            let r = distances(&s.mass, &s.pos);
            let small = s.is_small();
            let bins = ((r.iter().cloned().fold(0.0, f64::max) / 20.0) as usize + 1).min(500);
            let part = |want: bool| {
                r.iter()
                    .zip(&small)
                    .filter(|(_, s)| **s == want)
                    .map(|(x, _)| *x)
                    .collect::<Vec<f64>>()
            };
            let steps = |h: Vec<u64>| {
                h.iter()
                    .enumerate()
                    .flat_map(|(b, c)| {
                        [
                            (b as f64 * 20.0, *c as f64),
                            ((b + 1) as f64 * 20.0, *c as f64),
                        ]
                    })
                    .collect::<Vec<_>>()
            };
            Panel {
                title: format!("{label} (step {})", s.step),
                xlabel: "distance from centre of mass (m)".into(),
                ylabel: "particles per 20 m".into(),
                series: vec![
                    Series {
                        label: "small".into(),
                        color: "#d4a017".into(),
                        points: steps(histogram(&part(true), 20.0, bins)),
                    },
                    Series {
                        label: "large".into(),
                        color: "#c0392b".into(),
                        points: steps(histogram(&part(false), 20.0, bins)),
                    },
                ],
                y_range: None,
                hlines: vec![],
            }
        };
        let hp = [
            hist_panel(&first, "start"),
            hist_panel(&mid, "middle"),
            hist_panel(&last, "end"),
        ];
        write(
            out.join(format!("histograms-{name}.svg")),
            &svg::render(&hp, 480.0, 380.0),
            &mut files,
        )?;

        // Radial tracks of 8 large and 8 small particles that start at r >= 400 m.
        let all: Vec<Snap> = snaps
            .iter()
            .map(|(st, p)| read_snapshot(p, *st))
            .collect::<Result<_>>()?;
        let r0 = distances(&first.mass, &first.pos);
        let small0 = first.is_small();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
        let mut pick = |want: bool| {
            let mut c: Vec<usize> = (0..r0.len())
                .filter(|&i| small0[i] == want && r0[i] >= 400.0)
                .collect();
            let mut chosen = Vec::new();
            while chosen.len() < 8 && !c.is_empty() {
                chosen.push(c.swap_remove(rng.random_range(0..c.len())));
            }
            chosen
        };
        // Radial distances of every snapshot, computed once for all tracked particles.
        let radial: Vec<(f64, Vec<f64>)> = all
            .iter()
            .map(|s| (s.step as f64 * dt / 3600.0, distances(&s.mass, &s.pos)))
            .collect();
        let track_panel = |ids: Vec<usize>, label: &str| {
            let series = ids
                .iter()
                .enumerate()
                .map(|(n, &i)| Series {
                    label: String::new(),
                    color: svg::color(n),
                    points: radial.iter().map(|(t, r)| (*t, r[i])).collect(),
                })
                .collect();
            Panel {
                title: format!("{name}: {label} particles starting at r >= 400 m"),
                xlabel: "time (h)".into(),
                ylabel: "r (m)".into(),
                series,
                y_range: None,
                hlines: vec![],
            }
        };
        let tp = [
            track_panel(pick(false), "8 large"),
            track_panel(pick(true), "8 small"),
        ];
        write(
            out.join(format!("tracks-{name}.svg")),
            &svg::render(&tp, 560.0, 400.0),
            &mut files,
        )?;

        // Pictures: outside and cut open, at start, middle and end.
        for (label, s) in [("start", &first), ("middle", &mid), ("end", &last)] {
            let mt: f64 = s.mass.iter().sum();
            let com = s
                .mass
                .iter()
                .zip(&s.pos)
                .map(|(m, p)| *m * *p)
                .sum::<DVec3>()
                / mt;
            let small = s.is_small();
            let spheres: Vec<render::Sphere> = (0..s.pos.len())
                .map(|i| render::Sphere {
                    c: s.pos[i],
                    r: s.radius[i],
                    large: !small[i],
                })
                .collect();
            // Frame the body, not the few escapers: the 98th percentile of the extent.
            let mut ext: Vec<f64> = (0..s.pos.len())
                .map(|i| (s.pos[i] - com).truncate().abs().max_element() + s.radius[i])
                .collect();
            ext.sort_by(f64::total_cmp);
            let extent = ext[(ext.len() * 98 / 100).min(ext.len() - 1)] * 1.1;
            for (view, cut) in [("outside", false), ("cut", true)] {
                let path = out.join(format!("{name}-{label}-{view}.png"));
                render::write_png(&path, &render::render(&spheres, com, extent, 600, cut), 600)
                    .map_err(|e| anyhow!(e))?;
                files.push(path);
            }
        }

        // ParaView time series.
        let mut entries = Vec::new();
        let species_index = |s: &Snap| {
            s.is_small()
                .iter()
                .map(|b| if *b { 0 } else { 1 })
                .collect::<Vec<u32>>()
        };
        for s in &all {
            let f = format!("{name}-{:010}.vtp", s.step);
            let sp = species_index(s);
            write(
                out.join("vtk").join(&f),
                &vtk::vtp(&vtk::Points {
                    pos: &s.pos,
                    vel: &s.vel,
                    radius: &s.radius,
                    species: &sp,
                }),
                &mut files,
            )?;
            entries.push((s.step as f64 * dt, f));
        }
        write(
            out.join("vtk").join(format!("{name}.pvd")),
            &vtk::pvd(&entries),
            &mut files,
        )?;
    }
    write(
        out.join("ks.svg"),
        &svg::render(&ks_panels, 480.0, 400.0),
        &mut files,
    )?;
    if let Some(fig) = amplitude::figure(&run_points) {
        write(out.join("amplitude.svg"), &fig, &mut files)?;
        write(
            out.join("amplitude.csv"),
            &amplitude::csv(&run_points),
            &mut files,
        )?;
    }

    let mut md = shell_table_markdown(&shells);
    let replicas = replica_table_markdown(&shells);
    if !replicas.is_empty() {
        md += &format!("\nReplicas (mean +- sample standard deviation of the percent change; mean final count):\n\n{replicas}");
    }
    write(out.join("shells.md"), &format!("Percent change of small particles per shell, first to last snapshot (final count in parentheses); shell 1 is the centre.\n\n{md}"), &mut files)?;
    let mut csv =
        String::from("scene,shell,small_initial,small_final,particles_final,percent_change\n");
    for r in &shells {
        for k in 0..SHELLS {
            let pct = if r.initial[k] > 0 {
                100.0 * (r.last[k] as f64 - r.initial[k] as f64) / r.initial[k] as f64
            } else {
                f64::NAN
            };
            csv += &format!(
                "{},{},{},{},{},{}\n",
                r.scene,
                k + 1,
                r.initial[k],
                r.last[k],
                r.total[k],
                pct
            );
        }
    }
    write(out.join("shells.csv"), &csv, &mut files)?;
    Ok(Outcome { files, shells })
}
