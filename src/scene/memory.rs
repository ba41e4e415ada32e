//! What a scene costs in memory, estimated before anything is allocated, so that a scene that
//! cannot fit is refused at once with the estimate and the limit.
//!
//! Almost all of it is the contact-history slots (`max_contacts_per_particle` per particle, or a
//! species' `max_contacts`):
//! - host (every engine keeps the state there; the CPU engine steps it): the state's slots, the
//!   CPU engine's second set it writes each step, the copy a checkpoint or snapshot takes and
//!   the checkpoint's bytes: four sets of `Slot`s, plus about 1 kB of per-particle arrays. With
//!   24 slots that is 9.5 kB a particle, the peak resident memory measured on the CPU engine
//!   (between 10^4 and 4 10^4 particles);
//! - GPU (f64 forces): two slot buffers (ping-pong) and the readback staging copy, 96 B a slot
//!   each, the Verlet lists (3 ids a slot and 16 a particle, ensemble::LIST_PER_SLOT), plus
//!   about 1.3 kB of other per-particle buffers.
//!
//! `slots` below is the total of all particles' slots.

use crate::engine::Slot;

/// Host bytes a scene of `n` particles with `slots` contact slots in all needs at its peak.
pub fn host_bytes(n: u64, slots: u64) -> f64 {
    4.0 * slots as f64 * std::mem::size_of::<Slot>() as f64 + 1024.0 * n as f64
}

/// GPU bytes a particle of a tree scene adds (shaders/tree_build.wgsl): room for four cells
/// (16 B of indices and 16 f64 each, layout::tree_cell_capacity), two sort entries, its levels,
/// its count of earlier cells and its leaf.
pub const GPU_TREE_BYTES: f64 = 4.0 * (16.0 + 128.0) + 2.0 * 16.0 + 16.0 + 4.0 + 4.0;

/// GPU buffer bytes of the same scene (f64 forces; f32 forces need less), with or without
/// tree gravity.
pub fn gpu_bytes(n: u64, slots: u64, tree: bool) -> f64 {
    use crate::engine::ensemble::{LIST_EXTRA, LIST_PER_SLOT};
    let tree = if tree { GPU_TREE_BYTES } else { 0.0 };
    let lists = 4.0 * (LIST_PER_SLOT as f64 * slots as f64 + LIST_EXTRA as f64 * n as f64);
    3.0 * slots as f64 * 96.0 + lists + (1280.0 + tree) * n as f64
}

/// This machine's physical memory in bytes (Linux; None where it cannot be read).
pub fn physical_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024.0)
}

/// Bytes as a person reads them.
pub fn readable(bytes: f64) -> String {
    let gib = bytes / (1u64 << 30) as f64;
    if gib >= 1024.0 {
        format!("{:.1} TiB", gib / 1024.0)
    } else if gib >= 1.0 {
        format!("{gib:.1} GiB")
    } else {
        format!("{:.0} MiB", bytes / (1u64 << 20) as f64)
    }
}

/// Why `n` particles cannot be run here, if they cannot: more host memory than the machine has.
pub fn refusal(n: u64, slots: u64, physical: Option<f64>) -> Option<String> {
    let need = host_bytes(n, slots);
    let have = physical?;
    (need > have).then(|| {
        let fit = (have / (need / n as f64)) as u64;
        format!(
            "{n} particles need about {} of memory ({:.1} kB each, mostly {:.0} contact-history slots); this machine has {}, enough for about {fit}. Use fewer particles, or fewer slots (max_contacts_per_particle, or a species' max_contacts)",
            readable(need),
            need / n as f64 / 1000.0,
            slots as f64 / n as f64,
            readable(have)
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_the_measured_9_5_kb_a_particle_and_refuses_what_cannot_fit() {
        let per = host_bytes(1, 24);
        assert!((per - 9.5e3).abs() < 0.1e3, "{per}");
        // 10^6 particles fit in 24 GiB; 3e9 do not, and the message says what would.
        let gib24 = 24.0 * (1u64 << 30) as f64;
        assert!(refusal(1_000_000, 24_000_000, Some(gib24)).is_none());
        let no = refusal(3_000_000_000, 72_000_000_000, Some(gib24)).expect("refused");
        assert!(no.contains("25.8 TiB") && no.contains("24.0 GiB"), "{no}");
        assert!(no.contains("enough for about 2720629"), "{no}");
        assert!(refusal(3_000_000_000, 72_000_000_000, None).is_none());
        // On an 80 GiB GPU, f64 forces: about 10^7 particles.
        let fit = 80.0 * (1u64 << 30) as f64 / gpu_bytes(1, 24, true);
        assert!((9e6..1.2e7).contains(&fit), "{fit}");
    }
}
