//! The paper's figures of one scene, as SVG: K-S p against time (three panels shared by the
//! scenes of a run), small particles per shell against time, 20 m radial histograms at start,
//! middle and end, and radial tracks of 8 large and 8 small particles that start at r >= 400 m.

use super::svg::{self, Panel, Series};
use super::Snap;
use crate::analysis::radial::{distances, histogram, SHELLS};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;

/// series.csv columns of one scene, by name.
pub type Columns = BTreeMap<String, Vec<f64>>;

/// The sample times in hours.
pub fn hours(cols: &Columns) -> Vec<f64> {
    cols.get("time")
        .cloned()
        .unwrap_or_default()
        .iter()
        .map(|t| t / 3600.0)
        .collect()
}

/// The three K-S panels, empty; `add_ks_series` adds a scene to each.
pub fn ks_panels() -> Vec<Panel> {
    [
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
    .collect()
}

/// Scene `k`'s K-S p series, one per panel of `ks_panels`.
pub fn add_ks_series(panels: &mut [Panel], k: usize, name: &str, cols: &Columns) {
    let hours = hours(cols);
    for (panel, key) in panels.iter_mut().zip(["ks_ls_p", "ks_l0_p", "ks_s0_p"]) {
        if let Some(p) = cols.get(key) {
            let pts: Vec<(f64, f64)> = hours
                .iter()
                .copied()
                .zip(p.iter().map(|v| v.max(1e-300).log10()))
                .collect();
            panel.series.push(Series {
                label: name.to_string(),
                color: svg::color(k),
                points: svg::moving_average(&pts, 5),
            });
        }
    }
}

/// Small particles per shell against time, from the series.
pub fn shells_figure(name: &str, cols: &Columns) -> String {
    let hours = hours(cols);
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
    svg::render(&[shell_panel], 640.0, 420.0)
}

/// 20 m radial histograms of small and large particles at start, middle and end.
pub fn histograms_figure(first: &Snap, mid: &Snap, last: &Snap) -> String {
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
        hist_panel(first, "start"),
        hist_panel(mid, "middle"),
        hist_panel(last, "end"),
    ];
    svg::render(&hp, 480.0, 380.0)
}

/// Radial tracks of 8 large and 8 small particles that start at r >= 400 m (a fixed seed picks
/// them, so reports of one run show the same particles); `dt` turns steps into hours.
pub fn tracks_figure(name: &str, first: &Snap, all: &[Snap], dt: f64) -> String {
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
    svg::render(&tp, 560.0, 400.0)
}
