//! PNG pictures of an aggregate: an orthographic view from +z with a z-buffer and Lambert
//! shading, whole or cut open at the centre-of-mass plane (large red, small yellow).

use glam::DVec3;

#[derive(Clone, Copy)]
pub struct Sphere {
    pub c: DVec3,
    pub r: f64,
    pub large: bool,
}

/// `cut`: remove everything above z = z_com, showing the cut face flat-shaded.
pub fn render(spheres: &[Sphere], com: DVec3, extent: f64, size: u32, cut: bool) -> Vec<u8> {
    let n = size as usize;
    let mut depth = vec![f64::NEG_INFINITY; n * n];
    let mut rgb = vec![255u8; n * n * 3];
    let scale = size as f64 / (2.0 * extent);
    let light = DVec3::new(-0.4, 0.5, 0.77).normalize();
    for s in spheres {
        let rel = s.c - com;
        if cut && rel.z - s.r > 0.0 {
            continue;
        }
        let (cx, cy) = ((rel.x + extent) * scale, (extent - rel.y) * scale);
        let rp = s.r * scale;
        let (x0, x1) = (
            (cx - rp).floor().max(0.0) as usize,
            ((cx + rp).ceil() as usize).min(n - 1),
        );
        let (y0, y1) = (
            (cy - rp).floor().max(0.0) as usize,
            ((cy + rp).ceil() as usize).min(n - 1),
        );
        let base: [f64; 3] = if s.large {
            [220.0, 40.0, 30.0]
        } else {
            [245.0, 205.0, 40.0]
        };
        for py in y0..=y1 {
            for px in x0..=x1 {
                let (dx, dy) = (
                    (px as f64 + 0.5 - cx) / scale,
                    (cy - py as f64 - 0.5) / scale,
                );
                let h2 = s.r * s.r - dx * dx - dy * dy;
                if h2 < 0.0 {
                    continue;
                }
                let h = h2.sqrt();
                let (front, back) = (rel.z + h, rel.z - h);
                let (z, shade) = if cut && front > 0.0 {
                    if back > 0.0 {
                        continue;
                    }
                    (0.0, 0.8)
                } else {
                    let normal = DVec3::new(dx, dy, h) / s.r;
                    (front, 0.25 + 0.75 * normal.dot(light).max(0.0))
                };
                let k = py * n + px;
                if z > depth[k] {
                    depth[k] = z;
                    for ch in 0..3 {
                        rgb[3 * k + ch] = (base[ch] * shade).clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
    }
    rgb
}

pub fn write_png(path: &std::path::Path, rgb: &[u8], size: u32) -> anyhow::Result<()> {
    use anyhow::Context;
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size, size);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header()?;
    w.write_image_data(rgb)
        .with_context(|| format!("cannot write {}", path.display()))
}
