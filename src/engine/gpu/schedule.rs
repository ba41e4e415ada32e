//! The step schedule: which dispatches take the state from one step to the next, in each GPU
//! design, and how they are recorded into compute passes.

use super::{kernels, Design, GpuEngine};

/// Steps one scene-loop dispatch runs. On lavapipe (Mesa 22.3.6) a dispatch looping more than
/// about 64 steps of a 1000-particle scene (some 650 workgroup barriers) silently lost whole
/// steps in scenes that filled the workgroup (tests/gpu_scene_loop.rs found it; whether llvmpipe
/// or this shader is at fault is not known); at 16 the runs equal the CPU bit for bit.
pub(super) const SCENE_LOOP_STEPS_PER_DISPATCH: u64 = 16;

/// Steps recorded into one command buffer; bounds its size, not the work per submit.
pub(super) const STEPS_PER_SUBMIT: u64 = 256;

impl GpuEngine {
    /// Grid, gravity and contacts at the current positions and predicted velocities (the
    /// initial evaluation; steps record theirs through `for_each_dispatch`).
    pub(super) fn record_forces(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.uses_lists {
            self.kernels.build_grid.dispatch(pass, 0, self.step);
        } else if self.uses_contacts {
            self.kernels.cell_ids.dispatch(pass, 0, self.step);
            self.kernels.prefix_sum.dispatch(pass, 0, self.step);
            self.kernels.scatter.dispatch(pass, 0, self.step);
        }
        if self.uses_gravity {
            self.kernels.record_gravity(pass, self.step);
        }
        if self.uses_contacts {
            self.kernels
                .contacts
                .dispatch(pass, (self.step % 2) as usize, self.step);
        }
    }

    /// Call `f(name, kernel, parity, step)` for each dispatch that takes the state from step `s0`
    /// to `s1`, in order; `step` is the step the dispatch completes. The kick of one step and the
    /// kick-drift of the next run as one kernel; only the first kick-drift and the last kick stand
    /// alone. kick_drift bins the new positions (or, with Verlet lists, asks for a rebuild when a
    /// particle has moved far enough, and build_grid bins only the scenes that asked). With gravity impulses, gravity runs only at
    /// block ends and half-impulses close and open each block.
    pub(super) fn for_each_dispatch<'k>(
        &'k self,
        s0: u64,
        s1: u64,
        mut f: impl FnMut(&'static str, &'k kernels::Kernel, usize, u64),
    ) {
        let impulses = self.ensemble.gravity_impulses();
        let k = &self.kernels;
        if impulses && self.ensemble.is_gravity_step(s0) {
            f("gravity_impulse", &k.gravity_impulse, 0, s0);
        }
        f("kick_drift", &k.kick_drift, 0, s0 + 1);
        for s in s0..s1 {
            let done = s + 1;
            if self.uses_lists {
                f("build_grid", &k.build_grid, 0, done);
            } else if self.uses_contacts {
                f("prefix_sum", &k.prefix_sum, 0, done);
                f("scatter", &k.scatter, 0, done);
            }
            let block_end = impulses && self.ensemble.is_gravity_step(done);
            if self.uses_gravity && (!impulses || block_end) {
                f("gravity", &k.gravity, 0, done);
                if let Some(c) = &k.gravity_combine {
                    f("gravity_combine", c, 0, done);
                }
                for (name, t) in &k.tree {
                    f(name, t, 0, done);
                }
                if let Some(b) = &k.gravity_budget {
                    f("gravity_budget", b, 0, done);
                }
            }
            if self.uses_contacts {
                // Step s + 1 reads the slots step s wrote.
                f("contacts", &k.contacts, (s % 2) as usize, done);
            }
            if done < s1 {
                let fused = if block_end {
                    &k.kick_kick_drift_impulses
                } else {
                    &k.kick_kick_drift
                };
                f("kick_kick_drift", fused, 0, done);
            } else {
                f("kick", &k.kick, 0, done);
                if block_end {
                    f("gravity_impulse", &k.gravity_impulse, 0, done);
                }
            }
        }
    }

    /// Record the steps from `s0` to `s0 + steps` in this engine's design.
    pub(super) fn record(&self, pass: &mut wgpu::ComputePass<'_>, s0: u64, steps: u64) {
        match &self.kernels.scene_loop {
            Some(k) if self.design == Design::SceneLoop => {
                let mut s = s0;
                while s < s0 + steps {
                    let n = (s0 + steps - s).min(SCENE_LOOP_STEPS_PER_DISPATCH);
                    k.dispatch_chunk(pass, s + 1, n);
                    s += n;
                }
            }
            _ => self.for_each_dispatch(s0, s0 + steps, |_, k, parity, at| {
                k.dispatch(pass, parity, at)
            }),
        }
    }

    /// Host time to record one step's dispatches into a compute pass (mean of `steps` steps
    /// recorded and dropped unsubmitted), for the bench.
    pub fn host_record_seconds_per_step(&self, steps: u32) -> f64 {
        let mut enc = self.device.create_command_encoder(&Default::default());
        let t0 = std::time::Instant::now();
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.record(&mut pass, self.step, steps as u64);
        }
        let secs = t0.elapsed().as_secs_f64() / steps as f64;
        drop(enc);
        secs
    }

    /// Dispatches per step in `advance` (averaged over one submit of STEPS_PER_SUBMIT steps),
    /// for the bench.
    pub fn dispatches_per_step(&self) -> f64 {
        if self.design == Design::SceneLoop {
            return 1.0 / SCENE_LOOP_STEPS_PER_DISPATCH as f64;
        }
        let mut n = 0;
        self.for_each_dispatch(0, STEPS_PER_SUBMIT, |_, _, _, _| n += 1);
        n as f64 / STEPS_PER_SUBMIT as f64
    }
}
