//! ParaView files: one ASCII VTK PolyData (.vtp) per snapshot (points with radius, species and
//! velocity) and a .pvd collection that makes them a time series.

use glam::DVec3;
use std::fmt::Write as _;

pub struct Points<'a> {
    pub pos: &'a [DVec3],
    pub vel: &'a [DVec3],
    pub radius: &'a [f64],
    pub species: &'a [u32],
}

pub fn vtp(p: &Points) -> String {
    let n = p.pos.len();
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
<PolyData><Piece NumberOfPoints="{n}" NumberOfVerts="{n}">
<PointData Scalars="radius">
<DataArray type="Float64" Name="radius" format="ascii">"#
    );
    for r in p.radius {
        let _ = write!(s, "{r} ");
    }
    let _ = writeln!(
        s,
        "\n</DataArray>\n<DataArray type=\"Int32\" Name=\"species\" format=\"ascii\">"
    );
    for k in p.species {
        let _ = write!(s, "{k} ");
    }
    let _ = writeln!(s, "\n</DataArray>\n<DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">");
    for v in p.vel {
        let _ = write!(s, "{} {} {} ", v.x, v.y, v.z);
    }
    let _ = writeln!(s, "\n</DataArray>\n</PointData>\n<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">");
    for x in p.pos {
        let _ = write!(s, "{} {} {} ", x.x, x.y, x.z);
    }
    let _ = writeln!(s, "\n</DataArray></Points>\n<Verts><DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">");
    for i in 0..n {
        let _ = write!(s, "{i} ");
    }
    let _ = writeln!(
        s,
        "\n</DataArray><DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">"
    );
    for i in 0..n {
        let _ = write!(s, "{} ", i + 1);
    }
    let _ = writeln!(s, "\n</DataArray></Verts>\n</Piece></PolyData>\n</VTKFile>");
    s
}

/// A .pvd collection: (time, file name relative to the .pvd).
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(
            s,
            r#"<DataSet timestep="{t}" group="" part="0" file="{f}"/>"#
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}
