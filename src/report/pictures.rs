//! PNG pictures of a scene's aggregate: the outside and a cut through the centre-of-mass plane
//! (large red, small yellow), framed on the body rather than on the few escapers; for a spin-up
//! run also the views along its spin axis (pole-on) and across it (edge-on, the axis up).

use super::{render, Snap};
use anyhow::Result;
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};

/// `NAME-LABEL-outside.png` and `NAME-LABEL-cut.png` for each (label, snapshot), seen from +z;
/// with a spin `axis` also `NAME-LABEL-pole.png` (seen along it) and `NAME-LABEL-edge.png`
/// (seen across it, the axis pointing up).
pub fn write_pictures(
    out: &Path,
    name: &str,
    views: [(&str, &Snap); 3],
    axis: Option<DVec3>,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    for (label, s) in views {
        let com = crate::analysis::radial::centre_of_mass(&s.mass, &s.pos);
        let small = s.is_small();
        // About the centre of mass, so that a view's rotation turns the body in place.
        let centred: Vec<render::Sphere> = (0..s.pos.len())
            .map(|i| render::Sphere {
                c: s.pos[i] - com,
                r: s.radius[i],
                large: !small[i],
            })
            .collect();
        let mut looks = vec![("outside", None, false), ("cut", None, true)];
        if let Some(a) = axis {
            looks.extend([
                ("pole", Some(pole_on(a)), false),
                ("edge", Some(edge_on(a)), false),
            ]);
        }
        for (view, frame, cut) in looks {
            let spheres: Vec<render::Sphere> = match frame {
                Some(f) => centred
                    .iter()
                    .map(|sp| render::Sphere { c: f * sp.c, ..*sp })
                    .collect(),
                None => centred.clone(),
            };
            let path = out.join(format!("{name}-{label}-{view}.png"));
            let extent = framing(&spheres);
            let image = render::render(&spheres, DVec3::ZERO, extent, 600, cut);
            render::write_png(&path, &image, 600)?;
            files.push(path);
        }
    }
    Ok(())
}

/// Half the picture's width for spheres about the centre: the body, not the few escapers (the
/// 98th percentile of the extent in the image plane, plus a tenth).
fn framing(spheres: &[render::Sphere]) -> f64 {
    let mut ext: Vec<f64> = spheres
        .iter()
        .map(|s| s.c.truncate().abs().max_element() + s.r)
        .collect();
    ext.sort_by(f64::total_cmp);
    ext[(ext.len() * 98 / 100).min(ext.len() - 1)] * 1.1
}

/// The rotation that takes the unit `axis` to +z (the viewer looks down it): rows e1, e2, axis.
fn pole_on(axis: DVec3) -> DMat3 {
    let a = axis.normalize();
    let e1 = a.any_orthonormal_vector();
    DMat3::from_cols(e1, a.cross(e1), a).transpose()
}

/// The rotation that puts the unit `axis` along +y (up in the picture), seen from the side.
fn edge_on(axis: DVec3) -> DMat3 {
    let a = axis.normalize();
    let e1 = a.any_orthonormal_vector();
    // Rows e1 (right), a (up), e1 x a (towards the viewer): a right-handed frame.
    DMat3::from_cols(e1, a, e1.cross(a)).transpose()
}

/// The direction of a snapshot's orbital angular momentum about its centre of mass (the spin
/// axis of a spinning pile), or None if it hardly turns.
pub fn spin_axis(s: &Snap) -> Option<DVec3> {
    let com = crate::analysis::radial::centre_of_mass(&s.mass, &s.pos);
    let total: f64 = s.mass.iter().sum();
    let v_com = (0..s.pos.len())
        .map(|i| s.mass[i] * s.vel[i])
        .sum::<DVec3>()
        / total;
    let l: DVec3 = (0..s.pos.len())
        .map(|i| s.mass[i] * (s.pos[i] - com).cross(s.vel[i] - v_com))
        .sum();
    (l.length() > 0.0).then(|| l.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_frames_put_the_axis_where_they_say() {
        for a in [DVec3::Z, DVec3::X, DVec3::new(0.3, -0.5, 0.8).normalize()] {
            let p = pole_on(a);
            assert!((p * a - DVec3::Z).length() < 1e-15, "{a}");
            assert!((p.determinant() - 1.0).abs() < 1e-15);
            let e = edge_on(a);
            assert!((e * a - DVec3::Y).length() < 1e-15, "{a}");
            assert!((e.determinant() - 1.0).abs() < 1e-15);
        }
    }
}
