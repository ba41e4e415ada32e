//! The paper's shell table: 10 shells of 100 particles by rank of distance from the centre of
//! mass (shell 1 the centre); the percent change of small particles per shell from the first
//! snapshot to the last, the final count in parentheses; replicas as mean and spread.

use super::Snap;
use crate::analysis::radial::{count_per_shell, distances, shell_of, SHELLS};
use std::collections::BTreeMap;

pub struct ShellRow {
    pub scene: String,
    pub initial: [u64; SHELLS],
    pub last: [u64; SHELLS],
    pub total: [u64; SHELLS],
}

pub fn shell_counts(s: &Snap) -> ([u64; SHELLS], [u64; SHELLS]) {
    let shells = shell_of(&distances(&s.mass, &s.pos));
    let small: Vec<u32> = s.is_small().iter().map(|b| u32::from(*b)).collect();
    let all = vec![1u32; small.len()];
    (
        count_per_shell(&shells, &small, 1),
        count_per_shell(&shells, &all, 1),
    )
}

impl ShellRow {
    pub fn percent_change(&self, k: usize) -> Option<f64> {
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
            let pct = r
                .percent_change(k)
                .map_or_else(|| "n/a".to_string(), |p| format!("{p:+.1}%"));
            s += &format!(" {pct} ({}) |", r.last[k]);
        }
        s += "\n";
    }
    s
}

/// One row per scene and shell: initial and final small counts, particles, percent change.
pub fn shells_csv(rows: &[ShellRow]) -> String {
    let mut csv =
        String::from("scene,shell,small_initial,small_final,particles_final,percent_change\n");
    for r in rows {
        for k in 0..SHELLS {
            csv += &format!(
                "{},{},{},{},{},{}\n",
                r.scene,
                k + 1,
                r.initial[k],
                r.last[k],
                r.total[k],
                r.percent_change(k).unwrap_or(f64::NAN)
            );
        }
    }
    csv
}
