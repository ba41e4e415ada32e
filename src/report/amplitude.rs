//! A campaign at a glance, the way P16 compares its runs: how much each run sorted against its
//! shake amplitude (as a fraction of the aggregate's escape speed), with and without friction.
//! Written when a run directory holds scenes shaken at two or more amplitudes; replicas of one
//! run (same amplitude and friction) give a mean line and a bar over their range.

use super::svg::{self, Panel, Series};
use std::fmt::Write as _;

/// One scene's summary.
#[derive(Debug, Clone)]
pub struct RunPoint {
    pub scene: String,
    /// The largest shake v_max of the protocol (m/s).
    pub v_max: f64,
    /// Escape speed of the scene's first snapshot (params::bulk, the outer radius).
    pub v_esc: f64,
    pub friction: bool,
    /// Small particles in the two outer shells (the surface P16 watches), first and last snapshot.
    pub outer_small: (u64, u64),
    /// Large-vs-small K-S p at the last sample.
    pub ks_p_end: f64,
}

impl RunPoint {
    pub fn percent_of_escape(&self) -> f64 {
        100.0 * self.v_max / self.v_esc
    }
    pub fn outer_change(&self) -> f64 {
        let (a, b) = self.outer_small;
        if a == 0 {
            return f64::NAN;
        }
        100.0 * (b as f64 - a as f64) / a as f64
    }
}

/// What a panel plots of each run.
type Quantity = fn(&RunPoint) -> f64;

fn distinct_amplitudes(points: &[RunPoint]) -> usize {
    let mut v: Vec<f64> = points.iter().map(|p| p.v_max).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v.len()
}

/// The two panels as SVG, or None when fewer than two amplitudes were run.
pub fn figure(points: &[RunPoint]) -> Option<String> {
    if distinct_amplitudes(points) < 2 {
        return None;
    }
    // Title, y label, the value per run and the reference line.
    let quantities: [(&str, &str, Quantity, (f64, &str)); 2] = [
        (
            "small particles in the outer two shells",
            "change, first to last snapshot (%)",
            RunPoint::outer_change,
            (0.0, "no change"),
        ),
        (
            "K-S large vs small at the end",
            "log10 p",
            |p: &RunPoint| p.ks_p_end.max(1e-300).log10(),
            (0.05f64.log10(), "p = 0.05"),
        ),
    ];
    let panels: Vec<Panel> = quantities
        .iter()
        .map(|(title, ylabel, value, (line, line_label))| {
            let mut series = Vec::new();
            for (g, (friction, label)) in [(false, "frictionless"), (true, "with friction")]
                .into_iter()
                .enumerate()
            {
                let color = svg::color(g * 3);
                let mut by_amplitude: Vec<(f64, Vec<f64>)> = Vec::new();
                for p in points.iter().filter(|p| p.friction == friction) {
                    let x = p.percent_of_escape();
                    match by_amplitude.iter_mut().find(|(a, _)| *a == x) {
                        Some((_, v)) => v.push(value(p)),
                        None => by_amplitude.push((x, vec![value(p)])),
                    }
                }
                if by_amplitude.is_empty() {
                    continue;
                }
                by_amplitude.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
                series.push(Series {
                    label: label.to_string(),
                    color: color.clone(),
                    points: by_amplitude.iter().map(|(x, v)| (*x, mean(v))).collect(),
                });
                // The replicas' range as a vertical bar at their amplitude.
                for (x, v) in by_amplitude.iter().filter(|(_, v)| v.len() > 1) {
                    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    series.push(Series {
                        label: String::new(),
                        color: color.clone(),
                        points: vec![(*x, lo), (*x, hi)],
                    });
                }
            }
            Panel {
                title: title.to_string(),
                xlabel: "shake v_max (% of escape speed)".into(),
                ylabel: ylabel.to_string(),
                series,
                y_range: None,
                hlines: vec![(*line, line_label.to_string())],
            }
        })
        .collect();
    Some(svg::render(&panels, 520.0, 400.0))
}

pub fn csv(points: &[RunPoint]) -> String {
    let mut s = String::from(
        "scene,v_max,escape_speed,percent_of_escape,friction,outer_small_initial,outer_small_final,outer_percent_change,ks_ls_p_end\n",
    );
    for p in points {
        let _ = writeln!(
            s,
            "{},{},{},{:.3},{},{},{},{:.2},{:e}",
            p.scene,
            p.v_max,
            p.v_esc,
            p.percent_of_escape(),
            p.friction,
            p.outer_small.0,
            p.outer_small.1,
            p.outer_change(),
            p.ks_p_end
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(scene: &str, v_max: f64, friction: bool, outer: (u64, u64), p: f64) -> RunPoint {
        RunPoint {
            scene: scene.into(),
            v_max,
            v_esc: 0.5,
            friction,
            outer_small: outer,
            ks_p_end: p,
        }
    }

    #[test]
    fn one_amplitude_draws_nothing() {
        let pts = [
            point("a", 0.1, false, (70, 60), 1e-3),
            point("b", 0.1, true, (70, 50), 1e-4),
        ];
        assert!(figure(&pts).is_none());
    }

    #[test]
    fn groups_by_friction_with_replica_bars() {
        let pts = [
            point("a", 0.1, false, (70, 70), 0.5),
            point("b", 0.2, false, (70, 35), 1e-6),
            point("c-r0", 0.2, true, (70, 49), 1e-4),
            point("c-r1", 0.2, true, (70, 63), 1e-2),
            point("d", 0.1, true, (70, 70), 0.9),
        ];
        assert_eq!(pts[1].percent_of_escape(), 40.0);
        assert_eq!(pts[1].outer_change(), -50.0);
        let svg = figure(&pts).expect("two amplitudes");
        assert!(svg.contains(">frictionless<") && svg.contains(">with friction<"));
        // Per panel: one line per group, and one bar for the two replicas at 40 %.
        assert_eq!(svg.matches("<polyline").count(), 2 * 3);
        let table = csv(&pts);
        assert!(
            table.contains("c-r0,0.2,0.5,40.000,true,70,49,-30.00,1e-4"),
            "{table}"
        );
        assert_eq!(table.lines().count(), 1 + pts.len());
    }
}
