//! The fault words the kernels raise, turned into the engine's typed errors.

use super::{buffers, layout, GpuEngine};
use crate::engine::{Engine, EngineError};

impl GpuEngine {
    /// Turn raised fault words into the error for the lowest particle id of the first kind found.
    pub(super) fn check_faults(&mut self) -> Result<(), EngineError> {
        use layout::*;
        let words = self
            .read(&[(&self.buffers.status, (STATUS_WORDS * 4) as u64)])?
            .remove(0);
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(&words);
        let raised = |code: usize| w[4 * code] > 0;
        let at = |code: usize| {
            (
                w[4 * code + 1] as usize,
                w[4 * code + 2] as u64,
                w[4 * code + 3] as usize,
            )
        };
        for code in [
            FAULT_NON_FINITE,
            FAULT_COINCIDENT,
            FAULT_DEEP_OVERLAP,
            FAULT_OVERFLOW,
            FAULT_LIST_OVERFLOW,
        ] {
            if !raised(code) {
                continue;
            }
            let (i, step, other) = at(code);
            let (k, local) = self.ensemble.locate(i);
            let scene = self.ensemble.scenes[k].name.clone();
            self.queue
                .write_buffer(&self.buffers.status, 0, &buffers::status_reset());
            return Err(match code {
                FAULT_NON_FINITE => EngineError::NonFinite {
                    scene,
                    step,
                    particle: local,
                },
                FAULT_COINCIDENT => EngineError::Coincident {
                    scene,
                    step,
                    i: local,
                    j: local + other - i,
                },
                FAULT_DEEP_OVERLAP => {
                    let st = self.state()?;
                    let d = st.pos[i].distance(st.pos[other]);
                    let fraction = (self.ensemble.radius[i] + self.ensemble.radius[other] - d)
                        / self.ensemble.radius[i].min(self.ensemble.radius[other]);
                    EngineError::DeepOverlap {
                        scene,
                        step,
                        i: local,
                        j: local + other - i,
                        fraction,
                    }
                }
                FAULT_LIST_OVERFLOW => EngineError::ListOverflow {
                    scene,
                    step,
                    particle: local,
                    species: self.ensemble.species_name(i),
                    candidates: other,
                    listed: self.ensemble.list_capacity(i),
                    skin: self.ensemble.skin[k],
                },
                _ => EngineError::SlotOverflow {
                    scene,
                    step,
                    particle: local,
                    species: self.ensemble.species_name(i),
                    contacts: other,
                    slots: self.ensemble.slot_count(i),
                },
            });
        }
        Ok(())
    }
}
