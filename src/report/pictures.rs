//! PNG pictures of a scene's aggregate: the outside and a cut through the centre-of-mass plane
//! (large red, small yellow), framed on the body rather than on the few escapers.

use super::{render, Snap};
use anyhow::Result;
use std::path::{Path, PathBuf};

/// `NAME-LABEL-outside.png` and `NAME-LABEL-cut.png` for each (label, snapshot).
pub fn write_pictures(
    out: &Path,
    name: &str,
    views: [(&str, &Snap); 3],
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    for (label, s) in views {
        let com = crate::analysis::radial::centre_of_mass(&s.mass, &s.pos);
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
            render::write_png(&path, &render::render(&spheres, com, extent, 600, cut), 600)?;
            files.push(path);
        }
    }
    Ok(())
}
