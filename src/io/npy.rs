//! Snapshots as NumPy `.npy` (format 1.0): one structured array with a record per particle and
//! the CSV's columns, so `numpy.load(path)["x"]` and most analysis tools read it without a custom
//! parser. Little-endian u4 id, a fixed-width byte string species name (as wide as the longest
//! name), f8 for the rest: exact like the CSV, and about 40 % smaller for P16's names.

use super::snapshot::{Row, SnapshotError};
use crate::scene::particles::{Particles, Species};
use glam::DVec3;

const MAGIC: &[u8] = b"\x93NUMPY";
const FLOATS: [&str; 11] = [
    "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz",
];

/// The dtype description for species names of `width` bytes.
fn descr(width: usize) -> String {
    let mut d = format!("[('id', '<u4'), ('species', '|S{width}')");
    for f in FLOATS {
        d += &format!(", ('{f}', '<f8')");
    }
    d + "]"
}

/// One scene's particles as a .npy file's bytes.
pub fn to_npy(species: &[Species], p: &Particles) -> Vec<u8> {
    let width = species
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let mut header = format!(
        "{{'descr': {}, 'fortran_order': False, 'shape': ({},), }}",
        descr(width),
        p.len()
    );
    // Magic, version, length, header and its newline together a multiple of 64 bytes.
    while !(MAGIC.len() + 4 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let record = 4 + width + 8 * FLOATS.len();
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + header.len() + record * p.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for i in 0..p.len() {
        let sp = &species[p.species[i] as usize];
        out.extend_from_slice(&(i as u32).to_le_bytes());
        let mut name = sp.name.as_bytes().to_vec();
        name.resize(width, 0);
        out.extend_from_slice(&name);
        let (x, v, w) = (p.pos[i], p.vel[i], p.spin[i]);
        for f in [
            sp.radius, sp.mass, x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z,
        ] {
            out.extend_from_slice(&f.to_le_bytes());
        }
    }
    out
}

fn bad(why: impl Into<String>) -> SnapshotError {
    SnapshotError::Npy(why.into())
}

/// Read a .npy snapshot into rows (`line` is the record number from 1). Only the layout
/// `to_npy` writes is accepted; anything else is an error that says what was found.
pub fn parse_rows(bytes: &[u8]) -> Result<Vec<Row>, SnapshotError> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("not a .npy file (no \\x93NUMPY magic)"));
    }
    if bytes[6] != 1 {
        return Err(bad(format!(
            "format version {}.{}; this reads 1.0",
            bytes[6], bytes[7]
        )));
    }
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = bytes
        .get(10..10 + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("the header is cut short or not text"))?;
    let width: usize = header
        .split("('species', '|S")
        .nth(1)
        .and_then(|rest| rest.split('\'').next())
        .and_then(|w| w.parse().ok())
        .ok_or_else(|| bad(format!("no species field in the header {header:?}")))?;
    if !header.contains(&descr(width)) || !header.contains("'fortran_order': False") {
        return Err(bad(format!(
            "the header {header:?} is not a snapshot's (expected descr {})",
            descr(width)
        )));
    }
    let n: usize = header
        .split("'shape': (")
        .nth(1)
        .and_then(|rest| rest.split([',', ')']).next())
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| bad(format!("no one-dimensional shape in the header {header:?}")))?;
    let record = 4 + width + 8 * FLOATS.len();
    let data = &bytes[10 + len..];
    if data.len() != n * record {
        return Err(bad(format!(
            "{n} records of {record} bytes need {} bytes of data, found {}",
            n * record,
            data.len()
        )));
    }
    let mut rows = Vec::with_capacity(n);
    for (k, r) in data.chunks_exact(record).enumerate() {
        let name = &r[4..4 + width];
        let end = name.iter().position(|&b| b == 0).unwrap_or(width);
        let species = std::str::from_utf8(&name[..end])
            .map_err(|_| bad(format!("record {}: the species name is not UTF-8", k + 1)))?
            .to_string();
        let f = |i: usize| {
            let at = 4 + width + 8 * i;
            f64::from_le_bytes(r[at..at + 8].try_into().expect("8 bytes"))
        };
        let v: Vec<f64> = (0..FLOATS.len()).map(f).collect();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!(
                "record {}: {} is not finite",
                k + 1,
                FLOATS[i]
            )));
        }
        rows.push(Row {
            line: k + 1,
            species,
            radius: v[0],
            mass: v[1],
            pos: DVec3::new(v[2], v[3], v[4]),
            vel: DVec3::new(v[5], v[6], v[7]),
            spin: DVec3::new(v[8], v[9], v[10]),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particles() -> (Vec<Species>, Particles) {
        let species = vec![
            Species {
                name: "small".into(),
                radius: 40.0,
                density: 3000.0,
                mass: 8.04e8,
                inertia: 1.0,
                slots: 24,
            },
            Species {
                name: "large".into(),
                radius: 80.0,
                density: 3000.0,
                mass: 6.43e9,
                inertia: 1.0,
                slots: 24,
            },
        ];
        let mut p = Particles::default();
        p.push(
            0,
            DVec3::new(1.5, -2.0, 1e-300),
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::ZERO,
            false,
        );
        p.push(
            1,
            DVec3::new(-7.0, 3.25, 9.0),
            DVec3::ZERO,
            DVec3::new(1e-4, 0.0, -2e-4),
            false,
        );
        (species, p)
    }

    #[test]
    fn a_snapshot_round_trips_exactly_and_the_header_is_aligned() {
        let (species, p) = particles();
        let bytes = to_npy(&species, &p);
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        let rows = parse_rows(&bytes).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].species, "large");
        assert_eq!(rows[0].pos, p.pos[0]);
        assert_eq!(rows[1].spin, p.spin[1]);
        assert_eq!(rows[1].mass, 6.43e9);
    }

    #[test]
    fn damaged_files_say_what_is_wrong() {
        let (species, p) = particles();
        let bytes = to_npy(&species, &p);
        let err = parse_rows(&bytes[..bytes.len() - 3])
            .unwrap_err()
            .to_string();
        assert!(err.contains("bytes of data"), "{err}");
        let err = parse_rows(b"id,species\n").unwrap_err().to_string();
        assert!(err.contains("magic"), "{err}");
    }
}
