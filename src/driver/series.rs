//! series.csv: one row per sample per scene, and its truncation to a checkpoint on resume.

use crate::analysis::sorting;
use crate::engine::Diagnostics;
use crate::io::checkpoint;
use anyhow::{Context, Result};

pub const SERIES_HEADER: &str = "scene,name,step,time,kinetic_translational,kinetic_rotational,gravitational,spring,dissipated,total_energy,px,py,pz,lx,ly,lz,contacts,max_overlap_fraction,slot_overflows";

/// The column of the tree's force error measured at each sample (tree scenes with a tolerance).
pub const TREE_ERROR_COLUMN: &str = "tree_error";

/// The header; runs with a spin-up step add the spin columns (analysis::spin), runs with a
/// tree scene held to a tolerance the tree's measured error.
pub fn series_header(with_spin: bool, with_tree_error: bool) -> String {
    let spin = if with_spin {
        format!(",{}", crate::analysis::spin::CSV_HEADER)
    } else {
        String::new()
    };
    let tree = if with_tree_error {
        format!(",{TREE_ERROR_COLUMN}")
    } else {
        String::new()
    };
    format!("{SERIES_HEADER},{}{spin}{tree}", sorting::CSV_HEADER)
}

/// The columns a series with the given header holds beyond the common ones: (spin, tree
/// error); None for a header no layout of this version writes.
pub fn optional_columns(header: &str) -> Option<(bool, bool)> {
    let spin = header.contains(crate::analysis::spin::CSV_HEADER);
    let tree = header.ends_with(&format!(",{TREE_ERROR_COLUMN}"));
    (series_header(spin, tree) == header).then_some((spin, tree))
}

/// Whether a run's series carries the tree-error column.
pub(super) fn has_tree_error(scenes: &[crate::scene::Scene]) -> bool {
    scenes.iter().any(|s| s.tree_accuracy.is_some())
}

/// The largest tree error per scene index over the series' rows (a resumed run's rows before
/// the resume included); None where a scene has none.
pub(super) fn largest_tree_errors(
    path: &std::path::Path,
    scenes: usize,
) -> Result<Vec<Option<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let mut worst = vec![None; scenes];
    let Some(col) = header.split(',').position(|c| c == TREE_ERROR_COLUMN) else {
        return Ok(worst);
    };
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        let scene = fields.first().and_then(|f| f.parse::<usize>().ok());
        let err = fields.get(col).and_then(|f| f.parse::<f64>().ok());
        if let (Some(k), Some(err)) = (scene, err) {
            if let Some(w) = worst.get_mut(k) {
                *w = Some(w.map_or(err, |w: f64| w.max(err)));
            }
        }
    }
    Ok(worst)
}

/// The axis (None: the principal axis of largest inertia at each sample) and shedding radius of
/// a scene's first spin-up step: what its spin columns measure.
pub(super) fn spin_columns(scene: &crate::scene::Scene) -> Option<(Option<glam::DVec3>, f64)> {
    scene.protocol.iter().find_map(|p| match p {
        crate::config::ProtocolStep::SpinUp(s) => {
            Some((crate::analysis::spin::fixed_axis(&s.axis), s.shed_radius))
        }
        _ => None,
    })
}

pub(super) fn series_row(d: &Diagnostics, name: &str) -> String {
    let [px, py, pz] = d.momentum;
    let [lx, ly, lz] = d.angular_momentum;
    format!(
        "{},{name},{},{},{},{},{},{},{},{},{px},{py},{pz},{lx},{ly},{lz},{},{},{}",
        d.scene,
        d.step,
        d.time,
        d.kinetic_translational,
        d.kinetic_rotational,
        d.gravitational,
        d.spring,
        d.dissipated,
        d.total_energy(),
        d.contacts,
        d.max_overlap_fraction,
        d.slot_overflows
    )
}

/// Keep the series rows up to and including `step` (what the checkpoint had seen).
pub(super) fn truncate_series(path: &std::path::Path, step: u64) -> Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        let keep = i == 0
            || line
                .split(',')
                .nth(2)
                .and_then(|s| s.parse::<u64>().ok())
                .is_some_and(|s| s <= step);
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    checkpoint::write_atomic(path, out.as_bytes())
        .with_context(|| format!("cannot rewrite {}", path.display()))
}
