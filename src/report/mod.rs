//! `rubblepile report DIR`: the paper's tables and figures for a finished or running run:
//! the shell table (percent change of small particles per shell, final counts in parentheses),
//! K-S probability against time (three panels), small count per shell against time, 20 m radial
//! histograms, radial tracks, PNG pictures (outside and cut open) and a ParaView time series;
//! for a campaign of several amplitudes, sorting against amplitude (amplitude.rs).

pub mod amplitude;
pub mod figures;
pub mod pictures;
pub mod render;
pub mod shells;
pub mod spin;

pub use shells::{replica_table_markdown, shell_table_markdown, ShellRow};
pub mod svg;

use crate::analysis::radial::SHELLS;
use crate::io::run_dir::RunDir;
use crate::io::vtk;
use anyhow::{anyhow, bail, Context, Result};
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    let rows =
        crate::io::snapshot::read_rows(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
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
    // A run carried as manifest, series and checkpoint has no snapshot folder until it goes on.
    if !dir.snapshots().exists() {
        return Ok(v);
    }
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
        // A row still being written by a running run is left out whole.
        if f.len() != header.len() {
            continue;
        }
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
    let v_max = crate::config::shake_speeds(&cfg.protocol).fold(f64::NAN, f64::max);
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

/// One scene's figures, pictures and ParaView series; its shell row and amplitude point.
#[allow(clippy::too_many_arguments)]
fn scene_outputs(
    dir: &RunDir,
    manifest: &serde_json::Value,
    k: usize,
    name: &str,
    dt: f64,
    out: &Path,
    files: &mut Vec<PathBuf>,
    ks_panels: &mut [svg::Panel],
) -> Result<(ShellRow, Option<amplitude::RunPoint>)> {
    let snaps = snapshots_of(dir, name)?;
    // K-S and shell counts from the series (sample cadence).
    let cols = series_columns(dir, k)?;
    if snaps.is_empty() {
        return series_only_outputs(dir, manifest, k, name, &cols, out, files, ks_panels);
    }
    let first = read_snapshot(&snaps[0].1, snaps[0].0)?;
    let mid = read_snapshot(&snaps[snaps.len() / 2].1, snaps[snaps.len() / 2].0)?;
    let last = read_snapshot(&snaps[snaps.len() - 1].1, snaps[snaps.len() - 1].0)?;
    let (mut initial, _) = shells::shell_counts(&first);
    // Snapshots that begin after the run did (a carried run) leave its start to the series.
    let series_start = series_shells(&cols, 0).filter(|_| {
        cols.get("step")
            .and_then(|s| s.first())
            .is_some_and(|&s0| s0 < first.step as f64)
    });
    if let Some(start) = series_start {
        eprintln!(
            "{name}: the first snapshot is at step {}, after the series begins; the shell table counts from the series' first sample, the amplitude point's escape speed is that snapshot's",
            first.step
        );
        initial = start;
    }
    let (final_small, total) = shells::shell_counts(&last);
    let shell_row = ShellRow {
        scene: name.to_string(),
        initial,
        last: final_small,
        total,
    };

    let point = run_point(manifest, k, name, &first, (&initial, &final_small), &cols)?;
    figures::add_ks_series(ks_panels, k, name, &cols);
    let svgs = [
        ("shells", figures::shells_figure(name, &cols)),
        (
            "histograms",
            figures::histograms_figure(&first, &mid, &last),
        ),
    ];
    for (what, text) in svgs {
        write(out.join(format!("{what}-{name}.svg")), &text, files)?;
    }
    let spin_fig = spin::spin_figure(name, &cols);
    if let Some(fig) = &spin_fig {
        write(out.join(format!("spin-{name}.svg")), fig, files)?;
    }
    let all: Vec<Snap> = snaps
        .iter()
        .map(|(st, p)| read_snapshot(p, *st))
        .collect::<Result<_>>()?;
    write(
        out.join(format!("tracks-{name}.svg")),
        &figures::tracks_figure(name, &first, &all, dt),
        files,
    )?;
    let views = [("start", &first), ("middle", &mid), ("end", &last)];
    // A spin-up run is also seen along and across its spin axis at the end.
    let axis = spin_fig.and_then(|_| pictures::spin_axis(&last));
    pictures::write_pictures(out, name, views, axis, files)?;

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
            files,
        )?;
        entries.push((s.step as f64 * dt, f));
    }
    write(
        out.join("vtk").join(format!("{name}.pvd")),
        &vtk::pvd(&entries),
        files,
    )?;
    Ok((shell_row, point))
}

/// Small particles per shell at series row `row` (from the end when negative: -1 the last).
fn series_shells(cols: &BTreeMap<String, Vec<f64>>, row: isize) -> Option<[u64; SHELLS]> {
    let mut c = [0u64; SHELLS];
    for (s, count) in c.iter_mut().enumerate() {
        let col = cols.get(&format!("small_shell_{}", s + 1))?;
        let at = if row < 0 {
            col.len().checked_sub(row.unsigned_abs())?
        } else {
            row as usize
        };
        let v = *col.get(at)?;
        // A NaN (an unparsable field) is no count.
        if v.is_nan() || v < 0.0 {
            return None;
        }
        *count = v as u64;
    }
    Some(c)
}

/// Particles per shell of `n` ranked by distance: what `shell_of` gives every scene of `n`.
fn shell_sizes(n: usize) -> [u64; SHELLS] {
    let mut c = [0u64; SHELLS];
    for rank in 0..n {
        c[(rank * SHELLS / n).min(SHELLS - 1)] += 1;
    }
    c
}

/// A scene without snapshots (still before its first, or carried without them): the figures the
/// series gives (K-S, small particles per shell, spin) and the shell table from the series'
/// first and last samples; no histograms, tracks, pictures or amplitude point.
#[allow(clippy::too_many_arguments)]
fn series_only_outputs(
    dir: &RunDir,
    manifest: &serde_json::Value,
    k: usize,
    name: &str,
    cols: &BTreeMap<String, Vec<f64>>,
    out: &Path,
    files: &mut Vec<PathBuf>,
    ks_panels: &mut [svg::Panel],
) -> Result<(ShellRow, Option<amplitude::RunPoint>)> {
    let rows = cols.get("step").map_or(0, Vec::len);
    if rows == 0 {
        bail!(
            "{} has no snapshots of scene \"{name}\" and {} no samples of it yet; wait for the first one",
            dir.snapshots().display(),
            dir.series().display()
        );
    }
    let (Some(initial), Some(last)) = (series_shells(cols, 0), series_shells(cols, -1)) else {
        bail!(
            "{} has no snapshots of scene \"{name}\", and its series has no shell counts (a scene of one species or of fewer than 10 particles); there is nothing to report for it until a snapshot is written",
            dir.snapshots().display()
        );
    };
    let n = manifest["scenes"][k]["particles"].as_u64().unwrap_or(0) as usize;
    let last_step = cols
        .get("step")
        .and_then(|s| s.last())
        .copied()
        .unwrap_or(0.0);
    eprintln!(
        "{name}: no snapshots; figures from the series only, the shell table from its first and last samples (step {last_step}); no histograms, tracks, pictures or amplitude point"
    );
    figures::add_ks_series(ks_panels, k, name, cols);
    write(
        out.join(format!("shells-{name}.svg")),
        &figures::shells_figure(name, cols),
        files,
    )?;
    if let Some(fig) = spin::spin_figure(name, cols) {
        write(out.join(format!("spin-{name}.svg")), &fig, files)?;
    }
    let row = ShellRow {
        scene: name.to_string(),
        initial,
        last,
        total: shell_sizes(n),
    };
    Ok((row, None))
}

pub fn report(root: &Path) -> Result<Outcome> {
    let dir = RunDir::open(root)?;
    let manifest = dir.read_manifest()?;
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
    let mut ks_panels = figures::ks_panels();

    for (k, name) in names.iter().enumerate() {
        let (row, point) = scene_outputs(
            &dir,
            &manifest,
            k,
            name,
            dt,
            &out,
            &mut files,
            &mut ks_panels,
        )?;
        shells.push(row);
        run_points.extend(point);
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
    write(out.join("shells.md"), &format!("Percent change of small particles per shell, first to last snapshot (for a scene without snapshots, first to last sample of the series; where the snapshots begin after the series, from the series' first sample; final count in parentheses); shell 1 is the centre.\n\n{md}"), &mut files)?;
    write(
        out.join("shells.csv"),
        &shells::shells_csv(&shells),
        &mut files,
    )?;
    Ok(Outcome { files, shells })
}
