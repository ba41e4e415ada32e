//! The figure of a spin-up run, one scene: spin period against time with the onset of shedding
//! marked, the axis ratios against time, and the mass shed against the spin period.

use super::figures::{hours, Columns};
use super::svg::{self, Panel, Series};

/// `spin-NAME.svg`, for a scene whose series has the spin columns.
pub fn spin_figure(name: &str, cols: &Columns) -> Option<String> {
    let period: Vec<f64> = cols
        .get("spin_period")?
        .iter()
        .map(|p| p / 3600.0)
        .collect();
    if !period.iter().any(|p| p.is_finite()) {
        return None;
    }
    let t = hours(cols);
    let beyond = cols.get("mass_beyond").cloned().unwrap_or_default();
    let onset = beyond.iter().position(|&m| m > 0.0);
    let line = |label: &str, color: usize, ys: &[f64]| Series {
        label: label.into(),
        color: svg::color(color),
        points: t.iter().copied().zip(ys.iter().copied()).collect(),
    };
    let mut spin = Panel {
        title: format!("{name}: spin period"),
        xlabel: "time (h)".into(),
        ylabel: "period (h)".into(),
        series: vec![line("period", 0, &period)],
        y_range: None,
        hlines: vec![],
    };
    if let Some(k) = onset {
        let finite = period.iter().copied().filter(|p| p.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p), b.max(p))
        });
        spin.series.push(Series {
            label: format!("first shedding, P = {:.2} h", period[k]),
            color: svg::color(3),
            points: vec![(t[k], lo), (t[k], hi)],
        });
    }
    let ratios = Panel {
        title: format!("{name}: shape"),
        xlabel: "time (h)".into(),
        ylabel: "axis ratio".into(),
        series: ["axis_b_over_a", "axis_c_over_a"]
            .iter()
            .zip(["b / a", "c / a"])
            .enumerate()
            .filter_map(|(k, (col, label))| Some(line(label, k, cols.get(*col)?)))
            .collect(),
        y_range: None,
        hlines: vec![],
    };
    let shed = Panel {
        title: format!("{name}: mass shed"),
        xlabel: "spin period (h)".into(),
        ylabel: "mass beyond the shedding radius (%)".into(),
        series: vec![Series {
            label: String::new(),
            color: svg::color(0),
            points: period
                .iter()
                .copied()
                .zip(beyond.iter().map(|m| 100.0 * m))
                .collect(),
        }],
        y_range: None,
        hlines: vec![],
    };
    Some(svg::render(&[spin, ratios, shed], 420.0, 360.0))
}
