//! Minimal SVG line plots: panels side by side, each with axes, ticks, a title and a legend.
//! Enough for the paper's figures without a plotting dependency.

use std::fmt::Write as _;

/// Series with at most this many points are drawn with a marker at each point.
const MARKED_POINTS: usize = 40;

pub struct Series {
    pub label: String,
    pub color: String,
    pub points: Vec<(f64, f64)>,
}

pub struct Panel {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub series: Vec<Series>,
    /// Fixed y range (e.g. 0..1 for p-values); otherwise from the data.
    pub y_range: Option<(f64, f64)>,
    /// Horizontal reference lines (value, label), e.g. alpha = 0.05.
    pub hlines: Vec<(f64, String)>,
}

/// A qualitative palette for up to 12 lines (then it repeats).
pub fn color(k: usize) -> String {
    const C: [&str; 12] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
        "#bcbd22", "#17becf", "#393b79", "#ad494a",
    ];
    C[k % C.len()].to_string()
}

/// Round numbers spanning [lo, hi].
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

pub fn render(panels: &[Panel], panel_w: f64, panel_h: f64) -> String {
    let (ml, mr, mt, mb) = (70.0, 20.0, 34.0, 52.0);
    let width = panel_w * panels.len() as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{panel_h}" viewBox="0 0 {width} {panel_h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (k, p) in panels.iter().enumerate() {
        let f = Frame::of(
            p,
            k as f64 * panel_w + ml,
            mt,
            panel_w - ml - mr,
            panel_h - mt - mb,
        );
        f.axes(&mut s, p);
        f.series(&mut s, p);
        f.labels(&mut s, p, panel_h);
    }
    s.push_str("</svg>\n");
    s
}

/// Where one panel's plot area lies on the page and which data range it shows.
struct Frame {
    x0: f64,
    top: f64,
    w: f64,
    h: f64,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    /// The data range of the panel's finite points (or its fixed y range), never empty.
    fn of(p: &Panel, x0: f64, top: f64, w: f64, h: f64) -> Frame {
        let pts = p
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|q| q.0.is_finite() && q.1.is_finite());
        let (mut xl, mut xh, mut yl, mut yh) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            (xl, xh, yl, yh) = (xl.min(x), xh.max(x), yl.min(y), yh.max(y));
        }
        if !xl.is_finite() {
            (xl, xh, yl, yh) = (0.0, 1.0, 0.0, 1.0);
        }
        if let Some((a, b)) = p.y_range {
            (yl, yh) = (a, b);
        }
        if xh <= xl {
            xh = xl + 1.0;
        }
        if yh <= yl {
            yh = yl + 1.0;
        }
        Frame {
            x0,
            top,
            w,
            h,
            x: (xl, xh),
            y: (yl, yh),
        }
    }

    fn px(&self, x: f64) -> f64 {
        self.x0 + (x - self.x.0) / (self.x.1 - self.x.0) * self.w
    }

    fn py(&self, y: f64) -> f64 {
        self.top + self.h - (y - self.y.0) / (self.y.1 - self.y.0) * self.h
    }

    /// The frame, the ticks of both axes and the panel's reference lines.
    fn axes(&self, s: &mut String, p: &Panel) {
        let (x0, mt, w, h) = (self.x0, self.top, self.w, self.h);
        let _ = writeln!(
            s,
            r#"<rect x="{x0}" y="{mt}" width="{w}" height="{h}" fill="none" stroke="black"/>"#
        );
        for t in ticks(self.x.0, self.x.1) {
            let _ = writeln!(
                s,
                r#"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="black"/><text x="{0}" y="{3}" text-anchor="middle">{4}</text>"#,
                self.px(t),
                mt + h,
                mt + h + 5.0,
                mt + h + 18.0,
                fmt_tick(t)
            );
        }
        for t in ticks(self.y.0, self.y.1) {
            let _ = writeln!(
                s,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="black"/><text x="{3}" y="{4}" text-anchor="end">{5}</text>"#,
                x0 - 5.0,
                self.py(t),
                x0,
                x0 - 8.0,
                self.py(t) + 4.0,
                fmt_tick(t)
            );
        }
        for (v, label) in &p.hlines {
            if *v >= self.y.0 && *v <= self.y.1 {
                let _ = writeln!(
                    s,
                    r#"<line x1="{x0}" y1="{0}" x2="{1}" y2="{0}" stroke="gray" stroke-dasharray="4 3"/><text x="{2}" y="{3}" fill="gray" text-anchor="end">{4}</text>"#,
                    self.py(*v),
                    x0 + w,
                    x0 + w - 4.0,
                    self.py(*v) - 4.0,
                    esc(label)
                );
            }
        }
    }

    /// Each series as a polyline, with its points marked when there are few.
    fn series(&self, s: &mut String, p: &Panel) {
        for se in &p.series {
            let xy: Vec<(f64, f64)> = se
                .points
                .iter()
                .filter(|q| q.0.is_finite() && q.1.is_finite())
                .map(|&(x, y)| (self.px(x), self.py(y.clamp(self.y.0, self.y.1))))
                .collect();
            let d: Vec<String> = xy.iter().map(|(x, y)| format!("{x:.2},{y:.2}")).collect();
            if !d.is_empty() {
                let _ = writeln!(
                    s,
                    r#"<polyline fill="none" stroke="{}" stroke-width="1.5" points="{}"/>"#,
                    se.color,
                    d.join(" ")
                );
            }
            // Sparse series (one point per run, a few samples) get their points marked: a line
            // through two points hides where the data are, and one point draws no line at all.
            if xy.len() <= MARKED_POINTS {
                for (x, y) in &xy {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{x:.2}" cy="{y:.2}" r="3" fill="{}"/>"#,
                        se.color
                    );
                }
            }
        }
    }

    /// The legend, the title and the axis labels.
    fn labels(&self, s: &mut String, p: &Panel, panel_h: f64) {
        let (x0, mt, w, h) = (self.x0, self.top, self.w, self.h);
        for (i, se) in p
            .series
            .iter()
            .enumerate()
            .filter(|(_, se)| !se.label.is_empty())
        {
            let ly = mt + 14.0 + 14.0 * i as f64;
            let _ = writeln!(
                s,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="{3}" stroke-width="2"/><text x="{4}" y="{5}">{6}</text>"#,
                x0 + 8.0,
                ly,
                x0 + 24.0,
                se.color,
                x0 + 28.0,
                ly + 4.0,
                esc(&se.label)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="20" text-anchor="middle" font-weight="bold">{}</text>"#,
            x0 + w / 2.0,
            esc(&p.title)
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            x0 + w / 2.0,
            panel_h - 12.0,
            esc(&p.xlabel)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate({},{}) rotate(-90)" text-anchor="middle">{}</text>"#,
            x0 - 52.0,
            mt + h / 2.0,
            esc(&p.ylabel)
        );
    }
}

/// Centred moving average over `window` samples (shorter at the ends).
pub fn moving_average(v: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let half = window / 2;
    (0..v.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(v.len()));
            (
                v[i].0,
                v[a..b].iter().map(|p| p.1).sum::<f64>() / (b - a) as f64,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            ticks(0.0, 1.0),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        let t = ticks(3.0, 97.0);
        assert!(t.first().unwrap() >= &3.0 && t.last().unwrap() <= &97.0 && t.len() >= 3);
    }

    #[test]
    fn moving_average_keeps_length_and_smooths() {
        let v: Vec<(f64, f64)> = (0..10)
            .map(|i| (i as f64, if i % 2 == 0 { 1.0 } else { 0.0 }))
            .collect();
        let m = moving_average(&v, 5);
        assert_eq!(m.len(), 10);
        assert!((m[5].1 - 0.4).abs() < 1e-12 || (m[5].1 - 0.6).abs() < 1e-12);
    }
}
