//! Checkpoints: the complete engine state in a small binary format with a checksum, written
//! atomically (temporary file, fsync, rename) so a crash never leaves a half-written checkpoint
//! under the real name.

use crate::engine::gravity_budget::SceneBudget;
use crate::engine::{EngineState, Slot};
use crate::physics::pair::History;
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// Version 1; version 2 appends the gravity budget (written only where a scene has a tolerance,
/// so runs without one write the same bytes as before); version 3 adds what an extrapolated
/// hold needs (the evaluation before the last: its step, the evaluations since the last change
/// from outside, and where it saw the particles), written only where a scene extrapolates;
/// version 4 follows its magic with a flags word (bit 0: the version 3 fields are present) and
/// appends where the kept tree cells were built (`EngineState::tree_origin`), written only where
/// a scene's tree keeps its cells.
const MAGIC: &[u8; 8] = b"RPCKPT01";
const MAGIC_BUDGET: &[u8; 8] = b"RPCKPT02";
const MAGIC_LINEAR: &[u8; 8] = b"RPCKPT03";
const MAGIC_TREE: &[u8; 8] = b"RPCKPT04";

/// FNV-1a, 64 bit: enough to catch truncation and bit rot; not a security measure.
pub fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

struct Writer(Vec<u8>);
impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn v3(&mut self, v: DVec3) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn v3s(&mut self, v: &[DVec3]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.v3(*x));
    }
}

/// Why a checkpoint cannot be read back.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("not a rubblepile checkpoint (bad header)")]
    NotACheckpoint,
    #[error("checksum mismatch: the checkpoint is truncated or corrupted")]
    Checksum,
    #[error("the checkpoint ends early")]
    EndsEarly,
    #[error("the checkpoint holds an impossible array length")]
    ImpossibleLength,
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    In {
        path: std::path::PathBuf,
        source: Box<CheckpointError>,
    },
}

struct Reader<'a>(&'a [u8]);
impl Reader<'_> {
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        if self.0.len() < 8 {
            return Err(CheckpointError::EndsEarly);
        }
        let (h, t) = self.0.split_at(8);
        self.0 = t;
        Ok(u64::from_le_bytes(h.try_into().expect("8 bytes")))
    }
    fn f64(&mut self) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn v3(&mut self) -> Result<DVec3, CheckpointError> {
        Ok(DVec3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn len(&mut self) -> Result<usize, CheckpointError> {
        let n = self.u64()? as usize;
        if n > self.0.len() {
            return Err(CheckpointError::ImpossibleLength);
        }
        Ok(n)
    }
    fn v3s(&mut self) -> Result<Vec<DVec3>, CheckpointError> {
        let n = self.len()?;
        (0..n).map(|_| self.v3()).collect()
    }
}

pub fn encode(st: &EngineState) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(
        64 + st.pos.len() * 200 + st.slots.len() * 88,
    ));
    let budget = !st.gravity_budget.is_empty();
    let linear = budget && !st.gravity_origin_prev.is_empty();
    let tree = budget && !st.tree_origin.is_empty();
    w.0.extend_from_slice(match (budget, linear, tree) {
        (_, _, true) => MAGIC_TREE,
        (_, true, false) => MAGIC_LINEAR,
        (true, false, false) => MAGIC_BUDGET,
        (false, _, _) => MAGIC,
    });
    if tree {
        w.u64(u64::from(linear));
    }
    w.u64(st.step);
    for v in [&st.pos, &st.vel, &st.spin, &st.acc, &st.spin_acc] {
        w.v3s(v);
    }
    w.u64(st.slots.len() as u64);
    for s in &st.slots {
        w.u64(s.partner as u64);
        w.v3(s.history.s);
        w.v3(s.history.n_old);
        w.v3(s.history.theta_r);
        w.f64(s.history.theta_t);
    }
    for v in [&st.dissipated, &st.peak_overlap] {
        w.u64(v.len() as u64);
        v.iter().for_each(|x| w.f64(*x));
    }
    w.u64(st.overflow.len() as u64);
    st.overflow.iter().for_each(|x| w.u64(*x as u64));
    if budget {
        w.v3s(&st.gravity_origin);
        w.u64(st.gravity_budget.len() as u64);
        for b in &st.gravity_budget {
            w.f64(b.limit2);
            w.f64(b.floor2);
            w.f64(b.worst2);
            w.u64(b.last);
            w.u64(b.evaluations);
            if linear {
                w.u64(b.prev);
                w.u64(b.since_void);
            }
        }
        if linear {
            w.v3s(&st.gravity_origin_prev);
        }
        if tree {
            w.v3s(&st.tree_origin);
        }
    }
    let sum = checksum(&w.0);
    w.u64(sum);
    w.0
}

pub fn decode(bytes: &[u8]) -> Result<EngineState, CheckpointError> {
    let known = |m: &[u8]| {
        [MAGIC, MAGIC_BUDGET, MAGIC_LINEAR, MAGIC_TREE]
            .iter()
            .any(|k| m == &k[..])
    };
    if bytes.len() < MAGIC.len() + 8 || !known(&bytes[..8]) {
        return Err(CheckpointError::NotACheckpoint);
    }
    let budget = &bytes[..8] != MAGIC;
    let tree = &bytes[..8] == MAGIC_TREE;
    let mut linear = &bytes[..8] == MAGIC_LINEAR;
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    if checksum(body) != stored {
        return Err(CheckpointError::Checksum);
    }
    let mut r = Reader(&body[8..]);
    if tree {
        linear = r.u64()? & 1 != 0;
    }
    let step = r.u64()?;
    let (pos, vel, spin, acc, spin_acc) = (r.v3s()?, r.v3s()?, r.v3s()?, r.v3s()?, r.v3s()?);
    let ns = r.len()?;
    let mut slots = Vec::with_capacity(ns);
    for _ in 0..ns {
        let partner = r.u64()? as u32;
        let history = History {
            s: r.v3()?,
            n_old: r.v3()?,
            theta_r: r.v3()?,
            theta_t: r.f64()?,
        };
        slots.push(Slot { partner, history });
    }
    let mut f64s = || -> Result<Vec<f64>, CheckpointError> {
        let n = r.len()?;
        (0..n).map(|_| r.f64()).collect()
    };
    let dissipated = f64s()?;
    let peak_overlap = f64s()?;
    let n = r.len()?;
    let overflow = (0..n)
        .map(|_| r.u64().map(|v| v as u32))
        .collect::<Result<_, _>>()?;
    let (mut gravity_origin, mut gravity_budget) = (Vec::new(), Vec::new());
    let (mut gravity_origin_prev, mut tree_origin) = (Vec::new(), Vec::new());
    if budget {
        gravity_origin = r.v3s()?;
        let scenes = r.len()?;
        for _ in 0..scenes {
            let mut b = SceneBudget {
                limit2: r.f64()?,
                floor2: r.f64()?,
                worst2: r.f64()?,
                last: r.u64()?,
                evaluations: r.u64()?,
                ..Default::default()
            };
            if linear {
                (b.prev, b.since_void) = (r.u64()?, r.u64()?);
            }
            gravity_budget.push(b);
        }
        if linear {
            gravity_origin_prev = r.v3s()?;
        }
        if tree {
            tree_origin = r.v3s()?;
        }
    }
    Ok(EngineState {
        step,
        pos,
        vel,
        spin,
        acc,
        spin_acc,
        slots,
        dissipated,
        peak_overlap,
        overflow,
        gravity_origin,
        gravity_budget,
        gravity_origin_prev,
        tree_origin,
    })
}

/// Write `bytes` to `path` so that `path` is either the old file or the complete new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    if let Some(dir) = path.parent() {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

pub fn save(path: &Path, st: &EngineState) -> std::io::Result<()> {
    write_atomic(path, &encode(st))
}

pub fn load(path: &Path) -> Result<EngineState, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes).map_err(|e| CheckpointError::In {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}
