//! Snapshot CSV: `id,species,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz`, one row per particle.
//! Numbers are written in Rust's shortest round-trip form, so reading a snapshot back is exact.

use crate::scene::particles::{species_index, Particles, Species};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

pub const HEADER: &str = "id,species,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz";

/// Render one scene's particles (of these species) as snapshot CSV.
pub fn to_csv(species: &[Species], p: &Particles) -> String {
    let mut out = String::with_capacity(160 * p.len() + 64);
    out.push_str(HEADER);
    out.push('\n');
    for i in 0..p.len() {
        let sp = &species[p.species[i] as usize];
        let (x, v, w) = (p.pos[i], p.vel[i], p.spin[i]);
        let _ = writeln!(
            out,
            "{i},{},{},{},{},{},{},{},{},{},{},{},{}",
            sp.name, sp.radius, sp.mass, x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z
        );
    }
    out
}

/// One snapshot row, read without a scene (what the report needs).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Line number in the file (1-based), for error messages.
    pub line: usize,
    pub species: String,
    pub radius: f64,
    pub mass: f64,
    pub pos: DVec3,
    pub vel: DVec3,
    pub spin: DVec3,
}

/// What is wrong with a snapshot or particle CSV; lines count from 1 (the header).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    #[error("the first line must be the header `{HEADER}`")]
    Header,
    #[error("line {line} has {found} columns, expected 13")]
    Columns { line: usize, found: usize },
    #[error("line {line}, column {column}: `{text}` is not a finite number")]
    NotFinite {
        line: usize,
        column: usize,
        text: String,
    },
    #[error("line {line}: no species named \"{species}\" in the scene's species list")]
    UnknownSpecies { line: usize, species: String },
    #[error("line {line}: radius {radius} does not match species \"{species}\" (radius {want})")]
    Radius {
        line: usize,
        radius: f64,
        species: String,
        want: f64,
    },
    #[error("cannot read the particle file ({0})")]
    Read(String),
    #[error("{0}")]
    Npy(String),
}

/// Parse snapshot CSV into rows: the header must match and every number be finite. Errors name
/// the line (and column) so the caller can prefix the file.
pub fn parse_rows(text: &str) -> Result<Vec<Row>, SnapshotError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim() == HEADER => {}
        _ => return Err(SnapshotError::Header),
    }
    let mut out = Vec::new();
    for (ln, line) in lines {
        let row = ln + 1;
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 13 {
            return Err(SnapshotError::Columns {
                line: row,
                found: f.len(),
            });
        }
        let num = |k: usize| -> Result<f64, SnapshotError> {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SnapshotError::NotFinite {
                    line: row,
                    column: k + 1,
                    text: f[k].to_string(),
                })
        };
        let v3 = |a: usize| -> Result<DVec3, SnapshotError> {
            Ok(DVec3::new(num(a)?, num(a + 1)?, num(a + 2)?))
        };
        out.push(Row {
            line: row,
            species: f[1].to_string(),
            radius: num(2)?,
            mass: num(3)?,
            pos: v3(4)?,
            vel: v3(7)?,
            spin: v3(10)?,
        });
    }
    Ok(out)
}

/// Parse snapshot CSV against a scene's species; radii must agree with the species table.
pub fn parse_particles(text: &str, species: &[Species]) -> Result<Particles, SnapshotError> {
    particles_of(parse_rows(text)?, species)
}

/// Rows checked against a scene's species; radii must agree with the species table.
fn particles_of(rows: Vec<Row>, species: &[Species]) -> Result<Particles, SnapshotError> {
    let mut out = Particles::default();
    for r in rows {
        let line = r.line;
        let sp =
            species_index(species, &r.species).ok_or_else(|| SnapshotError::UnknownSpecies {
                line,
                species: r.species.clone(),
            })?;
        let want = species[sp as usize].radius;
        if (r.radius - want).abs() > 1e-9 * want {
            return Err(SnapshotError::Radius {
                line,
                radius: r.radius,
                species: r.species,
                want,
            });
        }
        out.push(sp, r.pos, r.vel, r.spin, false);
    }
    Ok(out)
}

pub fn read_particles(path: &Path, species: &[Species]) -> Result<Particles, SnapshotError> {
    let rows = read_rows(path)?;
    particles_of(rows, species)
}

/// The rows of a snapshot file, CSV or (by its `.npy` extension) NumPy, either of them
/// gzip-compressed with `.gz` after its extension (a 10^5-particle pile is some 3 MB so, 15 as
/// CSV).
pub fn read_rows(path: &Path) -> Result<Vec<Row>, SnapshotError> {
    let bytes = std::fs::read(path).map_err(|e| SnapshotError::Read(e.to_string()))?;
    let (bytes, inner) = if path.extension().is_some_and(|x| x == "gz") {
        let mut out = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&bytes[..]), &mut out)
            .map_err(|e| SnapshotError::Read(format!("not a readable gzip file: {e}")))?;
        (
            out,
            Path::new(path.file_stem().unwrap_or_default()).to_path_buf(),
        )
    } else {
        (bytes, path.to_path_buf())
    };
    if inner.extension().is_some_and(|x| x == "npy") {
        super::npy::parse_rows(&bytes)
    } else {
        let text = String::from_utf8(bytes)
            .map_err(|_| SnapshotError::Read("a CSV snapshot must be UTF-8 text".into()))?;
        parse_rows(&text)
    }
}
